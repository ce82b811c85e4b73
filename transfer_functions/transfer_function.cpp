#include "transfer_function.h"

#include <algorithm>
#include <cstdio>

#include "plugin/base/error.h"

namespace mvr {

namespace {

template <typename P, typename F>
double interpolate(const std::vector<P>& pts, double s, F get) {
    if (pts.empty()) return 0.0;
    if (!(s > pts.front().x)) return get(pts.front());  // also NaN -> first point
    if (s >= pts.back().x) return get(pts.back());
    // First point with x > s.
    auto it = std::upper_bound(pts.begin(), pts.end(), s,
                               [](double v, const P& p) { return v < p.x; });
    const P& b = *it;
    const P& a = *(it - 1);
    double w = b.x > a.x ? (s - a.x) / (b.x - a.x) : 1.0;
    return get(a) + w * (get(b) - get(a));
}

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

}  // namespace

Rgb TransferFunction::color_at(double s) const {
    if (color.empty()) return {1, 1, 1};
    return {interpolate(color, s, [](const ColorPoint& p) { return p.r; }),
            interpolate(color, s, [](const ColorPoint& p) { return p.g; }),
            interpolate(color, s, [](const ColorPoint& p) { return p.b; })};
}

double TransferFunction::opacity_at(double s) const {
    return interpolate(opacity, s, [](const OpacityPoint& p) { return p.a; });
}

void TransferFunction::range(double* lo, double* hi) const {
    double a = INFINITY, b = -INFINITY;
    for (const auto& p : color) a = std::min(a, p.x), b = std::max(b, p.x);
    for (const auto& p : opacity) a = std::min(a, p.x), b = std::max(b, p.x);
    if (a > b) a = b = 0;
    *lo = a;
    *hi = b;
}

double TransferFunction::max_opacity(double lo, double hi) const {
    double m = std::max(opacity_at(lo), opacity_at(hi));
    for (const auto& p : opacity)
        if (p.x >= lo && p.x <= hi) m = std::max(m, p.a);
    return m;
}

std::string TransferFunction::cache_key() const {
    std::string key;
    auto put = [&](double x) { key.append(reinterpret_cast<const char*>(&x), sizeof x); };
    put(unit_distance);
    for (const auto& p : color) put(p.x), put(p.r), put(p.g), put(p.b);
    put(-1);
    for (const auto& p : opacity) put(p.x), put(p.a);
    return key;
}

void TransferFunction::validate(const std::string& source) const {
    const std::string where = source + (name.empty() ? "" : " (transfer function \"" + name + "\")");
    if (!(unit_distance > 0.0) || !std::isfinite(unit_distance))
        fail(where + ": opacity unit distance must be a positive number, got " +
             fmt(unit_distance));
    if (opacity.empty()) fail(where + ": no opacity points");
    for (size_t i = 0; i < opacity.size(); ++i) {
        const auto& p = opacity[i];
        std::string id = where + ": opacity point " + std::to_string(i) + " (x=" + fmt(p.x) + ")";
        if (!std::isfinite(p.x)) fail(id + ": scalar value is not a finite number");
        if (!std::isfinite(p.a)) fail(id + ": opacity is not a finite number");
        if (p.a < 0.0 || p.a > 1.0) fail(id + ": opacity " + fmt(p.a) + " is outside [0, 1]");
        if (i > 0 && p.x < opacity[i - 1].x)
            fail(id + ": points are not sorted (x=" + fmt(p.x) + " after x=" +
                 fmt(opacity[i - 1].x) + ")");
    }
    for (size_t i = 0; i < color.size(); ++i) {
        const auto& p = color[i];
        std::string id = where + ": colour point " + std::to_string(i) + " (x=" + fmt(p.x) + ")";
        if (!std::isfinite(p.x)) fail(id + ": scalar value is not a finite number");
        for (double c : {p.r, p.g, p.b}) {
            if (!std::isfinite(c)) fail(id + ": colour component is not a finite number");
            if (c < 0.0 || c > 1.0) fail(id + ": colour component " + fmt(c) + " is outside [0, 1]");
        }
        if (i > 0 && p.x < color[i - 1].x)
            fail(id + ": points are not sorted (x=" + fmt(p.x) + " after x=" + fmt(color[i - 1].x) +
                 ")");
    }
}

double mean_log_transmittance(double a0, double a1) {
    a0 = std::clamp(a0, 0.0, 1.0);
    a1 = std::clamp(a1, 0.0, 1.0);
    if (a0 >= 1.0 && a1 >= 1.0) return INFINITY;
    const double d = a1 - a0;
    // Where a changes little against 1 - a the midpoint is the mean to (d / v)^2 / 24, 4e-6
    // relative here, at one logarithm instead of two.
    if (std::abs(d) < 1e-2 * (1.0 - std::max(a0, a1))) return -std::log1p(-0.5 * (a0 + a1));
    auto H = [](double v) { return v > 0 ? v * std::log(v) - v : 0.0; };
    return (H(1.0 - a1) - H(1.0 - a0)) / d;
}

}  // namespace mvr
