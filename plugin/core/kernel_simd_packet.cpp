// The packets of the CPU kernel's vector path (kernel.h, Packet): one ray per vector lane,
// each lane on its own stretches and volumes. See kernel_simd.cpp for the overview.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "plugin/core/kernel_simd_packet.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "plugin/core/kernel_classify-inl.h"

HWY_BEFORE_NAMESPACE();
namespace mvr::kernel {
namespace HWY_NAMESPACE {

namespace hn = hwy::HWY_NAMESPACE;

// The packet path (kernel.h): one ray per lane, one sample per live lane and step. The lane
// arrays hold each lane's sample index, its current stretch (end and set of volumes) and, per
// volume of the packet, the lane's ray in that volume (position of its first sample, step,
// first and last sample, their partial lengths); the lanes' sums are LaneSums.
// kOne: the packet has one volume (most packets), so every live lane is on it and no lane
// has co-located samples: the step needs no per-volume masks, counts or slots. (Rays of one
// volume with one stretch go to the ray queues, queue_impl; a packet's lanes have brick
// stretches or several volumes.)
template <ScalarType kType, bool kMask, bool kOne>
HWY_NOINLINE void packet_impl(Packet& p) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    constexpr int M = kMaxPacket;
    static_assert(hn::MaxLanes(DF()) <= kMaxPacket, "packet arrays hold every lane");
    const int nv = static_cast<int>(p.vols.size());
    // The lanes' arrays as the caller wrote them (Packet::lane_f, lane_i; heap arrays:
    // unaligned loads), sample indices relative to p.base.
    const float* F = p.lane_f.data();
    const int32_t* I = p.lane_i.data();
    const int64_t base = p.base;
    // more[l]: -1 while lane l has a stretch after its current one.
    HWY_ALIGN int32_t k[M] = {}, hi[M] = {}, bits[M] = {}, live[M] = {}, more[M] = {};
    int at[M] = {};
    auto enter = [&](int l, const PacketStretch& q) {
        k[l] = static_cast<int32_t>(q.k0 - base);
        hi[l] = static_cast<int32_t>(q.k1 - base);
        bits[l] = static_cast<int32_t>(q.bits);
    };
    for (int l = 0; l < p.lanes; ++l) {
        p.terminated[l] = false;
        at[l] = p.first[l];
        if (p.first[l] < p.first[l + 1]) {
            enter(l, p.stretches[static_cast<size_t>(p.first[l])]);
            live[l] = -1;
            more[l] = p.first[l] + 1 < p.first[l + 1] ? -1 : 0;
        }
    }
    // Volumes in their order in the scene: the sequential mode combines them in that order.
    int ord[kMaxPacketVolumes];
    for (int j = 0; j < nv; ++j) ord[j] = j;
    if (nv > 1)
        std::sort(ord, ord + nv, [&](int a, int b) { return p.vols[static_cast<size_t>(a)] < p.vols[static_cast<size_t>(b)]; });
    const VF zero = hn::Zero(df);
    const VI ione = hn::Set(di, 1);
    const VF stop = hn::Set(df, p.tau_stop < 3e38 ? static_cast<float>(p.tau_stop) : INFINITY);
    const OverlapMode mode = p.mode;
    LaneSums sums;
    // The lanes' state in registers; the arrays are read back only after a lane changes stretch.
    VI vlive = hn::Load(di, live), vk = hn::Load(di, k), vhi = hn::Load(di, hi), vbits = hn::Load(di, bits);
    VI vmore = hn::Load(di, more);
    VI kstop = hn::Zero(di), vterm = hn::Zero(di);
    // The samples taken, counted per lane (a vector subtraction a step, where a count of the
    // mask's bits and a store took four instructions) and summed every 2^20 steps, in the
    // colour's every-16-steps branch (a lane takes at most kMaxPacketVolumes a step, so the
    // count stays far below 2^31), and at the end.
    VI vtaken = hn::Zero(di);
    uint64_t slots = 0;
    auto flush_taken = [&] {
        p.taken += static_cast<uint64_t>(static_cast<uint32_t>(hn::GetLane(hn::SumOfLanes(di, vtaken))));
        vtaken = hn::Zero(di);
    };
    for (int step = 1;; ++step) {
        const auto alive = hn::RebindMask(df, hn::Ne(vlive, hn::Zero(di)));
        if (hn::AllFalse(df, alive)) break;
        // One volume per lane: its premultiplied colour and depth (q*); where several meet,
        // the slot of the sample array (s*), as in the per-ray path's run_impl.
        VF qr = zero, qg = zero, qb = zero, qt = zero;
        VF sr = zero, sg = zero, sb = zero, sw = zero, st = zero;
        VI count = hn::Zero(di);
        // Some live lane has several volumes here: only then the slots are filled.
        const bool multi = !kOne && nv > 1 && !hn::AllFalse(df, hn::And(alive, hn::RebindMask(df, hn::Ne(hn::And(vbits, hn::Sub(vbits, ione)), hn::Zero(di)))));
        for (int jj = 0; jj < (kOne ? 1 : nv); ++jj) {
            const int j = kOne ? 0 : ord[jj];
            const auto lanes =
                kOne ? alive : hn::And(alive, hn::RebindMask(df, hn::TestBit(vbits, hn::Set(di, int32_t(1) << j))));
            if (!kOne && hn::AllFalse(df, lanes)) continue;
            const VolumeSetup& v = *p.vols[static_cast<size_t>(j)];
            const float* f = F + static_cast<size_t>(j) * 8 * M;
            const int32_t* n = I + static_cast<size_t>(j) * 2 * M;
            VF pr, pg, pb, alpha, tau;
            vtaken = hn::Sub(vtaken, hn::VecFromMask(di, hn::RebindMask(di, lanes)));
            slots += static_cast<uint64_t>(N);
            const LaneRay ray = LaneRay::load(n, f);
            if (!lane_sample<kType, kMask>(v, ray, vk, lanes, multi, pr, pg, pb, alpha, tau)) continue;
            if constexpr (kOne) {  // the classifiers give 0 on lanes without a sample
                qr = pr, qg = pg, qb = pb, qt = tau;
                continue;
            }
            const auto put = hn::And(lanes, hn::Gt(tau, zero));
            count = hn::IfThenElse(hn::RebindMask(di, put), hn::Add(count, ione), count);
            qr = hn::IfThenElse(put, pr, qr);
            qg = hn::IfThenElse(put, pg, qg);
            qb = hn::IfThenElse(put, pb, qb);
            qt = hn::IfThenElse(put, tau, qt);
            if (multi) slot_add_pm(mode, put, alpha, tau, pr, pg, pb, sr, sg, sb, sw, st);
        }
        const auto several = hn::RebindMask(df, hn::Gt(count, ione));
        if (!kOne && HWY_UNLIKELY(!hn::AllFalse(df, several))) {
            // Co-located samples of several volumes, combined as Composite does a slot.
            VF tau, pr, pg, pb;
            slot_optics(mode, sr, sg, sb, sw, st, tau, pr, pg, pb);
            qr = hn::IfThenElse(several, pr, qr);
            qg = hn::IfThenElse(several, pg, qg);
            qb = hn::IfThenElse(several, pb, qb);
            qt = hn::IfThenElse(several, tau, qt);
            p.overlap_steps += hn::CountTrue(df, several);
        }
        sums.add(step, qr, qg, qb, qt);
        if (HWY_UNLIKELY((step & 0xFFFFF) == 0)) flush_taken();
        const VF ts = sums.ts;
        const auto term = hn::RebindMask(di, hn::And(alive, hn::Ge(ts, stop)));
        if (HWY_UNLIKELY(!hn::AllFalse(di, term))) {
            kstop = hn::IfThenElse(term, vk, kstop);
            vterm = hn::Or(vterm, hn::VecFromMask(di, term));
            vlive = hn::IfThenZeroElse(term, vlive);
        }
        vk = hn::Add(vk, ione);
        const auto ended = hn::And(hn::Ne(vlive, hn::Zero(di)), hn::Gt(vk, vhi));
        if (HWY_UNLIKELY(!hn::AllFalse(di, ended))) {
            // Lanes past their stretch: done (their last one), in the vectors; or on to the next
            // stretch (jumping a gap), lane by lane.
            const auto next = hn::And(ended, hn::Ne(vmore, hn::Zero(di)));
            vlive = hn::IfThenZeroElse(hn::AndNot(next, ended), vlive);
            if (HWY_UNLIKELY(!hn::AllFalse(di, next))) {
                uint8_t mb[8] = {};
                hn::StoreMaskBits(di, next, mb);
                hn::Store(vk, di, k);
                for (int byte = 0; byte < (N + 7) / 8; ++byte)
                    for (unsigned m = mb[byte]; m; m &= m - 1) {
                        const int l = byte * 8 + __builtin_ctz(m);
                        const int32_t from = k[l];
                        enter(l, p.stretches[static_cast<size_t>(++at[l])]);
                        more[l] = at[l] + 1 < p.first[l + 1] ? -1 : 0;
                        p.jumped += static_cast<uint64_t>(k[l] - from);
                    }
                vk = hn::Load(di, k), vhi = hn::Load(di, hi), vbits = hn::Load(di, bits), vmore = hn::Load(di, more);
            }
        }
    }
    flush_taken();
    p.lane_slots += slots;
    {
        HWY_ALIGN int32_t ks[M] = {}, tm[M] = {};
        hn::Store(kstop, di, ks);
        hn::Store(vterm, di, tm);
        for (int l = 0; l < p.lanes; ++l)
            if (tm[l]) {
                p.terminated[l] = true;
                p.k_stop[l] = ks[l] + base;
            }
    }
    HWY_ALIGN float r[M] = {}, g[M] = {}, b[M] = {}, sum[M] = {}, comp[M] = {};
    hn::StoreU(sums.opacity(), df, p.opacity);
    hn::Store(sums.r(), df, r);
    hn::Store(sums.g(), df, g);
    hn::Store(sums.b(), df, b);
    hn::Store(sums.ts, df, sum);
    hn::Store(sums.tc, df, comp);
    for (int l = 0; l < p.lanes; ++l) {
        p.acc[l].r = r[l];
        p.acc[l].g = g[l];
        p.acc[l].b = b[l];
        p.acc[l].tau = static_cast<double>(sum[l]) - static_cast<double>(comp[l]);
    }
}

template <ScalarType kType, bool kMask>
void trace_packet_t(Packet& p) {
    if (p.vols.size() == 1)
        packet_impl<kType, kMask, true>(p);
    else
        packet_impl<kType, kMask, false>(p);
}

void TracePacket(Packet& p) {
    if (p.lanes == 0 || p.vols.empty()) return;
    const bool mask = p.vols[0]->mask != nullptr;
    switch (p.vols[0]->type) {
        case ScalarType::Int16:
            return mask ? trace_packet_t<ScalarType::Int16, true>(p) : trace_packet_t<ScalarType::Int16, false>(p);
        case ScalarType::UInt16:
            return mask ? trace_packet_t<ScalarType::UInt16, true>(p) : trace_packet_t<ScalarType::UInt16, false>(p);
        case ScalarType::UInt8:
            return mask ? trace_packet_t<ScalarType::UInt8, true>(p) : trace_packet_t<ScalarType::UInt8, false>(p);
        case ScalarType::Float32:
            return mask ? trace_packet_t<ScalarType::Float32, true>(p) : trace_packet_t<ScalarType::Float32, false>(p);
        default:
            return;  // not reached: packets hold vector-path volumes only
    }
}

int PacketLanes() {
    const DF df;
    return std::min(static_cast<int>(hn::Lanes(df)), kMaxPacket);
}

}  // namespace HWY_NAMESPACE
}  // namespace mvr::kernel
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mvr::kernel {
HWY_EXPORT(TracePacket);
HWY_EXPORT(PacketLanes);

void trace_packet_simd(Packet& p) { HWY_DYNAMIC_DISPATCH(TracePacket)(p); }
int packet_lanes() { return HWY_DYNAMIC_DISPATCH(PacketLanes)(); }
}  // namespace mvr::kernel
#endif
