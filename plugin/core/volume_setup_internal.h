// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// A frame's set-up: the camera frame, and each volume's kernel set-up (kernel.h, VolumeSetup)
// with what it was made from, so that a viewer's next frame keeps what did not change.
#pragma once

#include <cstring>
#include <memory>
#include <vector>

#include "plugin/core/camera.h"
#include "plugin/core/kernel.h"
#include "plugin/core/render_settings.h"
#include "plugin/core/volume.h"

namespace mvr::detail {

// The camera frame exactly as RayGenerator builds it.
struct Frame {
    Vec3 pos, fwd, right, up;
    double half_w, half_h;
    bool parallel;
};
Frame camera_frame(const Camera& cam, int w, int h);

// A volume's set-up but for the camera (aim): its index box, voxels, mask, tables and bricks.
kernel::VolumeSetup volume_setup(const RenderVolume& v, const RenderSettings& st);

// The camera's rays in the index space of a volume (world_to_index W).
void aim(kernel::VolumeRays& s, const Mat4& W, const Frame& fr);

// What volume_setup() read of a volume and the settings: a viewer's frames (FrameBuffer) keep
// the set-up of a volume that did not change from the frame before, and only aim it. Building
// it again took about a microsecond per volume (the tables' and bricks' cache lookups by key,
// the matrix inverse).
struct KeptSetup {
    // Held, so that no other grid or mask can come to their addresses while kept.
    std::shared_ptr<const Grid> grid;
    const void* voxels = nullptr;
    std::shared_ptr<const std::vector<uint8_t>> mask;
    size_t mask_size = 0;
    IndexBox crop;
    Mat4 transform;
    TransferFunction tf;
    Interpolation interpolation = Interpolation::Linear;
    bool preintegrated = false, skipping = true;
    double sample_distance = 0;
    int lut_size = 0, preintegration_size = 0;
    Integrator integrator = Integrator::Exponential;

    template <typename T>
    static bool same_points(const std::vector<T>& a, const std::vector<T>& b) {
        return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
    }
    // (A grid is immutable; its voxels and a mask are compared by address, as the tables'
    // and bricks' caches do.)
    bool matches(const RenderVolume& v, const RenderSettings& st) const {
        return grid == v.grid && voxels == v.grid->data.get() && mask == v.mask &&
               (!v.mask || mask_size == v.mask->size()) && std::memcmp(&crop, &v.crop, sizeof crop) == 0 &&
               std::memcmp(&transform, &v.transform, sizeof transform) == 0 && tf.unit_distance == v.tf.unit_distance &&
               same_points(tf.color, v.tf.color) && same_points(tf.opacity, v.tf.opacity) &&
               interpolation == v.interpolation && preintegrated == v.preintegrated &&
               skipping == kernel::skipping_enabled() && sample_distance == st.sample_distance &&
               lut_size == st.lut_size && preintegration_size == st.preintegration_size && integrator == st.integrator;
    }
    void keep(const RenderVolume& v, const RenderSettings& st) {
        grid = v.grid;
        voxels = v.grid->data.get();
        mask = v.mask;
        mask_size = v.mask ? v.mask->size() : 0;
        crop = v.crop;
        transform = v.transform;
        tf = v.tf;
        interpolation = v.interpolation;
        preintegrated = v.preintegrated;
        skipping = kernel::skipping_enabled();
        sample_distance = st.sample_distance;
        lut_size = st.lut_size;
        preintegration_size = st.preintegration_size;
        integrator = st.integrator;
    }
};

// The frame's volumes (those with a crop box), set up into `out`. With `kept` (a viewer's
// FrameBuffer), out holds the frame before's set-ups: those of volumes that did not change
// stay as they are. (Written anew, even in place, the set-ups' cache lines, which the other
// threads read in the frame before, were taken back from their cores one by one: two to three
// microseconds of a small frame. The camera's part, VolumeRays, is each thread's.)
void setup_volumes(const std::vector<RenderVolume>& volumes, const RenderSettings& st,
                   std::vector<kernel::VolumeSetup>& out, std::vector<KeptSetup>* kept);

}  // namespace mvr::detail
