// The ray queues of the CPU kernel's vector path (kernel.h, RayQueue): rays of one volume and
// one stretch, idle lanes refilled from the queue. See kernel_simd.cpp for the overview.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "plugin/core/kernel_simd_queue.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "plugin/core/kernel_classify-inl.h"

HWY_BEFORE_NAMESPACE();
namespace mvr::kernel {
namespace HWY_NAMESPACE {

namespace hn = hwy::HWY_NAMESPACE;

// The queue path (kernel.h, RayQueue): rays of one volume, one stretch each, a lane per ray
// as in packet_impl's one-volume packets, every lane refilled from the queue when its ray is
// done. A refill runs once kRefillIdle lanes are idle (half the lanes of a narrower vector),
// or all are (at the start): the rays done are written out in the order they finished
// (compressed vectors), the next rays of the queue fill the idle lanes in lane order (each
// array's next vector of rays, expanded into the idle lanes), and the idle lanes' sums start
// from zero. A vector's worth of arithmetic per refill whatever the number of lanes (copying
// rays lane by lane, a refill took about as long as the steps it saved). Refilling at every
// idle lane measured no faster than at 4 of 16, with a refill every other step on short rays.
// Each lane keeps its ray's arithmetic as on the packets (two-level colour sums, Kahan's
// compensated depth), except that the colour's 16-step groups start where the queue's steps
// are, not at the ray's first sample (a rounding difference of a few ulp).
constexpr int kRefillIdle = 4;

// Puts the first lanes of a vector into the lanes of mask m in lane order (lane i of m's
// lanes gets element i); the other lanes keep `old`. A native expand on AVX-512, else a
// permutation by the lanes' ranks among m's.
#if !(HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL)
// For LaneExpand: rank[m][l], lane l's rank among the lanes of the 8-bit mask m.
struct RankTable {
    int32_t rank[256][8] = {};
    constexpr RankTable() {
        for (int m = 0; m < 256; ++m)
            for (int l = 0, c = 0; l < 8; ++l)
                if (m >> l & 1) rank[m][l] = c++;
    }
};
constexpr RankTable kRanks{};
#endif

struct LaneExpand {
    hn::Mask<DI> m;
#if HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
    explicit LaneExpand(hn::Mask<DI> mask) : m(mask) {}
    HWY_INLINE VI operator()(VI old, VI v) const { return VI{_mm512_mask_expand_epi32(old.raw, m.raw, v.raw)}; }
    HWY_INLINE VF operator()(VF old, VF v) const { return VF{_mm512_mask_expand_ps(old.raw, m.raw, v.raw)}; }
#else
    // Vectors of at most 8 lanes: each lane's rank among a mask's lanes from a table by the
    // mask's bits (a prefix count in vectors took three permutations and more).
    VI rank;
    explicit LaneExpand(hn::Mask<DI> mask) : m(mask) {
        static_assert(hn::MaxLanes(DI()) <= 8, "one byte of mask bits");
        const DI di;
        uint8_t bits[8] = {};
        hn::StoreMaskBits(di, m, bits);
        rank = hn::LoadU(di, kRanks.rank[bits[0]]);
    }
    HWY_INLINE VI operator()(VI old, VI v) const {
        const DI di;
        return hn::IfThenElse(m, hn::TableLookupLanes(v, hn::IndicesFromVec(di, rank)), old);
    }
    HWY_INLINE VF operator()(VF old, VF v) const {
        const DF df;
        return hn::IfThenElse(hn::RebindMask(df, m), hn::TableLookupLanes(v, hn::IndicesFromVec(df, rank)), old);
    }
#endif
};

template <ScalarType kType, bool kMask>
HWY_NOINLINE void queue_impl(RayQueue& q) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    static_assert(hn::MaxLanes(DF()) <= RayQueue::kPad, "a whole vector past the queue's end stays in its arrays");
    const VolumeSetup& v = *q.vol;
    const VF zero = hn::Zero(df);
    const VI izero = hn::Zero(di), ione = hn::Set(di, 1), none = hn::Set(di, -1);
    const VF stop = hn::Set(df, q.tau_stop < 3e38 ? static_cast<float>(q.tau_stop) : INFINITY);
    const int idle_at = std::max(1, std::min(kRefillIdle, N / 2));
    const int n = q.n;
    // Lane state: the ray (-1: none), its ray in the volume, the sample, live (-1) or not.
    VI vray = none, vk = izero, vlive = izero;
    // The lanes' rays in arrays (as the packets' lane arrays), loaded at each step: kept in
    // vectors they took ten registers, which AVX2's sixteen could not spare.
    constexpr int M = kMaxPacket;
    HWY_ALIGN float lf[8 * M] = {};
    HWY_ALIGN int32_t li[2 * M] = {};
    for (int l = 0; l < M; ++l) li[M + l] = -1;
    LaneSums sums;
    VI kstop = izero, vterm = izero, vtaken = izero;
    uint64_t slots = 0, refills = 0;
    int next = 0, done = 0;
    auto flush_taken = [&] {
        q.taken += static_cast<uint64_t>(static_cast<uint32_t>(hn::GetLane(hn::SumOfLanes(di, vtaken))));
        vtaken = izero;
    };
    for (int step = 1;; ++step) {
        const auto idle = hn::Eq(vlive, izero);
        const int n_idle = static_cast<int>(hn::CountTrue(di, idle));
        if (HWY_UNLIKELY(n_idle == N || (n_idle >= idle_at && next < n))) {
            // The idle lanes' rays done, in lane order after the ones written before.
            const auto out = hn::And(idle, hn::Ne(vray, none));
            if (!hn::AllFalse(di, out)) {
                const auto outf = hn::RebindMask(df, out);
                hn::StoreU(hn::Compress(vray, out), di, q.ray + done);
                hn::StoreU(hn::Compress(sums.r(), outf), df, q.r + done);
                hn::StoreU(hn::Compress(sums.g(), outf), df, q.g + done);
                hn::StoreU(hn::Compress(sums.b(), outf), df, q.b + done);
                hn::StoreU(hn::Compress(sums.ts, outf), df, q.sum + done);
                hn::StoreU(hn::Compress(sums.tc, outf), df, q.comp + done);
                hn::StoreU(hn::Compress(kstop, out), di, q.k_stop + done);
                hn::StoreU(hn::Compress(vterm, out), di, q.terminated + done);
                done += static_cast<int>(hn::CountTrue(di, out));
            }
            if (next >= n) break;  // every lane idle and no ray left
            ++refills;
            // The next rays into the idle lanes, in lane order (the first idle lanes when fewer
            // rays are left than lanes idle).
            const LaneExpand e(idle);
            auto take = idle;  // (lanes of idle not in take get rays past the queue: masked below)
            if (HWY_UNLIKELY(n - next < n_idle))  // lane l of idle takes ray rank(l), if there is one
                take = hn::And(idle, hn::Lt(e(izero, hn::Iota(di, 0)), hn::Set(di, n - next)));
            for (int a = 0; a < 2; ++a) {
                const VI old = hn::Load(di, li + a * M);
                hn::Store(hn::IfThenElse(take, e(old, hn::LoadU(di, q.k[a] + next)), old), di, li + a * M);
            }
            const auto takef = hn::RebindMask(df, take);
            for (int a = 0; a < 8; ++a) {
                const VF old = hn::Load(df, lf + a * M);
                hn::Store(hn::IfThenElse(takef, e(old, hn::LoadU(df, q.f[a] + next)), old), df, lf + a * M);
            }
            vk = hn::IfThenElse(take, hn::Load(di, li), vk);
            vray = hn::IfThenElse(take, e(vray, hn::Iota(di, next)), hn::IfThenElse(idle, none, vray));
            vlive = hn::IfThenElse(take, none, vlive);
            next += static_cast<int>(hn::CountTrue(di, take));
            const auto idlef = hn::RebindMask(df, idle);
            sums.clear(idlef);
            kstop = hn::IfThenZeroElse(idle, kstop), vterm = hn::IfThenZeroElse(idle, vterm);
        }
        const auto alive = hn::RebindMask(df, hn::Ne(vlive, izero));
        VF qr, qg, qb, alpha, qt;
        vtaken = hn::Sub(vtaken, hn::VecFromMask(di, hn::RebindMask(di, alive)));
        slots += static_cast<uint64_t>(N);
        const LaneRay ray = LaneRay::load(li, lf);
        if (!lane_sample<kType, kMask>(v, ray, vk, alive, false, qr, qg, qb, alpha, qt)) qr = qg = qb = qt = zero;
        sums.add(step, qr, qg, qb, qt);
        if (HWY_UNLIKELY((step & 0xFFFFF) == 0)) flush_taken();
        const VF ts = sums.ts;
        // Terminated, or past the last sample: done (no branch: lanes end at most steps).
        const auto term = hn::RebindMask(di, hn::And(alive, hn::Ge(ts, stop)));
        kstop = hn::IfThenElse(term, vk, kstop);
        vterm = hn::Or(vterm, hn::VecFromMask(di, term));
        vk = hn::Add(vk, ione);
        vlive = hn::IfThenZeroElse(hn::Or(term, hn::Gt(vk, ray.ke)), vlive);
    }
    flush_taken();
    q.lane_slots += slots;
    q.refills += refills;
    for (int i = 0; i < done; i += N)
        hn::Store(LaneSums::opacity(hn::Load(df, q.sum + i), hn::Load(df, q.comp + i)), df, q.opacity + i);
}

template <ScalarType kType>
void trace_queue_t(RayQueue& q) {
    if (q.vol->mask)
        queue_impl<kType, true>(q);
    else
        queue_impl<kType, false>(q);
}

void TraceQueue(RayQueue& q) {
    if (q.n == 0 || !q.vol) return;
    switch (q.vol->type) {
        case ScalarType::Int16: return trace_queue_t<ScalarType::Int16>(q);
        case ScalarType::UInt16: return trace_queue_t<ScalarType::UInt16>(q);
        case ScalarType::UInt8: return trace_queue_t<ScalarType::UInt8>(q);
        case ScalarType::Float32: return trace_queue_t<ScalarType::Float32>(q);
        default: return;  // not reached: queues hold vector-path volumes only
    }
}

}  // namespace HWY_NAMESPACE
}  // namespace mvr::kernel
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mvr::kernel {
HWY_EXPORT(TraceQueue);

void trace_queue_simd(RayQueue& q) { HWY_DYNAMIC_DISPATCH(TraceQueue)(q); }
}  // namespace mvr::kernel
#endif
