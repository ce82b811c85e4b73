// A camera as VTK describes one (position, focal point, view up, vertical view angle or
// parallel scale) and the primary rays it shoots through pixel centres, so that mvr's own
// renders and renders inside a VTK window put every ray in the same place.
#pragma once

#include "plugin/base/math.h"

namespace mvr {

struct Camera {
    Vec3 position{0, 0, 1};
    Vec3 focal_point{0, 0, 0};
    Vec3 view_up{0, 1, 0};
    double view_angle = 30.0;  // degrees, vertical (VTK's default)
    bool parallel = false;
    double parallel_scale = 1.0;  // half the viewport height in world units (parallel only)
};

struct Ray {
    Vec3 origin;
    Vec3 dir;  // unit length
};

// The camera's frame for a width x height view: unit forward, right and up vectors and the
// half extent of the view at unit distance (perspective) or in world units (parallel). The
// one definition every backend shoots its rays from (RayGenerator, the GL program's uniforms,
// the projected outlines of footprint.h). A view up parallel to the view direction picks
// another up.
struct ViewBasis {
    Vec3 forward, right, up;
    double half_w = 1, half_h = 1;
};
ViewBasis view_basis(const Camera& cam, int width, int height);

// Precomputed camera frame; ray(x, y) for pixel (x, y) of a w x h image, y = 0 the top row.
class RayGenerator {
public:
    RayGenerator(const Camera& cam, int width, int height);
    Ray ray(double px, double py) const;  // px, py continuous pixel coordinates (centre: +0.5)
    Ray pixel_ray(int x, int y) const { return ray(x + 0.5, y + 0.5); }
    Vec3 forward() const { return forward_; }

private:
    Camera cam_;
    int w_, h_;
    Vec3 forward_, right_, up_;
    double half_h_, half_w_;
};

// A camera looking at the box [lo, hi] along `view_dir` (world direction from the camera to
// the scene) with `view_up`, as close as it can be with every corner of the box inside a
// view of the given aspect (width / height), with a 5% margin; zoom > 1 moves closer.
Camera fit_camera(Vec3 lo, Vec3 hi, Vec3 view_dir, Vec3 view_up, double view_angle = 30.0,
                  double zoom = 1.0, double aspect = 1.0);

}  // namespace mvr
