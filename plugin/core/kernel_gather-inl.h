// Voxel fetches of the vector path: x pairs from one 32-bit gather, trilinear and nearest
// interpolation of CT and mask, and the transfer-function table gathers (pairs, quads).
// Part of the CPU kernel's vector path (kernel_simd.cpp has the overview). Highway's
// per-target header: each translation unit that re-includes itself through
// hwy/foreach_target.h compiles this once per instruction set, hence the toggled guard.
// Every function here is inline or a template, so several units can include it.
#if defined(MVR_CORE_KERNEL_GATHER_INL_H_) == defined(HWY_TARGET_TOGGLE)
#ifdef MVR_CORE_KERNEL_GATHER_INL_H_
#undef MVR_CORE_KERNEL_GATHER_INL_H_
#else
#define MVR_CORE_KERNEL_GATHER_INL_H_
#endif

#include <hwy/highway.h>

#include <algorithm>
#include <cstring>
#include <limits>

#include "plugin/core/kernel.h"

HWY_BEFORE_NAMESPACE();
namespace mvr::kernel {
namespace HWY_NAMESPACE {

namespace hn = hwy::HWY_NAMESPACE;
using DF = hn::ScalableTag<float>;
using DI = hn::RebindToSigned<DF>;
using DU = hn::RebindToUnsigned<DF>;
using VF = hn::Vec<DF>;
using VI = hn::Vec<DI>;

// The two voxels of an x pair from the 32-bit word read at the first one (8- and 16-bit data).
template <ScalarType kType>
HWY_INLINE void decode_pair(VI g, VF& lo, VF& hi) {
    const DF df;
    const DI di;
    const DU du;
    if constexpr (kType == ScalarType::Int16) {
        lo = hn::ConvertTo(df, hn::ShiftRight<16>(hn::ShiftLeft<16>(g)));
        hi = hn::ConvertTo(df, hn::ShiftRight<16>(g));
    } else if constexpr (kType == ScalarType::UInt16) {
        const auto u = hn::BitCast(du, g);
        lo = hn::ConvertTo(df, hn::BitCast(di, hn::And(u, hn::Set(du, 0xFFFFu))));
        hi = hn::ConvertTo(df, hn::BitCast(di, hn::ShiftRight<16>(u)));
    } else {  // UInt8
        const auto u = hn::BitCast(du, g);
        lo = hn::ConvertTo(df, hn::BitCast(di, hn::And(u, hn::Set(du, 0xFFu))));
        hi = hn::ConvertTo(df, hn::BitCast(di, hn::And(hn::ShiftRight<8>(u), hn::Set(du, 0xFFu))));
    }
}

// Lower and upper voxel of the x pair starting at element offset `off`.
template <ScalarType kType>
HWY_INLINE void fetch_pair(const uint8_t* base, size_t total_bytes, VI off, VF& lo, VF& hi) {
    const DF df;
    const DI di;
    const DU du;
    if constexpr (kType == ScalarType::Int16 || kType == ScalarType::UInt16) {
        decode_pair<kType>(hn::GatherOffset(di, reinterpret_cast<const int32_t*>(base), hn::ShiftLeft<1>(off)), lo, hi);
    } else if constexpr (kType == ScalarType::UInt8) {
        // The 4-byte read at the last voxels would pass the end: read earlier, shift down.
        VI limit = hn::Set(di, static_cast<int32_t>(total_bytes) - 4);
        auto g = hn::BitCast(du, hn::Zero(di));
        if (HWY_LIKELY(hn::AllFalse(di, hn::Gt(off, limit)))) {
            g = hn::BitCast(du, hn::GatherOffset(di, reinterpret_cast<const int32_t*>(base), off));
        } else {
            VI shift = hn::Max(hn::Zero(di), hn::Sub(off, limit));
            g = hn::BitCast(du, hn::GatherOffset(di, reinterpret_cast<const int32_t*>(base), hn::Sub(off, shift)));
            g = hn::Shr(g, hn::BitCast(du, hn::ShiftLeft<3>(shift)));
        }
        decode_pair<kType>(hn::BitCast(di, g), lo, hi);
    } else {  // Float32
        const float* f = reinterpret_cast<const float*>(base);
        lo = hn::GatherIndex(df, f, off);
        hi = hn::GatherIndex(df, f, hn::Add(off, hn::Set(di, 1)));
    }
}

#if HWY_TARGET == HWY_AVX2
// The float pairs at base + scale * off[l] for the 8 lanes l: their first and second floats.
// One 8-byte load per lane (lanes 0, 1, 4, 5 into one vector, 2, 3, 6, 7 into the other), then
// the even and the odd floats of each half: on AMD's Zen two 4-lane vpgatherqq cost more.
HWY_INLINE void load_pairs(const float* base, const int32_t* off, int scale, VF& first, VF& second) {
    // A pair is only float-aligned (voxel pairs start at any voxel): read through memcpy, not
    // a double* (UB, and UBSan's "misaligned load"); the compiler emits the same movsd/movhpd.
    auto pair = [&](int l) {
        double d;
        std::memcpy(&d, base + int64_t{scale} * off[l], sizeof d);
        return d;
    };
    auto two = [&](int l) {
        const double lo = pair(l), hi = pair(l + 1);
        return _mm_loadh_pd(_mm_load_sd(&lo), &hi);
    };
    const __m256 a = _mm256_castpd_ps(_mm256_insertf128_pd(_mm256_castpd128_pd256(two(0)), two(4), 1));
    const __m256 b = _mm256_castpd_ps(_mm256_insertf128_pd(_mm256_castpd128_pd256(two(2)), two(6), 1));
    first = VF{_mm256_shuffle_ps(a, b, 0x88)};
    second = VF{_mm256_shuffle_ps(a, b, 0xDD)};
}
#endif

// x truncated to int32 where every lane is known to be in range (clamped first, NaN-free):
// the bare conversion. Highway's ConvertTo also fixes up lanes that overflow, five more
// instructions per conversion on x86, where a trilinear sample has four (its cell's three
// axes and the table entry) and the kernel is bound by instruction throughput.
HWY_INLINE VI trunc_in_range(VF x) {
#if HWY_TARGET == HWY_AVX2
    return VI{_mm256_cvttps_epi32(x.raw)};
#elif HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
    return VI{_mm512_cvttps_epi32(x.raw)};
#elif HWY_TARGET == HWY_SSE4 || HWY_TARGET == HWY_SSSE3
    return VI{_mm_cvttps_epi32(x.raw)};
#else
    return hn::ConvertTo(DI(), x);
#endif
}

// exp(-x) for x >= 0 (the transmittance of optical depth x), to a few ulp: 2^-n e^r with
// n = round(x / ln 2), r = n ln 2 - x in [-ln 2 / 2, ln 2 / 2] (ln 2 in two parts, Cody and
// Waite), e^r by its Taylor polynomial of degree 7 (at most 7.4e-8 = 1.3 ulp off over 0..87;
// 2.3e-7 with degree 6). x is clamped to 87 (e^-87 = 1.6e-38, still a normal float), so
// infinity and NaN give that, not NaN. About half the instructions of hn::Exp, which handles
// every x; one runs per step.
HWY_INLINE VF exp_neg(VF x) {
    const DF df;
    const DI di;
    x = hn::Min(x, hn::Set(df, 87.0f));
    const VF n = hn::Round(hn::Mul(x, hn::Set(df, 1.44269504f)));
    VF r = hn::MulAdd(n, hn::Set(df, 0.693359375f), hn::Neg(x));
    r = hn::MulAdd(n, hn::Set(df, -2.12194440e-4f), r);
    VF p = hn::Set(df, 1.0f / 5040);
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f / 720));
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f / 120));
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f / 24));
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f / 6));
    p = hn::MulAdd(p, r, hn::Set(df, 0.5f));
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f));
    p = hn::MulAdd(p, r, hn::Set(df, 1.0f));
    const VI e = hn::ShiftLeft<23>(hn::Sub(hn::Set(di, 127), trunc_in_range(n)));  // 2^-n, n in 0..126
    return hn::Mul(p, hn::BitCast(df, e));
}

