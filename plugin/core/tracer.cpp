// A tracer's frame and its per-ray path (tracer_internal.h): the ray's pieces, cut to the
// stretches through visible bricks, marched through subspaces by the smart selector.
#include "plugin/core/tracer_internal.h"

#include <cstdio>
#include <cstdlib>

#include "plugin/core/ray_interval_internal.h"

namespace mvr::detail {

using kernel::kBrick;
using kernel::kTauMax;
using kernel::Lut;
using kernel::RayAcc;

void Tracer::begin_frame(const std::vector<VolumeSetup>& v, const RenderSettings& s, const Frame& fr) {
    vs_ = &v;
    st_ = &s;
    rays.resize(v.size());
    for (size_t i = 0; i < v.size(); ++i) aim(rays[i], v[i].world_to_index, fr);
    // The camera's rays, for both paths (worldlen, box_rays_simd).
    block.rr = dot(fr.right, fr.right);
    block.uu = dot(fr.up, fr.up);
    block.perspective = !fr.parallel;
    block.ds = s.sample_distance;
    block.n_max = std::max(1, kernel::packet_lanes());
    if (slots.r.size() != static_cast<size_t>(s.subspace_length + Slots::kPad)) slots = Slots(s.subspace_length);
    stats = RenderStats{};
    tau_stop = s.termination >= 1.0 ? INFINITY : -std::log1p(-s.termination);
    in_packet.assign(v.size(), -1);
    packet.clear();
    packet_lo = std::numeric_limits<int64_t>::max();
    packet_hi = std::numeric_limits<int64_t>::min();
    queue.clear();
    block.n = 0;
}

bool Tracer::collect(double nx, double ny, double t_max, const std::vector<int>& cand) {
    const double ds = st_->sample_distance;
    act.clear();
    for (int ci : cand) {
        const VolumeSetup& v = (*vs_)[static_cast<size_t>(ci)];
        const kernel::VolumeRays& r = rays[static_cast<size_t>(ci)];
        // The ray in this volume's index space from the precomputed bases (the same ray
        // RayGenerator gives, without a matrix product per pixel).
        Vec3 o = r.o0 + r.oR * nx + r.oU * ny;
        Vec3 d = r.dF + r.dR * nx + r.dU * ny;
        if (block.perspective) d = d / worldlen(nx, ny);  // unit length in world space
        RayInterval iv = slab_interval(o, d, v.lo, v.hi, ds, 0.0, t_max);
        if (iv.empty()) continue;
        add_piece(v, iv, o, d, segment_length(iv.k_begin, ds, iv.t_in, iv.t_out),
                  segment_length(iv.k_end, ds, iv.t_in, iv.t_out));
    }
    if (act.empty()) return false;
    ++stats.rays;
    return true;
}

void Tracer::add_piece(const VolumeSetup& v, const RayInterval& iv, const Vec3& o, const Vec3& d, double len_b,
               double len_e) {
    const double ds = st_->sample_distance;
    // Built in place (a copy of a stack temporary stalled on store forwarding).
    Active& a = act.emplace_back();
    a.v = &v;
    a.iv = iv;
    a.b0 = iv.k_begin;
    a.b1 = iv.k_end;
    a.p0 = o + d * (static_cast<double>(iv.k_begin) * ds);
    a.step = d * ds;
    a.len_b = static_cast<float>(len_b);
    a.len_e = static_cast<float>(len_e);
    stats.samples_inside += static_cast<uint64_t>(iv.k_end - iv.k_begin + 1);
    if (v.skip) {
        // The visible pieces replace the whole interval.
        const Active whole = a;
        act.pop_back();
        add_visible_pieces(whole, o, d, ds);
    }
}

void Tracer::march(float out[4]) {
    int64_t kmin = std::numeric_limits<int64_t>::max(), kmax = std::numeric_limits<int64_t>::min();
    for (const auto& a : act) kmin = std::min(kmin, a.b0), kmax = std::max(kmax, a.b1);
    if (st_->integrator == Integrator::Adaptive) {
        trace_adaptive(out);
        return;
    }
    const int K = st_->subspace_length;
    // The vector code writes whole vectors into the slots unchecked, so a sample array
    // left at another frame's K (begin_frame re-sizes it) would be written past its end.
    // An invariant: a stop, not an exception unwinding one thread while the others draw.
    if (static_cast<int>(slots.r.size()) < K + Slots::kPad) {
        std::fprintf(stderr, "mvr: internal error: a sample array of %zu slots for K = %d\n", slots.r.size(), K);
        std::abort();
    }
    const float term = static_cast<float>(st_->termination);
    kernel::RayAcc acc;
    acc.tau_stop = tau_stop;
    int64_t s0 = kmin;
    int64_t k_stop = kmax;  // last sample composited
    double tau_rate = 0;    // optical depth per sample seen so far (termination estimate)
    // Subspaces are K long, but not longer than the samples the ray is expected to need
    // before it terminates: past that point they would be sampled for nothing. Until the
    // ray has seen some opacity the length grows from 8 (doubling), then it follows the
    // estimate from the optical depth per sample seen so far.
    int L = term < 1.0f ? std::min(K, 8) : K;
    while (s0 <= kmax) {
        // The smart selector: which volumes are on the ray at s0, and until where.
        const Active* only = nullptr;
        int nactive = 0;
        int64_t next = std::numeric_limits<int64_t>::max();  // next volume entry after s0
        int64_t end = std::numeric_limits<int64_t>::max();   // first exit of an active one
        for (const auto& a : act) {
            if (a.b1 < s0) continue;
            if (a.b0 > s0) {
                next = std::min(next, a.b0);
                continue;
            }
            ++nactive;
            only = &a;
            end = std::min(end, a.b1);
        }
        if (nactive == 0) {
            if (next == std::numeric_limits<int64_t>::max()) break;
            stats.subspaces_skipped += static_cast<uint64_t>((next - s0) / K);
            stats.samples_jumped += static_cast<uint64_t>(next - s0);
            s0 = next;  // jump over the empty stretch: it costs nothing
            continue;
        }
        if (nactive == 1 && only->v->simd && kernel::simd_enabled()) {
            // One volume until it exits or another enters: sample and composite directly.
            const Active& a = *only;
            int64_t e = std::min(a.b1, next - 1);
            Run r = make_run(a, s0, e, 0);
            int taken = 0;
            int done = kernel::sample_direct_simd(*a.v, r, acc, &taken);
            stats.samples += static_cast<uint64_t>(taken);
            ++stats.subspaces;
            ++stats.single_volume_subspaces;
            if (done >= 0) {
                ++stats.terminated;
                k_stop = s0 + done;
                break;
            }
            s0 = e + 1;
            continue;
        }
        if (tau_rate > 0 && acc.tau > 0 && term < 1.0f) {
            double need = (acc.tau_stop - acc.tau) / tau_rate;
            L = static_cast<int>(std::clamp(std::ceil(need) + 1.0, std::min(4.0, double(K)), double(K)));
        }
        // Where several volumes meet, the subspace and its sample array: it ends at K
        // samples or where the overlap ends, whichever comes first.
        int64_t s1 = s0 + L - 1;
        if (nactive > 1) s1 = std::min(s1, std::max(s0, std::min(end, next - 1)));
        int nvol = 0;
        for (const auto& a : act) {
            if (a.b1 < s0 || a.b0 > s1) continue;
            Run r = make_run(a, std::max(a.b0, s0), std::min(a.b1, s1), s0);
            kernel::sample_run(*a.v, r, slots, st_->overlap);
            stats.samples += static_cast<uint64_t>(r.n);
            ++nvol;
        }
        ++stats.subspaces;
        if (nvol == 1) ++stats.single_volume_subspaces;
        const int n = static_cast<int>(std::min<int64_t>(s1 - s0 + 1, kmax - s0 + 1));
        const double tau_before = acc.tau;
        int done = kernel::composite(slots, n, acc, st_->overlap);
        if (done >= 0) {
            ++stats.terminated;
            k_stop = s0 + done;
            break;
        }
        if (acc.tau > tau_before) {
            double sub = (acc.tau - tau_before) / n;
            tau_rate = tau_rate > 0 ? 0.5 * (tau_rate + sub) : sub;
        }
        s0 = s1 + 1;
        if (tau_rate <= 0) L = std::min(K, 2 * L);
    }
    const VolumeSetup* prev = nullptr;
    for (const auto& a : act) {
        if (a.v == prev) continue;  // pieces of one volume share its interval
        prev = a.v;
        int64_t hi = std::min(a.iv.k_end, k_stop);
        if (hi >= a.iv.k_begin) stats.samples_needed += static_cast<uint64_t>(hi - a.iv.k_begin + 1);
    }
    write_pixel(acc, out);
}

inline bool Tracer::add_visible_pieces(const Active& a, Vec3 o, Vec3 d, double ds) {
    const VolumeSetup& v = *a.v;
    const double t0 = a.iv.t_in, t1 = a.iv.t_out;
    // Brick coordinates along the ray: b(t) = (o + t d - crop_lo) / B.
    double q[3], dq[3];
    int cell[3], stepc[3];
    double tnext[3], tdelta[3];
    for (int c = 0; c < 3; ++c) {
        q[c] = (o[c] + t0 * d[c] - v.crop_lo[c]) / kBrick;
        dq[c] = d[c] / kBrick;
        cell[c] = std::clamp(static_cast<int>(std::floor(q[c])), 0, v.bdims[c] - 1);
        if (dq[c] > 0) {
            stepc[c] = 1;
            tdelta[c] = 1.0 / dq[c];
            tnext[c] = t0 + (cell[c] + 1 - q[c]) / dq[c];
        } else if (dq[c] < 0) {
            stepc[c] = -1;
            tdelta[c] = -1.0 / dq[c];
            tnext[c] = t0 + (cell[c] - q[c]) / dq[c];
        } else {
            stepc[c] = 0;
            tdelta[c] = INFINITY;
            tnext[c] = INFINITY;
        }
    }
    const size_t before = act.size();
    double t = t0, open = -1;
    auto close = [&](double until) {
        int64_t k0 = std::max(a.iv.k_begin, static_cast<int64_t>(std::floor(open / ds - 0.5)) + 1);
        int64_t k1 = std::min(a.iv.k_end, static_cast<int64_t>(std::ceil(until / ds + 0.5)) - 1);
        if (v.seg) {
            // Segment rules read the scalars half a step beyond their sample: one sample
            // more on each side keeps segments that reach into a visible brick.
            k0 = std::max(a.iv.k_begin, k0 - 1);
            k1 = std::min(a.iv.k_end, k1 + 1);
        }
        if (k1 < k0) return;
        if (act.size() > before && act.back().b1 + 1 >= k0) {
            act.back().b1 = std::max(act.back().b1, k1);  // touching pieces merge
        } else {
            Active p = a;
            p.b0 = k0;
            p.b1 = k1;
            act.push_back(p);
        }
    };
    const uint8_t* visible = v.brick_visible->data();
    for (int guard = 0; guard < 3 * (v.bdims[0] + v.bdims[1] + v.bdims[2]) + 8; ++guard) {
        double texit = std::min({tnext[0], tnext[1], tnext[2], t1});
        size_t b = (static_cast<size_t>(cell[2]) * v.bdims[1] + cell[1]) * v.bdims[0] + cell[0];
        bool vis = visible[b] != 0;
        if (vis && open < 0) open = t;
        if (!vis && open >= 0) {
            close(t);
            open = -1;
        }
        if (texit >= t1) break;
        int c = tnext[0] <= tnext[1] && tnext[0] <= tnext[2] ? 0 : (tnext[1] <= tnext[2] ? 1 : 2);
        t = tnext[c];
        tnext[c] += tdelta[c];
        cell[c] += stepc[c];
        if (cell[c] < 0 || cell[c] >= v.bdims[c]) break;  // left the grid (rounding at t1)
    }
    if (open >= 0) close(t1);
    return act.size() > before;
}

Run Tracer::make_run(const Active& a, int64_t ka, int64_t kb, int64_t s0) {
    Run r;
    double off = static_cast<double>(ka - a.iv.k_begin);
    for (int c = 0; c < 3; ++c) {
        r.p[c] = a.p0[c] + off * a.step[c];
        r.step[c] = a.step[c];
    }
    r.k0 = ka;
    r.n = static_cast<int>(kb - ka + 1);
    r.slot0 = static_cast<int>(ka - s0);
    r.kb = a.iv.k_begin;
    r.ke = a.iv.k_end;
    r.len_b = a.len_b;
    r.len_e = a.len_e;
    return r;
}


}  // namespace mvr::detail
