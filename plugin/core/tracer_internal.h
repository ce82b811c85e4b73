// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// A thread's tracer: a ray's pieces (one per volume, cut to visible bricks), the per-ray march
// (smart selector and subspace sample array; tracer.cpp), the adaptive integrator
// (tracer_adaptive.cpp), and the packets and queues of rays of the vector path
// (tracer_packets.cpp).
#pragma once

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <limits>
#include <vector>

#include "plugin/core/image.h"
#include "plugin/core/kernel.h"
#include "plugin/core/ray_interval.h"
#include "plugin/core/render_settings.h"
#include "plugin/core/render_stats.h"
#include "plugin/core/volume_setup_internal.h"

namespace mvr::detail {

using kernel::Run;
using kernel::Slots;
using kernel::VolumeSetup;

// A piece of a ray in one volume.
struct Active {
    const VolumeSetup* v;
    RayInterval iv;     // the volume's whole interval (its ends carry the partial lengths)
    int64_t b0, b1;     // the samples of this piece: all of iv, or a stretch through visible bricks
    Vec3 p0;    // index position of sample iv.k_begin
    Vec3 step;  // index step per sample
    float len_b, len_e;
};

// A ray's pixel from its accumulator: premultiplied colour, opacity 1 - exp(-tau), clamped
// to [0, 1], colour never above opacity.
inline void write_pixel(const kernel::RayAcc& acc, float opacity, float out[4]) {
    out[0] = acc.r;
    out[1] = acc.g;
    out[2] = acc.b;
    out[3] = opacity;
    for (int c = 0; c < 4; ++c) out[c] = std::clamp(out[c], 0.0f, 1.0f);
    for (int c = 0; c < 3; ++c) out[c] = std::min(out[c], out[3]);
}
inline void write_pixel(const kernel::RayAcc& acc, float out[4]) {
    write_pixel(acc, static_cast<float>(-std::expm1(-acc.tau)), out);
}

// A thread's tracer, alone on its cache lines (each writes its statistics and packet state
// per ray: sharing a line with the other thread's cost 5-10% of a small frame on two threads).
// Kept between frames in the FrameBuffer (begin_frame starts one), so that its vectors keep
// their capacity and stay in memory that its thread allocated: when a frame's tracers were
// new ones, their vectors grew again in every frame, and the caller's thread freed what the
// worker's had allocated (glibc's free into another thread's arena).
struct alignas(128) Tracer {
    // The frame's volumes and settings (begin_frame).
    const std::vector<VolumeSetup>* vs_ = nullptr;
    const RenderSettings* st_ = nullptr;
    Slots slots{1};
    // A thread's scratch vectors are LineVectors (image.h): on cache lines of their own.
    LineVector<Active> act;
    RenderStats stats;

    double tau_stop = INFINITY;  // -ln(1 - termination): a ray stops at this optical depth

    // The camera's rays in each volume (begin_frame).
    LineVector<kernel::VolumeRays> rays;

    // Starts a frame: its volumes, settings and camera, statistics from zero; the buffers are
    // kept. Called on the tracer's own thread (its lines stay in its core's cache).
    void begin_frame(const std::vector<VolumeSetup>& v, const RenderSettings& s, const Frame& fr);

    // nx, ny: the pixel's normalised coordinates (RayGenerator's), t_max: depth limit.
    // cand: the volumes (indices into vs) whose projected rectangle covers this pixel's tile.
    // out holds 0 (what a pixel without a ray shows).
    void trace(double nx, double ny, double t_max, float out[4], const std::vector<int>& cand) {
        if (collect(nx, ny, t_max, cand)) march(out);
    }

    // The ray's pieces in act: each candidate volume's sample range on the ray, cut to the
    // stretches through visible bricks. False when the ray meets no volume.
    bool collect(double nx, double ny, double t_max, const std::vector<int>& cand);

    // Volume v's interval iv on the ray o + t d (index space) as a piece in act, or, for a
    // volume that skips bricks, the pieces through its visible bricks. len_b, len_e: the
    // partial segment lengths of its first and last sample.
    void add_piece(const VolumeSetup& v, const RayInterval& iv, const Vec3& o, const Vec3& d, double len_b,
                   double len_e);

    // Marches the ray through the pieces in act (the per-ray path: smart selector, subspace
    // sample array where volumes overlap, or the adaptive integrator).
    void march(float out[4]);

    // ---- The adaptive integrator ------------------------------------------------------------
    // The ray's pieces (volume intervals, cut to the stretches through visible bricks) are
    // merged into stretches with a fixed set of active volumes; empty stretches are jumped
    // over. Inside a stretch the extinction of all active volumes (mixed by extinction) is
    // integrated with steps h that are controlled by the error: each step compares the
    // trapezoid rule over the whole step with the two half steps (the midpoint sample is the
    // one new point, the end is shared with the next step), each piece composited with its
    // exact exponential attenuation, so stiff media stay in [0, 1]. The error of a step,
    // weighted by the transmittance in front of it, must stay below tolerance * h / L (L the
    // ray's length inside volumes): the image error stays below the tolerance. A step also
    // fails when the transfer function reaches a higher opacity over the scalars between its
    // samples than the samples show (a thin opaque layer the step could jump over), and it
    // never exceeds one voxel along the ray, so no layer the data can hold is stepped over.
    struct AdVol {
        const Active* a;
        double k_base;   // index position = p0 + step * (t / ds - k_base)
        float s0 = 0;    // scalar at the current step's front
        float m0 = 1;
        double sig0 = 0, c0[3] = {0, 0, 0};
    };
    LineVector<AdVol> on;
    struct Pt {
        float s = 0, m = 1;
        double sig = 0, c[3] = {0, 0, 0};
    };
    LineVector<Pt> pm, p1;  // the mid and end points of the current step, per active volume