// Cell index and weight along one axis: x clamped to [0, n-1], i0 <= n-2 (0 when n == 1).
HWY_INLINE VI cell(VF x, float nmax, int32_t i0max, VF& f) {
    const DF df;
    const DI di;
    x = hn::Min(hn::Max(x, hn::Zero(df)), hn::Set(df, nmax));
    VI i0 = hn::Min(trunc_in_range(x), hn::Set(di, i0max));
    f = hn::Sub(x, hn::ConvertTo(df, i0));
    return i0;
}

// The x pairs of the cells at element offsets o00 (lane by lane): rows y and y+1 (ny elements
// on) at z and z+1 (nz on). On AVX2 one index store per lane and scalar loads: on AMD's Zen an
// 8-lane vpgatherdd costs about twice the loads it stands for (g++ builds the vectors from the
// loads with vmovd / vpinsrd). Elsewhere four gathered pairs.
template <ScalarType kType>
HWY_INLINE void fetch_cell(const uint8_t* base, size_t total, VI o00, int32_t ny, int32_t nz, VF& l00, VF& h00,
                           VF& l10, VF& h10, VF& l01, VF& h01, VF& l11, VF& h11) {
    const DI di;
    const VI o10 = hn::Add(o00, hn::Set(di, ny)), o01 = hn::Add(o00, hn::Set(di, nz));
    const VI o11 = hn::Add(o10, hn::Set(di, nz));
#if HWY_TARGET == HWY_AVX2
    if constexpr (kType == ScalarType::Float32) {
        HWY_ALIGN int32_t ob[8];
        hn::Store(o00, di, ob);
        const float* f = reinterpret_cast<const float*>(base);
        load_pairs(f, ob, 1, l00, h00);
        load_pairs(f + ny, ob, 1, l10, h10);
        load_pairs(f + nz, ob, 1, l01, h01);
        load_pairs(f + ny + nz, ob, 1, l11, h11);
        return;
    } else {
        constexpr int kEs = kType == ScalarType::UInt8 ? 1 : 2;
        // 8-bit data reads four bytes at the pair: near the end of the grid that would pass it
        // (fetch_pair reads those from earlier).
        if (kType != ScalarType::UInt8 ||
            HWY_LIKELY(hn::AllFalse(di, hn::Gt(o11, hn::Set(di, static_cast<int32_t>(total) - 4))))) {
            HWY_ALIGN int32_t ob[8];
            hn::Store(o00, di, ob);
            auto w = [&](int l, int64_t d) {
                int32_t x;
                std::memcpy(&x, base + int64_t{ob[l]} * kEs + d, 4);
                return x;
            };
            auto row = [&](int64_t d) {
                return VI{_mm256_setr_epi32(w(0, d), w(1, d), w(2, d), w(3, d), w(4, d), w(5, d), w(6, d), w(7, d))};
            };
            const int64_t dy = int64_t{ny} * kEs, dz = int64_t{nz} * kEs;
            decode_pair<kType>(row(0), l00, h00);
            decode_pair<kType>(row(dy), l10, h10);
            decode_pair<kType>(row(dz), l01, h01);
            decode_pair<kType>(row(dy + dz), l11, h11);
            return;
        }
    }
#endif
    fetch_pair<kType>(base, total, o00, l00, h00);
    fetch_pair<kType>(base, total, o10, l10, h10);
    fetch_pair<kType>(base, total, o01, l01, h01);
    fetch_pair<kType>(base, total, o11, l11, h11);
}

