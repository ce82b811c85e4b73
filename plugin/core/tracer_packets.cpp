// The packet path of a tracer (tracer_internal.h): rays assembled into packets, a vector lane
// a ray, and the queue of rays through one volume, traced by the vector kernel.
#include "plugin/core/tracer_internal.h"


namespace mvr::detail {

using kernel::kBrick;
using kernel::kTauMax;
using kernel::Lut;
using kernel::RayAcc;

bool Tracer::add_lane(float out[4]) {
    int64_t lo = packet_lo, hi = packet_hi;
    size_t nvols = packet.vols.size();
    for (const auto& a : act) {
        lo = std::min(lo, a.iv.k_begin);
        hi = std::max(hi, a.iv.k_end);
        if (packet_volume(a.v) < 0) ++nvols;  // (an upper bound: pieces of one new volume count once each)
    }
    if (act.size() > 64 || !fits(lo, hi, nvols)) return false;
    const int l = packet.lanes;
    if (act.size() <= 2) {
        // One or two pieces (most rays): their stretches without the general sweep.
        const int nh = static_cast<int>(act.size());
        const int a0 = nh == 2 && act[1].b0 < act[0].b0 ? 1 : 0;
        int64_t kb[2], ke[2];
        uint32_t bits[2];
        for (int i = 0; i < nh; ++i) {
            const Active& a = act[static_cast<size_t>(i == 0 ? a0 : 1 - a0)];
            kb[i] = a.b0;
            ke[i] = a.b1;
            bits[i] = uint32_t{1} << add_lane_volume(a, l);
        }
        end_lane(nh, kb, ke, bits, out);
        return true;
    }
    ends.clear();
    uint32_t piece_bits[64];
    for (size_t i = 0; i < act.size(); ++i) {
        const Active& a = act[i];
        piece_bits[i] = uint32_t{1} << add_lane_volume(a, l);
        ends.push_back(a.b0);
        ends.push_back(a.b1 + 1);
    }
    std::sort(ends.begin(), ends.end());
    ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
    for (size_t e = 0; e + 1 < ends.size(); ++e) {
        uint32_t bits = 0;
        for (size_t i = 0; i < act.size(); ++i)
            if (act[i].b0 <= ends[e] && act[i].b1 >= ends[e]) bits |= piece_bits[i];
        if (!bits) continue;  // a gap: jumped
        auto& sv = packet.stretches;
        if (static_cast<int>(sv.size()) > packet.first[l] && sv.back().bits == bits && sv.back().k1 + 1 == ends[e])
            sv.back().k1 = ends[e + 1] - 1;
        else
            sv.push_back({ends[e], ends[e + 1] - 1, bits});
    }
    lane_out[l] = out;
    packet.first[l + 1] = static_cast<int>(packet.stretches.size());
    ++packet.lanes;
    return true;
}

inline int Tracer::add_lane_volume(const Active& a, int l) {
    int vol = packet_volume(a.v);
    if (vol < 0) vol = add_packet_volume(a.v);
    if (packet.lane_vols[l] & (uint32_t{1} << vol)) return vol;
    float p[3], step[3];
    for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(a.p0[c]), step[c] = static_cast<float>(a.step[c]);
    packet.set_lane_volume(vol, l, a.iv.k_begin, a.iv.k_end, a.len_b, a.len_e, p, step);
    return vol;
}

inline int Tracer::add_packet_volume(const VolumeSetup* v) {
    const int j = packet.add_volume(v);
    in_packet[static_cast<size_t>(v - vs_->data())] = j;
    return j;
}

inline bool Tracer::fits(int64_t lo, int64_t hi, size_t nvols) {
    if (hi - lo >= kernel::kPacketSpan || nvols > static_cast<size_t>(kernel::kMaxPacketVolumes)) return false;
    if (packet.lanes == 0) packet.base = lo - kernel::kPacketSpan;
    packet_lo = lo;
    packet_hi = hi;
    return true;
}

void Tracer::finish_packet() {
    if (packet.lanes == 0) return;
    packet.tau_stop = tau_stop;
    packet.mode = st_->overlap;
    kernel::trace_packet_simd(packet);
    stats.samples += packet.taken;
    stats.packet_samples += packet.taken;
    stats.packet_lane_slots += packet.lane_slots;
    stats.packet_rays += static_cast<uint64_t>(packet.lanes);
    stats.packet_overlap_steps += packet.overlap_steps;
    stats.samples_jumped += packet.jumped;
    for (int l = 0; l < packet.lanes; ++l) {
        int64_t k_stop = packet.stretches[static_cast<size_t>(packet.first[l + 1] - 1)].k1;
        if (packet.terminated[l]) {
            ++stats.terminated;
            k_stop = packet.k_stop[l];
        }
        for (uint32_t m = packet.lane_vols[l]; m; m &= m - 1) {
            const int j = __builtin_ctz(m);
            const int64_t kb = packet.lane_kb(j, l), hi = std::min(packet.lane_ke(j, l), k_stop);
            if (hi >= kb) stats.samples_needed += static_cast<uint64_t>(hi - kb + 1);
        }
        write_pixel(packet.acc[l], packet.opacity[l], lane_out[l]);
    }
    for (const VolumeSetup* v : packet.vols) in_packet[static_cast<size_t>(v - vs_->data())] = -1;
    packet.clear();
    packet_lo = std::numeric_limits<int64_t>::max();
    packet_hi = std::numeric_limits<int64_t>::min();
}

void Tracer::trace_block(const std::vector<int>& cand) {
    if (block.n == 0) return;
    if (boxes.size() < cand.size()) boxes.resize(cand.size());
    for (size_t c = 0; c < cand.size(); ++c)
        kernel::box_rays_simd((*vs_)[static_cast<size_t>(cand[c])], rays[static_cast<size_t>(cand[c])], block, boxes[c]);
    for (int l = 0; l < block.n; ++l) {
        if (packet.lanes == block.n_max) finish_packet();
        if (simple_lane(cand, l)) continue;
        act.clear();
        for (size_t c = 0; c < cand.size(); ++c) {
            const kernel::BoxRays& B = boxes[c];
            if (B.ke[l] < B.kb[l]) continue;
            RayInterval iv;
            iv.t_in = B.t_in[l];
            iv.t_out = B.t_out[l];
            iv.k_begin = static_cast<int64_t>(B.kb[l]);
            iv.k_end = static_cast<int64_t>(B.ke[l]);
            add_piece((*vs_)[static_cast<size_t>(cand[c])], iv, {B.o[0][l], B.o[1][l], B.o[2][l]},
                      {B.d[0][l], B.d[1][l], B.d[2][l]}, B.len_b[l], B.len_e[l]);
        }
        if (act.empty()) continue;
        ++stats.rays;
        if (!add_lane(block_out[l])) march(block_out[l]);
    }
    block.n = 0;
}

bool Tracer::simple_lane(const std::vector<int>& cand, int l) {
    int hit[2], nh = 0;
    for (size_t c = 0; c < cand.size(); ++c) {
        const kernel::BoxRays& B = boxes[c];
        if (B.ke[l] < B.kb[l]) continue;
        if (nh == 2 || (*vs_)[static_cast<size_t>(cand[c])].skip) return false;
        hit[nh++] = static_cast<int>(c);
    }
    if (nh == 0) return true;
    if (nh == 1) {
        queue_lane(&(*vs_)[static_cast<size_t>(cand[static_cast<size_t>(hit[0])])], boxes[static_cast<size_t>(hit[0])], l);
        return true;
    }
    if (nh == 2 && boxes[static_cast<size_t>(hit[1])].kb[l] < boxes[static_cast<size_t>(hit[0])].kb[l])
        std::swap(hit[0], hit[1]);
    int64_t kb[2], ke[2];
    int64_t lo = packet_lo, hi = packet_hi;
    int vol[2];
    size_t nvols = packet.vols.size();
    for (int i = 0; i < nh; ++i) {
        const kernel::BoxRays& B = boxes[static_cast<size_t>(hit[i])];
        kb[i] = static_cast<int64_t>(B.kb[l]);
        ke[i] = static_cast<int64_t>(B.ke[l]);
        lo = std::min(lo, kb[i]);
        hi = std::max(hi, ke[i]);
        vol[i] = packet_volume(&(*vs_)[static_cast<size_t>(cand[static_cast<size_t>(hit[i])])]);
        if (vol[i] < 0) vol[i] = static_cast<int>(nvols++);
    }
    if (!fits(lo, hi, nvols)) return false;
    for (int i = 0; i < nh; ++i) {
        const kernel::BoxRays& B = boxes[static_cast<size_t>(hit[i])];
        if (vol[i] == static_cast<int>(packet.vols.size()))
            add_packet_volume(&(*vs_)[static_cast<size_t>(cand[static_cast<size_t>(hit[i])])]);
        float p[3], step[3];
        for (int c = 0; c < 3; ++c)
            p[c] = static_cast<float>(B.p0[c][l]), step[c] = static_cast<float>(B.d[c][l] * block.ds);
        packet.set_lane_volume(vol[i], packet.lanes, kb[i], ke[i], static_cast<float>(B.len_b[l]),
                               static_cast<float>(B.len_e[l]), p, step);
        stats.samples_inside += static_cast<uint64_t>(ke[i] - kb[i] + 1);
    }
    const uint32_t bits[2] = {uint32_t{1} << vol[0], uint32_t{1} << vol[1 % nh]};
    ++stats.rays;
    end_lane(nh, kb, ke, bits, block_out[l]);
    return true;
}

inline void Tracer::queue_lane(const VolumeSetup* v, const kernel::BoxRays& B, int l) {
    const int64_t kb = static_cast<int64_t>(B.kb[l]), ke = static_cast<int64_t>(B.ke[l]);
    if (queue.n > 0 && (queue.n == kernel::RayQueue::kCap || queue.vol != v ||
                        std::max(queue_hi, ke) - std::min(queue_lo, kb) >= kernel::kPacketSpan))
        flush_queue();
    if (queue.n == 0) {
        queue.vol = v;
        queue.base = kb - kernel::kPacketSpan;
        queue_lo = kb;
        queue_hi = ke;
    }
    queue_lo = std::min(queue_lo, kb);
    queue_hi = std::max(queue_hi, ke);
    float p[3], step[3];
    for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(B.p0[c][l]), step[c] = static_cast<float>(B.d[c][l] * block.ds);
    queue.set(queue.n, kb, ke, static_cast<float>(B.len_b[l]), static_cast<float>(B.len_e[l]), p, step);
    queue_out[queue.n++] = block_out[l];
    stats.samples_inside += static_cast<uint64_t>(ke - kb + 1);
    ++stats.rays;
}

void Tracer::flush_queue() {
    if (queue.n == 0) return;
    kernel::RayQueue& q = queue;
    q.tau_stop = tau_stop;
    kernel::trace_queue_simd(q);
    stats.samples += q.taken;
    stats.packet_samples += q.taken;
    stats.packet_lane_slots += q.lane_slots;
    stats.packet_rays += static_cast<uint64_t>(q.n);
    stats.queue_rays += static_cast<uint64_t>(q.n);
    stats.queue_refills += q.refills;
    for (int i = 0; i < q.n; ++i) {
        const int r = q.ray[i];
        int32_t k_stop = q.k[1][r];
        if (q.terminated[i]) {
            ++stats.terminated;
            k_stop = q.k_stop[i];
        }
        stats.samples_needed += static_cast<uint64_t>(k_stop - q.k[0][r] + 1);
        kernel::RayAcc acc;
        acc.r = q.r[i];
        acc.g = q.g[i];
        acc.b = q.b[i];
        acc.tau = static_cast<double>(q.sum[i]) - static_cast<double>(q.comp[i]);
        write_pixel(acc, q.opacity[i], queue_out[r]);
    }
    q.clear();
}

inline void Tracer::end_lane(int nh, const int64_t kb[2], const int64_t ke[2], const uint32_t bits[2], float* out) {
    auto& sv = packet.stretches;
    // Field by field (a braced temporary was copied through the stack with a stalled
    // store-to-load forward, 3% of a frame).
    auto push = [&](int64_t k0, int64_t k1, uint32_t bits) {
        kernel::PacketStretch& q = sv.emplace_back();
        q.k0 = k0;
        q.k1 = k1;
        q.bits = bits;
    };
    if (nh == 1 || kb[1] > ke[0]) {
        push(kb[0], ke[0], bits[0]);
        if (nh == 2) {
            if (bits[1] == bits[0] && kb[1] == ke[0] + 1)
                sv.back().k1 = ke[1];  // touching pieces of one volume
            else
                push(kb[1], ke[1], bits[1]);
        }
    } else {
        // Overlapping: the first alone, both, then the longer one alone.
        if (kb[0] < kb[1]) push(kb[0], kb[1] - 1, bits[0]);
        const int64_t both_end = std::min(ke[0], ke[1]);
        push(kb[1], both_end, bits[0] | bits[1]);
        if (ke[0] > both_end) push(both_end + 1, ke[0], bits[0]);
        if (ke[1] > both_end) push(both_end + 1, ke[1], bits[1]);
    }
    const int n = packet.lanes;
    lane_out[n] = out;
    packet.first[n + 1] = static_cast<int>(sv.size());
    ++packet.lanes;
}


}  // namespace mvr::detail
