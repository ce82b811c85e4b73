// The CPU subspace multi-volume ray caster (DESIGN.md) and its double-precision reference.
//
// Every ray takes samples at the world positions t_k = k * ds (k integer, t from the camera),
// shared by all volumes. Each volume's box is intersected once per ray in the volume's own
// index space, giving a sample range [k_begin, k_end]. The ray is walked in subspaces of K
// samples: each volume present in the subspace writes its classified samples into the slots
// of a K-long sample array (combining where several volumes meet at one slot, by the overlap
// mode), then the array is composited front to back with early ray termination. Subspaces
// that no volume touches are jumped over.
//
// Sample k stands for the ray segment [(k - 1/2) ds, (k + 1/2) ds) clipped to the volume's
// interval, so the first and last sample of a volume carry the partial length that lies in
// the box: a homogeneous slab integrates exactly, whatever its alignment to the samples.
#pragma once

#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "plugin/core/camera.h"
#include "plugin/core/render_settings.h"
#include "plugin/core/image.h"
#include "plugin/core/ray_interval.h"
#include "plugin/core/render_stats.h"
#include "plugin/core/volume.h"

namespace mvr {

using RenderProgress = std::function<void(double fraction)>;

// Optional per-pixel limit on t (world distance along the ray), e.g. from the depth of opaque
// geometry in a VTK scene: samples beyond it are not taken. Row 0 at the top, like Image.
struct DepthLimit {
    const float* t_max = nullptr;  // width * height values, or nullptr for none
};

// Renders premultiplied linear RGBA (background transparent). Never throws for numerical
// reasons: every output value is finite and in [0, 1].
Image render_cpu(const std::vector<RenderVolume>& volumes, const Camera& camera,
                 const RenderSettings& settings, RenderStats* stats = nullptr,
                 DepthLimit depth = {}, const RenderProgress& progress = {});

// An image kept between frames by a caller that renders again and again (a viewer, the
// mapper, the bench): a frame rewrites the 16 x 16 tiles that a volume's projection touches
// and clears only those of the previous frame's that it no longer touches, instead of
// writing all 4 MB of a 512 x 512 float image every frame (a fifth to a third of the frame
// of a small scene). The image is the renderer's: read it, don't write it.
// It also keeps the threads' scratch (packets, lane lists) between frames, in memory each
// thread allocated itself: one render at a time per FrameBuffer.
class FrameBuffer {
public:
    FrameBuffer();
    ~FrameBuffer();
    FrameBuffer(FrameBuffer&&) noexcept;
    FrameBuffer& operator=(FrameBuffer&&) noexcept;
    const Image& image() const { return image_; }
    // The image, moved out; the next frame starts from an unknown image again.
    Image take();

private:
    friend const Image& render_cpu(FrameBuffer&, const std::vector<RenderVolume>&, const Camera&,
                                   const RenderSettings&, RenderStats*, DepthLimit,
                                   const RenderProgress&);
    Image image_;
    std::vector<uint8_t> drawn_;  // per tile: 1 where a pixel may be non-zero
    struct Scratch;               // the threads' tracers and tile lists (raycaster.cpp)
    std::unique_ptr<Scratch> scratch_;
};

// The same render into `fb`: the pixels equal render_cpu's; returns fb.image().
const Image& render_cpu(FrameBuffer& fb, const std::vector<RenderVolume>& volumes,
                        const Camera& camera, const RenderSettings& settings,
                        RenderStats* stats = nullptr, DepthLimit depth = {},
                        const RenderProgress& progress = {});

// What rendering `v` with `settings` keeps resident on the CPU besides the CT and the mask,
// in bytes: its transfer-function table as the kernel lays it out, the pre-integration table
// where the volume is pre-integrated, and the empty-space bricks' ranges and visibility. The
// tables are the ones a frame uses (built and cached here if they are not yet); the bricks
// are counted from the crop box. `mvr plan` reports it.
struct VolumeMemory {
    size_t table_bytes = 0, preintegration_bytes = 0, brick_bytes = 0;
    size_t total() const { return table_bytes + preintegration_bytes + brick_bytes; }
};
VolumeMemory volume_memory(const RenderVolume& v, const RenderSettings& settings);
// The same for a scene's volumes together: volumes with equal tables (the parcels of one
// label, equal transfer functions) share them, counted once.
VolumeMemory volumes_memory(const std::vector<RenderVolume>& volumes, const RenderSettings& settings);

struct ReferenceSettings {
    int refine = 8;  // ds_ref = settings.sample_distance / refine
    bool early_termination = false;
};

// The reference: double precision, a finer step, the exact piecewise-linear transfer function
// (no table), no subspaces, no early termination. Slow; for tests and error measurements.
Image render_reference(const std::vector<RenderVolume>& volumes, const Camera& camera,
                       const RenderSettings& settings, const ReferenceSettings& ref = {},
                       DepthLimit depth = {});

}  // namespace mvr
