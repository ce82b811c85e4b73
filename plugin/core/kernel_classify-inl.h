// Classification and compositing of the vector path: sample positions, table lookup, step
// opacity (stiff samples by the scalar code), the sample array's slots, the compositing scan,
// the single-volume direct path, and the lanes' rays and sums shared by packets and queues.
// Part of the CPU kernel's vector path (kernel_simd.cpp has the overview). Highway's
// per-target header: each translation unit that re-includes itself through
// hwy/foreach_target.h compiles this once per instruction set, hence the toggled guard.
// Every function here is inline or a template, so several units can include it.
#if defined(MVR_CORE_KERNEL_CLASSIFY_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef MVR_CORE_KERNEL_CLASSIFY_INL_H_
#undef MVR_CORE_KERNEL_CLASSIFY_INL_H_
#else
#define MVR_CORE_KERNEL_CLASSIFY_INL_H_
#endif

#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

#include "plugin/core/kernel_gather-inl.h"

HWY_BEFORE_NAMESPACE();
namespace mvr::kernel {
namespace HWY_NAMESPACE {

// Index coordinate a of a sample, q = first + offset * step, clamped into the volume's box.
HWY_INLINE VF in_box(const VolumeSetup& v, int a, VF offset, VF step, VF first) {
    const DF df;
    return hn::Min(hn::Max(hn::MulAdd(offset, step, first), hn::Set(df, v.flo[a])), hn::Set(df, v.fhi[a]));
}

// The constants of one run, broadcast once.
struct RunConsts {
    VF sx, sy, sz, px, py, pz, one, zero, vds;
    int64_t first, last;
    HWY_INLINE RunConsts(const VolumeSetup& v, const Run& run) {
        const DF df;
        sx = hn::Set(df, static_cast<float>(run.step[0]));
        sy = hn::Set(df, static_cast<float>(run.step[1]));
        sz = hn::Set(df, static_cast<float>(run.step[2]));
        px = hn::Set(df, static_cast<float>(run.p[0]));
        py = hn::Set(df, static_cast<float>(run.p[1]));
        pz = hn::Set(df, static_cast<float>(run.p[2]));
        one = hn::Set(df, 1.0f);
        zero = hn::Zero(df);
        vds = hn::Set(df, v.ds);
        first = run.kb - run.k0;
        last = run.ke - run.k0;
    }
};

// Classifies one vector of samples at clamped index positions x, y, z: colour, step opacity
// (0 where nothing is there) and, when `need_tau`, optical depth. `active`: the lanes with a
// sample; `len`: each lane's step length (ds but for partial segments); `partial`: the lanes
// whose length is not ds. Returns false when no lane has a sample. Shared by the runs of one
// ray (classify) and the packets of rays (packet_impl).
// The table entry of each lane's sample at clamped index positions x, y, z, as an index of
// float pairs into a table of `stride` floats per entry; `valid`: the lanes of `active` with
// data (not NaN, mask > 0; invalid lanes read entry 0), m: the mask fraction (1 without one).
// False when no lane is valid. The first half of classify_at and classify_pm.
template <ScalarType kType, bool kMask>
HWY_INLINE bool table_index(const VolumeSetup& v, VF x, VF y, VF z, hn::Mask<DF> active, int stride, VI& idx,
                            hn::Mask<DF>& valid, VF& m) {
    const DF df;
    const DI di;
    const Lut& L = *v.lut;
    const VF zero = hn::Zero(df);
    VF val = voxel_at<kType>(v.linear, v.voxels, v.total_bytes, v.vgrid, x, y, z);
    valid = active;
    if constexpr (kType == ScalarType::Float32) valid = hn::AndNot(hn::IsNaN(val), valid);
    m = hn::Set(df, 1.0f);
    if constexpr (kMask) {
        m = mask_at(v, x, y, z);
        valid = hn::And(valid, hn::Gt(m, zero));
    }
    if (hn::AllFalse(df, valid)) return false;
    VF e = hn::MulAdd(val, hn::Set(df, L.scale), hn::Set(df, L.bias));
    e = hn::IfThenElseZero(valid, hn::Min(hn::Max(e, zero), hn::Set(df, v.lut_top)));
    idx = hn::Mul(trunc_in_range(e), hn::Set(di, stride / 2));
    return true;
}

template <ScalarType kType, bool kMask>
HWY_INLINE bool classify_at(const VolumeSetup& v, VF x, VF y, VF z, hn::Mask<DF> active, VF len,
                            hn::Mask<DF> partial, bool need_tau, VF& cr, VF& cg, VF& cb, VF& alpha,
                            VF& tau, hn::Mask<DF>& stiff) {
    const DF df;
    const Lut& L = *v.lut;
    const VF one = hn::Set(df, 1.0f), zero = hn::Zero(df), vds = hn::Set(df, v.ds);
    VI idx;
    hn::Mask<DF> valid;
    VF m;
    if (!table_index<kType, kMask>(v, x, y, z, active, Lut::kStride, idx, valid, m)) return false;
    VF op = zero;
    tau = zero;
    gather_quad(L.e.data(), idx, cr, cg, cb, alpha);
    // Stiff samples (opacity >= kStiffOpacity: the full step's opacity from alpha_stiff on)
    // are finished over their segments by the caller (finish_stiff).
    stiff = L.table.any_stiff ? hn::And(valid, hn::Ge(alpha, hn::Set(df, L.table.alpha_stiff))) : hn::FirstN(df, 0);
    auto general = hn::And(hn::Or(hn::Lt(m, one), partial), valid);
    const bool need_general = !hn::AllFalse(df, general);
    if (need_general || need_tau) gather_pair(L.e.data() + 4, idx, op, tau);
    if (need_general && !kMask) {
        // Without a mask only partial steps are general: the optical depth over len is the
        // table's depth of a full step scaled, tau = tau(ds) len / ds (the same
        // -(len / u) ln(1 - a), without a logarithm); an opaque sample stays opaque.
        auto opaque = hn::And(hn::Ge(op, one), hn::Gt(len, zero));
        VF t = hn::Min(hn::Set(df, kTauMax), hn::Mul(tau, hn::Div(len, vds)));
        t = hn::IfThenElse(opaque, hn::Set(df, kTauMax), t);
        VF al = hn::IfThenElse(opaque, one, hn::Neg(hn::Expm1(df, hn::Neg(t))));
        alpha = hn::IfThenElse(general, al, alpha);
        tau = hn::IfThenElse(general, t, tau);
    } else if (need_general) {
        // alpha = 1 - (1 - a m)^(len / u), via tau = -(len / u) ln(1 - a m).
        VF a = hn::Mul(op, hn::Min(m, one));
        auto opaque = hn::And(hn::Ge(a, one), hn::Gt(len, zero));
        VF ac = hn::Min(a, hn::Set(df, 0.99999994f));
        VF t = hn::Min(hn::Set(df, kTauMax),
                       hn::Mul(hn::Neg(hn::Mul(len, hn::Set(df, v.inv_unit))), hn::Log1p(df, hn::Neg(ac))));
        t = hn::IfThenElse(opaque, hn::Set(df, kTauMax), t);
        VF al = hn::IfThenElse(opaque, one, hn::Neg(hn::Expm1(df, hn::Neg(t))));
        alpha = hn::IfThenElse(general, al, alpha);
        tau = hn::IfThenElse(general, t, tau);
    }
    alpha = hn::IfThenElseZero(hn::And(valid, hn::Gt(alpha, zero)), alpha);
    return true;
}

// The packets' classifier of a volume without a mask: premultiplied colour pr, pg, pb and
// optical depth tau from the premultiplied table (two gathered pairs, where classify_at takes
// three). A partial step of length len has depth tau len / ds and opacity 1 - exp(-that);
// its colour is the full step's scaled by the ratio of the two opacities (an opaque sample
// stays opaque). The same sample as classify_at's, premultiplied. False when no lane has one.
template <ScalarType kType>
HWY_INLINE bool classify_pm(const VolumeSetup& v, VF x, VF y, VF z, hn::Mask<DF> active, VF len,
                            hn::Mask<DF> partial, VF& pr, VF& pg, VF& pb, VF& tau, hn::Mask<DF>& stiff) {
    const DF df;
    const Lut& L = *v.lut;
    const VF zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    VI idx;
    hn::Mask<DF> valid;
    VF m;
    if (!table_index<kType, false>(v, x, y, z, active, Lut::kPmStride, idx, valid, m)) return false;
    gather_quad(L.pm.data(), idx, pr, pg, pb, tau);
    stiff = L.table.any_stiff ? hn::And(valid, hn::Ge(tau, hn::Set(df, L.table.tau_stiff))) : hn::FirstN(df, 0);
    const auto part = hn::And(partial, valid);
    if (!hn::AllFalse(df, part)) {
        const VF full = hn::Neg(hn::Expm1(df, hn::Neg(tau)));
        auto opaque = hn::And(hn::Ge(tau, hn::Set(df, kTauMax)), hn::Gt(len, zero));
        VF t = hn::Min(hn::Set(df, kTauMax), hn::Mul(tau, hn::Mul(len, hn::Set(df, 1.0f / v.ds))));
        t = hn::IfThenElse(opaque, hn::Set(df, kTauMax), t);
        const VF al = hn::IfThenElse(opaque, one, hn::Neg(hn::Expm1(df, hn::Neg(t))));
        const auto some = hn::Gt(full, zero);
        const VF k = hn::IfThenElse(part, hn::IfThenElseZero(some, hn::Div(al, hn::IfThenElse(some, full, one))), one);
        pr = hn::Mul(pr, k), pg = hn::Mul(pg, k), pb = hn::Mul(pb, k);
        tau = hn::IfThenElse(part, t, tau);
    }
    tau = hn::IfThenElseZero(valid, tau);
    pr = hn::IfThenElseZero(valid, pr), pg = hn::IfThenElseZero(valid, pg), pb = hn::IfThenElseZero(valid, pb);
    return true;
}

// The lanes `stiff` of a vector of samples, integrated over their segments by the scalar code
// (stiff_sample, kernel.h): q* their index positions before clamping, s* the index step per
// sample, len their lengths, is_b / is_e the volume's first / last sample. Their colour,
// opacity and optical depth replace those in cr .. tau; the other lanes keep theirs.
static HWY_NOINLINE void finish_stiff(const VolumeSetup& v, hn::Mask<DF> stiff, VF qx, VF qy, VF qz, VF sx, VF sy, VF sz,
                               VF len, hn::Mask<DF> is_b, hn::Mask<DF> is_e, VF& cr, VF& cg, VF& cb, VF& alpha,
                               VF& tau) {
    const DF df;
    const DI di;
    constexpr size_t M = hn::MaxLanes(df);
    HWY_ALIGN float a[11][M];
    HWY_ALIGN int32_t w[3][M];
    const VF in[11] = {qx, qy, qz, sx, sy, sz, len, cr, cg, cb, alpha};
    for (int k = 0; k < 11; ++k) hn::Store(in[k], df, a[k]);
    HWY_ALIGN float t[M];
    hn::Store(tau, df, t);
    hn::Store(hn::VecFromMask(di, hn::RebindMask(di, stiff)), di, w[0]);
    hn::Store(hn::VecFromMask(di, hn::RebindMask(di, is_b)), di, w[1]);
    hn::Store(hn::VecFromMask(di, hn::RebindMask(di, is_e)), di, w[2]);
    const size_t N = hn::Lanes(df);
    for (size_t l = 0; l < N; ++l) {
        if (!w[0][l]) continue;
        const float q[3] = {a[0][l], a[1][l], a[2][l]}, st[3] = {a[3][l], a[4][l], a[5][l]};
        const StiffOptics o = stiff_sample(v, q, st, a[6][l], (w[1][l] ? 1 : 0) | (w[2][l] ? 2 : 0));
        a[7][l] = o.r, a[8][l] = o.g, a[9][l] = o.b, a[10][l] = o.alpha;
        t[l] = o.tau;
    }
    cr = hn::Load(df, a[7]), cg = hn::Load(df, a[8]), cb = hn::Load(df, a[9]);
    alpha = hn::Load(df, a[10]);
    tau = hn::Load(df, t);
}

// Classifies samples i .. i + lanes - 1 of a run (positions from the run start, no
// accumulated drift, clamped into the box; the volume's first and last sample are partial).
template <ScalarType kType, bool kMask>
HWY_INLINE bool classify(const VolumeSetup& v, const Run& run, const RunConsts& c, int i, int lanes,
                         bool need_tau, VF& cr, VF& cg, VF& cb, VF& alpha, VF& tau) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    const VF fi = hn::Iota(df, static_cast<float>(i));
    const VF x = in_box(v, 0, fi, c.sx, c.px), y = in_box(v, 1, fi, c.sy, c.py), z = in_box(v, 2, fi, c.sz, c.pz);
    VF len = c.vds;
    auto partial = hn::FirstN(df, 0);
    if (c.first >= i && c.first < i + N) {
        auto lane = hn::RebindMask(df, hn::Eq(hn::Iota(di, i), hn::Set(di, static_cast<int32_t>(c.first))));
        len = hn::IfThenElse(lane, hn::Set(df, run.len_b), len);
        partial = hn::Or(partial, lane);
    }
    if (c.last >= i && c.last < i + N) {
        auto lane = hn::RebindMask(df, hn::Eq(hn::Iota(di, i), hn::Set(di, static_cast<int32_t>(c.last))));
        len = hn::IfThenElse(lane, hn::Set(df, run.len_e), len);
        partial = hn::Or(partial, lane);
    }
    hn::Mask<DF> stiff;
    if (!classify_at<kType, kMask>(v, x, y, z, hn::FirstN(df, static_cast<size_t>(lanes)), len, partial, need_tau,
                                   cr, cg, cb, alpha, tau, stiff))
        return false;
    if (HWY_UNLIKELY(!hn::AllFalse(df, stiff))) {
        auto lane_is = [&](int64_t k) {
            return hn::RebindMask(df, hn::Eq(hn::Iota(di, i), hn::Set(di, static_cast<int32_t>(k))));
        };
        finish_stiff(v, stiff, hn::MulAdd(fi, c.sx, c.px), hn::MulAdd(fi, c.sy, c.py), hn::MulAdd(fi, c.sz, c.pz),
                     c.sx, c.sy, c.sz, len, lane_is(c.first), lane_is(c.last), cr, cg, cb, alpha, tau);
    }
    return true;
}

// Pre-integrated classification (v.seg == 2, transfer_functions/preintegration.h): sample j
// owns the segment between the scalars at its two ends (half a step before and after it, or
// the volume's entry / exit point for its first / last sample). The back end of one sample
// is the front end of the next, so a vector takes one trilinear sample per lane; the front of
// lane 0 is carried over from the previous vector of the run. Optical depth is exact from
// the prefix integral (a float pair per node), colour bilinear in the n x n table; lanes with
// a scalar outside the table's range are finished by the scalar code (which splits them).
struct PreCarry {
    float back = 0;
    bool valid = false;
};

HWY_INLINE VF lane_set(VF v, int lane, float value) {
    const DF df;
    const DI di;
    auto m = hn::RebindMask(df, hn::Eq(hn::Iota(di, 0), hn::Set(di, lane)));
    return hn::IfThenElse(m, hn::Set(df, value), v);
}

template <ScalarType kType, bool kMask>
HWY_INLINE bool classify_pre(const VolumeSetup& v, const Run& run, const RunConsts& c, int i, int lanes,
                             PreCarry& carry, VF& cr, VF& cg, VF& cb, VF& alpha, VF& tau) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    const PreintegrationTable& T = *v.pre;
    const auto active = hn::FirstN(df, static_cast<size_t>(lanes));
    const VF fi = hn::Iota(df, static_cast<float>(i));
    auto px = [&](VF off, VF st, VF p, int a) { return in_box(v, a, off, st, p); };
    auto scalar_at = [&](double off) {
        return sample_scalar(v, static_cast<float>(run.p[0] + off * run.step[0]),
                             static_cast<float>(run.p[1] + off * run.step[1]),
                             static_cast<float>(run.p[2] + off * run.step[2]));
    };
    // Back ends of the lanes' segments; fronts are the backs shifted up by one lane.
    const VF fb = hn::Add(fi, hn::Set(df, 0.5f));
    VF vb = trilinear<kType>(v.voxels, v.total_bytes, v.vgrid, px(fb, c.sx, c.px, 0),
                             px(fb, c.sy, c.py, 1), px(fb, c.sz, c.pz, 2));
    const double ds = v.ds;
    const bool one = run.kb == run.ke;
    if (c.last >= i && c.last < i + N && !one)
        vb = lane_set(vb, static_cast<int>(c.last - i), scalar_at(static_cast<double>(c.last) - 0.5 + run.len_e / ds));
    VI from = hn::Max(hn::Sub(hn::Iota(di, 0), hn::Set(di, 1)), hn::Zero(di));
    VF vf = hn::TableLookupLanes(vb, hn::IndicesFromVec(df, from));
    vf = lane_set(vf, 0, carry.valid ? carry.back : scalar_at(i - 0.5));
    if (c.first >= i && c.first < i + N && !one)
        vf = lane_set(vf, static_cast<int>(c.first - i), scalar_at(static_cast<double>(c.first) + 0.5 - run.len_b / ds));
    carry.back = hn::ExtractLane(vb, static_cast<size_t>(lanes - 1));
    carry.valid = true;
    auto valid = active;
    if constexpr (kType == ScalarType::Float32) {
        vf = hn::IfThenElse(hn::IsNaN(vf), vb, vf);  // NaN voxels are no data: the other end
        vb = hn::IfThenElse(hn::IsNaN(vb), vf, vb);
        valid = hn::AndNot(hn::IsNaN(vf), valid);
    }
    VF m = c.one;
    if constexpr (kMask) {
        VF x = px(fi, c.sx, c.px, 0), y = px(fi, c.sy, c.py, 1), z = px(fi, c.sz, c.pz, 2);
        m = mask_at(v, x, y, z);
        valid = hn::And(valid, hn::Gt(m, c.zero));
    }
    if (hn::AllFalse(df, valid)) return false;
    const VF sf = hn::IfThenElseZero(valid, hn::MulAdd(vf, hn::Set(df, v.slope), hn::Set(df, v.intercept)));
    const VF sb = hn::IfThenElseZero(valid, hn::MulAdd(vb, hn::Set(df, v.slope), hn::Set(df, v.intercept)));
    const float lo = static_cast<float>(T.lo), hi = static_cast<float>(T.hi);
    const VF vlo = hn::Set(df, lo), vhi = hn::Set(df, hi);
    auto inside = hn::And(hn::And(hn::Ge(sf, vlo), hn::Le(sf, vhi)), hn::And(hn::Ge(sb, vlo), hn::Le(sb, vhi)));
    // Optical depth: mean extinction over [sf, sb] from the prefix integral.
    const int F = T.prefix_cells;
    const float h = static_cast<float>((T.hi - T.lo) / F);
    auto prefix = [&](VF s, VF& hi_, VF& lo_, VF& sig, VF& frac) {
        VF x = hn::Min(hn::Max(hn::Mul(hn::Sub(s, vlo), hn::Set(df, 1.0f / h)), c.zero), hn::Set(df, static_cast<float>(F)));
        VI ic = hn::Min(trunc_in_range(x), hn::Set(di, F - 1));
        frac = hn::Sub(x, hn::ConvertTo(df, ic));
        VI pair = hn::Add(ic, ic);
        VF pad;
        gather_pair(T.prefix_f.data(), pair, hi_, lo_);
        gather_pair(T.prefix_f.data() + 2, pair, sig, pad);
    };
    VF hf, lf, sgf, ff, hb, lb, sgb, fbk;
    prefix(sf, hf, lf, sgf, ff);
    prefix(sb, hb, lb, sgb, fbk);
    const VF vh = hn::Set(df, h);
    VF delta = hn::Add(hn::Add(hn::Sub(hb, hf), hn::Sub(lb, lf)),
                       hn::Mul(vh, hn::Sub(hn::Mul(fbk, sgb), hn::Mul(ff, sgf))));
    VF dsv = hn::Sub(sb, sf);
    auto wide = hn::Gt(hn::Abs(dsv), hn::Mul(vh, hn::Set(df, 0.25f)));
    VF sigma = hn::IfThenElse(wide, hn::Div(delta, hn::IfThenElse(wide, dsv, c.one)), sgf);
    sigma = hn::Max(sigma, c.zero);
    // Segment lengths: ds, except the volume's first and last sample.
    VF len = c.vds;
    if (c.first >= i && c.first < i + N) len = lane_set(len, static_cast<int>(c.first - i), run.len_b);
    if (c.last >= i && c.last < i + N) len = lane_set(len, static_cast<int>(c.last - i), run.len_e);
    tau = hn::Mul(sigma, len);
    // Colour: bilinear over (front, back) in the table.
    const int n = T.n;
    const float kx = static_cast<float>((n - 1) / (T.hi - T.lo));
    VF xs = hn::Min(hn::Max(hn::Mul(hn::Sub(sf, vlo), hn::Set(df, kx)), c.zero), hn::Set(df, n - 1.0f));
    VF ys = hn::Min(hn::Max(hn::Mul(hn::Sub(sb, vlo), hn::Set(df, kx)), c.zero), hn::Set(df, n - 1.0f));
    VI i0 = hn::Min(trunc_in_range(xs), hn::Set(di, n - 2));
    VI j0 = hn::Min(trunc_in_range(ys), hn::Set(di, n - 2));
    VF fx = hn::Sub(xs, hn::ConvertTo(df, i0)), fy = hn::Sub(ys, hn::ConvertTo(df, j0));
    VI e00 = hn::Add(hn::Mul(i0, hn::Set(di, n)), j0);
    cr = cg = cb = c.zero;
    const float* E = T.e.data();
    auto corner = [&](VI e, VF w) {
        VF r, g;
        gather_pair(E, hn::Add(e, e), r, g);
        VF b = hn::GatherIndex(df, E + 2, hn::ShiftLeft<2>(e));
        cr = hn::MulAdd(w, r, cr);
        cg = hn::MulAdd(w, g, cg);
        cb = hn::MulAdd(w, b, cb);
    };
    const VF gx = hn::Sub(c.one, fx), gy = hn::Sub(c.one, fy);
    corner(e00, hn::Mul(gx, gy));
    corner(hn::Add(e00, hn::Set(di, 1)), hn::Mul(gx, fy));
    corner(hn::Add(e00, hn::Set(di, n)), hn::Mul(fx, gy));
    corner(hn::Add(e00, hn::Set(di, n + 1)), hn::Mul(fx, fy));
    auto outside = hn::AndNot(inside, valid);
    // Stiff segments (a mean extinction of an opacity >= kStiffOpacity, e.g. reaching 1):
    // the scalar code integrates them as every integrator's stiff samples (tf_table.h).
    auto stiff = hn::FirstN(df, 0);
    if (v.lut->table.any_stiff) {
        stiff = hn::And(valid, hn::Ge(tau, hn::Mul(hn::Set(df, v.lut->table.tau_stiff / v.ds), len)));
        outside = hn::Or(outside, stiff);
    }
    if (HWY_UNLIKELY(!hn::AllFalse(df, outside))) {
        // Segments reaching out of the TF's range: split by the scalar code.
        HWY_ALIGN float a_sf[hn::MaxLanes(df)], a_sb[hn::MaxLanes(df)], a_len[hn::MaxLanes(df)],
            a_r[hn::MaxLanes(df)], a_g[hn::MaxLanes(df)], a_b[hn::MaxLanes(df)], a_t[hn::MaxLanes(df)];
        HWY_ALIGN int32_t a_o[hn::MaxLanes(df)];
        hn::Store(sf, df, a_sf);
        hn::Store(sb, df, a_sb);
        hn::Store(len, df, a_len);
        hn::Store(cr, df, a_r);
        hn::Store(cg, df, a_g);
        hn::Store(cb, df, a_b);
        hn::Store(tau, df, a_t);
        hn::Store(hn::VecFromMask(di, hn::RebindMask(di, outside)), di, a_o);
        HWY_ALIGN int32_t a_s[hn::MaxLanes(df)];
        hn::Store(hn::VecFromMask(di, hn::RebindMask(di, stiff)), di, a_s);
        for (int l = 0; l < N; ++l) {
            if (!a_o[l]) continue;
            if (a_s[l]) {
                // The table is over rescaled scalars, the TfTable over stored ones.
                const StiffSegment o = stiff_segment(v.lut->table, (a_sf[l] - v.intercept) / v.slope,
                                                     (a_sb[l] - v.intercept) / v.slope, a_len[l]);
                a_r[l] = o.r, a_g[l] = o.g, a_b[l] = o.b;
                a_t[l] = static_cast<float>(o.tau);
                continue;
            }
            SegmentOptics o = preintegrated_segment(T, a_sf[l], a_sb[l], a_len[l]);
            a_r[l] = static_cast<float>(o.r), a_g[l] = static_cast<float>(o.g), a_b[l] = static_cast<float>(o.b);
            a_t[l] = static_cast<float>(o.tau);
        }
        cr = hn::Load(df, a_r);
        cg = hn::Load(df, a_g);
        cb = hn::Load(df, a_b);
        tau = hn::Load(df, a_t);
    }
    if constexpr (kMask) {
        auto part = hn::And(valid, hn::Lt(m, c.one));
        if (!hn::AllFalse(df, part)) {
            // Opacity times mask through the segment's mean opacity per unit distance.
            const VF u = hn::Set(df, 1.0f / v.inv_unit);
            VF a = hn::Mul(hn::Neg(hn::Expm1(df, hn::Neg(hn::Div(hn::Mul(tau, u), len)))), m);
            a = hn::Min(a, hn::Set(df, 0.99999994f));
            VF t = hn::Div(hn::Mul(hn::Neg(hn::Log1p(df, hn::Neg(a))), len), u);
            tau = hn::IfThenElse(part, t, tau);
        }
    }
    tau = hn::IfThenElseZero(valid, hn::Min(tau, hn::Set(df, kTauMax)));
    alpha = hn::Neg(hn::Expm1(df, hn::Neg(tau)));
    alpha = hn::IfThenElseZero(hn::And(valid, hn::Gt(alpha, c.zero)), alpha);
    return true;
}

