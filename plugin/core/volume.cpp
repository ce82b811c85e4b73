#include "volume.h"

#include <algorithm>
#include <cmath>

namespace mvr {

void RenderVolume::index_bounds(double lo[3], double hi[3]) const {
    for (int a = 0; a < 3; ++a) {
        lo[a] = crop.lo[a];
        hi[a] = crop.hi[a];
        if (crop.hi[a] == crop.lo[a]) {
            lo[a] -= 0.5;
            hi[a] += 0.5;
        }
    }
}

namespace {

std::array<Vec3, 8> world_corners(const RenderVolume& v) {
    double lo[3], hi[3];
    v.index_bounds(lo, hi);
    Mat4 m = v.index_to_world();
    std::array<Vec3, 8> c;
    for (int i = 0; i < 8; ++i)
        c[i] = m.point({i & 1 ? hi[0] : lo[0], i & 2 ? hi[1] : lo[1], i & 4 ? hi[2] : lo[2]});
    return c;
}

}  // namespace

void RenderVolume::world_bounds(Vec3* lo, Vec3* hi) const {
    auto c = world_corners(*this);
    *lo = *hi = c[0];
    for (const auto& p : c)
        for (int a = 0; a < 3; ++a) {
            (*lo)[a] = std::min((*lo)[a], p[a]);
            (*hi)[a] = std::max((*hi)[a], p[a]);
        }
}

bool volumes_overlap(const RenderVolume& a, const RenderVolume& b) {
    auto ca = world_corners(a), cb = world_corners(b);
    // Candidate separating axes: the 3 edge directions of each box and their 9 cross products.
    auto edges = [](const std::array<Vec3, 8>& c) {
        return std::array<Vec3, 3>{c[1] - c[0], c[2] - c[0], c[4] - c[0]};
    };
    auto ea = edges(ca), eb = edges(cb);
    std::vector<Vec3> axes;
    for (auto e : ea) axes.push_back(e);
    for (auto e : eb) axes.push_back(e);
    for (auto x : ea)
        for (auto y : eb) axes.push_back(cross(x, y));
    for (auto ax : axes) {
        if (length(ax) < 1e-12) continue;
        double amin = INFINITY, amax = -INFINITY, bmin = INFINITY, bmax = -INFINITY;
        for (auto p : ca) amin = std::min(amin, dot(p, ax)), amax = std::max(amax, dot(p, ax));
        for (auto p : cb) bmin = std::min(bmin, dot(p, ax)), bmax = std::max(bmax, dot(p, ax));
        // Touching boxes (shared face) do not overlap in volume.
        double eps = 1e-9 * std::max({1.0, std::fabs(amax), std::fabs(bmax)});
        if (amax <= bmin + eps || bmax <= amin + eps) return false;
    }
    return true;
}

}  // namespace mvr
