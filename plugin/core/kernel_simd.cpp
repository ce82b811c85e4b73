// The vector sampling path of the CPU kernel: the samples of one run (one volume, one stretch
// of a ray) are classified a vector at a time -- positions, trilinear interpolation of CT and
// mask from gathers, transfer-function lookup, opacity of the (partial) step -- and combined
// into the subspace's sample array with vector loads and stores. Highway compiles it for each
// instruction set (AVX-512, AVX2, SSE4, portable) and picks the best one at run time.
//
// Gathers fetch two x-neighbours at once: a 32-bit gather at the byte offset of voxel i
// returns voxels i and i+1 of 16-bit data (and i..i+3 of 8-bit data), halving the gathers
// of a trilinear sample.//
// The vector path is split along its seams so that no translation unit carries all of it
// for every instruction set (a sanitizer build of the single file took more than 28 minutes):
// kernel_gather-inl.h (voxel and table fetches) and kernel_classify-inl.h (classification,
// slots, compositing, lane rays) are per-target headers; this file has the per-ray runs, the
// direct path, compositing of the sample array, the packets' slab tests and the target
// choice; kernel_simd_packet.cpp the packets of rays; kernel_simd_queue.cpp the ray queues.
#undef HWY_TARGET_INCLUDE
#define HWY_TARGET_INCLUDE "plugin/core/kernel_simd.cpp"
#include <hwy/foreach_target.h>  // IWYU pragma: keep
#include <hwy/highway.h>

#include "plugin/core/kernel_classify-inl.h"

HWY_BEFORE_NAMESPACE();
namespace mvr::kernel {
namespace HWY_NAMESPACE {

namespace hn = hwy::HWY_NAMESPACE;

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
HWY_EXPORT(BoxRaysImpl);

void box_rays_simd(const VolumeSetup& v, const VolumeRays& r, const RayBlock& b, BoxRays& out) {
    HWY_DYNAMIC_DISPATCH(BoxRaysImpl)(v, r, b, out);
}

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