// One sample array slot per lane (kernel.h, Slots): adds the classified samples of lanes
// `put` by the overlap mode.
HWY_INLINE void slot_add(OverlapMode mode, hn::Mask<DF> put, VF alpha, VF tau, VF cr, VF cg, VF cb, VF& sr,
                         VF& sg, VF& sb, VF& sw, VF& st) {
    const DF df;
    VF w = mode == OverlapMode::Sequential ? hn::Mul(hn::Sub(hn::Set(df, 1.0f), sw), alpha)
           : mode == OverlapMode::Weighted ? alpha
                                            : tau;
    w = hn::IfThenElseZero(put, w);
    sr = hn::MulAdd(w, cr, sr);
    sg = hn::MulAdd(w, cg, sg);
    sb = hn::MulAdd(w, cb, sb);
    sw = hn::Add(sw, w);
    if (mode != OverlapMode::Sequential) st = hn::Add(st, hn::IfThenElseZero(put, tau));
}

// slot_add for a premultiplied sample (pr, pg, pb = alpha c), as the packets classify them.
HWY_INLINE void slot_add_pm(OverlapMode mode, hn::Mask<DF> put, VF alpha, VF tau, VF pr, VF pg, VF pb, VF& sr,
                            VF& sg, VF& sb, VF& sw, VF& st) {
    const DF df;
    const VF zero = hn::Zero(df);
    // The colour's weight over alpha: w / alpha with w = (1 - sw) alpha, alpha or tau.
    VF f = mode == OverlapMode::Sequential ? hn::Sub(hn::Set(df, 1.0f), sw)
           : mode == OverlapMode::Weighted ? hn::Set(df, 1.0f)
                                            : hn::IfThenElseZero(hn::Gt(alpha, zero),
                                                                 hn::Div(tau, hn::IfThenElse(hn::Gt(alpha, zero), alpha,
                                                                                             hn::Set(df, 1.0f))));
    f = hn::IfThenElseZero(put, f);
    sr = hn::MulAdd(f, pr, sr);
    sg = hn::MulAdd(f, pg, sg);
    sb = hn::MulAdd(f, pb, sb);
    const VF w = mode == OverlapMode::Sequential ? hn::Mul(f, alpha)
                 : mode == OverlapMode::Weighted ? hn::IfThenElseZero(put, alpha)
                                                  : hn::IfThenElseZero(put, tau);
    sw = hn::Add(sw, w);
    if (mode != OverlapMode::Sequential) st = hn::Add(st, hn::IfThenElseZero(put, tau));
}