    void ad_eval(const AdVol& w, double t, float* sval, float* mval, double* sig, double c[3]) const;

    // How much more extinction the volume's TF reaches at its points strictly between the
    // scalars lo and hi (stored units) than at lo, mid and hi themselves: a peak of the TF that
    // the step's three samples fall around. 0 when there is none.
    static double hidden_peak(const VolumeSetup& v, float lo, float mid, float hi, float m);

    void trace_adaptive(float out[4]);

    // Walks the ray through the volume's bricks (a 3D DDA in brick units) and adds one piece
    // per stretch of visible bricks, as sample ranges. False when no brick on the ray is visible.
    // Inline, defined in tracer.cpp beside its one caller add_piece: a call out of line made
    // the default scene's frame 5% slower (the walk is a fifth of it).
    inline bool add_visible_pieces(const Active& a, Vec3 o, Vec3 d, double ds);

    // The run of volume a's samples ka..kb, written into slots from s0 on.
    static Run make_run(const Active& a, int64_t ka, int64_t kb, int64_t s0);

    // ---- Packets of rays ----------------------------------------------------------------------
    // (The helpers declared inline below are defined in tracer_packets.cpp, where all their
    // callers are: out of line they cost about 1% of a frame.)
    kernel::Packet packet;
    float* lane_out[kernel::kMaxPacket] = {};
    // The packet's sample range (32-bit lane indices); empty while it has no lane.
    int64_t packet_lo = std::numeric_limits<int64_t>::max(), packet_hi = std::numeric_limits<int64_t>::min();

    // Adds the ray whose pieces are in act to the packet as its next lane (its pixel: out):
    // the lane's volumes and its stretches (the pieces' ends sorted; between two ends, the
    // set of pieces present). False when the ray takes the per-ray path instead: its samples
    // lie too far from the packet's for 32-bit lane indices, or the packet would hold more
    // than kMaxPacketVolumes volumes.
    LineVector<int64_t> ends;
    bool add_lane(float out[4]);

    // The packet's index of piece a's volume (added when new), and the volume's ray on lane l
    // (once: pieces of one volume share its ray).
    inline int add_lane_volume(const Active& a, int l);

    // Index of volume v in the packet, or -1: looked up by v's place in vs (a search of the
    // packet's volumes per lane was a tenth of this loop's time at two cubes 50% overlapping).
    LineVector<int> in_packet;  // per volume of vs: its index in the packet, or -1
    int packet_volume(const VolumeSetup* v) const { return in_packet[static_cast<size_t>(v - vs_->data())]; }
    inline int add_packet_volume(const VolumeSetup* v);

    // Whether the packet can take a lane with its samples in [lo, hi] (the packet's range
    // included) and nvols volumes in all: 32-bit lane indices, a 32-bit set of volumes. When
    // it can, the packet's range becomes [lo, hi] (and with its first lane, its sample origin:
    // every index of a packet that fits lies in [0, 2 kPacketSpan) from there).
    inline bool fits(int64_t lo, int64_t hi, size_t nvols);

    // Traces the packet's lanes and writes their pixels and statistics.
    void finish_packet();

    // The packet path's block of pixels: their rays (block.n of them, pixels block_out) are
    // tested against each candidate volume's box a vector of rays at a time, then each ray
    // with a volume on it becomes a lane of the packet (or, when it does not fit one, is
    // marched on its own). A full packet is traced; the caller traces the last one of a tile
    // (finish_packet).
    kernel::RayBlock block;
    float* block_out[kernel::kMaxPacket] = {};
    LineVector<kernel::BoxRays> boxes;
    void trace_block(const std::vector<int>& cand);

    // Lane l of the block straight from the box tests when its ray meets one or two volumes,
    // none with skipping bricks (most rays): add_lane's stretches without the pieces in act.
    // False when it takes the general way (more volumes, bricks, or not fitting the packet);
    // true when it is done (added as a lane, or meeting no volume).
    bool simple_lane(const std::vector<int>& cand, int l);

    // ---- The queue of one volume's rays (kernel.h, RayQueue) --------------------------------------
    kernel::RayQueue queue;
    float* queue_out[kernel::RayQueue::kCap] = {};
    int64_t queue_lo = 0, queue_hi = 0;  // the queue's sample range (32-bit indices)

    // Lane l of the block, whose ray meets volume v alone (box B), into the queue; the queue is
    // traced first when it is full or holds another volume's rays, or when the ray's samples
    // lie too far from its others for 32-bit indices.
    inline void queue_lane(const VolumeSetup* v, const kernel::BoxRays& B, int l);

    // Traces the queue's rays and writes their pixels and statistics.
    void flush_queue();

    // The stretches of a lane with one or two pieces (samples kb[i]..ke[i] of the volumes in
    // bits[i], kb[0] <= kb[1]), and the lane closed with its pixel out.
    inline void end_lane(int nh, const int64_t kb[2], const int64_t ke[2], const uint32_t bits[2], float* out);

    // |fwd + nx right' + ny up'| in world space (right' and up' carry half_w and half_h).
    double worldlen(double nx, double ny) const {
        return std::sqrt(1.0 + nx * nx * block.rr + ny * ny * block.uu);
    }

};

}  // namespace mvr::detail
