#include "plugin/core/ray_interval.h"

#include "plugin/core/ray_interval_internal.h"

namespace mvr {

RayInterval intersect_index_space(Vec3 o, Vec3 d, const double lo[3], const double hi[3], double ds,
                                  double t_min, double t_max) {
    return detail::slab_interval(o, d, lo, hi, ds, t_min, t_max);
}

RayInterval intersect_volume(const Mat4& world_to_index, const double lo[3], const double hi[3],
                             Vec3 origin, Vec3 dir, double ds, double t_min, double t_max) {
    return intersect_index_space(world_to_index.point(origin), world_to_index.vector(dir), lo, hi,
                                 ds, t_min, t_max);
}

}  // namespace mvr