// A slot's combined sample as optical depth and premultiplied colour, ready to composite.
HWY_INLINE void slot_optics(OverlapMode mode, VF sr, VF sg, VF sb, VF sw, VF st, VF& tau, VF& pr, VF& pg, VF& pb) {
    const DF df;
    const VF zero = hn::Zero(df), one = hn::Set(df, 1.0f);
    if (mode == OverlapMode::Sequential) {
        VF a = hn::Min(sw, hn::Set(df, 0.99999994f));
        tau = hn::Neg(hn::Log1p(df, hn::Neg(hn::Max(a, zero))));
        pr = sr, pg = sg, pb = sb;
    } else {
        const auto ok = hn::And(hn::Gt(st, zero), hn::Gt(sw, zero));
        const VF alpha = hn::Neg(hn::Expm1(df, hn::Neg(st)));
        const VF k = hn::IfThenElseZero(ok, hn::Div(alpha, hn::IfThenElse(ok, sw, one)));
        pr = hn::Mul(sr, k), pg = hn::Mul(sg, k), pb = hn::Mul(sb, k);
        tau = hn::IfThenElseZero(ok, st);
    }
}

template <ScalarType kType, bool kMask, bool kPre>
HWY_INLINE void run_impl(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    const DF df;
    const int N = static_cast<int>(hn::Lanes(df));
    const RunConsts c(v, run);
    const VF zero = c.zero;
    PreCarry carry;
    for (int i = 0; i < run.n; i += N) {
        VF cr, cg, cb, alpha, tau;
        bool any;
        if constexpr (kPre)
            any = classify_pre<kType, kMask>(v, run, c, i, std::min(N, run.n - i), carry, cr, cg, cb, alpha, tau);
        else
            any = classify<kType, kMask>(v, run, c, i, std::min(N, run.n - i), mode != OverlapMode::Sequential,
                                         cr, cg, cb, alpha, tau);
        if (!any) continue;
        float* sr = s.r.data() + run.slot0 + i;
        float* sg = s.g.data() + run.slot0 + i;
        float* sb = s.b.data() + run.slot0 + i;
        float* sw = s.w.data() + run.slot0 + i;
        float* st = s.t.data() + run.slot0 + i;
        // Slots are padded: whole-vector loads and stores are in bounds; inactive lanes add 0.
        VF vr = hn::LoadU(df, sr), vg = hn::LoadU(df, sg), vb = hn::LoadU(df, sb), vw = hn::LoadU(df, sw);
        VF vt = hn::LoadU(df, st);
        slot_add(mode, hn::Gt(alpha, zero), alpha, tau, cr, cg, cb, vr, vg, vb, vw, vt);
        hn::StoreU(vr, df, sr);
        hn::StoreU(vg, df, sg);
        hn::StoreU(vb, df, sb);
        hn::StoreU(vw, df, sw);
        if (mode != OverlapMode::Sequential) hn::StoreU(vt, df, st);
    }
}

