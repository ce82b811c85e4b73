// Pre-integrated transfer functions (Engel, Kraus, Ertl 2001) in the exponential model of
// DESIGN.md: the emission-absorption integral over one ray segment along which the scalar
// goes linearly from a front value sf to a back value sb, tabulated over (sf, sb) for one
// segment length. A step transfer function crossed by a segment is then integrated exactly
// (up to the table resolution), however coarse the step: the error no longer depends on
// where the samples fall relative to the step.
//
// The table covers the TF's own point range [lo, hi]; outside it the TF is constant, so a
// segment reaching out of the range is split at lo and hi into constant pieces and one
// tabulated piece (preintegrated_segment does this), which keeps segments that cross the
// range exact without spending table entries on scalars where nothing changes.
//
// Shared by every backend: the CPU kernel calls preintegrated_segment, the GLSL backend
// uploads `e` as an RGBA float texture and does the same split in the shader.
#pragma once

#include <string>
#include <vector>

#include "transfer_functions/transfer_function.h"

namespace mvr {

struct PreintegrationTable {
    int n = 1;            // entries per axis: scalar x_i = lo + (hi - lo) i / (n - 1)
    double lo = 0, hi = 0;
    double length = 1;    // the segment length the entries hold (world units, the step)
    double tau_max = 1e4;  // optical depth of an opaque segment (finite, like the CPU tables)
    // n * n entries, entry (front i, back j) at (i * n + j) * 4: the segment's effective
    // colour r, g, b (its premultiplied colour divided by its opacity 1 - exp(-tau)) and its
    // optical depth tau over `length`. Colour includes the attenuation inside the segment.
    std::vector<float> e;
    // Prefix integral P(s) of the extinction over [lo, hi] on a fine uniform grid
    // (prefix_cells cells of width h): the optical depth of a segment whose scalar goes
    // linearly from a to b over a length l is l (P(b) - P(a)) / (b - a), exact whatever the
    // table resolution. The CPU takes optical depths from it and colours from `e`; `e`'s tau
    // is the same value sampled on the n x n grid (for backends that interpolate one texture).
    // 4 floats per node i, for scalar and vector code alike: the prefix as a pair of floats
    // (hi + lo, ~1e-14 relative) and the cell's mean extinction sigma_i; at fraction f of
    // cell i, P = hi + lo + f h sigma_i.
    int prefix_cells = 0;
    std::vector<float> prefix_f;
    // The TF outside [lo, hi]: extinction (per world unit) and colour.
    double sigma_lo = 0, sigma_hi = 0;
    Rgb color_lo, color_hi;
};

// Builds the table for segments of `length` (> 0). n >= 2 entries per axis (1 when the TF has
// a single point). Every entry is finite: an opacity of 1 gives tau_max.
PreintegrationTable build_preintegration_table(const TransferFunction& tf, double length, int n = 256);
// What build_preintegration_table(tf, length, n) depends on, as one cache key for the CPU and
// GL backends (`tf_key` is tf.cache_key()).
std::string preintegration_table_key(const std::string& tf_key, double length, int n);

// One segment: effective colour (r, g, b in [0, 1]) and optical depth (>= 0, finite).
struct SegmentOptics {
    double r = 0, g = 0, b = 0;
    double tau = 0;
};

// The segment of length len (>= 0) from scalar sf to scalar sb (linear in between): bilinear
// in the table inside [lo, hi], constant pieces outside it, composed front to back. The
// optical depth of a tabulated piece scales with its length (exact for a linear scalar); its
// colour is the table's for `length`. NaN scalars give an empty segment.
SegmentOptics preintegrated_segment(const PreintegrationTable& t, double sf, double sb, double len);

}  // namespace mvr
