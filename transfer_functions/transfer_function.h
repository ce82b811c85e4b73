// The transfer-function model shared by every backend: piecewise-linear colour and opacity
// over the (rescaled) scalar, with an opacity unit distance, and the numerical model that
// turns opacity per unit distance into the opacity of one step (DESIGN.md, "Numerical model").
#pragma once

#include <cmath>
#include <string>
#include <vector>

namespace mvr {

struct ColorPoint {
    double x, r, g, b;
};
struct OpacityPoint {
    double x, a;
};

struct Rgb {
    double r = 0, g = 0, b = 0;
};

struct TransferFunction {
    std::string name;
    std::vector<ColorPoint> color;      // sorted by x
    std::vector<OpacityPoint> opacity;  // sorted by x, a in [0, 1]
    // Opacity values are "per unit_distance" of world length (VTK's
    // ScalarOpacityUnitDistance): a step of length unit_distance has opacity a.
    double unit_distance = 1.0;

    // Piecewise-linear; clamped to the end values outside the points (VTK's default).
    Rgb color_at(double s) const;
    double opacity_at(double s) const;
    // Scalar range covered by the points (union of colour and opacity points).
    void range(double* lo, double* hi) const;
    // Largest opacity over [lo, hi] (piecewise-linear, so the maximum is at a point or an end).
    double max_opacity(double lo, double hi) const;
    // The bytes of the points and the unit distance: equal keys, equal functions. Caches of
    // tables built from a TF (lookup tables, pre-integration, brick visibility) key on it, so
    // any edit rebuilds them.
    std::string cache_key() const;

    // Fails (mvr::Error) on unsorted points, opacity outside [0, 1], NaN or infinite values,
    // a non-positive unit distance, or no points; the message names `source` and the point.
    void validate(const std::string& source) const;
};

// ---- numerical model; the GLSL backend has functions of the same names ----------------------

// Opacity of a step of length ds through a medium whose opacity per unit distance u is a:
//   alpha = 1 - (1 - a)^(ds / u) = -expm1((ds / u) * log1p(-a)).
// Exact for constant extinction, in [0, 1] for every step. a is clamped to [0, 1];
// a = 1 gives 1 for ds > 0 and 0 for ds = 0; NaN a gives 0.
inline double alphaFromOpacity(double a, double ds, double u) {
    if (!(a > 0.0) || !(ds > 0.0)) return 0.0;  // also catches NaN
    if (a >= 1.0) return 1.0;
    double r = ds / u;
    if (!(r < 1e300)) return 1.0;  // infinite step through a non-zero opacity
    return -std::expm1(r * std::log1p(-a));
}
inline float alphaFromOpacity(float a, float ds, float u) {
    if (!(a > 0.0f) || !(ds > 0.0f)) return 0.0f;
    if (a >= 1.0f) return 1.0f;
    float r = ds / u;
    if (!(r < 1e30f)) return 1.0f;
    return -std::expm1(r * std::log1p(-a));
}

// Extinction coefficient sigma = -ln(1 - a) / u (infinite for a = 1).
inline double extinctionFromOpacity(double a, double u) {
    if (!(a > 0.0)) return 0.0;
    if (a >= 1.0) return INFINITY;
    return -std::log1p(-a) / u;
}

// The mean of -ln(1 - a) while a goes linearly from a0 to a1: the extinction times the unit
// distance, averaged over a stretch along which the opacity is linear. Closed form,
// (H(1 - a1) - H(1 - a0)) / (a1 - a0) with H(v) = v ln v - v, so it is finite when one end
// is 1 (a rising linearly to 1 averages to 1); infinite only when both ends are 1.
double mean_log_transmittance(double a0, double a1);

// Front-to-back compositing of one sample (colour c, step opacity alpha) onto the
// premultiplied accumulator (C, A):  C += (1 - A) alpha c,  A += (1 - A) alpha.
template <typename T>
inline void compositeFrontToBack(T& cr, T& cg, T& cb, T& ca, T r, T g, T b, T alpha) {
    T w = (T(1) - ca) * alpha;
    cr += w * r;
    cg += w * g;
    cb += w * b;
    ca += w;
}

}  // namespace mvr