// Inclusive prefix sum of the lanes of v (lane j: v_0 + ... + v_j), in log2(N) steps of
// "shift up by k lanes, filling with 0, and add".
HWY_INLINE VF prefix_sum(VF v) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    const VI lane = hn::Iota(di, 0);
    for (int k = 1; k < N; k *= 2) {
        VI from = hn::Max(hn::Sub(lane, hn::Set(di, k)), hn::Zero(di));
        VF shifted = hn::TableLookupLanes(v, hn::IndicesFromVec(df, from));
        auto keep = hn::RebindMask(df, hn::Lt(lane, hn::Set(di, k)));
        v = hn::Add(v, hn::IfThenElseZero(hn::Not(keep), shifted));
    }
    return v;
}

// Composites one vector of samples -- optical depths tau and premultiplied colours p -- onto
// the ray, front to back. Lanes at and beyond `lanes` must have tau = 0 and p = 0. Compositing
// is a scan: the transmittance in front of lane j is exp(-(tau_ray + tau_0 + ... + tau_{j-1}));
// the prefix sums are short (one vector) in float, the ray's depth is kept in double. Returns
// the lane at which the depth reached tau_stop, or -1.
HWY_INLINE int scan_composite(VF tau, VF pr, VF pg, VF pb, RayAcc& acc) {
    const DF df;
    const DI di;
    const int N = static_cast<int>(hn::Lanes(df));
    const VF incl = prefix_sum(tau);
    // exp(-incl) relative to the ray's transmittance so far; then shifted by one lane.
    const float T0 = static_cast<float>(std::exp(-acc.tau));
    const VF e_incl = hn::Exp(df, hn::Neg(incl));
    VI from = hn::Max(hn::Sub(hn::Iota(di, 0), hn::Set(di, 1)), hn::Zero(di));
    VF e_excl = hn::TableLookupLanes(e_incl, hn::IndicesFromVec(df, from));
    e_excl = hn::IfThenElse(hn::RebindMask(df, hn::Eq(hn::Iota(di, 0), hn::Zero(di))), hn::Set(df, 1.0f), e_excl);
    VF excl = hn::Mul(hn::Set(df, T0), e_excl);
    const double room = acc.tau_stop - acc.tau;
    auto stop = hn::Ge(incl, hn::Set(df, room < 3e38 ? static_cast<float>(room) : INFINITY));
    int last = N - 1, done = -1;
    if (!hn::AllFalse(df, stop)) {
        last = static_cast<int>(hn::FindFirstTrue(df, stop));
        done = last;
        excl = hn::IfThenElseZero(hn::RebindMask(df, hn::Lt(hn::Iota(di, 0), hn::Set(di, last + 1))), excl);
    }
    acc.r += hn::GetLane(hn::SumOfLanes(df, hn::Mul(excl, pr)));
    acc.g += hn::GetLane(hn::SumOfLanes(df, hn::Mul(excl, pg)));
    acc.b += hn::GetLane(hn::SumOfLanes(df, hn::Mul(excl, pb)));
    acc.tau += static_cast<double>(hn::ExtractLane(incl, static_cast<size_t>(last)));
    return done;
}