template <ScalarType kType>
HWY_INLINE VF trilinear(const uint8_t* base, size_t total, const SimdGrid& g, VF x, VF y, VF z) {
    VF fx, fy, fz;
    VI i = cell(x, g.fmax[0], g.i0max[0], fx);
    VI j = cell(y, g.fmax[1], g.i0max[1], fy);
    VI k = cell(z, g.fmax[2], g.i0max[2], fz);
    const DI di;
    VI o00 = hn::Add(hn::Add(hn::Mul(k, hn::Set(di, g.sz)), hn::Mul(j, hn::Set(di, g.sy))), i);
    VF l00, h00, l10, h10, l01, h01, l11, h11;
    fetch_cell<kType>(base, total, o00, g.ny, g.nz, l00, h00, l10, h10, l01, h01, l11, h11);
    if constexpr (kType == ScalarType::Float32) {
        // NaN voxels are no data: the sample interpolates the valid corners of its cell with
        // renormalised weights, and is NaN (skipped) only when all eight are NaN.
        const DF df;
        const VF one = hn::Set(df, 1.0f), zero = hn::Zero(df);
        const VF gx = hn::Sub(one, fx), gy = hn::Sub(one, fy), gz = hn::Sub(one, fz);
        VF sum = zero, wsum = zero;
        auto add = [&](VF v, VF w) {
            auto ok = hn::Not(hn::IsNaN(v));
            w = hn::IfThenElseZero(ok, w);
            sum = hn::MulAdd(w, hn::IfThenElseZero(ok, v), sum);
            wsum = hn::Add(wsum, w);
        };
        add(l00, hn::Mul(hn::Mul(gx, gy), gz));
        add(h00, hn::Mul(hn::Mul(fx, gy), gz));
        add(l10, hn::Mul(hn::Mul(gx, fy), gz));
        add(h10, hn::Mul(hn::Mul(fx, fy), gz));
        add(l01, hn::Mul(hn::Mul(gx, gy), fz));
        add(h01, hn::Mul(hn::Mul(fx, gy), fz));
        add(l11, hn::Mul(hn::Mul(gx, fy), fz));
        add(h11, hn::Mul(hn::Mul(fx, fy), fz));
        auto any = hn::Gt(wsum, zero);
        return hn::IfThenElse(any, hn::Div(sum, hn::IfThenElse(any, wsum, one)), hn::Set(df, NAN));
    }
    VF c00 = hn::MulAdd(fx, hn::Sub(h00, l00), l00);
    VF c10 = hn::MulAdd(fx, hn::Sub(h10, l10), l10);
    VF c01 = hn::MulAdd(fx, hn::Sub(h01, l01), l01);
    VF c11 = hn::MulAdd(fx, hn::Sub(h11, l11), l11);
    VF c0 = hn::MulAdd(fy, hn::Sub(c10, c00), c00);
    VF c1 = hn::MulAdd(fy, hn::Sub(c11, c01), c01);
    return hn::MulAdd(fz, hn::Sub(c1, c0), c0);
}

