// The scalar paths of the CPU kernel (kernel.h): trilinear and nearest sampling, a run of one
// volume's samples into the sample array (one-sample and segment rules), stiff samples, the
// compositing of a subspace, and the switch between these and the vector path.
#include <algorithm>
#include <cmath>
#include <limits>

#include "plugin/core/kernel.h"
#include "plugin/core/runtime_internal.h"

namespace mvr {

namespace kernel {

void Slots::reset(int n) {
    std::fill_n(r.begin(), n, 0.f);
    std::fill_n(g.begin(), n, 0.f);
    std::fill_n(b.begin(), n, 0.f);
    std::fill_n(w.begin(), n, 0.f);
    std::fill_n(t.begin(), n, 0.f);
}

SimdGrid simd_grid(const int dims[3], int64_t sy, int64_t sz) {
    SimdGrid g;
    for (int a = 0; a < 3; ++a) {
        g.fmax[a] = static_cast<float>(dims[a] - 1);
        g.imax[a] = dims[a] - 1;
        g.i0max[a] = std::max(dims[a] - 2, 0);
    }
    g.sy = static_cast<int32_t>(sy);
    g.sz = static_cast<int32_t>(sz);
    g.ny = dims[1] > 1 ? g.sy : 0;
    g.nz = dims[2] > 1 ? g.sz : 0;
    return g;
}

// The switches of kernel.h: thin forwarders to the one owner of the process-wide state.
void set_simd_enabled(bool on) { detail::runtime().simd = on; }
bool simd_enabled() { return detail::runtime().simd; }
void set_skipping_enabled(bool on) { detail::runtime().skipping = on; }
bool skipping_enabled() { return detail::runtime().skipping; }

namespace {

// Clamped cell lookup along one axis: voxel indices i0, i1 and the weight of i1.
inline void cell(float x, int n, int& i0, int& i1, float& f) {
    float fl = std::floor(x);
    i0 = static_cast<int>(fl);
    f = x - fl;
    if (i0 < 0) {
        i0 = i1 = 0;
        f = 0;
    } else if (i0 >= n - 1) {
        i0 = i1 = n - 1;
        f = 0;
    } else {
        i1 = i0 + 1;
    }
}

template <typename T>
inline float trilinear(const T* d, int64_t sy, int64_t sz, const int dims[3], float x, float y,
                       float z) {
    int i0, i1, j0, j1, k0, k1;
    float fx, fy, fz;
    cell(x, dims[0], i0, i1, fx);
    cell(y, dims[1], j0, j1, fy);
    cell(z, dims[2], k0, k1, fz);
    auto at = [&](int i, int j, int k) { return static_cast<float>(d[k * sz + j * sy + i]); };
    if constexpr (!std::numeric_limits<T>::is_integer) {
        // NaN voxels are no data: interpolate the valid corners with renormalised weights.
        float sum = 0, wsum = 0;
        for (int c = 0; c < 8; ++c) {
            float w = (c & 1 ? fx : 1 - fx) * (c & 2 ? fy : 1 - fy) * (c & 4 ? fz : 1 - fz);
            float v = at(c & 1 ? i1 : i0, c & 2 ? j1 : j0, c & 4 ? k1 : k0);
            if (v != v) continue;
            sum += w * v;
            wsum += w;
        }
        return wsum > 0 ? sum / wsum : NAN;
    }
    float c00 = at(i0, j0, k0) + fx * (at(i1, j0, k0) - at(i0, j0, k0));
    float c10 = at(i0, j1, k0) + fx * (at(i1, j1, k0) - at(i0, j1, k0));
    float c01 = at(i0, j0, k1) + fx * (at(i1, j0, k1) - at(i0, j0, k1));
    float c11 = at(i0, j1, k1) + fx * (at(i1, j1, k1) - at(i0, j1, k1));
    float c0 = c00 + fy * (c10 - c00);
    float c1 = c01 + fy * (c11 - c01);
    return c0 + fz * (c1 - c0);
}

template <typename T>
inline float nearest(const T* d, int64_t sy, int64_t sz, const int dims[3], float x, float y,
                     float z) {
    int i = std::clamp(static_cast<int>(std::floor(x + 0.5f)), 0, dims[0] - 1);
    int j = std::clamp(static_cast<int>(std::floor(y + 0.5f)), 0, dims[1] - 1);
    int k = std::clamp(static_cast<int>(std::floor(z + 0.5f)), 0, dims[2] - 1);
    return static_cast<float>(d[k * sz + j * sy + i]);
}

// Adds one classified sample (colour c, step opacity alpha, optical depth tau) to slot j,
// combined with what the slot holds by the overlap mode (Slots in kernel.h).
inline void add_to_slot(Slots& s, int j, OverlapMode mode, float alpha, float tau, float cr, float cg,
                        float cb) {
    const float w = mode == OverlapMode::Sequential ? (1.0f - s.w[j]) * alpha
                    : mode == OverlapMode::Weighted ? alpha
                                                    : tau;
    s.r[j] += w * cr;
    s.g[j] += w * cg;
    s.b[j] += w * cb;
    s.w[j] += w;
    if (mode != OverlapMode::Sequential) s.t[j] += tau;
}

template <typename T, bool kLinear, bool kMask>
void scalar_run(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    const T* vox = reinterpret_cast<const T*>(v.voxels);
    const Lut& L = *v.lut;
    const float maxi = static_cast<float>(L.n - 1);
    const float sx = static_cast<float>(run.step[0]), sy = static_cast<float>(run.step[1]),
                sz = static_cast<float>(run.step[2]);
    const float px = static_cast<float>(run.p[0]), py = static_cast<float>(run.p[1]),
                pz = static_cast<float>(run.p[2]);
    for (int i = 0; i < run.n; ++i) {
        const int64_t k = run.k0 + i;
        const float fi = static_cast<float>(i);
        // Positions are computed from the run start (no accumulated drift) and clamped into
        // the box: end samples may sit up to half a step outside it.
        float x = std::clamp(std::fma(fi, sx, px), v.flo[0], v.fhi[0]);
        float y = std::clamp(std::fma(fi, sy, py), v.flo[1], v.fhi[1]);
        float z = std::clamp(std::fma(fi, sz, pz), v.flo[2], v.fhi[2]);
        float val = kLinear ? trilinear(vox, v.sy, v.sz, v.dims, x, y, z)
                            : nearest(vox, v.sy, v.sz, v.dims, x, y, z);
        if constexpr (!std::numeric_limits<T>::is_integer) {
            if (val != val) continue;  // NaN voxels contribute nothing
        }
        float m = 1.0f;
        if constexpr (kMask) {
            float mx = x - v.mlo[0], my = y - v.mlo[1], mz = z - v.mlo[2];
            m = (kLinear ? trilinear(v.mask, v.msy, v.msz, v.mdims, mx, my, mz)
                         : nearest(v.mask, v.msy, v.msz, v.mdims, mx, my, mz)) *
                (1.0f / 255.0f);
            if (!(m > 0.0f)) continue;
        }
        const int idx = static_cast<int>(std::clamp(val * L.scale + L.bias, 0.0f, maxi));
        float len = v.ds;
        bool partial = false;
        if (k == run.kb) len = run.len_b, partial = true;
        if (k == run.ke) len = run.len_e, partial = true;
        const int j = run.slot0 + i;
        float alpha, tau = 0;
        if (L.table.any_stiff && L.alpha(idx) >= L.table.alpha_stiff) {
            const float q[3] = {std::fma(fi, sx, px), std::fma(fi, sy, py), std::fma(fi, sz, pz)};
            const float st[3] = {sx, sy, sz};
            StiffOptics o = stiff_sample(v, q, st, len, (k == run.kb ? 1 : 0) | (k == run.ke ? 2 : 0));
            if (!(o.alpha > 0.0f)) continue;
            add_to_slot(s, j, mode, o.alpha, o.tau, o.r, o.g, o.b);
            continue;
        }
        if (!partial && (!kMask || m >= 1.0f)) {
            alpha = L.alpha(idx);
            tau = L.tau(idx);
        } else {
            float a = L.opacity(idx) * std::min(m, 1.0f);
            if (a >= 1.0f) {
                alpha = len > 0 ? 1.0f : 0.0f;
                tau = len > 0 ? kTauMax : 0.0f;
            } else {
                tau = std::min(kTauMax, -(len * v.inv_unit) * std::log1p(-a));
                alpha = -std::expm1(-tau);
            }
        }
        if (!(alpha > 0.0f)) continue;
        add_to_slot(s, j, mode, alpha, tau, L.r(idx), L.g(idx), L.b(idx));
    }
}

// Segment rules (trapezoid, pre-integrated): sample k stands for the segment around it, and
// the scalars at the segment's two ends decide its optical depth and colour. The back of
// one sample's segment is the front of the next, so a run of n samples takes n + 1 scalars.
template <typename T, bool kLinear, bool kMask>
void segment_run(const VolumeSetup& v, const Run& run, Slots& s, OverlapMode mode) {
    const T* vox = reinterpret_cast<const T*>(v.voxels);
    const Lut& L = *v.lut;
    const float maxi = static_cast<float>(L.n - 1);
    const double ds = v.ds;
    auto pos = [&](double off, int c) {
        return std::clamp(static_cast<float>(run.p[c] + off * run.step[c]), v.flo[c], v.fhi[c]);
    };
    auto scalar_at = [&](double off) {
        float x = pos(off, 0), y = pos(off, 1), z = pos(off, 2);
        return kLinear ? trilinear(vox, v.sy, v.sz, v.dims, x, y, z) : nearest(vox, v.sy, v.sz, v.dims, x, y, z);
    };
    // The segment ends of sample i, in steps from the run's first sample: the volume's first
    // and last samples own only the part of their segment inside the volume.
    const bool one = run.kb == run.ke;
    auto front = [&](int i) {
        return run.k0 + i == run.kb && !one ? i + 0.5 - run.len_b / ds : i - 0.5;
    };
    auto back = [&](int i) {
        return run.k0 + i == run.ke && !one ? i - 0.5 + run.len_e / ds : i + 0.5;
    };
    float f = scalar_at(front(0));
    for (int i = 0; i < run.n; ++i) {
        const int64_t k = run.k0 + i;
        float b = scalar_at(back(i));
        float sf = f, sb = b;
        f = b;
        if constexpr (!std::numeric_limits<T>::is_integer) {
            if (sf != sf) sf = sb;  // NaN voxels are no data: use the other end
            if (sb != sb) sb = sf;
            if (sf != sf) continue;
        }
        double len = ds;
        if (k == run.kb) len = run.len_b;
        if (k == run.ke) len = run.len_e;
        if (!(len > 0)) continue;
        float m = 1.0f;
        if constexpr (kMask) {
            m = sample_mask(v, pos(i, 0), pos(i, 1), pos(i, 2));
            if (!(m > 0.0f)) continue;
        }
        double tau;
        float cr, cg, cb;
        if (v.seg == 2) {
            SegmentOptics o = preintegrated_segment(*v.pre, sf * v.slope + v.intercept,
                                                    sb * v.slope + v.intercept, len);
            tau = o.tau;
            cr = static_cast<float>(o.r), cg = static_cast<float>(o.g), cb = static_cast<float>(o.b);
            if (L.table.any_stiff && tau >= L.table.tau_stiff * (len / ds)) {
                // Stiff (kStiffOpacity): as every integrator's stiff samples (tf_table.h).
                StiffSegment st = stiff_segment(L.table, sf, sb, len);
                tau = st.tau;
                cr = st.r, cg = st.g, cb = st.b;
            }
        } else {
            const int i0 = static_cast<int>(std::clamp(sf * L.scale + L.bias, 0.0f, maxi));
            const int i1 = static_cast<int>(std::clamp(sb * L.scale + L.bias, 0.0f, maxi));
            const double t0 = L.tau(i0), t1 = L.tau(i1);  // optical depths of a full step
            if (L.table.any_stiff && (L.alpha(i0) >= L.table.alpha_stiff || L.alpha(i1) >= L.table.alpha_stiff)) {
                // A stiff end (an opacity of 1 there makes the trapezoid opaque): the segment
                // by the exact extinction integral, as the exponential rule's stiff samples.
                StiffSegment o = stiff_segment(L.table, sf, sb, len);
                tau = o.tau;
                cr = o.r, cg = o.g, cb = o.b;
            } else {
                tau = 0.5 * (t0 + t1) * (len / ds);
                const double w0 = t0 + t1 > 0 ? t0 / (t0 + t1) : 0.5, w1 = 1.0 - w0;
                cr = static_cast<float>(w0 * L.r(i0) + w1 * L.r(i1));
                cg = static_cast<float>(w0 * L.g(i0) + w1 * L.g(i1));
                cb = static_cast<float>(w0 * L.b(i0) + w1 * L.b(i1));
            }
        }
        if (kMask) tau = masked_depth(tau, m, len, 1.0 / v.inv_unit);  // opacity times mask
        tau = std::min<double>(kTauMax, tau);
        const float ftau = static_cast<float>(tau);
        const float alpha = static_cast<float>(-std::expm1(-tau));
        if (!(alpha > 0.0f)) continue;
        add_to_slot(s, run.slot0 + i, mode, alpha, ftau, cr, cg, cb);
    }
}

// Calls f with a value of the C++ type of the voxels (f(uint8_t{}), f(int16_t{}), ...): the
// one switch over the stored types of the scalar paths.
template <typename F>
auto with_voxel_type(ScalarType t, F&& f) {
    switch (t) {
        case ScalarType::UInt8: return f(uint8_t{});
        case ScalarType::Int8: return f(int8_t{});
        case ScalarType::UInt16: return f(uint16_t{});
        case ScalarType::Int16: return f(int16_t{});
        case ScalarType::UInt32: return f(uint32_t{});
        case ScalarType::Int32: return f(int32_t{});
        case ScalarType::Float32: return f(float{});
        case ScalarType::Float64: break;
    }
    return f(double{});
}

template <typename T>
void scalar_type(const VolumeSetup& v, const Run& r, Slots& s, OverlapMode m) {
    if (v.seg) {
        if (v.linear)
            v.mask ? segment_run<T, true, true>(v, r, s, m) : segment_run<T, true, false>(v, r, s, m);
        else
            v.mask ? segment_run<T, false, true>(v, r, s, m) : segment_run<T, false, false>(v, r, s, m);
        return;
    }
    if (v.linear)
        v.mask ? scalar_run<T, true, true>(v, r, s, m) : scalar_run<T, true, false>(v, r, s, m);
    else
        v.mask ? scalar_run<T, false, true>(v, r, s, m) : scalar_run<T, false, false>(v, r, s, m);
}

}  // namespace

void sample_run_scalar(const VolumeSetup& v, const Run& r, Slots& s, OverlapMode m) {
    with_voxel_type(v.type, [&](auto t) { scalar_type<decltype(t)>(v, r, s, m); });
}

namespace {
template <typename T>
float scalar_of(const VolumeSetup& v, float x, float y, float z) {
    const T* vox = reinterpret_cast<const T*>(v.voxels);
    return v.linear ? trilinear(vox, v.sy, v.sz, v.dims, x, y, z) : nearest(vox, v.sy, v.sz, v.dims, x, y, z);
}
}  // namespace

float sample_scalar(const VolumeSetup& v, float x, float y, float z) {
    x = std::clamp(x, v.flo[0], v.fhi[0]);
    y = std::clamp(y, v.flo[1], v.fhi[1]);
    z = std::clamp(z, v.flo[2], v.fhi[2]);
    return with_voxel_type(v.type, [&](auto t) { return scalar_of<decltype(t)>(v, x, y, z); });
}

float sample_mask(const VolumeSetup& v, float x, float y, float z) {
    if (!v.mask) return 1.0f;
    x = std::clamp(x, v.flo[0], v.fhi[0]) - v.mlo[0];
    y = std::clamp(y, v.flo[1], v.fhi[1]) - v.mlo[1];
    z = std::clamp(z, v.flo[2], v.fhi[2]) - v.mlo[2];
    float m = v.linear ? trilinear(v.mask, v.msy, v.msz, v.mdims, x, y, z)
                       : nearest(v.mask, v.msy, v.msz, v.mdims, x, y, z);
    return m * (1.0f / 255.0f);
}

StiffOptics stiff_sample(const VolumeSetup& v, const float q[3], const float s[3], float len, int which) {
    StiffOptics o;
    if (!(len > 0.0f)) return o;
    const double r = len / v.ds;
    double f = which == 1 ? 0.5 - r : -0.5;
    double b = which == 2 ? r - 0.5 : 0.5;
    if (which == 3) {
        // The volume's only sample: its segment is the ray's stretch inside the index box.
        for (int a = 0; a < 3; ++a) {
            if (!(std::abs(s[a]) > 0)) continue;
            double t0 = (v.lo[a] - q[a]) / s[a], t1 = (v.hi[a] - q[a]) / s[a];
            if (t0 > t1) std::swap(t0, t1);
            f = std::max(f, t0), b = std::min(b, t1);
        }
        if (!(b > f)) f = -0.5 * r, b = 0.5 * r;
    }
    auto at = [&](double off) {
        return static_cast<double>(sample_scalar(v, static_cast<float>(q[0] + off * s[0]),
                                                 static_cast<float>(q[1] + off * s[1]),
                                                 static_cast<float>(q[2] + off * s[2])));
    };
    double sf = at(f), sb = at(b);
    if (sf != sf) sf = sb;  // NaN voxels are no data: use the other end
    if (sb != sb) sb = sf;
    if (sf != sf) sf = sb = at(0.0);
    if (sf != sf) return o;
    StiffSegment seg = stiff_segment(v.lut->table, sf, sb, len);
    double tau = seg.tau;
    if (v.mask) {
        const float m = sample_mask(v, q[0], q[1], q[2]);
        if (!(m > 0.0f)) return o;
        tau = masked_depth(tau, m, len, 1.0 / v.inv_unit);
    }
    o.tau = static_cast<float>(std::min<double>(kTauMax, tau));
    o.alpha = static_cast<float>(-std::expm1(-tau));
    o.r = seg.r, o.g = seg.g, o.b = seg.b;
    return o;
}

int composite_scalar(Slots& s, int n, RayAcc& acc, OverlapMode mode) {
    int done = -1;
    for (int j = 0; j < n; ++j) {
        double tau;
        float pr, pg, pb;
        if (mode == OverlapMode::Sequential) {
            float a = s.w[j];
            if (!(a > 0.0f)) continue;
            tau = a >= 1.0f ? kTauMax : -std::log1p(-static_cast<double>(a));
            pr = s.r[j], pg = s.g[j], pb = s.b[j];
        } else {
            tau = s.t[j];
            if (!(tau > 0.0) || !(s.w[j] > 0.0f)) continue;
            float alpha = static_cast<float>(-std::expm1(-tau));
            float k = alpha / s.w[j];
            pr = s.r[j] * k, pg = s.g[j] * k, pb = s.b[j] * k;
        }
        float T = static_cast<float>(std::exp(-acc.tau));
        acc.r += T * pr;
        acc.g += T * pg;
        acc.b += T * pb;
        acc.tau += tau;
        if (acc.tau >= acc.tau_stop) {
            done = j;
            break;
        }
    }
    s.reset(n);
    return done;
}

int composite(Slots& s, int n, RayAcc& acc, OverlapMode mode) {
    return simd_enabled() ? composite_simd(s, n, acc, mode) : composite_scalar(s, n, acc, mode);
}

void sample_run(const VolumeSetup& v, const Run& r, Slots& s, OverlapMode m) {
    if (v.simd && simd_enabled())
        sample_run_simd(v, r, s, m);
    else
        sample_run_scalar(v, r, s, m);
}

}  // namespace kernel

}  // namespace mvr
