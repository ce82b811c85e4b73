// Internal to the CPU backend (raycaster.cpp, kernel_simd.cpp): the per-render set-up of
// each volume, one run of samples of one volume, and the sample array of a subspace.
#pragma once

#include <cmath>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plugin/base/math.h"
#include "plugin/core/grid.h"
#include "plugin/core/raycaster.h"
#include "plugin/core/tf_table.h"
#include "transfer_functions/preintegration.h"

namespace mvr::kernel {

// Optical depth that stands for an opaque sample: exp(-kTauMax) is 0 in float, and the finite
// value keeps colour weights (tau_v / sum tau) defined when a sample is fully opaque.
constexpr float kTauMax = static_cast<float>(kOpaqueDepth);

// Transfer-function table over the TF's own point range (outside it the TF is constant, so
// clamping the index is exact). Entry i holds six floats -- r, g | b, alpha | opacity, tau --
// as three 8-byte pairs, so the vector path fetches two values per gathered element: colour,
// step opacity of a full step, opacity per unit distance, optical depth of a full step.
struct Lut {
    static constexpr int kStride = 6;
    int n = 1;
    float scale = 0, bias = 0.5f;  // entry = stored * scale + bias, truncated
    std::vector<float> e;          // n * kStride
    // The same entries premultiplied for the packets: alpha r, alpha g | alpha b, tau (two
    // pairs, so that a sample of a volume without a mask costs two gathered pairs, not three).
    // Empty in the tables of masked volumes, whose packets do not read it.
    static constexpr int kPmStride = 4;
    std::vector<float> pm;  // n * kPmStride
    float r(int i) const { return e[i * kStride + 0]; }
    float g(int i) const { return e[i * kStride + 1]; }
    float b(int i) const { return e[i * kStride + 2]; }
    float alpha(int i) const { return e[i * kStride + 3]; }
    float opacity(int i) const { return e[i * kStride + 4]; }
    float tau(int i) const { return e[i * kStride + 5]; }
    // The sampled TF these entries lay out, with the extinction integral that stiff samples
    // (full-step optical depth >= tau_stiff: opacity >= kStiffOpacity) are integrated with.
    TfTable table;
};

// A grid as the vector sampler reads it, derived once per frame (simd_grid), not at every
// step: per axis the largest index (as float for clamping positions, as int for nearest
// sampling) and the largest first corner of a cell (0 along an axis of one voxel); the
// strides in elements, and the offsets of a cell's next row and slice (0 along such an axis).
struct SimdGrid {
    float fmax[3] = {0, 0, 0};
    int32_t imax[3] = {0, 0, 0};
    int32_t i0max[3] = {0, 0, 0};
    int32_t sy = 0, sz = 0, ny = 0, nz = 0;
};
SimdGrid simd_grid(const int dims[3], int64_t sy, int64_t sz);

// The camera's rays in a volume's index space: origin = o0 + nx oR + ny oU, direction before
// normalisation = dF + nx dR + ny dU (nx, ny the pixel's normalised coordinates). Each thread
// computes its own from the frame's camera (the volumes' set-ups stay as the frame before
// left them, read by every thread).
struct VolumeRays {
    Vec3 o0, oR, oU, dF, dR, dU;
};

struct VolumeSetup {
    Mat4 world_to_index;
    double lo[3], hi[3];    // the index box the ray is clipped to
    float flo[3], fhi[3];
    // Voxels (shared grid).
    const uint8_t* voxels = nullptr;
    ScalarType type = ScalarType::Int16;
    int dims[3] = {1, 1, 1};
    int64_t sy = 0, sz = 0;
    size_t total_bytes = 0;
    // Optional crop-sized mask, 0..255.
    const uint8_t* mask = nullptr;
    int mdims[3] = {1, 1, 1};
    int64_t msy = 0, msz = 0;
    float mlo[3] = {0, 0, 0};
    size_t mask_bytes = 0;
    std::shared_ptr<const Lut> lut;  // shared with the table cache: never copied per frame
    SimdGrid vgrid, mgrid;           // the voxels' and the mask's, for the vector path
    float lut_top = 0;               // lut->n - 1, the last table entry
    float ds = 1, inv_unit = 1;
    bool linear = true;
    bool simd = false;  // the vector path handles this volume (type, sizes, interpolation)
    // Segment rules (Integrator): 0 one sample per segment (exponential), 1 trapezoid over the
    // segment's ends, 2 pre-integrated (table `pre`, over rescaled scalars). Scalar path only.
    int seg = 0;
    std::shared_ptr<const PreintegrationTable> pre;
    const TransferFunction* tf = nullptr;  // the volume's TF (the adaptive integrator asks it)
    float slope = 1, intercept = 0;  // stored -> rescaled scalar
    // Empty-space skipping: bricks of kBrick^3 voxels of the crop box; a brick is visible
    // when some sample inside it can have opacity (mask and transfer function). Rays sample
    // only the stretches through visible bricks. Off when (nearly) every brick is visible.
    bool skip = false;
    int bdims[3] = {0, 0, 0};
    double crop_lo[3] = {0, 0, 0};
    std::shared_ptr<const std::vector<uint8_t>> brick_visible;  // shared with its cache, not copied per frame
};

constexpr int kBrick = 8;

// One contiguous run of samples of one volume within a subspace.
struct Run {
    double p[3];        // index-space position of the run's first sample
    double step[3];     // index-space step per sample
    int64_t k0;         // global sample index of the first sample
    int n;              // samples in the run
    int slot0;          // slot of the first sample
    int64_t kb, ke;     // the volume's first and last sample on this ray
    float len_b, len_e;  // partial segment lengths of samples kb and ke
};

// Sample array of one subspace, structure of arrays. Sequential mode keeps premultiplied
// colour in r,g,b and opacity in w. Weighted/extinction keep sum(w_v c_v) in r,g,b, sum(w_v)
// in w and the optical depth sum(tau_v) in t (1 - prod(1 - alpha_v) = 1 - exp(-sum tau_v)),
// with w_v = alpha_v (weighted) or tau_v (extinction). Optical depths, not products of
// (1 - alpha), because 1 - alpha rounds badly in float for the faint samples of long rays.
// Padded so that vector code may load and store whole vectors past the used slots.
struct Slots {
    static constexpr int kPad = 64;
    LineVector<float> r, g, b, w, t;  // (a thread's own lines: image.h)
    explicit Slots(int K)
        : r(K + kPad, 0.f), g(K + kPad, 0.f), b(K + kPad, 0.f), w(K + kPad, 0.f), t(K + kPad, 0.f) {}
    void reset(int n);
};

// The scalar (stored units; NaN where there is no data) and mask fraction at an index-space
// position (clamped into the box), any voxel type: the adaptive integrator's point sampler.
float sample_scalar(const VolumeSetup& v, float x, float y, float z);
float sample_mask(const VolumeSetup& v, float x, float y, float z);

// A stiff sample (its table entry at or above the table's alpha_stiff / tau_stiff, tf_table.h)
// integrated over its segment: the scalars at the segment's two ends, linear in between, and
// the exact extinction integral. q: the sample's index position (not clamped), s: the index
// step per sample, len: its length; which: 0 a full step, 1 the volume's first sample (the
// segment ends half a step after it), 2 the last (it begins half a step before), 3 both.
// The mask, where the volume has one, scales the segment's opacity. Scalar code for every
// path (rare: a ray is opaque after a few stiff samples).
struct StiffOptics {
    float tau = 0, alpha = 0, r = 0, g = 0, b = 0;
};
StiffOptics stiff_sample(const VolumeSetup& v, const float q[3], const float s[3], float len, int which);

// Samples one run of one volume into the slots. Vector code where v.simd, else scalar.
void sample_run(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode);
// The scalar path (any type, nearest or linear); also what the vector path is tested against.
void sample_run_scalar(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode);
// The vector path (kernel_simd.cpp), dispatched at run time to the best instruction set.
void sample_run_simd(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode);
// The state of a ray: premultiplied colour and the optical depth in front (in double, so that
// 1e5 faint steps do not drift); its opacity is 1 - exp(-tau).
struct RayAcc {
    float r = 0, g = 0, b = 0;
    double tau = 0;
    double tau_stop = INFINITY;  // -ln(1 - termination): the ray stops at this depth
};

// Composites slots [0, n) front to back onto the ray and resets them; returns the slot at
// which the ray's optical depth reached tau_stop, or -1.
int composite(Slots& s, int n, RayAcc& acc, OverlapMode mode);
int composite_scalar(Slots& s, int n, RayAcc& acc, OverlapMode mode);
int composite_simd(Slots& s, int n, RayAcc& acc, OverlapMode mode);
// The smart selector's single-volume path (vector only, v.simd): classifies and composites
// the run's samples directly onto acc, stopping where the opacity reaches `term`. Returns the
// sample (relative to the run) where the ray terminated, or -1; adds the samples taken.
int sample_direct_simd(const VolumeSetup& v, const Run& run, RayAcc& acc, int* taken);
// The packet path: up to kMaxPacket rays traced together, one ray per vector lane (DESIGN.md:
// "packets of rays"). Each lane walks its own stretches -- runs of samples with one set of
// volumes present -- and jumps the gaps between them; every step classifies one sample of
// every live lane (one vector per volume that some lane is in, other lanes masked off),
// combines the samples co-located on a lane by the overlap mode (the sample array of the
// per-ray path, one slot per lane) and composites them onto that lane's ray. A lane stops
// where its opacity reaches the termination threshold: it takes no sample past it.
constexpr int kMaxPacket = 16;
constexpr int kMaxPacketVolumes = 32;  // a lane's volumes are bits of a 32-bit set
// A packet's sample indices lie within kPacketSpan of each other: the lanes' arrays hold them
// relative to Packet::base in int32, from 0 up.
constexpr int64_t kPacketSpan = int64_t{1} << 29;
// Samples k0..k1 of a lane's ray, with the volumes of set `bits` (bit j: Packet::vols[j]).
struct PacketStretch {
    int64_t k0 = 0, k1 = -1;
    uint32_t bits = 0;
};
struct Packet {
    LineVector<const VolumeSetup*> vols;  // the packet's volumes: one voxel type, all with
                                           // or all without a mask, v.simd, v.seg == 0
    LineVector<PacketStretch> stretches;  // lane l's, sorted: [first[l], first[l + 1])
    int first[kMaxPacket + 1] = {};
    int lanes = 0;
    // Each lane's ray in each volume, in the arrays the kernel's vectors load (written as the
    // lanes are added, structure of arrays): for volume j and lane l, floats
    // lane_f[(8 j + a) kMaxPacket + l] for a = 0..7: the index position of the volume's first
    // sample on the ray (x y z), the index step (x y z), the partial lengths of its first and
    // last sample; int32 lane_i[(2 j + a) kMaxPacket + l]: that first and last sample, relative
    // to base. A lane not on volume j has position 0 (in every box after clamping) and first
    // and last -1 (never a partial step: a lane's sample index is never negative).
    LineVector<float> lane_f;
    LineVector<int32_t> lane_i;
    int64_t base = 0;                    // the packet's sample origin (set with its first lane)
    uint32_t lane_vols[kMaxPacket] = {};  // lane l's volumes (bit j: vols[j])
    // Adds volume v to the packet; returns its index.
    int add_volume(const VolumeSetup* v) {
        vols.push_back(v);
        lane_f.resize(lane_f.size() + 8 * kMaxPacket, 0.0f);
        lane_i.resize(lane_i.size() + 2 * kMaxPacket, -1);
        return static_cast<int>(vols.size()) - 1;
    }
    // Lane l's ray in volume j: samples kb..ke (absolute), p the position of sample kb.
    void set_lane_volume(int j, int l, int64_t kb, int64_t ke, float len_b, float len_e, const float p[3],
                         const float step[3]) {
        float* f = lane_f.data() + static_cast<size_t>(j) * 8 * kMaxPacket + l;
        for (int c = 0; c < 3; ++c) {
            f[c * kMaxPacket] = p[c];
            f[(3 + c) * kMaxPacket] = step[c];
        }
        f[6 * kMaxPacket] = len_b;
        f[7 * kMaxPacket] = len_e;
        int32_t* n = lane_i.data() + static_cast<size_t>(j) * 2 * kMaxPacket + l;
        n[0] = static_cast<int32_t>(kb - base);
        n[kMaxPacket] = static_cast<int32_t>(ke - base);
        lane_vols[l] |= uint32_t{1} << j;
    }
    // Lane l's first and last sample (absolute) in volume j.
    int64_t lane_kb(int j, int l) const { return base + lane_i[static_cast<size_t>(j) * 2 * kMaxPacket + l]; }
    int64_t lane_ke(int j, int l) const {
        return base + lane_i[(static_cast<size_t>(j) * 2 + 1) * kMaxPacket + l];
    }
    OverlapMode mode = OverlapMode::Extinction;
    double tau_stop = INFINITY;
    // Results per lane.
    RayAcc acc[kMaxPacket];
    float opacity[kMaxPacket] = {};  // 1 - exp(-acc.tau), in float (the pixel's alpha)
    int64_t k_stop[kMaxPacket] = {};  // the sample where the ray terminated, if it did
    bool terminated[kMaxPacket] = {};
    uint64_t taken = 0;       // samples classified (live lanes of a volume only)
    uint64_t lane_slots = 0;  // vector lanes the classifications ran (taken / lane_slots: use)
    uint64_t overlap_steps = 0;  // lane steps where several volumes met
    uint64_t jumped = 0;         // empty samples jumped over between stretches
    // (The packet's vectors are a thread's scratch, on cache lines of their own: LineVector,
    // image.h.)
    void clear() {
        vols.clear();
        lane_f.clear();
        lane_i.clear();
        stretches.clear();
        for (int l = 0; l < lanes; ++l) lane_vols[l] = 0;
        lanes = 0;
        first[0] = 0;
        taken = lane_slots = overlap_steps = jumped = 0;
    }
};
// A queue of rays through one volume, each a single stretch of samples (no gap, no other
// volume on it): the rays of a tile that meet just one volume without bricks (most rays of a
// scene of separate boxes). The kernel keeps every vector lane busy: a lane whose ray is done
// (terminated or out of the volume) takes the queue's next ray, a vector of rays' worth of
// arithmetic at a time, so that the short rays of a silhouette or of an opaque face do not
// leave lanes idle while the longest ray of a packet goes on (kernel_simd.cpp, queue_impl).
struct RayQueue {
    static constexpr int kCap = 256;  // a 16 x 16 tile's rays
    static constexpr int kPad = kMaxPacket;  // whole-vector loads and stores past the end
    const VolumeSetup* vol = nullptr;
    int n = 0;
    int64_t base = 0;  // the rays' sample origin (first and last relative to it, in int32)
    // Ray r, structure of arrays: f[a][r] for a = 0..7 the index position of its first sample
    // (x y z), the index step (x y z), the partial lengths of its first and last sample; k[0][r],
    // k[1][r] its first and last sample relative to base.
    alignas(64) float f[8][kCap + kPad];
    alignas(64) int32_t k[2][kCap + kPad];
    // Results in the order the rays finished: ray[i] is the ray of result i; the colour
    // premultiplied, the optical depth as a compensated sum (tau = sum - comp), the opacity
    // 1 - exp(-tau) in float (the pixel's alpha), and where a terminated ray stopped.
    alignas(64) int32_t ray[kCap + kPad];
    alignas(64) float r[kCap + kPad], g[kCap + kPad], b[kCap + kPad];
    alignas(64) float sum[kCap + kPad], comp[kCap + kPad], opacity[kCap + kPad];
    alignas(64) int32_t k_stop[kCap + kPad], terminated[kCap + kPad];
    double tau_stop = INFINITY;
    uint64_t taken = 0;       // samples classified
    uint64_t lane_slots = 0;  // vector lanes the classifications ran
    uint64_t refills = 0;     // times lanes took new rays (the first fill included)
    // Ray r's arrays from a packet lane's values (kb, ke absolute).
    void set(int r_, int64_t kb, int64_t ke, float len_b, float len_e, const float p[3], const float step[3]) {
        for (int c = 0; c < 3; ++c) {
            f[c][r_] = p[c];
            f[3 + c][r_] = step[c];
        }
        f[6][r_] = len_b;
        f[7][r_] = len_e;
        k[0][r_] = static_cast<int32_t>(kb - base);
        k[1][r_] = static_cast<int32_t>(ke - base);
    }
    void clear() {
        vol = nullptr;
        n = 0;
        taken = lane_slots = refills = 0;
    }
};
// Traces the queue's rays; results in the queue's result arrays, one per ray.
void trace_queue_simd(RayQueue& q);

// The rays of a packet's pixels, for the slab tests of box_rays_simd.
struct RayBlock {
    int n = 0;  // rays (lanes); the arrays are read in whole vectors up to kMaxPacket
    int n_max = kMaxPacket;  // lanes of a packet (the vector's)
    double nx[kMaxPacket] = {}, ny[kMaxPacket] = {};  // normalised pixel coordinates
    double t_max[kMaxPacket] = {};                    // depth limit per ray
    bool perspective = true;
    double rr = 0, uu = 0;  // |right'|^2 and |up'|^2: a perspective ray's world length
    double ds = 1;          // sample distance
};
// The block's rays against one volume's box, lane by lane: what the per-ray slab test
// (intersect_index_space) and the ray's set-up give, computed a vector of rays at a time.
struct BoxRays {
    double kb[kMaxPacket], ke[kMaxPacket];  // first and last sample (whole numbers); ke < kb: missed
    double t_in[kMaxPacket], t_out[kMaxPacket];
    double o[3][kMaxPacket], d[3][kMaxPacket];  // the ray in index space (unit world length)
    double p0[3][kMaxPacket];                   // index position of sample kb
    double len_b[kMaxPacket], len_e[kMaxPacket];  // partial segment lengths of kb and ke
};
void box_rays_simd(const VolumeSetup& v, const VolumeRays& r, const RayBlock& b, BoxRays& out);

// Rays per packet on this machine's vector path (its float lanes, at most kMaxPacket).
int packet_lanes();
// Traces the packet's rays; results in p.acc, p.k_stop, p.terminated, p.taken.
void trace_packet_simd(Packet& p);
// Which instruction set the vector path runs on this machine ("AVX3", "AVX2", "SSE4", ...).
const char* simd_target();
// The instruction sets the vector path is compiled for that this machine can run, best first
// ("AVX3", "AVX2", "SSE4", ...), and a switch that makes it run one of them: each target has
// code of its own (AVX2 reads voxels and tables with scalar loads where the others gather), so
// tests check every one the machine has. "" returns to the best; false for an unknown name.
std::vector<std::string> simd_targets();
bool use_simd_target(const std::string& name);
// Forces the scalar path everywhere (tests and the bench compare the two).
void set_simd_enabled(bool on);
bool simd_enabled();
// Turns empty-space skipping (bricks) off everywhere (tests compare with and without).
void set_skipping_enabled(bool on);
bool skipping_enabled();

}  // namespace mvr::kernel