// The smart selector's single-volume path: where only one volume is on the ray, its samples
// are classified and composited directly, vector by vector, without the sample array; the
// ray stops at the sample where it terminates. Chunks are sized by the expected remaining
// samples, so little is sampled past termination.
template <ScalarType kType, bool kMask, bool kPre>
HWY_INLINE int direct_impl(const VolumeSetup& v, const Run& run, RayAcc& acc, int* taken) {
    const DF df;
    const int N = static_cast<int>(hn::Lanes(df));
    const RunConsts c(v, run);
    // Whole vectors from the start: a gather costs the same for 8 lanes as for 16, so shorter
    // first chunks would take fewer samples past termination but run slower.
    int lanes = N;
    int i = 0;
    PreCarry carry;
    while (i < run.n) {
        const int m = std::min(lanes, run.n - i);
        *taken += m;
        VF cr, cg, cb, alpha, tau;
        bool any;
        if constexpr (kPre)
            any = classify_pre<kType, kMask>(v, run, c, i, m, carry, cr, cg, cb, alpha, tau);
        else
            any = classify<kType, kMask>(v, run, c, i, m, true, cr, cg, cb, alpha, tau);
        if (any) {
            const double tau0 = acc.tau;
            tau = hn::IfThenElseZero(hn::Gt(alpha, c.zero), tau);
            int d = scan_composite(tau, hn::Mul(alpha, cr), hn::Mul(alpha, cg), hn::Mul(alpha, cb), acc);
            if (d >= 0) return i + d;
            // Expected samples to termination from the optical depth per sample so far.
            if (acc.tau > tau0 && std::isfinite(acc.tau_stop)) {
                double need = (acc.tau_stop - acc.tau) / ((acc.tau - tau0) / m);
                lanes = static_cast<int>(std::clamp(std::ceil(need) + 1.0, 1.0, double(N)));
            }
        }
        i += m;
    }
    return -1;
}

