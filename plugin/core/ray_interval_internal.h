// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// The per-ray slab test and a sample's segment length, inline for the per-pixel loops.
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>

#include "plugin/core/ray_interval.h"

namespace mvr::detail {

// The slab test of intersect_index_space, inline for the per-pixel loop.
inline RayInterval slab_interval(const Vec3& o, const Vec3& d, const double lo[3], const double hi[3],
                                 double ds, double t_min, double t_max) {
    RayInterval iv;
    double t0 = t_min, t1 = t_max;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            // Parallel to this pair of faces: inside the slab for every t, or never. Testing
            // explicitly keeps 0 * inf = NaN out of the slab test.
            if (o[a] < lo[a] || o[a] > hi[a]) return iv;
            continue;
        }
        double inv = 1.0 / d[a];
        double ta = (lo[a] - o[a]) * inv, tb = (hi[a] - o[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    if (!(t1 > t0) || !std::isfinite(t0) || !std::isfinite(t1)) return iv;  // NaN-safe
    iv.t_in = t0;
    iv.t_out = t1;
    // Sample k owns [(k - 1/2) ds, (k + 1/2) ds): take every k whose segment meets (t0, t1).
    iv.k_begin = static_cast<int64_t>(std::floor(t0 / ds - 0.5)) + 1;
    iv.k_end = static_cast<int64_t>(std::ceil(t1 / ds + 0.5)) - 1;
    return iv;
}

// Length of sample k's segment inside [t0, t1].
inline double segment_length(int64_t k, double ds, double t0, double t1) {
    double a = std::max(t0, (static_cast<double>(k) - 0.5) * ds);
    double b = std::min(t1, (static_cast<double>(k) + 0.5) * ds);
    return std::max(0.0, b - a);
}

}  // namespace mvr::detail
