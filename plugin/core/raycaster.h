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
#include "plugin/core/volume.h"

namespace mvr {

struct RenderStats {
    uint64_t pixels_traced = 0;     // pixels inside the projected volume boxes
    uint64_t rays = 0;              // rays that hit at least one volume box
    uint64_t samples = 0;           // classified samples taken (all volumes)
    // Samples inside a volume up to where each ray terminated (all of them for rays that did
    // not): what an ideal caster must take. samples / samples_needed is the overshoot.
    uint64_t samples_needed = 0;
    // Samples of all volume intervals, before termination and empty-space skipping.
    uint64_t samples_inside = 0;
    uint64_t subspaces = 0;         // subspaces sampled and composited
    uint64_t single_volume_subspaces = 0;  // ... of them with one volume (smart selector path)
    uint64_t subspaces_skipped = 0;  // subspaces jumped over (no volume touches them)
    uint64_t samples_jumped = 0;     // empty samples between volumes jumped over (both paths)
    uint64_t terminated = 0;        // rays stopped early by opacity
    // The packet path (rays traced a vector of rays at a time, one sample per lane and step):
    // the rays it traced and the vector lanes its classifications ran, of which `samples`
    // counts only the lanes with a sample (lane use = packet samples / packet_lane_slots).
    uint64_t packet_rays = 0;
    uint64_t packet_samples = 0;
    uint64_t packet_lane_slots = 0;
    uint64_t packet_overlap_steps = 0;  // lane steps where several volumes met (combined)
    // Of the packet rays, those of the queues of one-volume rays whose idle lanes take the
    // queue's next rays (kernel.h, RayQueue), and the times lanes were refilled.
    uint64_t queue_rays = 0;
    uint64_t queue_refills = 0;
    std::string simd;               // instruction set of the vector path, or "scalar"
    double seconds = 0;
    std::string str() const;
    // Which paths the rays took: packets (queued or not, lane steps that combined co-located
    // samples) or ray by ray (subspaces composited directly with one volume, or through the
    // sample array, or skipped), and the empty samples jumped.
    std::string paths() const;
};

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
    struct Scratch;               // the threads' tracers (raycaster.cpp)
    std::unique_ptr<Scratch> scratch_;
};

// The same render into `fb`: the pixels equal render_cpu's; returns fb.image().
const Image& render_cpu(FrameBuffer& fb, const std::vector<RenderVolume>& volumes,
                        const Camera& camera, const RenderSettings& settings,
                        RenderStats* stats = nullptr, DepthLimit depth = {},
                        const RenderProgress& progress = {});

struct ReferenceSettings {
    int refine = 8;  // ds_ref = settings.sample_distance / refine
    bool early_termination = false;
};

// The reference: double precision, a finer step, the exact piecewise-linear transfer function
// (no table), no subspaces, no early termination. Slow; for tests and error measurements.
Image render_reference(const std::vector<RenderVolume>& volumes, const Camera& camera,
                       const RenderSettings& settings, const ReferenceSettings& ref = {},
                       DepthLimit depth = {});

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
