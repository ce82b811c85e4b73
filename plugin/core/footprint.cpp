#include "plugin/core/footprint.h"

#include <algorithm>
#include <cmath>
#include <map>

namespace mvr {

BoxCorners box_corners(const Mat4& m, const double lo[3], const double hi[3]) {
    BoxCorners c;
    for (int i = 0; i < 8; ++i)
        c[i] = m.point(Vec3{(i & 1) ? hi[0] : lo[0], (i & 2) ? hi[1] : lo[1], (i & 4) ? hi[2] : lo[2]});
    return c;
}

namespace {

using P2 = Outline::P;

double cross2(P2 o, P2 a, P2 b) { return (a.x - o.x) * (b.y - o.y) - (a.y - o.y) * (b.x - o.x); }

// Convex hull of the n points at p (reordered), counter-clockwise, without repeated points
// (monotone chain); one or two points when the projection is degenerate.
std::vector<P2> hull_of(P2* p, size_t n) {
    std::sort(p, p + n, [](P2 a, P2 b) { return a.x < b.x || (a.x == b.x && a.y < b.y); });
    n = static_cast<size_t>(std::unique(p, p + n, [](P2 a, P2 b) { return a.x == b.x && a.y == b.y; }) - p);
    if (n < 3) return std::vector<P2>(p, p + n);
    P2 h[16];  // at most 2 n - 1 points for n <= 8
    size_t k = 0;
    for (size_t i = 0; i < n; ++i) {
        while (k >= 2 && cross2(h[k - 2], h[k - 1], p[i]) <= 0) --k;
        h[k++] = p[i];
    }
    for (size_t i = n - 1, t = k + 1; i-- > 0;) {
        while (k >= t && cross2(h[k - 2], h[k - 1], p[i]) <= 0) --k;
        h[k++] = p[i];
    }
    return std::vector<P2>(h, h + k - 1);
}

}  // namespace

bool Outline::contains(double x, double y, double margin) const {
    if (unbounded) return true;
    if (hull.empty()) return false;
    if (x < lo[0] - margin || x > hi[0] + margin || y < lo[1] - margin || y > hi[1] + margin) return false;
    for (const auto& e : edges)  // none for a point or a segment: its grown bounding box
        if (e[0] * x + e[1] * y < e[2] - margin) return false;
    return true;
}

bool Outline::row_span(double y, double margin, double* x0, double* x1) const {
    if (unbounded) {
        *x0 = -INFINITY;
        *x1 = INFINITY;
        return true;
    }
    if (hull.empty() || y < lo[1] - margin || y > hi[1] + margin) return false;
    double a = lo[0] - margin, b = hi[0] + margin;
    // Each edge's half-plane n . (x, y) >= c - margin bounds x from one side; an edge along
    // the row's direction (n_x = 0) holds the whole row or none of it.
    for (const auto& e : edges) {
        const double r = e[2] - margin - e[1] * y;
        if (e[0] > 0)
            a = std::max(a, r / e[0]);
        else if (e[0] < 0)
            b = std::min(b, r / e[0]);
        else if (r > 0)
            return false;
    }
    if (!(a <= b)) return false;
    *x0 = a;
    *x1 = b;
    return true;
}

bool Outline::meets(double x0, double y0, double x1, double y1) const {
    if (unbounded) return true;
    if (hull.empty()) return false;
    if (x1 < lo[0] || x0 > hi[0] || y1 < lo[1] || y0 > hi[1]) return false;
    const P2 r[4] = {{x0, y0}, {x1, y0}, {x1, y1}, {x0, y1}};
    // Separated when every corner is outside one edge's half-plane (the bounding box above
    // covered the rectangle's own axes). A segment (two hull points) has no edges: its two
    // sides are the two half-planes of its line.
    if (hull.size() == 2) {
        int right = 0, left = 0;
        for (const P2& q : r) {
            const double c = cross2(hull[0], hull[1], q);
            right += c < 0;
            left += c > 0;
        }
        return right < 4 && left < 4;
    }
    for (const auto& e : edges) {
        bool all_out = true;
        for (const P2& q : r) all_out &= e[0] * q.x + e[1] * q.y < e[2];
        if (all_out) return false;
    }
    return true;
}

Outline project_outline(const Camera& cam, int width, int height, const BoxCorners& box) {
    Outline o;
    // The camera frame of RayGenerator: a point q (relative to the camera) is on the ray of
    // normalised coordinates (nx, ny) when q's right and up parts are nx half_w and ny half_h
    // times its depth (perspective) or are those (parallel).
    const ViewBasis vb = view_basis(cam, width, height);
    const Vec3 fwd = vb.forward, right = vb.right, up = vb.up;
    const double half_h = vb.half_h, half_w = vb.half_w;
    P2 pts[8];
    int behind = 0;
    bool finite = true;
    for (int i = 0; i < 8; ++i) {
        Vec3 q = box[static_cast<size_t>(i)] - cam.position;
        double z = dot(q, fwd), sx = dot(q, right) / half_w, sy = dot(q, up) / half_h;
        if (!cam.parallel) {
            // A corner on or behind the camera's plane.
            if (!(z > 1e-9 * length(q))) {
                ++behind;
                continue;
            }
            sx /= z;
            sy /= z;
        }
        finite = finite && std::isfinite(sx) && std::isfinite(sy);
        pts[i] = {(sx + 1) * 0.5 * width, (sy + 1) * 0.5 * height};
    }
    // Every corner behind the camera's plane: the box (convex) has no point in front of the
    // camera, and no ray (t > 0) meets it: an empty outline. Some: the whole plane.
    if (behind == 8) return o;
    if (behind > 0 || !finite) {
        o.unbounded = true;
        return o;
    }
    o.hull = hull_of(pts, 8);
    if (o.hull.size() >= 3)
        for (size_t i = 0; i < o.hull.size(); ++i) {
            P2 a = o.hull[i], b = o.hull[(i + 1) % o.hull.size()];
            double ex = b.x - a.x, ey = b.y - a.y, l = std::sqrt(ex * ex + ey * ey);
            if (!(l > 0)) continue;
            double nx = -ey / l, ny = ex / l;  // left of a->b: the inside (counter-clockwise)
            o.edges.push_back({nx, ny, nx * a.x + ny * a.y});
        }
    o.lo[0] = o.lo[1] = INFINITY;
    o.hi[0] = o.hi[1] = -INFINITY;
    for (const P2& p : o.hull) {
        o.lo[0] = std::min(o.lo[0], p.x);
        o.lo[1] = std::min(o.lo[1], p.y);
        o.hi[0] = std::max(o.hi[0], p.x);
        o.hi[1] = std::max(o.hi[1], p.y);
    }
    return o;
}

namespace {

// Tile (i, j) of a tx x ty grid is covered by box b when the box's outline, grown by margin,
// meets it; an unbounded outline covers every tile. Calls cover(b, j tx + i) for each.
template <typename Cover>
void cover_tiles(const Camera& cam, int width, int height, const std::vector<BoxCorners>& boxes, int tile,
                 double margin, int tx, int ty, Cover&& cover) {
    for (size_t b = 0; b < boxes.size(); ++b) {
        Outline o = project_outline(cam, width, height, boxes[b]);
        if (o.unbounded) {
            for (int t = 0; t < tx * ty; ++t) cover(b, t);
            continue;
        }
        // Tiles whose (grown) rectangle meets the bounding box, then the outline.
        const int i0 = std::max(0, static_cast<int>(std::floor((o.lo[0] - margin) / tile)));
        const int i1 = std::min(tx - 1, static_cast<int>(std::floor((o.hi[0] + margin) / tile)));
        const int j0 = std::max(0, static_cast<int>(std::floor((o.lo[1] - margin) / tile)));
        const int j1 = std::min(ty - 1, static_cast<int>(std::floor((o.hi[1] + margin) / tile)));
        for (int j = j0; j <= j1; ++j)
            for (int i = i0; i <= i1; ++i)
                if (o.meets(i * tile - margin, j * tile - margin, (i + 1) * tile + margin, (j + 1) * tile + margin))
                    cover(b, j * tx + i);
    }
}

// The tiles with in(tile index) as rectangles: runs per tile row, a run equal to the one
// below extending its rectangle.
template <typename In>
std::vector<ScreenRect> merge_tiles(int width, int height, int tile, int tx, int ty, In&& in) {
    std::vector<ScreenRect> out, open;  // open: rectangles ending at the current row
    for (int j = 0; j < ty; ++j) {
        std::vector<ScreenRect> next;
        for (int i = 0; i < tx;) {
            if (!in(j * tx + i)) {
                ++i;
                continue;
            }
            int e = i;
            while (e < tx && in(j * tx + e)) ++e;
            ScreenRect r{i * tile, j * tile, std::min(width, e * tile), std::min(height, (j + 1) * tile)};
            auto it = std::find_if(open.begin(), open.end(),
                                   [&](const ScreenRect& q) { return q.x0 == r.x0 && q.x1 == r.x1; });
            if (it != open.end()) {
                r.y0 = it->y0;
                open.erase(it);
            }
            next.push_back(r);
            i = e;
        }
        for (const ScreenRect& q : open) out.push_back(q);
        open = std::move(next);
    }
    for (const ScreenRect& q : open) out.push_back(q);
    return out;
}

}  // namespace

std::vector<ScreenRect> footprint(const Camera& cam, int width, int height,
                                  const std::vector<BoxCorners>& boxes, int tile, double margin) {
    if (width < 1 || height < 1 || boxes.empty()) return {};
    tile = std::max(1, tile);
    const int tx = (width + tile - 1) / tile, ty = (height + tile - 1) / tile;
    std::vector<char> covered(static_cast<size_t>(tx) * ty, 0);
    cover_tiles(cam, width, height, boxes, tile, margin, tx, ty,
                [&](size_t, int t) { covered[static_cast<size_t>(t)] = 1; });
    return merge_tiles(width, height, tile, tx, ty, [&](int t) { return covered[static_cast<size_t>(t)] != 0; });
}

std::vector<FootprintGroup> footprint_groups(const Camera& cam, int width, int height,
                                             const std::vector<BoxCorners>& boxes, int tile, double margin) {
    std::vector<FootprintGroup> out;
    if (width < 1 || height < 1 || boxes.empty()) return out;
    tile = std::max(1, tile);
    const int tx = (width + tile - 1) / tile, ty = (height + tile - 1) / tile;
    // Per tile the boxes covering it, in increasing order (cover_tiles goes box by box).
    std::vector<std::vector<int>> sets(static_cast<size_t>(tx) * ty);
    cover_tiles(cam, width, height, boxes, tile, margin, tx, ty,
                [&](size_t b, int t) { sets[static_cast<size_t>(t)].push_back(static_cast<int>(b)); });
    // Per tile its group, -1 for none; the groups in the order their sets first appear.
    std::map<std::vector<int>, int> index;
    std::vector<int> group(sets.size(), -1);
    for (size_t t = 0; t < sets.size(); ++t) {
        if (sets[t].empty()) continue;
        auto it = index.find(sets[t]);
        if (it == index.end()) {
            it = index.emplace(sets[t], static_cast<int>(out.size())).first;
            out.push_back({sets[t], {}});
        }
        group[t] = it->second;
    }
    for (size_t g = 0; g < out.size(); ++g)
        out[g].rects = merge_tiles(width, height, tile, tx, ty,
                                   [&](int t) { return group[static_cast<size_t>(t)] == static_cast<int>(g); });
    return out;
}

}  // namespace mvr
