// The vector sampling path of the CPU kernel: the samples of one run (one volume, one stretch
// of a ray) are classified a vector at a time -- positions, trilinear interpolation of CT and
// mask from gathers, transfer-function lookup, opacity of the (partial) step -- and combined
// into the subspace's sample array with vector loads and stores. Highway compiles it for each
// instruction set (AVX-512, AVX2, SSE4, portable) and picks the best one at run time.
//
// Gathers fetch two x-neighbours at once: a 32-bit gather at the byte offset of voxel i
// returns voxels i and i+1 of 16-bit data (and i..i+3 of 8-bit data), halving the gathers
// of a trilinear sample.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "plugin/core/kernel_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>
#include <hwy/contrib/math/math-inl.h>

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
    auto two = [&](int l) {
        return _mm_loadh_pd(_mm_load_sd(reinterpret_cast<const double*>(base + int64_t{scale} * off[l])),
                            reinterpret_cast<const double*>(base + int64_t{scale} * off[l + 1]));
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
HWY_NOINLINE void finish_stiff(const VolumeSetup& v, hn::Mask<DF> stiff, VF qx, VF qy, VF qz, VF sx, VF sy, VF sz,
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

// The slab test of slab_interval (raycaster.cpp) for a vector of rays in double: the same
// operations in the same order, so a ray gets the samples the per-ray path gives it (up to
// the rounding of fused multiply-adds).
HWY_NOINLINE void BoxRaysImpl(const VolumeSetup& v, const VolumeRays& r, const RayBlock& b, BoxRays& out) {
    const hn::ScalableTag<double> dd;
    using VD = hn::Vec<decltype(dd)>;
    const int N = static_cast<int>(hn::Lanes(dd));
    const VD zero = hn::Zero(dd), one = hn::Set(dd, 1.0), half = hn::Set(dd, 0.5), ds = hn::Set(dd, b.ds);
    const double* o0 = &r.o0.x;
    const double* oR = &r.oR.x;
    const double* oU = &r.oU.x;
    const double* dF = &r.dF.x;
    const double* dR = &r.dR.x;
    const double* dU = &r.dU.x;
    for (int i = 0; i < b.n; i += N) {
        const VD nx = hn::LoadU(dd, b.nx + i), ny = hn::LoadU(dd, b.ny + i);
        VD o[3], d[3];
        VD w = one;
        if (b.perspective)
            w = hn::Sqrt(hn::Add(hn::Add(one, hn::Mul(hn::Mul(nx, nx), hn::Set(dd, b.rr))),
                                 hn::Mul(hn::Mul(ny, ny), hn::Set(dd, b.uu))));
        VD t0 = zero, t1 = hn::LoadU(dd, b.t_max + i);
        auto bad = hn::Lt(one, zero);  // all false
        for (int a = 0; a < 3; ++a) {
            o[a] = hn::Add(hn::Add(hn::Set(dd, o0[a]), hn::Mul(hn::Set(dd, oR[a]), nx)), hn::Mul(hn::Set(dd, oU[a]), ny));
            d[a] = hn::Add(hn::Add(hn::Set(dd, dF[a]), hn::Mul(hn::Set(dd, dR[a]), nx)), hn::Mul(hn::Set(dd, dU[a]), ny));
            if (b.perspective) d[a] = hn::Div(d[a], w);
            const VD lo = hn::Set(dd, v.lo[a]), hi = hn::Set(dd, v.hi[a]);
            // Parallel to this pair of faces: inside the slab for every t, or never.
            const auto flat = hn::Eq(d[a], zero);
            bad = hn::Or(bad, hn::And(flat, hn::Or(hn::Lt(o[a], lo), hn::Gt(o[a], hi))));
            const VD inv = hn::Div(one, hn::IfThenElse(flat, one, d[a]));
            const VD ta = hn::Mul(hn::Sub(lo, o[a]), inv), tb = hn::Mul(hn::Sub(hi, o[a]), inv);
            t0 = hn::IfThenElse(flat, t0, hn::Max(t0, hn::Min(ta, tb)));
            t1 = hn::IfThenElse(flat, t1, hn::Min(t1, hn::Max(ta, tb)));
        }
        const auto ok = hn::AndNot(bad, hn::And(hn::Gt(t1, t0), hn::And(hn::IsFinite(t0), hn::IsFinite(t1))));
        // Sample k owns [(k - 1/2) ds, (k + 1/2) ds): every k whose segment meets (t0, t1).
        const VD kb = hn::IfThenElse(ok, hn::Add(hn::Floor(hn::Sub(hn::Div(t0, ds), half)), one), zero);
        const VD ke = hn::IfThenElse(ok, hn::Sub(hn::Ceil(hn::Add(hn::Div(t1, ds), half)), one), hn::Set(dd, -1.0));
        auto seg = [&](VD k) {
            const VD a = hn::Max(t0, hn::Mul(hn::Sub(k, half), ds));
            const VD c = hn::Min(t1, hn::Mul(hn::Add(k, half), ds));
            return hn::Max(zero, hn::Sub(c, a));
        };
        hn::StoreU(kb, dd, out.kb + i);
        hn::StoreU(ke, dd, out.ke + i);
        hn::StoreU(t0, dd, out.t_in + i);
        hn::StoreU(t1, dd, out.t_out + i);
        hn::StoreU(seg(kb), dd, out.len_b + i);
        hn::StoreU(seg(ke), dd, out.len_e + i);
        const VD tk = hn::Mul(kb, ds);
        for (int a = 0; a < 3; ++a) {
            hn::StoreU(o[a], dd, out.o[a] + i);
            hn::StoreU(d[a], dd, out.d[a] + i);
            hn::StoreU(hn::Add(o[a], hn::Mul(d[a], tk)), dd, out.p0[a] + i);
        }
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

template <bool kPre>
void sample_run_t(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    const bool mask = v.mask != nullptr;
    switch (v.type) {
        case ScalarType::Int16:
            return mask ? run_impl<ScalarType::Int16, true, kPre>(v, run, s, mode)
                        : run_impl<ScalarType::Int16, false, kPre>(v, run, s, mode);
        case ScalarType::UInt16:
            return mask ? run_impl<ScalarType::UInt16, true, kPre>(v, run, s, mode)
                        : run_impl<ScalarType::UInt16, false, kPre>(v, run, s, mode);
        case ScalarType::UInt8:
            return mask ? run_impl<ScalarType::UInt8, true, kPre>(v, run, s, mode)
                        : run_impl<ScalarType::UInt8, false, kPre>(v, run, s, mode);
        case ScalarType::Float32:
            return mask ? run_impl<ScalarType::Float32, true, kPre>(v, run, s, mode)
                        : run_impl<ScalarType::Float32, false, kPre>(v, run, s, mode);
        default:
            return;  // not reached: v.simd is false for other types
    }
}

void SampleRun(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    if (v.seg == 2)
        sample_run_t<true>(v, run, s, mode);
    else
        sample_run_t<false>(v, run, s, mode);
}

int Composite(Slots& s, int n, RayAcc& acc, OverlapMode mode) {
    const DF df;
    const int N = static_cast<int>(hn::Lanes(df));
    const VF zero = hn::Zero(df);
    int done = -1;
    for (int j = 0; j < n && done < 0; j += N) {
        const auto active = hn::FirstN(df, static_cast<size_t>(n - j));
        VF tau, pr, pg, pb;
        slot_optics(mode, hn::LoadU(df, s.r.data() + j), hn::LoadU(df, s.g.data() + j), hn::LoadU(df, s.b.data() + j),
                    hn::LoadU(df, s.w.data() + j), hn::LoadU(df, s.t.data() + j), tau, pr, pg, pb);
        tau = hn::IfThenElseZero(active, hn::Max(tau, zero));
        pr = hn::IfThenElseZero(active, pr);
        pg = hn::IfThenElseZero(active, pg);
        pb = hn::IfThenElseZero(active, pb);
        int d = scan_composite(tau, pr, pg, pb, acc);
        if (d >= 0) done = j + d;
    }
    for (int j = 0; j < n; j += N) {
        hn::StoreU(zero, df, s.r.data() + j);
        hn::StoreU(zero, df, s.g.data() + j);
        hn::StoreU(zero, df, s.b.data() + j);
        hn::StoreU(zero, df, s.w.data() + j);
        hn::StoreU(zero, df, s.t.data() + j);
    }
    return done;
}

template <bool kPre>
int sample_direct_t(const VolumeSetup& v, const Run& run, RayAcc& acc, int* taken) {
    const bool mask = v.mask != nullptr;
    switch (v.type) {
        case ScalarType::Int16:
            return mask ? direct_impl<ScalarType::Int16, true, kPre>(v, run, acc, taken)
                        : direct_impl<ScalarType::Int16, false, kPre>(v, run, acc, taken);
        case ScalarType::UInt16:
            return mask ? direct_impl<ScalarType::UInt16, true, kPre>(v, run, acc, taken)
                        : direct_impl<ScalarType::UInt16, false, kPre>(v, run, acc, taken);
        case ScalarType::UInt8:
            return mask ? direct_impl<ScalarType::UInt8, true, kPre>(v, run, acc, taken)
                        : direct_impl<ScalarType::UInt8, false, kPre>(v, run, acc, taken);
        case ScalarType::Float32:
            return mask ? direct_impl<ScalarType::Float32, true, kPre>(v, run, acc, taken)
                        : direct_impl<ScalarType::Float32, false, kPre>(v, run, acc, taken);
        default:
            return -1;
    }
}

int SampleDirect(const VolumeSetup& v, const Run& run, RayAcc& acc, int* taken) {
    return v.seg == 2 ? sample_direct_t<true>(v, run, acc, taken) : sample_direct_t<false>(v, run, acc, taken);
}

const char* TargetName() { return hwy::TargetName(HWY_TARGET); }

}  // namespace HWY_NAMESPACE
}  // namespace mvr::kernel
HWY_AFTER_NAMESPACE();

#if HWY_ONCE
namespace mvr::kernel {
HWY_EXPORT(SampleRun);
HWY_EXPORT(TargetName);
HWY_EXPORT(Composite);
HWY_EXPORT(SampleDirect);
HWY_EXPORT(TracePacket);
HWY_EXPORT(TraceQueue);
HWY_EXPORT(PacketLanes);
HWY_EXPORT(BoxRaysImpl);

void box_rays_simd(const VolumeSetup& v, const VolumeRays& r, const RayBlock& b, BoxRays& out) {
    HWY_DYNAMIC_DISPATCH(BoxRaysImpl)(v, r, b, out);
}

void trace_packet_simd(Packet& p) { HWY_DYNAMIC_DISPATCH(TracePacket)(p); }
void trace_queue_simd(RayQueue& q) { HWY_DYNAMIC_DISPATCH(TraceQueue)(q); }
int packet_lanes() { return HWY_DYNAMIC_DISPATCH(PacketLanes)(); }

int sample_direct_simd(const VolumeSetup& v, const Run& run, RayAcc& acc, int* taken) {
    return HWY_DYNAMIC_DISPATCH(SampleDirect)(v, run, acc, taken);
}

int composite_simd(Slots& s, int n, RayAcc& acc, OverlapMode mode) {
    return HWY_DYNAMIC_DISPATCH(Composite)(s, n, acc, mode);
}

void sample_run_simd(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    HWY_DYNAMIC_DISPATCH(SampleRun)(v, run, s, mode);
}

const char* simd_target() { return HWY_DYNAMIC_DISPATCH(TargetName)(); }

std::vector<std::string> simd_targets() {
    std::vector<std::string> out;
    for (int64_t t : hwy::SupportedAndGeneratedTargets()) out.push_back(hwy::TargetName(t));
    return out;
}

bool use_simd_target(const std::string& name) {
    hwy::SetSupportedTargetsForTest(0);  // the machine's own set (also what "" leaves)
    if (name.empty()) return true;
    for (int64_t t : hwy::SupportedAndGeneratedTargets())
        if (name == hwy::TargetName(t)) {
            hwy::SetSupportedTargetsForTest(t);
            return true;
        }
    return false;
}
}  // namespace mvr::kernel
#endif
