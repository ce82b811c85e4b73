// One volume's transfer function sampled for one step: the table every backend lays out in its
// own way (the CPU kernel's Lut, the GLSL backend's textures), and the integral of its
// extinction that integrates a stiff segment (an opacity reaching 1) exactly.
//
// Entries: n nodes over the TF's point range [lo, hi] (node i at lo + (hi - lo) i / (n - 1)),
// each with its colour, opacity per unit distance a, the opacity and optical depth of a full
// step ds. Between nodes the table's opacity is linear (the TF is piecewise linear; 4096
// nodes resolve its points), and outside [lo, hi] it is the end value.
//
// Opacity 1 (most CT presets end there): the extinction sigma = -ln(1 - a) / u is infinite
// where a = 1, but its integral over a cell in which a rises linearly to 1 is finite:
// int_0^1 -ln(v) dv = 1. The prefix P(x) = int_0^x sigma (x the table coordinate) is taken in
// closed form cell by cell, so a segment along which the scalar goes linearly from xf to xb
// has the optical depth len (P(xb) - P(xf)) / (xb - xf) exactly, wherever the samples fall.
// Cells where a = 1 at both ends are opaque: they are counted apart (`opaque`) and weigh
// sigma_cap = kTauMax / ds each, so P stays finite and a segment that ends one-tenth of a
// step into an opaque stretch still comes out opaque.
#pragma once

#include <string>

#include <cmath>
#include <cstdint>
#include <vector>

#include "transfer_functions/transfer_function.h"

namespace mvr {

// Optical depth that stands for an opaque step: exp(-kOpaqueDepth) is 0 in float, and the
// finite value keeps colour weights (tau_v / sum tau) defined when a sample is fully opaque.
constexpr double kOpaqueDepth = 1e4;

// From this opacity per unit distance on, a sample is stiff: its step is integrated over its
// segment (the scalars at its two ends and P) instead of by its midpoint. Below it the
// midpoint rule's error is second order and small; above it -ln(1 - a) bends too fast (at
// a = 1 the midpoint makes a whole step opaque). Each stiff sample has an optical depth of at
// least ln(4) ds / u, so a ray meets at most about 3.3 u / ds of them before termination
// (0.99): a few at the default steps.
constexpr double kStiffOpacity = 0.75;

struct TfTable {
    int n = 1;
    double lo = 0, hi = 0;  // the TF's point range (rescaled scalars)
    double ds = 1, unit = 1;
    // Stored scalar -> table coordinate x = stored * k + k0 (node i at x = i), in double.
    double k = 0, k0 = 0;
    std::vector<float> r, g, b;
    std::vector<double> opacity;  // a per unit distance at each node, in [0, 1]
    std::vector<float> alpha;     // opacity of a full step ds
    std::vector<float> tau;       // optical depth of a full step (kOpaqueDepth at a = 1)
    // P at each node (the finite part: cells with a < 1 somewhere, in closed form) and the
    // count of opaque cells up to it; P(x) = prefix + opaque * sigma_cap.
    std::vector<double> prefix, opaque;
    // The colour-weighted integral Q = int c sigma over the finite cells (each cell's colour
    // the mean of its nodes'): a stretch with no opaque cell has the mean colour dQ / dP.
    std::vector<double> qr, qg, qb;
    double sigma_cap = 1;  // kOpaqueDepth / ds
    bool any_opaque = false;  // an opaque cell, or an opaque end value beyond the range
    // Per node, for a segment's entry into an opaque stretch without a search: the first
    // opaque cell at or after it (n: none) and the top of the last one at or below it (-1:
    // none); cell j (nodes j, j + 1) is opaque when a = 1 at both.
    std::vector<int> next_opaque, prev_opaque;
    // Stiff entries (opacity >= kStiffOpacity): whether there are any, and the least
    // full-step opacity and optical depth among them, which the kernels compare a sample's
    // entry with (alpha_stiff for an entry's alpha, tau_stiff for its depth).
    bool any_stiff = false;
    float alpha_stiff = 2, tau_stiff = INFINITY;

    // The continuous table coordinate of a stored scalar, clamped to [0, n - 1] (the TF is
    // constant outside its range).
    double coord(double stored) const;
    // The extinction integral from node 0 to coordinate x: finite part and opaque cells
    // (fractional within a cell; closed form), and Q where q is given; outside [0, n - 1]
    // it goes on with the end node's values.
    void prefix_at(double x, double* finite, double* opaque_cells, double q[3] = nullptr) const;
    // Optical depth of a segment of length len (world units, >= 0) along which the stored
    // scalar goes linearly from sf to sb; capped at kOpaqueDepth. NaN ends: 0.
    double segment_depth(double sf, double sb, double len) const;
    // Where a segment from table coordinate xf to xb first meets an opaque cell (a = 1 at
    // both its ends, or an opaque end value beyond the range); NaN where it meets none.
    double opaque_entry(double xf, double xb) const;
    // The opaque cells up to coordinate x (prefix_at's count alone, without the logarithms).
    double opaque_at(double x) const;
    // The node nearest a stored scalar, as the kernels look entries up, and its colour and
    // opacity per unit distance.
    int nearest(double stored) const;
    Rgb color(double stored) const;
    double nearest_opacity(double stored) const { return opacity[nearest(stored)]; }
};

// Samples `tf` for steps of ds (> 0) on n >= 1 nodes, stored scalars rescaled by slope and
// intercept. Every backend's table comes from here.
TfTable sample_tf_table(const TransferFunction& tf, double slope, double intercept, double ds, int n);

// What sample_tf_table(tf, slope, intercept, ds, n) depends on, as one cache key for every
// backend that lays the table out (the CPU's Lut, GL's texture rows): `tf_key` is
// tf.cache_key(). Equal keys give equal tables.
std::string tf_table_key(const std::string& tf_key, double slope, double intercept, double ds, int n);

// A stiff sample's segment from stored scalar sf to sb (linear in between) of length len: its
// part in front of an opaque stretch with the optical depth exact from P and the
// extinction-weighted colour dQ / dP, then, where it enters one, the stretch's colour for the
// light left. Its optical depth and effective colour (premultiplied colour over opacity).
struct StiffSegment {
    double tau = 0;
    float r = 0, g = 0, b = 0;
};
StiffSegment stiff_segment(const TfTable& t, double sf, double sb, double len);

// A segment's optical depth tau over length len with a mask fraction m < 1 scaling its mean
// opacity per unit distance u ("opacity times mask", as the one-sample rule does).
double masked_depth(double tau, double m, double len, double u);

}  // namespace mvr