// A lane's ray in one volume, as the packets' vectors hold it: its first and last sample kb,
// ke (relative to the packet's origin), the index position of kb (p) and the index step (s),
// the partial lengths lb, le of kb and ke.
struct LaneRay {
    VI kb, ke;
    VF p[3], s[3];
    VF lb, le;
    // From lane arrays of kMaxPacket lanes a row: int32 first and last sample (n, n + M),
    // floats p x y z, s x y z, lb, le (f .. f + 7 M).
    static HWY_INLINE LaneRay load(const int32_t* n, const float* f) {
        const DF df;
        const DI di;
        constexpr int M = kMaxPacket;
        return {hn::LoadU(di, n), hn::LoadU(di, n + M),
                {hn::LoadU(df, f), hn::LoadU(df, f + M), hn::LoadU(df, f + 2 * M)},
                {hn::LoadU(df, f + 3 * M), hn::LoadU(df, f + 4 * M), hn::LoadU(df, f + 5 * M)},
                hn::LoadU(df, f + 6 * M), hn::LoadU(df, f + 7 * M)};
    }
};

// Sample vk of each lane of `lanes` on its ray in volume v, classified: premultiplied colour
// pr, pg, pb and optical depth tau, 0 on the other lanes; the opacity alpha too where the
// volume has a mask or need_alpha. False when no lane has a sample (mask 0 everywhere).
template <ScalarType kType, bool kMask>
HWY_INLINE bool lane_sample(const VolumeSetup& v, const LaneRay& ray, VI vk, hn::Mask<DF> lanes, bool need_alpha,
                            VF& pr, VF& pg, VF& pb, VF& alpha, VF& tau) {
    const DF df;
    const VF zero = hn::Zero(df);
    const VF fk = hn::ConvertTo(df, hn::Sub(vk, ray.kb));
    const VF x = in_box(v, 0, fk, ray.s[0], ray.p[0]), y = in_box(v, 1, fk, ray.s[1], ray.p[1]),
             z = in_box(v, 2, fk, ray.s[2], ray.p[2]);
    const auto is_b = hn::RebindMask(df, hn::Eq(vk, ray.kb));
    const auto is_e = hn::RebindMask(df, hn::Eq(vk, ray.ke));
    const VF len = hn::IfThenElse(is_e, ray.le, hn::IfThenElse(is_b, ray.lb, hn::Set(df, v.ds)));
    alpha = zero;
    hn::Mask<DF> stiff;
    auto finish = [&](VF& cr, VF& cg, VF& cb, VF& al, VF& t) {
        finish_stiff(v, stiff, hn::MulAdd(fk, ray.s[0], ray.p[0]), hn::MulAdd(fk, ray.s[1], ray.p[1]),
                     hn::MulAdd(fk, ray.s[2], ray.p[2]), ray.s[0], ray.s[1], ray.s[2], len, is_b, is_e, cr, cg, cb,
                     al, t);
    };
    if constexpr (kMask) {
        VF cr, cg, cb;
        if (!classify_at<kType, kMask>(v, x, y, z, lanes, len, hn::Or(is_b, is_e), true, cr, cg, cb, alpha, tau,
                                       stiff))
            return false;
        if (HWY_UNLIKELY(!hn::AllFalse(df, stiff))) finish(cr, cg, cb, alpha, tau);
        pr = hn::Mul(alpha, cr), pg = hn::Mul(alpha, cg), pb = hn::Mul(alpha, cb);
        tau = hn::IfThenElseZero(hn::Gt(alpha, zero), tau);
    } else {
        if (!classify_pm<kType>(v, x, y, z, lanes, len, hn::Or(is_b, is_e), pr, pg, pb, tau, stiff)) return false;
        if (HWY_UNLIKELY(!hn::AllFalse(df, stiff))) {
            VF cr = zero, cg = zero, cb = zero, al = zero, t = tau;
            finish(cr, cg, cb, al, t);
            pr = hn::IfThenElse(stiff, hn::Mul(al, cr), pr);
            pg = hn::IfThenElse(stiff, hn::Mul(al, cg), pg);
            pb = hn::IfThenElse(stiff, hn::Mul(al, cb), pb);
            tau = t;
        }
        if (need_alpha) alpha = hn::Neg(hn::Expm1(df, hn::Neg(tau)));
    }
    return true;
}