// The voxel nearest to each lane's position (the scalar path's nearest(): floor(q + 1/2),
// clamped into the grid): one gathered element per sample where trilinear() takes four pairs.
template <ScalarType kType>
HWY_INLINE VF nearest_at(const uint8_t* base, size_t total, const SimdGrid& g, VF x, VF y, VF z) {
    const DF df;
    const DI di;
    auto index = [&](VF q, int a) {
        return hn::Min(hn::Max(trunc_in_range(hn::Floor(hn::Add(q, hn::Set(df, 0.5f)))), hn::Zero(di)),
                       hn::Set(di, g.imax[a]));
    };
    const VI off = hn::Add(hn::Add(hn::Mul(index(z, 2), hn::Set(di, g.sz)), hn::Mul(index(y, 1), hn::Set(di, g.sy))),
                           index(x, 0));
    if constexpr (kType == ScalarType::Float32) {
        return hn::GatherIndex(df, reinterpret_cast<const float*>(base), off);
    }
    VF lo, hi;
    if constexpr (kType == ScalarType::UInt8) {
        fetch_pair<kType>(base, total, off, lo, hi);  // reads the last voxels from earlier
        return lo;
    } else {
        // The pair read at the grid's last voxel would pass the end: that voxel is read as the
        // upper half of the pair before it.
        const VI back = hn::Max(hn::Zero(di), hn::Sub(off, hn::Set(di, static_cast<int32_t>(total / 2) - 2)));
        fetch_pair<kType>(base, total, hn::Sub(off, back), lo, hi);
        return hn::IfThenElse(hn::RebindMask(df, hn::Gt(back, hn::Zero(di))), hi, lo);
    }
}

// A volume's sample by its interpolation.
template <ScalarType kType>
HWY_INLINE VF voxel_at(bool linear, const uint8_t* base, size_t total, const SimdGrid& g,
                       VF x, VF y, VF z) {
    return linear ? trilinear<kType>(base, total, g, x, y, z) : nearest_at<kType>(base, total, g, x, y, z);
}

// The interpolated mask fraction (0..1) at clamped index positions x, y, z.
HWY_INLINE VF mask_at(const VolumeSetup& v, VF x, VF y, VF z) {
    const DF df;
    return hn::Mul(voxel_at<ScalarType::UInt8>(v.linear, v.mask, v.mask_bytes, v.mgrid,
                                               hn::Sub(x, hn::Set(df, v.mlo[0])),
                                               hn::Sub(y, hn::Set(df, v.mlo[1])),
                                               hn::Sub(z, hn::Set(df, v.mlo[2]))),
                   hn::Set(df, 1.0f / 255.0f));
}

// Two floats per element: the 8-byte pair at float offset 2 * idx (idx in units of pairs).
HWY_INLINE void gather_pair(const float* base, VI idx, VF& first, VF& second) {
    const DF df;
#if HWY_TARGET == HWY_SCALAR
    const DI di;
    first = hn::GatherIndex(df, base, hn::Add(idx, idx));
    second = hn::GatherIndex(df, base, hn::Add(hn::Add(idx, idx), hn::Set(di, 1)));
#elif HWY_TARGET == HWY_AVX2
    // One 8-byte load per lane (load_pairs).
    (void)df;
    HWY_ALIGN int32_t i[8];
    hn::Store(idx, DI(), i);
    load_pairs(base, i, 2, first, second);
#else
    const hn::Repartition<int64_t, DF> d64;
    const hn::Half<DI> dh;
    const int64_t* b = reinterpret_cast<const int64_t*>(base);
    auto lo = hn::GatherIndex(d64, b, hn::PromoteTo(d64, hn::LowerHalf(dh, idx)));
    auto hi = hn::GatherIndex(d64, b, hn::PromoteTo(d64, hn::UpperHalf(dh, idx)));
    VF flo = hn::BitCast(df, lo), fhi = hn::BitCast(df, hi);
    first = hn::ConcatEven(df, fhi, flo);
    second = hn::ConcatOdd(df, fhi, flo);
#endif
}

