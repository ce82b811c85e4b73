#include "camera.h"

#include <algorithm>
#include <cmath>

namespace mvr {

ViewBasis view_basis(const Camera& cam, int width, int height) {
    ViewBasis b;
    b.forward = normalize(cam.focal_point - cam.position);
    b.right = normalize(cross(b.forward, cam.view_up));
    if (length(b.right) == 0) {  // view up parallel to the view direction: pick any up
        Vec3 alt = std::fabs(b.forward.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{0, 1, 0};
        b.right = normalize(cross(b.forward, alt));
    }
    b.up = cross(b.right, b.forward);
    double aspect = height > 0 ? static_cast<double>(width) / height : 1.0;
    b.half_h = cam.parallel ? cam.parallel_scale : std::tan(cam.view_angle * M_PI / 360.0);
    b.half_w = b.half_h * aspect;
    return b;
}

RayGenerator::RayGenerator(const Camera& cam, int width, int height)
    : cam_(cam), w_(width), h_(height) {
    ViewBasis b = view_basis(cam, width, height);
    forward_ = b.forward;
    right_ = b.right;
    up_ = b.up;
    half_h_ = b.half_h;
    half_w_ = b.half_w;
}

Ray RayGenerator::ray(double px, double py) const {
    double nx = 2.0 * px / w_ - 1.0;  // -1 at the left edge, +1 at the right
    double ny = 1.0 - 2.0 * py / h_;  // +1 at the top
    if (cam_.parallel) {
        return {cam_.position + right_ * (nx * half_w_) + up_ * (ny * half_h_), forward_};
    }
    return {cam_.position, normalize(forward_ + right_ * (nx * half_w_) + up_ * (ny * half_h_))};
}

Camera fit_camera(Vec3 lo, Vec3 hi, Vec3 view_dir, Vec3 view_up, double view_angle, double zoom,
                  double aspect) {
    Camera c;
    Vec3 centre = (lo + hi) * 0.5;
    Vec3 fwd = normalize(view_dir);
    Vec3 right = normalize(cross(fwd, view_up));
    if (length(right) == 0) right = normalize(cross(fwd, std::fabs(fwd.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{0, 1, 0}));
    Vec3 up = cross(right, fwd);
    if (!(zoom > 0)) zoom = 1;
    if (!(aspect > 0)) aspect = 1;
    const double margin = 1.05;
    double tan_h = std::tan(view_angle * M_PI / 360.0) / zoom, tan_w = tan_h * aspect;
    double dist = 0, half = 0, depth = 0;
    for (int i = 0; i < 8; ++i) {
        Vec3 p{i & 1 ? hi.x : lo.x, i & 2 ? hi.y : lo.y, i & 4 ? hi.z : lo.z};
        Vec3 d = p - centre;
        double x = std::fabs(dot(d, right)) * margin, y = std::fabs(dot(d, up)) * margin;
        double z = dot(d, fwd);
        // Perspective: the corner at depth z (from the centre) must satisfy |x| <= tan_w (D + z).
        dist = std::max({dist, x / tan_w - z, y / tan_h - z});
        half = std::max({half, y, x / aspect});
        depth = std::max(depth, std::fabs(z));
    }
    if (!(dist > depth)) dist = depth + 1.0;
    c.focal_point = centre;
    c.position = centre - fwd * dist;
    c.view_up = up;
    c.view_angle = view_angle;
    c.parallel_scale = half > 0 ? half / zoom : 1.0;
    return c;
}

}  // namespace mvr
