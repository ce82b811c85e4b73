// Where on the screen volumes can be: a box's projected outline (the convex hull of its
// corners), and the pixels whose rays may meet one of several boxes as a few non-overlapping
// rectangles of whole tiles. The GLSL backend draws only these rectangles instead of a quad
// over the whole viewport, so pixels no volume projects to run no fragment at all (on
// llvmpipe a fragment costs its program's straight-line code even when it hits nothing).
// Pure arithmetic (no GL), so it lives in the core with its tests. The CPU backend traces,
// in each row of a tile, the pixels between where the row crosses the outlines (row_span).
#pragma once

#include <array>
#include <vector>

#include "plugin/base/math.h"
#include "plugin/core/camera.h"

namespace mvr {

// Pixels [x0, x1) x [y0, y1) of the viewport, counted from its lower left corner (GL's
// convention; mvr images count rows from the top).
struct ScreenRect {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    long long pixels() const { return static_cast<long long>(x1 - x0) * (y1 - y0); }
};

using BoxCorners = std::array<Vec3, 8>;  // a box's world corners (a parallelepiped)

// The corners of the index-space box [lo, hi] in world coordinates.
BoxCorners box_corners(const Mat4& index_to_world, const double lo[3], const double hi[3]);

// A box's outline on a width x height viewport, in pixels from the lower left corner (pixel
// (x, y) has its centre at (x + 0.5, y + 0.5)): the convex hull of the projected corners,
// counter-clockwise; one or two points when the box projects to a point or a segment.
// `unbounded`: a corner lies on or behind the camera's plane (perspective), and the outline
// is the whole plane; every corner behind it: the outline is empty (no hull, not unbounded).
struct Outline {
    bool unbounded = false;
    struct P {
        double x, y;
    };
    std::vector<P> hull;
    double lo[2] = {0, 0}, hi[2] = {0, 0};  // the hull's bounding box
    // Per hull edge a->b (three or more points): the unit normal n pointing inside and
    // n . a, so that a point p is inside the edge's half-plane when n . p >= n . a.
    std::vector<std::array<double, 3>> edges;
    // The point is inside the outline grown by `margin` pixels (conservatively: the grown
    // bounding box and every edge moved out by the margin).
    bool contains(double x, double y, double margin) const;
    // The rectangle [x0, x1] x [y0, y1] meets the outline.
    bool meets(double x0, double y0, double x1, double y1) const;
    // Where the horizontal line at height y crosses the outline grown by `margin` (as
    // contains(): every x in [*x0, *x1] at this y is contained); false when it misses it.
    bool row_span(double y, double margin, double* x0, double* x1) const;
};

// RayGenerator's projection of the camera: a ray of pixel (x, y) meets the box only if the
// pixel's centre lies in the outline (up to rounding, hence the margins below).
Outline project_outline(const Camera& camera, int width, int height, const BoxCorners& box);

// Rectangles covering every pixel of a width x height viewport whose ray (RayGenerator's, for
// this camera) meets one of the boxes: each box's projected outline grown by `margin` pixels,
// rounded out to tiles of `tile` pixels and merged into runs. The rectangles do not overlap,
// so drawing each once draws every covered pixel once. A box reaching behind the camera's
// plane (perspective) covers the viewport; one wholly behind it covers nothing.
std::vector<ScreenRect> footprint(const Camera& camera, int width, int height,
                                  const std::vector<BoxCorners>& boxes, int tile = 8,
                                  double margin = 1.0);

// The same tiles grouped by the boxes whose outlines meet them: a group's rays meet no box
// outside its set (`boxes`, indices in increasing order). Together the groups' rectangles are
// footprint()'s tiles, each once. The GLSL backend draws each group with the program of just
// its set's volumes (one volume's tiles with a one-volume program) where that program is
// smaller than the scene's.
struct FootprintGroup {
    std::vector<int> boxes;
    std::vector<ScreenRect> rects;
    long long pixels() const {
        long long n = 0;
        for (const ScreenRect& r : rects) n += r.pixels();
        return n;
    }
};
std::vector<FootprintGroup> footprint_groups(const Camera& camera, int width, int height,
                                             const std::vector<BoxCorners>& boxes, int tile = 8,
                                             double margin = 1.0);

}  // namespace mvr