// Four floats per element: the 16 bytes at float offset 2 * idx (idx in units of pairs), as
// two gather_pair calls would give them. On AVX2 one 16-byte load per lane and a 4 x 4
// transpose in each half of the vector: on AMD's Zen the four 4-lane 64-bit gathers cost about
// 2.5 times as much. On AVX-512 the same in each quarter: with the four 8-lane 64-bit gathers
// it replaces, a Zen 5 sampled long rays at 514 M samples/s, with the loads at 698 M/s (the
// voxels' 32-bit gathers measured no faster as loads, nor gather_pair's).
#if HWY_TARGET == HWY_AVX2 || HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
// The 4 x 4 transposes in each 128-bit block of rows r0..r3 (block q of r_j: the entry of lane
// 4q + j): the entries' first floats in a, their second in b, and so on.
HWY_INLINE void transpose_quads(VF r0, VF r1, VF r2, VF r3, VF& a, VF& b, VF& c, VF& d) {
    const DF df;
    const hn::Repartition<double, DF> dd;
    const VF t0 = hn::InterleaveLower(df, r0, r1), t1 = hn::InterleaveUpper(df, r0, r1);
    const VF t2 = hn::InterleaveLower(df, r2, r3), t3 = hn::InterleaveUpper(df, r2, r3);
    a = hn::BitCast(df, hn::InterleaveLower(dd, hn::BitCast(dd, t0), hn::BitCast(dd, t2)));
    b = hn::BitCast(df, hn::InterleaveUpper(dd, hn::BitCast(dd, t0), hn::BitCast(dd, t2)));
    c = hn::BitCast(df, hn::InterleaveLower(dd, hn::BitCast(dd, t1), hn::BitCast(dd, t3)));
    d = hn::BitCast(df, hn::InterleaveUpper(dd, hn::BitCast(dd, t1), hn::BitCast(dd, t3)));
}
#endif

HWY_INLINE void gather_quad(const float* base, VI idx, VF& a, VF& b, VF& c, VF& d) {
#if HWY_TARGET == HWY_AVX2
    HWY_ALIGN int32_t i[8];
    hn::Store(idx, DI(), i);
    auto rows = [&](int l) {
        return VF{_mm256_insertf128_ps(_mm256_castps128_ps256(_mm_loadu_ps(base + 2 * int64_t{i[l]})),
                                       _mm_loadu_ps(base + 2 * int64_t{i[l + 4]}), 1)};
    };
    transpose_quads(rows(0), rows(1), rows(2), rows(3), a, b, c, d);
#elif HWY_TARGET == HWY_AVX3 || HWY_TARGET == HWY_AVX3_DL
    // The same on 16 lanes: four 16-byte loads into each vector (lanes l, l + 4, l + 8,
    // l + 12), then the transpose in each 128-bit block.
    HWY_ALIGN int32_t i[16];
    hn::Store(idx, DI(), i);
    auto rows = [&](int l) {
        __m512 r = _mm512_castps128_ps512(_mm_loadu_ps(base + 2 * int64_t{i[l]}));
        r = _mm512_insertf32x4(r, _mm_loadu_ps(base + 2 * int64_t{i[l + 4]}), 1);
        r = _mm512_insertf32x4(r, _mm_loadu_ps(base + 2 * int64_t{i[l + 8]}), 2);
        return VF{_mm512_insertf32x4(r, _mm_loadu_ps(base + 2 * int64_t{i[l + 12]}), 3)};
    };
    transpose_quads(rows(0), rows(1), rows(2), rows(3), a, b, c, d);
#else
    gather_pair(base, idx, a, b);
    gather_pair(base + 2, idx, c, d);
#endif
}

}  // namespace HWY_NAMESPACE
}  // namespace mvr::kernel
HWY_AFTER_NAMESPACE();

#endif  // MVR_CORE_KERNEL_GATHER_INL_H_
