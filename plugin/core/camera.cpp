#include "camera.h"

#include <cmath>

namespace mvr {

RayGenerator::RayGenerator(const Camera& cam, int width, int height)
    : cam_(cam), w_(width), h_(height) {
    forward_ = normalize(cam.focal_point - cam.position);
    right_ = normalize(cross(forward_, cam.view_up));
    if (length(right_) == 0) {  // view up parallel to the view direction: pick any up
        Vec3 alt = std::fabs(forward_.z) < 0.9 ? Vec3{0, 0, 1} : Vec3{0, 1, 0};
        right_ = normalize(cross(forward_, alt));
    }
    up_ = cross(right_, forward_);
    double aspect = height > 0 ? static_cast<double>(width) / height : 1.0;
    half_h_ = cam.parallel ? cam.parallel_scale : std::tan(cam.view_angle * M_PI / 360.0);
    half_w_ = half_h_ * aspect;
}

Ray RayGenerator::ray(double px, double py) const {
    double nx = 2.0 * px / w_ - 1.0;  // -1 at the left edge, +1 at the right
    double ny = 1.0 - 2.0 * py / h_;  // +1 at the top
    if (cam_.parallel) {
        return {cam_.position + right_ * (nx * half_w_) + up_ * (ny * half_h_), forward_};
    }
    return {cam_.position, normalize(forward_ + right_ * (nx * half_w_) + up_ * (ny * half_h_))};
}

Camera fit_camera(Vec3 lo, Vec3 hi, Vec3 view_dir, Vec3 view_up, double view_angle, double zoom) {
    Camera c;
    Vec3 centre = (lo + hi) * 0.5;
    double radius = 0.5 * length(hi - lo);
    if (!(radius > 0)) radius = 1;
    double dist = radius / std::sin(view_angle * M_PI / 360.0) / (zoom > 0 ? zoom : 1.0);
    c.focal_point = centre;
    c.position = centre - normalize(view_dir) * dist;
    c.view_up = view_up;
    c.view_angle = view_angle;
    c.parallel_scale = radius / (zoom > 0 ? zoom : 1.0);
    return c;
}

}  // namespace mvr
