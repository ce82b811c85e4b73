// Where on the screen the volumes can be: the pixels whose rays may meet a volume's box, as
// a few non-overlapping rectangles of whole tiles. The GLSL backend draws only these instead
// of a quad over the whole viewport, so pixels no volume projects to run no fragment at all
// (on llvmpipe a fragment costs its program's straight-line code even when it hits nothing).
// Pure arithmetic, no GL.
#pragma once

#include <array>
#include <vector>

#include "plugin/base/math.h"
#include "plugin/core/camera.h"

namespace mvr::gl {

// Pixels [x0, x1) x [y0, y1) of the viewport, counted from its lower left corner (GL's
// convention; mvr images count rows from the top).
struct PixelRect {
    int x0 = 0, y0 = 0, x1 = 0, y1 = 0;
    long long pixels() const { return static_cast<long long>(x1 - x0) * (y1 - y0); }
};

using BoxCorners = std::array<Vec3, 8>;  // a box's world corners (a parallelepiped)

// The corners of the index-space box [lo, hi] in world coordinates.
BoxCorners box_corners(const Mat4& index_to_world, const double lo[3], const double hi[3]);

// Rectangles covering every pixel of a width x height viewport whose ray (RayGenerator's, for
// this camera) meets one of the boxes: each box's projected outline (the convex hull of its
// corners) grown by `margin` pixels, rounded out to tiles of `tile` pixels and merged into
// horizontal runs. The rectangles do not overlap, so drawing each once draws every covered
// pixel once. A box reaching behind the camera's plane (perspective) covers the viewport.
std::vector<PixelRect> footprint(const Camera& camera, int width, int height,
                                 const std::vector<BoxCorners>& boxes, int tile = 8,
                                 double margin = 1.0);

}  // namespace mvr::gl
