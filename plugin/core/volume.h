// A volume as the ray caster sees it: a crop box of a shared voxel grid, an optional mask,
// a transfer function and a transform. Tissue volumes of one CT share one Grid.
#pragma once

#include <array>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plugin/base/math.h"
#include "plugin/core/grid.h"
#include "transfer_functions/transfer_function.h"

namespace mvr {

// Inclusive voxel index range [lo, hi] on each axis.
struct IndexBox {
    std::array<int, 3> lo{0, 0, 0};
    std::array<int, 3> hi{-1, -1, -1};
    bool empty() const { return hi[0] < lo[0] || hi[1] < lo[1] || hi[2] < lo[2]; }
    std::array<int, 3> size() const {
        return {hi[0] - lo[0] + 1, hi[1] - lo[1] + 1, hi[2] - lo[2] + 1};
    }
    size_t voxel_count() const {
        if (empty()) return 0;
        auto s = size();
        return static_cast<size_t>(s[0]) * s[1] * s[2];
    }
    static IndexBox whole(const Grid& g) {
        return {{0, 0, 0}, {g.dims[0] - 1, g.dims[1] - 1, g.dims[2] - 1}};
    }
};

enum class Interpolation { Nearest, Linear };

struct RenderVolume {
    std::string name;
    std::shared_ptr<const Grid> grid;  // shared voxels (the CT)
    IndexBox crop;                     // the part of grid this volume covers
    // Optional crop-sized mask (x fastest), 0..255: the fraction of the voxel that belongs
    // to the volume. A sample's opacity is the TF opacity times the interpolated mask.
    std::shared_ptr<const std::vector<uint8_t>> mask;
    TransferFunction tf;
    // World = transform * grid->index_to_world * index. The user's per-volume transform.
    Mat4 transform;
    Interpolation interpolation = Interpolation::Linear;
    // Pre-integrated transfer function for this volume (transfer_functions/preintegration.h),
    // whatever RenderSettings::integrator says for the others.
    bool preintegrated = false;

    // index -> world for this volume (transform * index_to_world).
    Mat4 index_to_world() const { return transform * grid->index_to_world; }
    // The box the ray caster marches in index space: voxel centres crop.lo .. crop.hi; an axis
    // one voxel thick gets +-0.5 so a one-slice volume has a thickness.
    void index_bounds(double lo[3], double hi[3]) const;
    // Axis-aligned world bounds of the transformed index box.
    void world_bounds(Vec3* lo, Vec3* hi) const;
};

// True when the world-space boxes of a and b intersect (oriented boxes: separating axis test).
bool volumes_overlap(const RenderVolume& a, const RenderVolume& b);

}  // namespace mvr