// The lanes' front-to-back sums: the colour in two levels (16 steps into p*, then into a*, so
// that the rounding of 1e5 faint steps stays that of 1e5 / 16 sums, as on the per-ray path)
// and the optical depth in front of each lane, summed in float with Kahan's compensation
// (depth = ts - tc), so long rays of faint samples stay accurate without double lanes.
struct LaneSums {
    VF ar, ag, ab, pr, pg, pb, ts, tc;
    LaneSums() {
        const DF df;
        ar = ag = ab = pr = pg = pb = ts = tc = hn::Zero(df);
    }
    // Step `step` (from 1) of every lane: premultiplied colour q*, optical depth qt (0 on lanes
    // without a sample).
    HWY_INLINE void add(int step, VF qr, VF qg, VF qb, VF qt) {
        const DF df;
        const VF T = exp_neg(ts);  // the sample's colour attenuated by the depth in front of it
        pr = hn::MulAdd(T, qr, pr);
        pg = hn::MulAdd(T, qg, pg);
        pb = hn::MulAdd(T, qb, pb);
        if ((step & 15) == 0) {
            ar = hn::Add(ar, pr), ag = hn::Add(ag, pg), ab = hn::Add(ab, pb);
            pr = pg = pb = hn::Zero(df);
        }
        const VF y = hn::Sub(qt, tc);
        const VF t = hn::Add(ts, y);
        tc = hn::Sub(hn::Sub(t, ts), y);
        ts = t;
    }
    VF r() const { return hn::Add(ar, pr); }
    VF g() const { return hn::Add(ag, pg); }
    VF b() const { return hn::Add(ab, pb); }
    // 1 - exp(-(sum - comp)): the opacity of a compensated depth.
    static HWY_INLINE VF opacity(VF sum, VF comp) {
        const DF df;
        return hn::Neg(hn::Expm1(df, hn::Neg(hn::Sub(sum, comp))));
    }
    VF opacity() const { return opacity(ts, tc); }
    // Lanes m start from nothing.
    HWY_INLINE void clear(hn::Mask<DF> m) {
        ar = hn::IfThenZeroElse(m, ar), ag = hn::IfThenZeroElse(m, ag), ab = hn::IfThenZeroElse(m, ab);
        pr = hn::IfThenZeroElse(m, pr), pg = hn::IfThenZeroElse(m, pg), pb = hn::IfThenZeroElse(m, pb);
        ts = hn::IfThenZeroElse(m, ts), tc = hn::IfThenZeroElse(m, tc);
    }
};

}  // namespace HWY_NAMESPACE
}  // namespace mvr::kernel
HWY_AFTER_NAMESPACE();

#endif  // MVR_CORE_KERNEL_CLASSIFY_INL_H_
