// One ray against one volume's box: the slab test in the volume's index space, and the samples
// k ds of the ray that the box holds (raycaster.h: sample k stands for the segment around it).
#pragma once

#include <cstdint>

#include "plugin/base/math.h"

namespace mvr {

// The sample range of one ray through one volume: samples k_begin..k_end (inclusive), with
// the ray's interval [t_in, t_out]. Exposed for tests and the render plan.
struct RayInterval {
    int64_t k_begin = 0, k_end = -1;
    double t_in = 0, t_out = -1;
    bool empty() const { return k_end < k_begin; }
};
// Intersects a ray (world origin, unit direction) with a volume's index box, clipped to
// [t_min, t_max]. Rays parallel to a face are handled without dividing by zero.
RayInterval intersect_volume(const Mat4& world_to_index, const double lo[3], const double hi[3],
                             Vec3 origin, Vec3 dir, double ds, double t_min, double t_max);
// The same with the ray already in index space (origin o, direction d: t stays world length).
RayInterval intersect_index_space(Vec3 o, Vec3 d, const double lo[3], const double hi[3], double ds,
                                  double t_min, double t_max);

}  // namespace mvr
