// What a CPU render did: rays, samples, subspaces and the paths the rays took (render_cpu's
// `stats`). Each thread's tracer counts its own; the frame's are their sum (operator+=).
#pragma once

#include <cstdint>
#include <string>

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
    // Adds another tracer's counters (not simd and seconds, which describe the whole frame).
    RenderStats& operator+=(const RenderStats& o);
    // Which paths the rays took: packets (queued or not, lane steps that combined co-located
    // samples) or ray by ray (subspaces composited directly with one volume, or through the
    // sample array, or skipped), and the empty samples jumped.
    std::string paths() const;
};

}  // namespace mvr
