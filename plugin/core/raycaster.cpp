#include "raycaster.h"

#include <algorithm>
#include <cstring>
#include <atomic>
#include <chrono>
#include <cmath>
#include <condition_variable>
#include <functional>
#include <cstdio>
#include <cstdlib>
#include <initializer_list>
#include <limits>
#include <thread>
#include <map>
#include <mutex>
#include <tuple>

#include <pthread.h>

#include "plugin/base/error.h"
#include "plugin/core/footprint.h"
#include "plugin/core/kernel.h"

namespace mvr {

std::string RenderStats::str() const {
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%.1f ms (%s), %llu rays, %llu samples (%.1f per ray, %.3fx those inside the volumes up to termination), "
                  "%llu subspaces (%llu with one volume), %llu skipped, %llu rays terminated early",
                  seconds * 1e3, simd.c_str(), static_cast<unsigned long long>(rays),
                  static_cast<unsigned long long>(samples),
                  rays ? static_cast<double>(samples) / rays : 0.0,
                  samples_needed ? static_cast<double>(samples) / samples_needed : 1.0,
                  static_cast<unsigned long long>(subspaces),
                  static_cast<unsigned long long>(single_volume_subspaces),
                  static_cast<unsigned long long>(subspaces_skipped),
                  static_cast<unsigned long long>(terminated));
    std::string out = buf;
    if (packet_rays) {
        std::snprintf(buf, sizeof buf, "; %llu rays in packets (%llu of them queued, lanes refilled %llu times; %.0f%% of the lanes used)",
                      static_cast<unsigned long long>(packet_rays), static_cast<unsigned long long>(queue_rays),
                      static_cast<unsigned long long>(queue_refills),
                      packet_lane_slots ? 100.0 * static_cast<double>(packet_samples) / packet_lane_slots : 0.0);
        out += buf;
    }
    return out;
}

std::string RenderStats::paths() const {
    const uint64_t per_ray = rays - std::min(rays, packet_rays);
    char buf[512];
    std::snprintf(buf, sizeof buf,
                  "%llu rays: %llu in packets (%llu of them queued; %llu lane steps combined samples of several "
                  "volumes), %llu ray by ray (%llu subspaces with one volume composited directly, %llu through the "
                  "sample array, %llu skipped); %llu empty samples jumped",
                  static_cast<unsigned long long>(rays), static_cast<unsigned long long>(packet_rays),
                  static_cast<unsigned long long>(queue_rays), static_cast<unsigned long long>(packet_overlap_steps),
                  static_cast<unsigned long long>(per_ray), static_cast<unsigned long long>(single_volume_subspaces),
                  static_cast<unsigned long long>(subspaces - std::min(subspaces, single_volume_subspaces)),
                  static_cast<unsigned long long>(subspaces_skipped), static_cast<unsigned long long>(samples_jumped));
    return buf;
}

namespace {
// The slab test of intersect_index_space, inline for the per-pixel loop.
inline RayInterval slab_interval(const Vec3& o, const Vec3& d, const double lo[3], const double hi[3],
                                 double ds, double t_min, double t_max) {
    RayInterval iv;
    double t0 = t_min, t1 = t_max;
    for (int a = 0; a < 3; ++a) {
        if (d[a] == 0.0) {
            // Parallel to this pair of faces: inside the slab for every t, or never. Testing
            // explicitly keeps 0 * inf = NaN out of the slab test.
            if (o[a] < lo[a] || o[a] > hi[a]) return iv;
            continue;
        }
        double inv = 1.0 / d[a];
        double ta = (lo[a] - o[a]) * inv, tb = (hi[a] - o[a]) * inv;
        if (ta > tb) std::swap(ta, tb);
        t0 = std::max(t0, ta);
        t1 = std::min(t1, tb);
    }
    if (!(t1 > t0) || !std::isfinite(t0) || !std::isfinite(t1)) return iv;  // NaN-safe
    iv.t_in = t0;
    iv.t_out = t1;
    // Sample k owns [(k - 1/2) ds, (k + 1/2) ds): take every k whose segment meets (t0, t1).
    iv.k_begin = static_cast<int64_t>(std::floor(t0 / ds - 0.5)) + 1;
    iv.k_end = static_cast<int64_t>(std::ceil(t1 / ds + 0.5)) - 1;
    return iv;
}
}  // namespace

RayInterval intersect_index_space(Vec3 o, Vec3 d, const double lo[3], const double hi[3], double ds,
                                  double t_min, double t_max) {
    return slab_interval(o, d, lo, hi, ds, t_min, t_max);
}

RayInterval intersect_volume(const Mat4& world_to_index, const double lo[3], const double hi[3],
                             Vec3 origin, Vec3 dir, double ds, double t_min, double t_max) {
    return intersect_index_space(world_to_index.point(origin), world_to_index.vector(dir), lo, hi,
                                 ds, t_min, t_max);
}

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

namespace {
std::atomic<bool> g_simd{true};
}
void set_simd_enabled(bool on) { g_simd = on; }
bool simd_enabled() { return g_simd; }
namespace {
std::atomic<bool> g_skip{true};
}
void set_skipping_enabled(bool on) { g_skip = on; }
bool skipping_enabled() { return g_skip; }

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
    return g_simd ? composite_simd(s, n, acc, mode) : composite_scalar(s, n, acc, mode);
}

void sample_run(const VolumeSetup& v, const Run& r, Slots& s, OverlapMode m) {
    if (v.simd && g_simd)
        sample_run_simd(v, r, s, m);
    else
        sample_run_scalar(v, r, s, m);
}

}  // namespace kernel

namespace {

using kernel::kBrick;
using kernel::RayAcc;
using kernel::kTauMax;
using kernel::Lut;
using kernel::Run;
using kernel::Slots;
using kernel::VolumeSetup;

// Length of sample k's segment inside [t0, t1].
inline double segment_length(int64_t k, double ds, double t0, double t1) {
    double a = std::max(t0, (static_cast<double>(k) - 0.5) * ds);
    double b = std::min(t1, (static_cast<double>(k) + 0.5) * ds);
    return std::max(0.0, b - a);
}

// premultiplied: also the packets' premultiplied copy (Lut::pm), which only volumes without a
// mask read (a masked volume's packets classify from the entries and the mask).
Lut build_lut(const TransferFunction& tf, const Grid& g, double ds, int n, bool premultiplied) {
    Lut L;
    L.table = sample_tf_table(tf, g.rescale_slope, g.rescale_intercept, ds, n);
    const TfTable& t = L.table;
    L.n = t.n;
    // Padded by one entry of zeros: vector code may read a whole vector of pairs.
    L.e.assign(static_cast<size_t>(L.n + 1) * Lut::kStride, 0.0f);
    if (premultiplied) L.pm.assign(static_cast<size_t>(L.n + 1) * Lut::kPmStride, 0.0f);
    for (int i = 0; i < L.n; ++i) {
        float* e = &L.e[static_cast<size_t>(i) * Lut::kStride];
        e[0] = t.r[i], e[1] = t.g[i], e[2] = t.b[i];
        e[3] = t.alpha[i];
        e[4] = static_cast<float>(t.opacity[i]);
        e[5] = t.tau[i];
        if (!premultiplied) continue;
        float* q = &L.pm[static_cast<size_t>(i) * Lut::kPmStride];
        for (int c = 0; c < 3; ++c) q[c] = e[3] * e[c];
        q[3] = e[5];
    }
    if (L.n > 1) {
        L.scale = static_cast<float>(t.k);
        L.bias = static_cast<float>(t.k0 + 0.5);
    }
    return L;
}

void check_settings(const RenderSettings& st) { st.validate("render"); }

// The camera frame exactly as RayGenerator builds it.
struct Frame {
    Vec3 pos, fwd, right, up;
    double half_w, half_h;
    bool parallel;
};

Frame camera_frame(const Camera& cam, int w, int h) {
    Frame f;
    RayGenerator g(cam, w, h);
    // Recover the frame from rays through known points (keeps one definition of the camera).
    Ray c = g.ray(w * 0.5, h * 0.5), r = g.ray(w, h * 0.5), u = g.ray(w * 0.5, 0);
    f.parallel = cam.parallel;
    f.fwd = g.forward();
    if (cam.parallel) {
        f.pos = c.origin;
        f.right = r.origin - c.origin;  // already scaled by half_w
        f.up = u.origin - c.origin;
        f.half_w = f.half_h = 1;
    } else {
        f.pos = cam.position;
        // r.dir = normalize(fwd + right * half_w): right * half_w = r.dir / dot(r.dir, fwd) - fwd.
        f.right = r.dir / dot(r.dir, f.fwd) - f.fwd;
        f.up = u.dir / dot(u.dir, f.fwd) - f.fwd;
        f.half_w = f.half_h = 1;
    }
    return f;
}

// Tables are rebuilt only when their inputs change (a transfer-function edit, a new step):
// building one costs 4096 evaluations of the piecewise-linear functions and of log/exp, which
// would dominate the frame time of small or distant volumes.
// A cache key: the transfer function's (TransferFunction::cache_key) and the numbers a table
// built from it depends on.
std::string table_key(const std::string& tf_key, std::initializer_list<double> extra) {
    std::string key = tf_key;
    for (double x : extra) key.append(reinterpret_cast<const char*>(&x), sizeof x);
    return key;
}

std::shared_ptr<const Lut> cached_lut(const TransferFunction& tf, const std::string& tf_key, const Grid& g,
                                      double ds, int n, bool premultiplied) {
    const std::string key =
        table_key(tf_key, {ds, double(n), g.rescale_slope, g.rescale_intercept, premultiplied ? 1.0 : 0.0});
    static std::mutex mu;
    static std::map<std::string, std::shared_ptr<const Lut>> cache;
    {
        std::lock_guard<std::mutex> lock(mu);
        auto it = cache.find(key);
        if (it != cache.end()) return it->second;
    }
    auto L = std::make_shared<const Lut>(build_lut(tf, g, ds, n, premultiplied));
    std::lock_guard<std::mutex> lock(mu);
    if (cache.size() > 1024) cache.clear();
    cache.emplace(key, L);
    return L;
}

// Pre-integration tables likewise: n^2 segment integrals, rebuilt on a TF edit or a new step.
std::shared_ptr<const PreintegrationTable> cached_preintegration(const TransferFunction& tf,
                                                                 const std::string& tf_key, double ds, int n) {
    const std::string key = table_key(tf_key, {ds, double(n)});
    static std::mutex mu;
    static std::map<std::string, std::shared_ptr<const PreintegrationTable>> cache;
    {
        std::lock_guard<std::mutex> lock(mu);
        auto it = cache.find(key);
        if (it != cache.end()) return it->second;
    }
    auto t = std::make_shared<const PreintegrationTable>(build_preintegration_table(tf, ds, n));
    std::lock_guard<std::mutex> lock(mu);
    if (cache.size() > 64) cache.clear();
    cache[key] = t;
    return t;
}

// Per-brick scalar range and mask maximum of a volume's crop box (each brick's voxels plus
// the one-voxel border that trilinear samples inside it can reach). Depends only on the data,
// so it is computed once per (grid, mask, crop) and kept; the transfer function decides per
// render which bricks are visible.
struct BrickData {
    int bdims[3];
    std::vector<float> lo, hi;   // stored values
    std::vector<uint8_t> mmax;   // mask maximum (255 without a mask)
};

struct BrickKey {
    const void* grid;
    const void* mask;
    std::array<int, 3> lo, hi;
    bool operator<(const BrickKey& o) const {
        return std::tie(grid, mask, lo, hi) < std::tie(o.grid, o.mask, o.lo, o.hi);
    }
};

struct BrickEntry {
    std::weak_ptr<const std::vector<uint8_t>> grid_data, mask_data;  // detect reuse of addresses
    std::shared_ptr<const BrickData> data;
};

std::mutex g_brick_mutex;
std::map<BrickKey, BrickEntry> g_bricks;

template <typename T>
void brick_ranges(const Grid& g, const IndexBox& crop, const uint8_t* mask, BrickData& b) {
    const T* d = reinterpret_cast<const T*>(g.data->data());
    auto cs = crop.size();
    for (int a = 0; a < 3; ++a) b.bdims[a] = (cs[a] + kBrick - 1) / kBrick;
    size_t n = static_cast<size_t>(b.bdims[0]) * b.bdims[1] * b.bdims[2];
    b.lo.assign(n, INFINITY);
    b.hi.assign(n, -INFINITY);
    b.mmax.assign(n, mask ? 0 : 255);
    // Each voxel updates the bricks whose extended range [B*i - 1, B*(i+1)] ... holds it:
    // its own brick, and the previous one along an axis when it sits on that brick's border.
    for (int k = 0; k < cs[2]; ++k)
        for (int j = 0; j < cs[1]; ++j) {
            const T* row = d + g.index(crop.lo[0], crop.lo[1] + j, crop.lo[2] + k);
            const uint8_t* mrow = mask ? mask + (static_cast<size_t>(k) * cs[1] + j) * cs[0] : nullptr;
            int bk[2] = {k / kBrick, (k % kBrick == 0 && k > 0) ? k / kBrick - 1 : -1};
            int bj[2] = {j / kBrick, (j % kBrick == 0 && j > 0) ? j / kBrick - 1 : -1};
            for (int i = 0; i < cs[0]; ++i) {
                float v = static_cast<float>(row[i]);
                uint8_t m = mrow ? mrow[i] : 255;
                int bi[2] = {i / kBrick, (i % kBrick == 0 && i > 0) ? i / kBrick - 1 : -1};
                for (int z : bk) {
                    if (z < 0) continue;
                    for (int y : bj) {
                        if (y < 0) continue;
                        for (int x : bi) {
                            if (x < 0) continue;
                            size_t q = (static_cast<size_t>(z) * b.bdims[1] + y) * b.bdims[0] + x;
                            if (v == v) {
                                b.lo[q] = std::min(b.lo[q], v);
                                b.hi[q] = std::max(b.hi[q], v);
                            }
                            b.mmax[q] = std::max(b.mmax[q], m);
                        }
                    }
                }
            }
        }
}

std::shared_ptr<const BrickData> bricks_for(const RenderVolume& v) {
    BrickKey key{v.grid->data.get(), v.mask ? v.mask.get() : nullptr, v.crop.lo, v.crop.hi};
    {
        std::lock_guard<std::mutex> lock(g_brick_mutex);
        auto it = g_bricks.find(key);
        if (it != g_bricks.end() && !it->second.grid_data.expired() &&
            (!v.mask || !it->second.mask_data.expired()) &&
            it->second.grid_data.lock() == v.grid->data && (!v.mask || it->second.mask_data.lock() == v.mask))
            return it->second.data;
    }
    auto b = std::make_shared<BrickData>();
    const Grid& g = *v.grid;
    const uint8_t* m = v.mask ? v.mask->data() : nullptr;
    switch (g.type) {
        case ScalarType::UInt8: brick_ranges<uint8_t>(g, v.crop, m, *b); break;
        case ScalarType::Int8: brick_ranges<int8_t>(g, v.crop, m, *b); break;
        case ScalarType::UInt16: brick_ranges<uint16_t>(g, v.crop, m, *b); break;
        case ScalarType::Int16: brick_ranges<int16_t>(g, v.crop, m, *b); break;
        case ScalarType::UInt32: brick_ranges<uint32_t>(g, v.crop, m, *b); break;
        case ScalarType::Int32: brick_ranges<int32_t>(g, v.crop, m, *b); break;
        case ScalarType::Float32: brick_ranges<float>(g, v.crop, m, *b); break;
        case ScalarType::Float64: brick_ranges<double>(g, v.crop, m, *b); break;
    }
    std::lock_guard<std::mutex> lock(g_brick_mutex);
    if (g_bricks.size() > 512) g_bricks.clear();  // a bound, not an LRU: scenes rarely change
    BrickEntry e;
    e.grid_data = v.grid->data;
    if (v.mask) e.mask_data = v.mask;
    e.data = b;
    g_bricks[key] = e;
    return b;
}

// Which bricks can show anything under the volume's transfer function.
// Visibility depends on the bricks and the transfer function only, so it is kept per (bricks,
// TF) and recomputed when the TF is edited, not every frame.
struct VisEntry {
    std::shared_ptr<const BrickData> bricks;  // keeps the address from being reused
    std::shared_ptr<const std::vector<uint8_t>> visible;
    size_t count = 0;
};

void brick_visibility(const RenderVolume& v, const std::string& tf_key, VolumeSetup& s) {
    auto b = bricks_for(v);
    for (int a = 0; a < 3; ++a) {
        s.bdims[a] = b->bdims[a];
        s.crop_lo[a] = v.crop.lo[a];
    }
    const Grid& g = *v.grid;
    static std::mutex mu;
    static std::map<std::pair<const BrickData*, std::string>, VisEntry> cache;
    auto key = std::make_pair(b.get(), table_key(tf_key, {g.rescale_slope, g.rescale_intercept}));
    size_t visible = 0;
    bool found = false;
    {
        std::lock_guard<std::mutex> lock(mu);
        auto it = cache.find(key);
        if (it != cache.end()) {
            s.brick_visible = it->second.visible;  // shared, not copied
            visible = it->second.count;
            found = true;
        }
    }
    if (!found) {
        auto vis = std::make_shared<std::vector<uint8_t>>(b->lo.size(), 0);
        for (size_t q = 0; q < b->lo.size(); ++q) {
            if (b->mmax[q] == 0 || !(b->lo[q] <= b->hi[q])) continue;
            double x0 = b->lo[q] * g.rescale_slope + g.rescale_intercept;
            double x1 = b->hi[q] * g.rescale_slope + g.rescale_intercept;
            if (x0 > x1) std::swap(x0, x1);
            if (v.tf.max_opacity(x0, x1) > 0) {
                (*vis)[q] = 1;
                ++visible;
            }
        }
        std::lock_guard<std::mutex> lock(mu);
        if (cache.size() > 256) cache.clear();
        s.brick_visible = vis;
        cache[key] = VisEntry{b, s.brick_visible, visible};
    }
    // Skipping pays only where a good part of the box is empty.
    s.skip = kernel::skipping_enabled() && visible < 0.85 * static_cast<double>(b->lo.size());
}

// A volume's set-up but for the camera (aim): its index box, voxels, mask, tables and bricks.
VolumeSetup volume_setup(const RenderVolume& v, const RenderSettings& st) {
    const Grid& g = *v.grid;
    if (g.data->size() < g.bytes())
        fail("render: volume \"" + v.name + "\": voxel buffer smaller than its grid");
    VolumeSetup s;
    bool ok = true;
    s.world_to_index = inverse(v.index_to_world(), &ok);
    if (!ok) fail("render: volume \"" + v.name + "\" has a singular transform");
    v.index_bounds(s.lo, s.hi);
    for (int a = 0; a < 3; ++a) {
        s.flo[a] = static_cast<float>(s.lo[a]);
        s.fhi[a] = static_cast<float>(s.hi[a]);
        s.dims[a] = g.dims[a];
    }
    s.voxels = g.data->data();
    s.type = g.type;
    s.sy = g.dims[0];
    s.sz = static_cast<int64_t>(g.dims[0]) * g.dims[1];
    s.total_bytes = g.bytes();
    if (v.mask) {
        auto cs = v.crop.size();
        if (v.mask->size() != v.crop.voxel_count())
            fail("render: mask of volume \"" + v.name + "\" does not match its crop box");
        s.mask = v.mask->data();
        for (int a = 0; a < 3; ++a) {
            s.mdims[a] = cs[a];
            s.mlo[a] = static_cast<float>(v.crop.lo[a]);
        }
        s.msy = cs[0];
        s.msz = static_cast<int64_t>(cs[0]) * cs[1];
        s.mask_bytes = v.mask->size();
    }
    const std::string tf_key = v.tf.cache_key();
    s.lut = cached_lut(v.tf, tf_key, g, st.sample_distance, st.lut_size, !v.mask);
    s.lut_top = static_cast<float>(s.lut->n - 1);
    s.vgrid = kernel::simd_grid(s.dims, s.sy, s.sz);
    if (s.mask) s.mgrid = kernel::simd_grid(s.mdims, s.msy, s.msz);
    if (v.preintegrated || st.integrator == Integrator::Preintegrated) {
        s.seg = 2;
        s.pre = cached_preintegration(v.tf, tf_key, st.sample_distance, st.preintegration_size);
    } else if (st.integrator == Integrator::Trapezoid) {
        s.seg = 1;
    }
    s.tf = &v.tf;
    s.slope = static_cast<float>(g.rescale_slope);
    s.intercept = static_cast<float>(g.rescale_intercept);
    s.ds = static_cast<float>(st.sample_distance);
    s.inv_unit = static_cast<float>(1.0 / v.tf.unit_distance);
    s.linear = v.interpolation == Interpolation::Linear;
    // The vector path: linear interpolation of 8/16-bit or float voxels, offsets in int32,
    // and (except 8-bit, which guards its reads) x pairs that stay inside each row.
    bool type_ok = g.type == ScalarType::UInt8 || g.type == ScalarType::Int16 ||
                   g.type == ScalarType::UInt16 || g.type == ScalarType::Float32;
    brick_visibility(v, tf_key, s);
    // Nearest interpolation on the vector path too, but for pre-integration (its vector
    // classification interpolates).
    s.simd = (s.linear || s.seg == 0) && type_ok && s.total_bytes < (size_t{1} << 30) &&
             (g.type == ScalarType::UInt8 ? s.total_bytes >= 4 : g.dims[0] >= 2) &&
             (!s.mask || s.mask_bytes >= 4) &&
             (s.seg == 0 || (s.seg == 2 && s.pre->n >= 2 && s.pre->prefix_cells > 0));
    return s;
}

// The camera's rays in the index space of a volume (world_to_index W).
void aim(kernel::VolumeRays& s, const Mat4& W, const Frame& fr) {
    if (fr.parallel) {
        s.o0 = W.point(fr.pos);
        s.oR = W.vector(fr.right);
        s.oU = W.vector(fr.up);
        s.dF = W.vector(fr.fwd);
        s.dR = s.dU = {0, 0, 0};
    } else {
        s.o0 = W.point(fr.pos);
        s.oR = s.oU = {0, 0, 0};
        s.dF = W.vector(fr.fwd);
        s.dR = W.vector(fr.right);
        s.dU = W.vector(fr.up);
    }
}

// What volume_setup() read of a volume and the settings: a viewer's frames (FrameBuffer) keep
// the set-up of a volume that did not change from the frame before, and only aim it. Building
// it again took about a microsecond per volume (the tables' and bricks' cache lookups by key,
// the matrix inverse).
struct KeptSetup {
    // Held, so that no other grid or mask can come to their addresses while kept.
    std::shared_ptr<const Grid> grid;
    const void* voxels = nullptr;
    std::shared_ptr<const std::vector<uint8_t>> mask;
    size_t mask_size = 0;
    IndexBox crop;
    Mat4 transform;
    TransferFunction tf;
    Interpolation interpolation = Interpolation::Linear;
    bool preintegrated = false, skipping = true;
    double sample_distance = 0;
    int lut_size = 0, preintegration_size = 0;
    Integrator integrator = Integrator::Exponential;

    template <typename T>
    static bool same_points(const std::vector<T>& a, const std::vector<T>& b) {
        return a.size() == b.size() && (a.empty() || std::memcmp(a.data(), b.data(), a.size() * sizeof(T)) == 0);
    }
    // (A grid is immutable; its voxels and a mask are compared by address, as the tables'
    // and bricks' caches do.)
    bool matches(const RenderVolume& v, const RenderSettings& st) const {
        return grid == v.grid && voxels == v.grid->data.get() && mask == v.mask &&
               (!v.mask || mask_size == v.mask->size()) && std::memcmp(&crop, &v.crop, sizeof crop) == 0 &&
               std::memcmp(&transform, &v.transform, sizeof transform) == 0 && tf.unit_distance == v.tf.unit_distance &&
               same_points(tf.color, v.tf.color) && same_points(tf.opacity, v.tf.opacity) &&
               interpolation == v.interpolation && preintegrated == v.preintegrated &&
               skipping == kernel::skipping_enabled() && sample_distance == st.sample_distance &&
               lut_size == st.lut_size && preintegration_size == st.preintegration_size && integrator == st.integrator;
    }
    void keep(const RenderVolume& v, const RenderSettings& st) {
        grid = v.grid;
        voxels = v.grid->data.get();
        mask = v.mask;
        mask_size = v.mask ? v.mask->size() : 0;
        crop = v.crop;
        transform = v.transform;
        tf = v.tf;
        interpolation = v.interpolation;
        preintegrated = v.preintegrated;
        skipping = kernel::skipping_enabled();
        sample_distance = st.sample_distance;
        lut_size = st.lut_size;
        preintegration_size = st.preintegration_size;
        integrator = st.integrator;
    }
};

// The frame's volumes (those with a crop box), set up into `out`. With `kept` (a viewer's
// FrameBuffer), out holds the frame before's set-ups: those of volumes that did not change
// stay as they are. (Written anew, even in place, the set-ups' cache lines, which the other
// threads read in the frame before, were taken back from their cores one by one: two to three
// microseconds of a small frame. The camera's part, VolumeRays, is each thread's.)
void setup_volumes(const std::vector<RenderVolume>& volumes, const RenderSettings& st,
                   std::vector<VolumeSetup>& out, std::vector<KeptSetup>* kept) {
    size_t n = 0;
    for (const RenderVolume& v : volumes) {
        if (!v.grid || !v.grid->data) fail("render: volume \"" + v.name + "\" has no voxels");
        n += !v.crop.empty();
    }
    if (!kept || kept->size() != n || out.size() != n) {
        out.clear();
        out.resize(n);
        if (kept) kept->assign(n, KeptSetup{});
    }
    size_t j = 0;
    for (const RenderVolume& v : volumes) {
        if (v.crop.empty()) continue;
        if (!kept || !(*kept)[j].matches(v, st)) {
            out[j] = volume_setup(v, st);
            if (kept) (*kept)[j].keep(v, st);
        }
        if (out[j].tf != &v.tf) out[j].tf = &v.tf;
        ++j;
    }
}

struct Active {
    const VolumeSetup* v;
    RayInterval iv;     // the volume's whole interval (its ends carry the partial lengths)
    int64_t b0, b1;     // the samples of this piece: all of iv, or a stretch through visible bricks
    Vec3 p0;    // index position of sample iv.k_begin
    Vec3 step;  // index step per sample
    float len_b, len_e;
};

// A ray's pixel from its accumulator: premultiplied colour, opacity 1 - exp(-tau), clamped
// to [0, 1], colour never above opacity.
void write_pixel(const kernel::RayAcc& acc, float opacity, float out[4]) {
    out[0] = acc.r;
    out[1] = acc.g;
    out[2] = acc.b;
    out[3] = opacity;
    for (int c = 0; c < 4; ++c) out[c] = std::clamp(out[c], 0.0f, 1.0f);
    for (int c = 0; c < 3; ++c) out[c] = std::min(out[c], out[3]);
}
void write_pixel(const kernel::RayAcc& acc, float out[4]) {
    write_pixel(acc, static_cast<float>(-std::expm1(-acc.tau)), out);
}

// A thread's tracer, alone on its cache lines (each writes its statistics and packet state
// per ray: sharing a line with the other thread's cost 5-10% of a small frame on two threads).
// Kept between frames in the FrameBuffer (begin_frame starts one), so that its vectors keep
// their capacity and stay in memory that its thread allocated: when a frame's tracers were
// new ones, their vectors grew again in every frame, and the caller's thread freed what the
// worker's had allocated (glibc's free into another thread's arena).
struct alignas(128) Tracer {
    // The frame's volumes and settings (begin_frame).
    const std::vector<VolumeSetup>* vs_ = nullptr;
    const RenderSettings* st_ = nullptr;
    Slots slots{1};
    // A thread's scratch vectors are LineVectors (image.h): on cache lines of their own.
    LineVector<Active> act;
    RenderStats stats;

    double tau_stop = INFINITY;  // -ln(1 - termination): a ray stops at this optical depth

    // The camera's rays in each volume (begin_frame).
    LineVector<kernel::VolumeRays> rays;

    // Starts a frame: its volumes, settings and camera, statistics from zero; the buffers are
    // kept. Called on the tracer's own thread (its lines stay in its core's cache).
    void begin_frame(const std::vector<VolumeSetup>& v, const RenderSettings& s, const Frame& fr) {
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

    // nx, ny: the pixel's normalised coordinates (RayGenerator's), t_max: depth limit.
    // cand: the volumes (indices into vs) whose projected rectangle covers this pixel's tile.
    // out holds 0 (what a pixel without a ray shows).
    void trace(double nx, double ny, double t_max, float out[4], const std::vector<int>& cand) {
        if (collect(nx, ny, t_max, cand)) march(out);
    }

    // The ray's pieces in act: each candidate volume's sample range on the ray, cut to the
    // stretches through visible bricks. False when the ray meets no volume.
    bool collect(double nx, double ny, double t_max, const std::vector<int>& cand) {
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

    // Volume v's interval iv on the ray o + t d (index space) as a piece in act, or, for a
    // volume that skips bricks, the pieces through its visible bricks. len_b, len_e: the
    // partial segment lengths of its first and last sample.
    void add_piece(const VolumeSetup& v, const RayInterval& iv, const Vec3& o, const Vec3& d, double len_b,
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

    // Marches the ray through the pieces in act (the per-ray path: smart selector, subspace
    // sample array where volumes overlap, or the adaptive integrator).
    void march(float out[4]) {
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

    // ---- The adaptive integrator ------------------------------------------------------------
    // The ray's pieces (volume intervals, cut to the stretches through visible bricks) are
    // merged into stretches with a fixed set of active volumes; empty stretches are jumped
    // over. Inside a stretch the extinction of all active volumes (mixed by extinction) is
    // integrated with steps h that are controlled by the error: each step compares the
    // trapezoid rule over the whole step with the two half steps (the midpoint sample is the
    // one new point, the end is shared with the next step), each piece composited with its
    // exact exponential attenuation, so stiff media stay in [0, 1]. The error of a step,
    // weighted by the transmittance in front of it, must stay below tolerance * h / L (L the
    // ray's length inside volumes): the image error stays below the tolerance. A step also
    // fails when the transfer function reaches a higher opacity over the scalars between its
    // samples than the samples show (a thin opaque layer the step could jump over), and it
    // never exceeds one voxel along the ray, so no layer the data can hold is stepped over.
    struct AdVol {
        const Active* a;
        double k_base;   // index position = p0 + step * (t / ds - k_base)
        float s0 = 0;    // scalar at the current step's front
        float m0 = 1;
        double sig0 = 0, c0[3] = {0, 0, 0};
    };
    LineVector<AdVol> on;
    struct Pt {
        float s = 0, m = 1;
        double sig = 0, c[3] = {0, 0, 0};
    };
    LineVector<Pt> pm, p1;  // the mid and end points of the current step, per active volume

    void ad_eval(const AdVol& w, double t, float* sval, float* mval, double* sig, double c[3]) const {
        const VolumeSetup& v = *w.a->v;
        const double q = t / st_->sample_distance - w.k_base;
        const float x = static_cast<float>(w.a->p0[0] + q * w.a->step[0]);
        const float y = static_cast<float>(w.a->p0[1] + q * w.a->step[1]);
        const float z = static_cast<float>(w.a->p0[2] + q * w.a->step[2]);
        float val = kernel::sample_scalar(v, x, y, z);
        float m = v.mask ? kernel::sample_mask(v, x, y, z) : 1.0f;
        *sval = val;
        *mval = m;
        *sig = 0;
        c[0] = c[1] = c[2] = 0;
        if (val != val || !(m > 0.0f)) return;
        // The table interpolated linearly (exact for the piecewise-linear TF between its
        // points): a nearest entry would be a staircase whose steps the error control sees.
        const Lut& L = *v.lut;
        const double li = std::clamp(static_cast<double>(val) * L.scale + L.bias - 0.5, 0.0, L.n - 1.0);
        const int i0 = static_cast<int>(li), i1 = std::min(i0 + 1, L.n - 1);
        const double f = li - i0;
        auto lerp = [&](float p, float q) { return p + f * (static_cast<double>(q) - p); };
        const double a = lerp(L.opacity(i0), L.opacity(i1)) * std::min(m, 1.0f);
        const double sig_cap = kTauMax / st_->sample_distance;
        *sig = a >= 1.0 ? sig_cap : std::min(sig_cap, -std::log1p(-a) * v.inv_unit);
        c[0] = lerp(L.r(i0), L.r(i1)), c[1] = lerp(L.g(i0), L.g(i1)), c[2] = lerp(L.b(i0), L.b(i1));
    }

    // How much more extinction the volume's TF reaches at its points strictly between the
    // scalars lo and hi (stored units) than at lo, mid and hi themselves: a peak of the TF that
    // the step's three samples fall around. 0 when there is none.
    static double hidden_peak(const VolumeSetup& v, float lo, float mid, float hi, float m) {
        if (!(lo == lo) || !(hi == hi) || !(mid == mid)) return 0;
        double a = lo * v.slope + v.intercept, b = hi * v.slope + v.intercept;
        if (a > b) std::swap(a, b);
        double inside = -1;
        for (const auto& p : v.tf->opacity)
            if (p.x > a && p.x < b) inside = std::max(inside, p.a);
        if (inside < 0) return 0;
        double seen = std::max({v.tf->opacity_at(a), v.tf->opacity_at(b),
                                v.tf->opacity_at(mid * v.slope + v.intercept)});
        if (!(inside > seen)) return 0;
        auto sigma = [&](double o) {
            o = std::clamp(o, 0.0, 1.0) * std::min(m, 1.0f);
            return o >= 1.0 ? static_cast<double>(kTauMax) : -std::log1p(-o) * v.inv_unit;
        };
        return sigma(inside) - sigma(seen);
    }

    void trace_adaptive(float out[4]) {
        const double ds = st_->sample_distance;
        const double tol = std::max(1e-9, st_->tolerance);
        kernel::RayAcc acc;
        acc.tau_stop = tau_stop;
        // Stretches: the sorted ends of every piece.
        std::vector<double> ends;
        std::vector<std::pair<double, double>> span(act.size());
        for (size_t i = 0; i < act.size(); ++i) {
            const Active& a = act[i];
            double ta = std::max(a.iv.t_in, (static_cast<double>(a.b0) - 0.5) * ds);
            double tb = std::min(a.iv.t_out, (static_cast<double>(a.b1) + 0.5) * ds);
            span[i] = {ta, tb};
            if (tb > ta) ends.push_back(ta), ends.push_back(tb);
        }
        std::sort(ends.begin(), ends.end());
        ends.erase(std::unique(ends.begin(), ends.end()), ends.end());
        double total = 0;
        for (size_t e = 0; e + 1 < ends.size(); ++e) {
            double mid = 0.5 * (ends[e] + ends[e + 1]);
            for (size_t i = 0; i < act.size(); ++i)
                if (span[i].first <= mid && span[i].second >= mid) {
                    total += ends[e + 1] - ends[e];
                    break;
                }
        }
        double h = ds;
        bool done = false;
        for (size_t e = 0; e + 1 < ends.size() && !done; ++e) {
            const double a0 = ends[e], b0 = ends[e + 1];
            const double mid = 0.5 * (a0 + b0);
            on.clear();
            double h_cap = INFINITY;
            for (size_t i = 0; i < act.size(); ++i) {
                if (!(span[i].first <= mid && span[i].second >= mid)) continue;
                AdVol w;
                w.a = &act[i];
                w.k_base = static_cast<double>(act[i].iv.k_begin);
                on.push_back(w);
                const Vec3& sp = act[i].step;
                double idx_per_world = std::sqrt(dot(sp, sp)) / ds;
                if (idx_per_world > 0) h_cap = std::min(h_cap, 1.0 / idx_per_world);  // one voxel
            }
            if (on.empty()) continue;  // empty stretch: jumped over
            const double h_min = std::min(ds, h_cap) / 256.0;
            // At most half a voxel (what the fixed step takes by default) and 4 steps; below a
            // tolerance of 1e-2 the cap shrinks with its square root (down to 1/16 voxel): a
            // layer thinner than the step that none of its samples touch is invisible to any
            // error estimate, and the cap is what bounds how thin a layer can be missed.
            const double shrink = std::clamp(std::sqrt(tol / 1e-2), 0.125, 1.0);
            h_cap = std::min(0.5 * shrink * h_cap, 4.0 * ds);
            // Where a rejected step saw extinction ahead: the smaller steps that follow do not
            // grow past it before they have sampled it, so a thin layer one step saw is not
            // stepped over by the next.
            double seen = -INFINITY;
            double t = a0;
            for (auto& w : on) ad_eval(w, t, &w.s0, &w.m0, &w.sig0, w.c0);
            stats.samples += on.size();
            while (t < b0 && !done) {
                h = std::clamp(h, h_min, h_cap);
                bool last = b0 - t < 1.5 * h_min || t + h >= b0;
                if (last) h = b0 - t;
                if (seen > t + 1.5 * h_min && t + h > seen) {
                    h = seen - t;
                    last = false;
                }
                const double tm = t + 0.5 * h, t1 = last ? b0 : t + h;
                // Mixture at the three points: extinction and sigma-weighted colour sums.
                double S[3] = {0, 0, 0}, N[3][3] = {{0, 0, 0}, {0, 0, 0}, {0, 0, 0}};
                double miss = 0;
                const size_t nv = on.size();
                pm.resize(nv);
                p1.resize(nv);
                for (size_t i = 0; i < nv; ++i) {
                    AdVol& w = on[i];
                    ad_eval(w, tm, &pm[i].s, &pm[i].m, &pm[i].sig, pm[i].c);
                    ad_eval(w, t1, &p1[i].s, &p1[i].m, &p1[i].sig, p1[i].c);
                    const double sg[3] = {w.sig0, pm[i].sig, p1[i].sig};
                    const double* cc[3] = {w.c0, pm[i].c, p1[i].c};
                    for (int k = 0; k < 3; ++k) {
                        S[k] += sg[k];
                        for (int ch = 0; ch < 3; ++ch) N[k][ch] += sg[k] * cc[k][ch];
                    }
                    float lo = std::min({w.s0, pm[i].s, p1[i].s}), hi = std::max({w.s0, pm[i].s, p1[i].s});
                    float mm = std::max({w.m0, pm[i].m, p1[i].m});
                    miss += std::min<double>(kTauMax, hidden_peak(*w.a->v, lo, pm[i].s, hi, mm)) * h;
                }
                stats.samples += 2 * nv;
                auto piece = [&](int k0, int k1, double len, double C[3]) {
                    double tau = std::min<double>(kTauMax, 0.5 * (S[k0] + S[k1]) * len);
                    double a = -std::expm1(-tau), den = S[k0] + S[k1];
                    for (int ch = 0; ch < 3; ++ch)
                        C[ch] = den > 0 ? a * (N[k0][ch] + N[k1][ch]) / den : 0.0;
                    return tau;
                };
                double CF[3], Ca[3], Cb[3];
                const double tF = piece(0, 2, h, CF);
                const double ta = piece(0, 1, 0.5 * h, Ca);
                const double tb = piece(1, 2, 0.5 * h, Cb);
                const double Ta = std::exp(-ta);
                double CH[3];
                for (int ch = 0; ch < 3; ++ch) CH[ch] = Ca[ch] + Ta * Cb[ch];
                const double T = std::exp(-acc.tau);
                double err = std::abs(std::exp(-tF) - std::exp(-(ta + tb)));
                for (int ch = 0; ch < 3; ++ch) err = std::max(err, std::abs(CF[ch] - CH[ch]));
                // The half steps' own error is about a third of their difference to the whole
                // step (trapezoid: local error ~ h^3, halves 4x smaller than the whole).
                err = T * (err / 3.0 + std::min(1.0, miss));
                const double budget = tol * h / std::max(total, 1e-300);
                // At the smallest step (the last one of a stretch may be up to 1.5x it) the step
                // is taken whatever the estimate says.
                if (err <= budget || h <= 1.5 * h_min) {
                    acc.r += static_cast<float>(T * CH[0]);
                    acc.g += static_cast<float>(T * CH[1]);
                    acc.b += static_cast<float>(T * CH[2]);
                    acc.tau += ta + tb;
                    t = t1;
                    for (size_t i = 0; i < nv; ++i) {
                        AdVol& w = on[i];
                        w.s0 = p1[i].s, w.m0 = p1[i].m, w.sig0 = p1[i].sig;
                        std::copy(p1[i].c, p1[i].c + 3, w.c0);
                    }
                    if (acc.tau >= acc.tau_stop) {
                        done = true;
                        ++stats.terminated;
                    }
                    // Trapezoid local error ~ h^3 against a budget ~ h: grow as (budget/err)^(1/2).
                    double f = err > 0 ? 0.9 * std::sqrt(budget / err) : 2.0;
                    h *= std::clamp(f, 0.5, 2.0);
                } else {
                    if (S[1] > 0 || S[2] > 0) seen = S[1] > 0 ? tm : t1;
                    double f = 0.9 * std::sqrt(budget / err);
                    h *= std::clamp(f, 0.125, 0.5);
                }
            }
        }
        write_pixel(acc, out);
    }

    // Walks the ray through the volume's bricks (a 3D DDA in brick units) and adds one piece
    // per stretch of visible bricks, as sample ranges. False when no brick on the ray is visible.
    bool add_visible_pieces(const Active& a, Vec3 o, Vec3 d, double ds) {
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

    // The run of volume a's samples ka..kb, written into slots from s0 on.
    static Run make_run(const Active& a, int64_t ka, int64_t kb, int64_t s0) {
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

    // ---- Packets of rays ----------------------------------------------------------------------
    kernel::Packet packet;
    float* lane_out[kernel::kMaxPacket] = {};
    // The packet's sample range (32-bit lane indices); empty while it has no lane.
    int64_t packet_lo = std::numeric_limits<int64_t>::max(), packet_hi = std::numeric_limits<int64_t>::min();

    // Adds the ray whose pieces are in act to the packet as its next lane (its pixel: out):
    // the lane's volumes and its stretches (the pieces' ends sorted; between two ends, the
    // set of pieces present). False when the ray takes the per-ray path instead: its samples
    // lie too far from the packet's for 32-bit lane indices, or the packet would hold more
    // than kMaxPacketVolumes volumes.
    LineVector<int64_t> ends;
    bool add_lane(float out[4]) {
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

    // The packet's index of piece a's volume (added when new), and the volume's ray on lane l
    // (once: pieces of one volume share its ray).
    int add_lane_volume(const Active& a, int l) {
        int vol = packet_volume(a.v);
        if (vol < 0) vol = add_packet_volume(a.v);
        if (packet.lane_vols[l] & (uint32_t{1} << vol)) return vol;
        float p[3], step[3];
        for (int c = 0; c < 3; ++c) p[c] = static_cast<float>(a.p0[c]), step[c] = static_cast<float>(a.step[c]);
        packet.set_lane_volume(vol, l, a.iv.k_begin, a.iv.k_end, a.len_b, a.len_e, p, step);
        return vol;
    }

    // Index of volume v in the packet, or -1: looked up by v's place in vs (a search of the
    // packet's volumes per lane was a tenth of this loop's time at two cubes 50% overlapping).
    LineVector<int> in_packet;  // per volume of vs: its index in the packet, or -1
    int packet_volume(const VolumeSetup* v) const { return in_packet[static_cast<size_t>(v - vs_->data())]; }
    int add_packet_volume(const VolumeSetup* v) {
        const int j = packet.add_volume(v);
        in_packet[static_cast<size_t>(v - vs_->data())] = j;
        return j;
    }

    // Whether the packet can take a lane with its samples in [lo, hi] (the packet's range
    // included) and nvols volumes in all: 32-bit lane indices, a 32-bit set of volumes. When
    // it can, the packet's range becomes [lo, hi] (and with its first lane, its sample origin:
    // every index of a packet that fits lies in [0, 2 kPacketSpan) from there).
    bool fits(int64_t lo, int64_t hi, size_t nvols) {
        if (hi - lo >= kernel::kPacketSpan || nvols > static_cast<size_t>(kernel::kMaxPacketVolumes)) return false;
        if (packet.lanes == 0) packet.base = lo - kernel::kPacketSpan;
        packet_lo = lo;
        packet_hi = hi;
        return true;
    }

    // Traces the packet's lanes and writes their pixels and statistics.
    void finish_packet() {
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

    // The packet path's block of pixels: their rays (block.n of them, pixels block_out) are
    // tested against each candidate volume's box a vector of rays at a time, then each ray
    // with a volume on it becomes a lane of the packet (or, when it does not fit one, is
    // marched on its own). A full packet is traced; the caller traces the last one of a tile
    // (finish_packet).
    kernel::RayBlock block;
    float* block_out[kernel::kMaxPacket] = {};
    LineVector<kernel::BoxRays> boxes;
    void trace_block(const std::vector<int>& cand) {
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

    // Lane l of the block straight from the box tests when its ray meets one or two volumes,
    // none with skipping bricks (most rays): add_lane's stretches without the pieces in act.
    // False when it takes the general way (more volumes, bricks, or not fitting the packet);
    // true when it is done (added as a lane, or meeting no volume).
    bool simple_lane(const std::vector<int>& cand, int l) {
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

    // ---- The queue of one volume's rays (kernel.h, RayQueue) --------------------------------------
    kernel::RayQueue queue;
    float* queue_out[kernel::RayQueue::kCap] = {};
    int64_t queue_lo = 0, queue_hi = 0;  // the queue's sample range (32-bit indices)

    // Lane l of the block, whose ray meets volume v alone (box B), into the queue; the queue is
    // traced first when it is full or holds another volume's rays, or when the ray's samples
    // lie too far from its others for 32-bit indices.
    void queue_lane(const VolumeSetup* v, const kernel::BoxRays& B, int l) {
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

    // Traces the queue's rays and writes their pixels and statistics.
    void flush_queue() {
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

    // The stretches of a lane with one or two pieces (samples kb[i]..ke[i] of the volumes in
    // bits[i], kb[0] <= kb[1]), and the lane closed with its pixel out.
    void end_lane(int nh, const int64_t kb[2], const int64_t ke[2], const uint32_t bits[2], float* out) {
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

    // |fwd + nx right' + ny up'| in world space (right' and up' carry half_w and half_h).
    double worldlen(double nx, double ny) const {
        return std::sqrt(1.0 + nx * nx * block.rr + ny * ny * block.uu);
    }

};

int thread_count(int requested) {
    if (requested > 0) return requested;
    // Asked once: glibc reads /sys/devices/system/cpu/online on every call (an open, a read
    // and a close: microseconds of a frame that may take a hundred).
    static const unsigned h = std::thread::hardware_concurrency();
    return h ? static_cast<int>(h) : 1;
}

// Worker threads kept between frames: starting and joining threads for every frame cost
// about 0.1 ms of system time, a quarter of a small frame. One frame at a time uses them (a
// render that finds them busy, from another thread, starts its own).
// A worker that finished waits a short while (kSpin) spinning before it sleeps, and the
// caller spins for its workers' last items the same way: on this virtual machine a wake-up
// through the kernel took tens of microseconds, a tenth of a small frame, each way. Frames
// that follow each other (a camera moving) so find the workers awake; a worker idle longer
// sleeps as before.
// A process forked from one with workers has none of them (fork copies one thread): the pool
// then starts no job. Marked by a fork handler, not by comparing getpid() at every frame: on
// this virtual machine a system call took 1.2 us, a hundredth of a small frame.
std::atomic<bool> g_forked{false};

class WorkerPool {
public:
    WorkerPool() { pthread_atfork(nullptr, nullptr, [] { g_forked.store(true); }); }  // (one pool)
    ~WorkerPool() {
        if (g_forked.load()) {  // a forked child: the workers are its parent's
            for (auto& t : threads_) t.detach();
            return;
        }
        {
            std::lock_guard<std::mutex> lock(m_);
            stop_ = true;
            generation_.fetch_add(1, std::memory_order_release);
        }
        wake_.notify_all();
        for (auto& t : threads_) t.join();
    }
    // Runs job(0) here and job(1) .. job(n - 1) on the workers; false (nothing run) when the
    // pool is in use.
    bool run(int n, const std::function<void(int)>& job) {
        std::unique_lock<std::mutex> busy(busy_, std::try_to_lock);
        if (!busy.owns_lock() || g_forked.load(std::memory_order_relaxed)) return false;
        {
            std::lock_guard<std::mutex> lock(m_);
            while (static_cast<int>(threads_.size()) < n - 1) {
                const int id = static_cast<int>(threads_.size()) + 1;
                threads_.emplace_back([this, id] { loop(id); });
            }
            job_ = &job;
            workers_ = n - 1;
            remaining_.store(n - 1, std::memory_order_relaxed);
            generation_.fetch_add(1, std::memory_order_release);
        }
        wake_.notify_all();
        job(0);
        if (!spin([&] { return remaining_.load(std::memory_order_acquire) == 0; })) {
            std::unique_lock<std::mutex> lock(m_);
            done_.wait(lock, [&] { return remaining_.load(std::memory_order_acquire) == 0; });
        }
        job_ = nullptr;
        return true;
    }

private:
    static constexpr std::chrono::microseconds kSpin{200};
    // Polls ready() for up to kSpin; true once it holds.
    template <typename Ready>
    static bool spin(Ready&& ready) {
        const auto until = std::chrono::steady_clock::now() + kSpin;
        for (int i = 0;; ++i) {
            if (ready()) return true;
#if defined(__x86_64__) || defined(__i386__)
            __builtin_ia32_pause();
#endif
            if ((i & 63) == 63 && std::chrono::steady_clock::now() > until) return false;
        }
    }
    void loop(int id) {
        uint64_t seen = 0;
        for (;;) {
            auto fresh = [&] { return generation_.load(std::memory_order_acquire) != seen; };
            if (!spin(fresh)) {
                std::unique_lock<std::mutex> lock(m_);
                wake_.wait(lock, fresh);
            }
            seen = generation_.load(std::memory_order_acquire);
            if (stop_) return;
            if (id > workers_) continue;
            (*job_)(id);
            if (remaining_.fetch_sub(1, std::memory_order_acq_rel) == 1) {
                std::lock_guard<std::mutex> lock(m_);
                done_.notify_one();
            }
        }
    }
    std::mutex busy_, m_;
    std::condition_variable wake_, done_;
    std::vector<std::thread> threads_;
    // Written by run() before generation_ moves on (release), read by the workers after
    // they see it move (acquire).
    const std::function<void(int)>* job_ = nullptr;
    int workers_ = 0;
    bool stop_ = false;
    std::atomic<int> remaining_{0};
    std::atomic<uint64_t> generation_{0};
};

WorkerPool& worker_pool() {
    static WorkerPool pool;
    return pool;
}

// A share of the items 0 .. count-1: [front, back), both in one word so that its owner taking
// from the front and another thread taking from the back never take the same item.
struct alignas(64) ItemRange {
    std::atomic<uint64_t> fb{0};
    static uint64_t pack(uint32_t f, uint32_t b) { return uint64_t{b} << 32 | f; }
    // The front item (front true) or the back one; -1 when the range is empty.
    int take(bool front) {
        uint64_t v = fb.load(std::memory_order_relaxed);
        for (;;) {
            const uint32_t f = static_cast<uint32_t>(v), b = static_cast<uint32_t>(v >> 32);
            if (f >= b) return -1;
            const uint64_t w = front ? pack(f + 1, b) : pack(f, b - 1);
            if (fb.compare_exchange_weak(v, w, std::memory_order_relaxed)) return static_cast<int>(front ? f : b - 1);
        }
    }
    int left() const {
        const uint64_t v = fb.load(std::memory_order_relaxed);
        const uint32_t f = static_cast<uint32_t>(v), b = static_cast<uint32_t>(v >> 32);
        return f < b ? static_cast<int>(b - f) : 0;
    }
};

template <typename RowFn>
// Runs fn(thread, item) for items 0 .. count-1 (rows or tiles) on `threads` threads. Thread i
// owns the i-th of `threads` equal runs of items and takes them in order; once its run is
// done it takes the last items of the run with the most left. So a thread draws about the
// same part of the picture frame after frame, and finds that part's voxels in its own core's
// cache (a shared counter handed the items out by arrival, and at three cubes 8 apart the
// frames right after other work took up to 10 frames to reach their steady time).
void parallel_rows(int height, int threads, RowFn&& fn, const RenderProgress& progress,
                   const std::function<void(int)>& start = {}) {
    std::atomic<int> done{0};
    threads = std::max(1, threads);
    std::vector<ItemRange> ranges(static_cast<size_t>(threads));
    for (int i = 0; i < threads; ++i)
        ranges[static_cast<size_t>(i)].fb.store(
            ItemRange::pack(static_cast<uint32_t>(int64_t{height} * i / threads),
                            static_cast<uint32_t>(int64_t{height} * (i + 1) / threads)),
            std::memory_order_relaxed);
    auto worker = [&](int id) {
        if (start) start(id);
        for (;;) {
            int y = ranges[static_cast<size_t>(id)].take(true);
            while (y < 0) {
                // Own run done: the back of the fullest other one (none left: finished).
                int best = -1, most = 0;
                for (int r = 0; r < threads; ++r) {
                    const int n = ranges[static_cast<size_t>(r)].left();
                    if (n > most) most = n, best = r;
                }
                if (best < 0) break;
                y = ranges[static_cast<size_t>(best)].take(false);  // (not its own: that is empty)
            }
            if (y < 0) break;
            fn(id, y);
            if (!progress) continue;  // (a shared counter only for the progress)
            int d = done.fetch_add(1) + 1;
            if (id == 0) progress(static_cast<double>(d) / height);
        }
    };
    const std::function<void(int)> job = worker;
    if (threads <= 1) {
        worker(0);
    } else if (!worker_pool().run(threads, job)) {
        std::vector<std::thread> pool;
        for (int i = 1; i < threads; ++i) pool.emplace_back(worker, i);
        worker(0);
        for (auto& t : pool) t.join();
    }
    if (progress) progress(1.0);
}

// The pixel rectangle [x0, x1] x [y0, y1] (rows from the top) that can see a volume: its
// projected outline's bounding rectangle plus a pixel of margin; the whole image when the
// outline is unbounded (some corner behind the camera); empty (x1 < x0) when it is off screen
// or wholly behind the camera (a camera turned away, or flown past the volume).
struct PixelRect {
    int x0, x1, y0, y1;
};

PixelRect outline_rect(const Outline& o, int w, int h) {
    if (o.unbounded) return {0, w - 1, 0, h - 1};
    if (o.hull.empty()) return {0, -1, 0, -1};
    // The outline counts pixels from the lower left (pixel x's centre at x + 1/2), the image's
    // rows from the top. Clamped before the conversion (a corner near the camera's plane
    // projects far off screen).
    auto clampi = [](double v, int lo_, int hi_) {
        return static_cast<int>(std::clamp(v, static_cast<double>(lo_) - 1, static_cast<double>(hi_) + 1));
    };
    PixelRect q;
    q.x0 = std::max(0, clampi(std::floor(o.lo[0]) - 1, 0, w));
    q.x1 = std::min(w - 1, clampi(std::ceil(o.hi[0]) + 1, -1, w - 1));
    q.y0 = std::max(0, clampi(std::floor(h - o.hi[1]) - 1, 0, h));
    q.y1 = std::min(h - 1, clampi(std::ceil(h - o.lo[1]) + 1, -1, h - 1));
    return q;
}

}  // namespace

struct FrameBuffer::Scratch {
    std::vector<std::unique_ptr<Tracer>> tracers;  // one per thread of the last frames
    std::vector<VolumeSetup> setups;  // the frame's (the tracers point into it)
    std::vector<KeptSetup> kept;      // what each set-up was made from
    // The tile lists of render_cpu: per tile the volumes whose rectangle touches it, the tiles
    // whose list is not empty, what to do per tile and the tiles to do.
    std::vector<std::vector<int>> tile_volumes;
    std::vector<int> listed, todo;
    std::vector<uint8_t> work;
    // The tiles listed in the frame before; whether drawn_ is known to be 1 on those only (it
    // is all 1 in a new image).
    std::vector<int> listed_before;
    bool known = false;
};
FrameBuffer::FrameBuffer() = default;
FrameBuffer::~FrameBuffer() = default;
FrameBuffer::FrameBuffer(FrameBuffer&&) noexcept = default;
FrameBuffer& FrameBuffer::operator=(FrameBuffer&&) noexcept = default;

Image FrameBuffer::take() {
    drawn_.clear();
    return std::move(image_);
}

Image render_cpu(const std::vector<RenderVolume>& volumes, const Camera& camera,
                 const RenderSettings& st, RenderStats* stats, DepthLimit depth,
                 const RenderProgress& progress) {
    FrameBuffer fb;
    render_cpu(fb, volumes, camera, st, stats, depth, progress);
    return fb.take();
}

const Image& render_cpu(FrameBuffer& fb, const std::vector<RenderVolume>& volumes,
                        const Camera& camera, const RenderSettings& st, RenderStats* stats,
                        DepthLimit depth, const RenderProgress& progress) {
    auto t0 = std::chrono::steady_clock::now();
    check_settings(st);
    Frame fr = camera_frame(camera, st.width, st.height);
    if (!fb.scratch_) fb.scratch_ = std::make_unique<FrameBuffer::Scratch>();
    std::vector<VolumeSetup>& vs = fb.scratch_->setups;
    setup_volumes(volumes, st, vs, &fb.scratch_->kept);
    constexpr int kTile = 16;
    const int tw = (st.width + kTile - 1) / kTile, th = (st.height + kTile - 1) / kTile;
    // Every pixel ends up written: the tiles a volume touches pixel by pixel below (zero where
    // no ray draws), the others cleared unless they are known to be zero from the frame before.
    Image& img = fb.image_;
    if (img.width != st.width || img.height != st.height ||
        fb.drawn_.size() != static_cast<size_t>(tw) * th) {
        img = Image(st.width, st.height, Image::kUninitialised);
        fb.drawn_.assign(static_cast<size_t>(tw) * th, 1);  // unknown contents
        fb.scratch_->known = false;
    }
    int threads = thread_count(st.threads);
    std::vector<std::unique_ptr<Tracer>>& kept = fb.scratch_->tracers;
    while (static_cast<int>(kept.size()) < threads) kept.push_back(std::make_unique<Tracer>());
    std::vector<Tracer*> tracers;  // (each begins the frame on its thread, below)
    for (int i = 0; i < threads; ++i) tracers.push_back(kept[static_cast<size_t>(i)].get());
    // Tiles of 16 x 16 pixels, each with the volumes whose projected rectangle touches it:
    // a ray tests only those (cost follows the volumes on screen, not all of them), and a
    // tile no volume touches costs nothing.
    // The packet path (kernel.h) when every volume is on the vector path with the one-sample
    // rule, of one voxel type, all with or all without a mask: blocks of pixels as many as the
    // vector's lanes.
    bool packets = !st.sample_array && kernel::simd_enabled() && st.integrator == Integrator::Exponential && !vs.empty() &&
                   kernel::packet_lanes() >= 4;
    for (const auto& v : vs)
        packets = packets && v.simd && v.seg == 0 && v.type == vs[0].type &&
                  (v.mask != nullptr) == (vs[0].mask != nullptr);
    const int lanes = packets ? kernel::packet_lanes() : 1;
    // Packet blocks two pixels wide (2 x 4 for 8 lanes, 2 x 8 for 16), as the share of the
    // packets' lane steps used measured. For 8 lanes (AVX2): at three cubes 8 apart 0.59 for
    // 2 x 4 against 0.48 for 4 x 2 (1 x 8: 0.66, but 0.83 against 0.89 on the atlas); on the
    // default scene, the atlas and two cubes touching 2 x 4 used as many or more (0.93, 0.89,
    // 0.88). For 16 (AVX-512), 2 x 8 against 4 x 4: three cubes 8 apart 0.75 against 0.63
    // (frames 0.143 -> 0.131 ms), 4 apart 0.78 against 0.74, two cubes touching or at 50%
    // overlap and the default scene the same (0.90, 0.92, 0.90), the atlas 0.80 against 0.84
    // (its frame 1% slower).
    const int bh = packets ? std::min(lanes / 2, 8) : 1, bw = packets ? lanes / bh : kTile;
    // Each volume's pixel rectangle, and its outline (the convex hull of its box's projected
    // corners, footprint.h): a tile row traces only the pixels where it crosses some
    // candidate's outline, grown by a pixel. A small or turned box fills half its rectangle or
    // less (at three cubes 8 apart half the rectangles' pixels met no volume).
    std::vector<PixelRect> rects;
    std::vector<Outline> outlines;
    if (!vs.empty())
        for (const auto& v : volumes)
            if (!v.crop.empty()) {
                double lo[3], hi[3];
                v.index_bounds(lo, hi);
                outlines.push_back(project_outline(camera, st.width, st.height, box_corners(v.index_to_world(), lo, hi)));
                rects.push_back(outline_rect(outlines.back(), st.width, st.height));
            }
    // The lists are the FrameBuffer's, kept between frames with their capacity (a list per
    // tile allocated and freed every frame took 3 us of a 100 us frame at 3 cubes 8 apart):
    // only the tiles listed in the last frame are emptied.
    FrameBuffer::Scratch& sc = *fb.scratch_;
    std::vector<std::vector<int>>& tile_volumes = sc.tile_volumes;
    if (tile_volumes.size() != static_cast<size_t>(tw) * th) {
        tile_volumes.assign(static_cast<size_t>(tw) * th, {});
        sc.listed.clear();
        sc.known = false;
    }
    std::vector<int>& before = sc.listed_before;  // the tiles drawn in the frame before
    before.swap(sc.listed);
    for (int t : before) tile_volumes[static_cast<size_t>(t)].clear();
    sc.listed.clear();
    for (int i = 0; i < static_cast<int>(rects.size()); ++i) {
        const PixelRect& q = rects[static_cast<size_t>(i)];
        if (q.x1 < q.x0 || q.y1 < q.y0) continue;
        for (int ty = q.y0 / kTile; ty <= q.y1 / kTile; ++ty)
            for (int tx = q.x0 / kTile; tx <= q.x1 / kTile; ++tx) {
                std::vector<int>& l = tile_volumes[static_cast<size_t>(ty) * tw + tx];
                if (l.empty()) sc.listed.push_back(ty * tw + tx);
                l.push_back(i);
            }
    }
    // Per tile: 1 = traced, 2 = to clear (drawn before, no volume now), 0 = nothing to do.
    // The threads share out only the tiles with work (a small scene has a few dozen of the
    // 1024 of a 512 x 512 frame).
    // Once the image's tiles are known (after a first frame into it), only the tiles drawn
    // before and those listed now can have work: a pass over all 1024 tiles' lists took 2 us.
    std::vector<uint8_t>& work = sc.work;
    std::vector<int>& todo = sc.todo;
    if (!sc.known || work.size() != tile_volumes.size()) {
        work.assign(tile_volumes.size(), 0);
        todo.clear();
        for (size_t t = 0; t < work.size(); ++t) {
            const bool drawn = !tile_volumes[t].empty();
            work[t] = drawn ? 1 : fb.drawn_[t] ? 2 : 0;
            fb.drawn_[t] = drawn;
            if (work[t]) todo.push_back(static_cast<int>(t));
        }
        sc.known = true;
    } else {
        for (int t : todo) work[static_cast<size_t>(t)] = 0;
        todo.clear();
        for (int t : before)
            if (tile_volumes[static_cast<size_t>(t)].empty()) {
                work[static_cast<size_t>(t)] = 2;
                fb.drawn_[static_cast<size_t>(t)] = 0;
                todo.push_back(t);
            }
        for (int t : sc.listed) {
            work[static_cast<size_t>(t)] = 1;
            fb.drawn_[static_cast<size_t>(t)] = 1;
            todo.push_back(t);
        }
        std::sort(todo.begin(), todo.end());  // (in rows: the threads take runs of them)
    }
    if (!todo.empty()) {
        parallel_rows(
            static_cast<int>(todo.size()), std::min(threads, static_cast<int>(todo.size())),
            [&](int id, int item) {
                const int t = todo[static_cast<size_t>(item)];
                const std::vector<int>& cand = tile_volumes[static_cast<size_t>(t)];
                const int tx = t % tw, ty = t / tw;
                const int x0 = tx * kTile, y0 = ty * kTile;
                const int x1 = std::min(st.width, x0 + kTile), y1 = std::min(st.height, y0 + kTile);
                if (work[static_cast<size_t>(t)] != 1) {
                    // A run of tiles to clear in this tile row is cleared by its first tile, a
                    // row of pixels at a time (not 16 at a time).
                    if (work[static_cast<size_t>(t)] == 0 || (tx > 0 && work[static_cast<size_t>(t) - 1] == 2)) return;
                    int tx1 = tx + 1;
                    while (tx1 < tw && work[static_cast<size_t>(ty) * tw + tx1] == 2) ++tx1;
                    const int xe = std::min(st.width, tx1 * kTile);
                    for (int y = y0; y < y1; ++y) std::fill(img.pixel(x0, y), img.pixel(x0, y) + 4 * (xe - x0), 0.0f);
                    return;
                }
                uint64_t n = 0;
                Tracer& tr = *tracers[static_cast<size_t>(id)];
                // The tile's normalised pixel coordinates, and its pixels inside some candidate's
                // rectangle (bit x - x0 of row y - y0).
                double nxs[kTile], nys[kTile];
                uint32_t in_row[kTile];
                for (int x = x0; x < x1; ++x) nxs[x - x0] = 2.0 * (x + 0.5) / st.width - 1.0;
                for (int y = y0; y < y1; ++y) {
                    nys[y - y0] = 1.0 - 2.0 * (y + 0.5) / st.height;
                    uint32_t m = 0;
                    for (int c : cand) {
                        const PixelRect& q = rects[static_cast<size_t>(c)];
                        int a = std::max(q.x0, x0) - x0, e = std::min(q.x1, x1 - 1) - x0;
                        if (y < q.y0 || y > q.y1 || a > e) continue;
                        // The outline's rows count from the bottom; pixel x's centre is x + 1/2.
                        // The span's ends are clamped to the tile before they become ints (a
                        // corner near the camera's plane projects far off screen).
                        double xa, xb;
                        if (!outlines[static_cast<size_t>(c)].row_span(st.height - y - 0.5, 1.0, &xa, &xb)) continue;
                        const double lo_x = x0 - 1.0, hi_x = x1;
                        a = std::max(a, static_cast<int>(std::ceil(std::clamp(xa - 0.5, lo_x, hi_x))) - x0);
                        e = std::min(e, static_cast<int>(std::floor(std::clamp(xb - 0.5, lo_x, hi_x))) - x0);
                        if (a <= e) m |= ((2u << e) - 1) & ~((1u << a) - 1);
                    }
                    in_row[y - y0] = m;
                }
                // Every pixel is written: 0 unless a ray draws it (whole rows, before the rays).
                for (int y = y0; y < y1; ++y) std::fill(img.pixel(x0, y), img.pixel(x0, y) + 4 * (x1 - x0), 0.0f);
                // Blocks of bw x bh pixels: one packet each on the packet path, else one ray
                // at a time; only the pixels of the rows' spans (their bits, in order).
                const uint32_t bw_bits = bw >= 32 ? ~0u : (1u << bw) - 1;
                for (int by = y0; by < y1; by += bh)
                    for (int bx = x0; bx < x1; bx += bw) {
                        int nb = 0;
                        kernel::RayBlock& b = tr.block;
                        for (int y = by; y < std::min(y1, by + bh); ++y)
                            for (uint32_t m = (in_row[y - y0] >> (bx - x0)) & bw_bits; m; m &= m - 1) {
                                const int x = bx + __builtin_ctz(m);  // (in_row has no bit at x1 or past it)
                                float* out = img.pixel(x, y);
                                ++n;
                                const double tmax = depth.t_max
                                                        ? depth.t_max[static_cast<size_t>(y) * st.width + x]
                                                        : std::numeric_limits<double>::infinity();
                                if (!packets) {
                                    tr.trace(nxs[x - x0], nys[y - y0], tmax, out, cand);
                                    continue;
                                }
                                b.nx[nb] = nxs[x - x0];
                                b.ny[nb] = nys[y - y0];
                                b.t_max[nb] = tmax;
                                tr.block_out[nb++] = out;
                            }
                        if (packets) {
                            b.n = nb;
                            tr.trace_block(cand);
                        }
                    }
                // The blocks' rays fill packets in turn (not one packet per block, which at the
                // volumes' silhouettes would leave lanes empty); the last one is traced here.
                if (packets) {
                    tr.finish_packet();
                    tr.flush_queue();
                }
                tr.stats.pixels_traced += n;
            },
            progress, [&](int id) { tracers[static_cast<size_t>(id)]->begin_frame(vs, st, fr); });
    }
    if (stats) {
        *stats = RenderStats{};
        // (The tracers that began this frame: one per thread that ran.)
        const int ran = todo.empty() ? 0 : std::min(threads, static_cast<int>(todo.size()));
        for (int i = 0; i < ran; ++i) {
            const Tracer& t = *tracers[static_cast<size_t>(i)];
            stats->rays += t.stats.rays;
            stats->samples += t.stats.samples;
            stats->samples_needed += t.stats.samples_needed;
            stats->samples_inside += t.stats.samples_inside;
            stats->subspaces += t.stats.subspaces;
            stats->single_volume_subspaces += t.stats.single_volume_subspaces;
            stats->subspaces_skipped += t.stats.subspaces_skipped;
            stats->samples_jumped += t.stats.samples_jumped;
            stats->terminated += t.stats.terminated;
            stats->packet_rays += t.stats.packet_rays;
            stats->packet_samples += t.stats.packet_samples;
            stats->packet_lane_slots += t.stats.packet_lane_slots;
            stats->packet_overlap_steps += t.stats.packet_overlap_steps;
            stats->queue_rays += t.stats.queue_rays;
            stats->queue_refills += t.stats.queue_refills;
            stats->pixels_traced += t.stats.pixels_traced;
        }
        bool any_simd = false;
        for (const auto& v : vs) any_simd |= v.simd;
        stats->simd = any_simd && kernel::simd_enabled() ? kernel::simd_target() : "scalar";
        stats->seconds =
            std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    }
    return img;
}

// ---------------------------------------------------------------------------------------------
// Reference: a plain per-sample loop in double precision, written independently of the
// subspace machinery above (only the slab test is shared), so that tests comparing the two
// check the subspace bookkeeping, the tables and the float arithmetic.

namespace {

double ref_axis(double x, int n, int* i0, int* i1) {
    double fl = std::floor(x);
    int i = static_cast<int>(fl);
    double f = x - fl;
    if (i < 0) {
        *i0 = *i1 = 0;
        return 0;
    }
    if (i >= n - 1) {
        *i0 = *i1 = n - 1;
        return 0;
    }
    *i0 = i;
    *i1 = i + 1;
    return f;
}

template <typename Get>
double ref_sample(Get get, const int dims[3], Vec3 p, bool linear) {
    if (!linear) {
        int i = std::clamp(static_cast<int>(std::floor(p.x + 0.5)), 0, dims[0] - 1);
        int j = std::clamp(static_cast<int>(std::floor(p.y + 0.5)), 0, dims[1] - 1);
        int k = std::clamp(static_cast<int>(std::floor(p.z + 0.5)), 0, dims[2] - 1);
        return get(i, j, k);
    }
    int i0, i1, j0, j1, k0, k1;
    double fx = ref_axis(p.x, dims[0], &i0, &i1);
    double fy = ref_axis(p.y, dims[1], &j0, &j1);
    double fz = ref_axis(p.z, dims[2], &k0, &k1);
    double v = 0, wsum = 0;
    for (int c = 0; c < 8; ++c) {
        // NaN voxels are no data: the valid corners with renormalised weights (as the kernel).
        double w = (c & 1 ? fx : 1 - fx) * (c & 2 ? fy : 1 - fy) * (c & 4 ? fz : 1 - fz);
        double x = get(c & 1 ? i1 : i0, c & 2 ? j1 : j0, c & 4 ? k1 : k0);
        if (std::isnan(x)) continue;
        v += w * x;
        wsum += w;
    }
    return wsum > 0 ? v / wsum : NAN;
}

}  // namespace

Image render_reference(const std::vector<RenderVolume>& volumes, const Camera& camera,
                       const RenderSettings& st, const ReferenceSettings& ref, DepthLimit depth) {
    check_settings(st);
    const double ds = st.sample_distance / std::max(1, ref.refine);
    struct RefVol {
        const RenderVolume* v;
        Mat4 w2i;
        double lo[3], hi[3];
        std::shared_ptr<const TfTable> stiff, decide;
    };
    std::vector<RefVol> rv;
    for (const auto& v : volumes) {
        if (v.crop.empty()) continue;
        RefVol r;
        r.v = &v;
        // Stiff samples (tf_table.h) are integrated over their segments here too, from a
        // 16x finer table than the renderer's (the reference's error stays below its own).
        // Which samples are stiff is decided as the renderer decides it, by the nearest
        // entry of a table of its size: the two rules differ by the step's discretisation
        // error, so a sample on the other side of the threshold would be a difference of
        // rules, not of precision.
        if (v.tf.max_opacity(-INFINITY, INFINITY) >= kStiffOpacity) {
            r.stiff = std::make_shared<const TfTable>(sample_tf_table(
                v.tf, v.grid->rescale_slope, v.grid->rescale_intercept, ds, 16 * std::max(1, st.lut_size)));
            r.decide = std::make_shared<const TfTable>(sample_tf_table(
                v.tf, v.grid->rescale_slope, v.grid->rescale_intercept, ds, std::max(1, st.lut_size)));
        }
        bool ok = true;
        r.w2i = inverse(v.index_to_world(), &ok);
        if (!ok) fail("render: volume \"" + v.name + "\" has a singular transform");
        v.index_bounds(r.lo, r.hi);
        rv.push_back(r);
    }
    Image img(st.width, st.height);
    RayGenerator rays(camera, st.width, st.height);
    parallel_rows(
        st.height, thread_count(st.threads),
        [&](int, int y) {
            for (int x = 0; x < st.width; ++x) {
                Ray ray = rays.pixel_ray(x, y);
                double tmax = depth.t_max ? depth.t_max[static_cast<size_t>(y) * st.width + x]
                                          : std::numeric_limits<double>::infinity();
                std::vector<RayInterval> iv(rv.size());
                int64_t kmin = std::numeric_limits<int64_t>::max(), kmax = std::numeric_limits<int64_t>::min();
                for (size_t i = 0; i < rv.size(); ++i) {
                    iv[i] = intersect_volume(rv[i].w2i, rv[i].lo, rv[i].hi, ray.origin, ray.dir,
                                             ds, 0.0, tmax);
                    if (iv[i].empty()) continue;
                    kmin = std::min(kmin, iv[i].k_begin);
                    kmax = std::max(kmax, iv[i].k_end);
                }
                double C[4] = {0, 0, 0, 0};
                for (int64_t k = kmin; k <= kmax; ++k) {
                    // Combine the samples of all volumes at this position.
                    double sr = 0, sg = 0, sb = 0, sw = 0, trans = 1;  // weighted/extinction
                    double q[4] = {0, 0, 0, 0};                         // sequential
                    bool any = false;
                    for (size_t i = 0; i < rv.size(); ++i) {
                        if (iv[i].empty() || k < iv[i].k_begin || k > iv[i].k_end) continue;
                        const RenderVolume& v = *rv[i].v;
                        const Grid& g = *v.grid;
                        double len = segment_length(k, ds, iv[i].t_in, iv[i].t_out);
                        Vec3 p = rv[i].w2i.point(ray.origin + ray.dir * (static_cast<double>(k) * ds));
                        for (int a = 0; a < 3; ++a) p[a] = std::clamp(p[a], rv[i].lo[a], rv[i].hi[a]);
                        bool lin = v.interpolation == Interpolation::Linear;
                        double s = ref_sample(
                            [&](int a, int b, int c) { return g.stored(g.index(a, b, c)); },
                            g.dims.data(), p, lin);
                        if (std::isnan(s)) continue;
                        const double stored = s;
                        s = s * g.rescale_slope + g.rescale_intercept;
                        double m = 1;
                        if (v.mask) {
                            auto cs = v.crop.size();
                            const auto& M = *v.mask;
                            Vec3 pl{p.x - v.crop.lo[0], p.y - v.crop.lo[1], p.z - v.crop.lo[2]};
                            m = ref_sample(
                                    [&](int a, int b, int c) {
                                        return static_cast<double>(
                                            M[(static_cast<size_t>(c) * cs[1] + b) * cs[0] + a]);
                                    },
                                    cs.data(), pl, lin) /
                                255.0;
                        }
                        double a = std::clamp(v.tf.opacity_at(s), 0.0, 1.0) * std::min(m, 1.0);
                        double alpha = alphaFromOpacity(a, len, v.tf.unit_distance);
                        double stiff_tau = -1;
                        Rgb stiff_c;
                        if (rv[i].stiff && rv[i].decide->nearest_opacity(stored) >= kStiffOpacity && len > 0) {
                            // The segment's ends (its part inside the volume), linear between.
                            const double t = static_cast<double>(k) * ds;
                            const double tf0 = std::max(iv[i].t_in, t - 0.5 * ds), tb0 = std::min(iv[i].t_out, t + 0.5 * ds);
                            auto at = [&](double tt) {
                                Vec3 q = rv[i].w2i.point(ray.origin + ray.dir * tt);
                                for (int a2 = 0; a2 < 3; ++a2) q[a2] = std::clamp(q[a2], rv[i].lo[a2], rv[i].hi[a2]);
                                return ref_sample([&](int a1, int b1, int c1) { return g.stored(g.index(a1, b1, c1)); },
                                                  g.dims.data(), q, lin);
                            };
                            double sf = at(tf0), sb = at(tb0);
                            if (sf != sf) sf = sb;
                            if (sb != sb) sb = sf;
                            StiffSegment o = stiff_segment(*rv[i].stiff, sf, sb, len);
                            stiff_tau = std::min<double>(kTauMax, masked_depth(o.tau, m, len, v.tf.unit_distance));
                            alpha = -std::expm1(-stiff_tau);
                            stiff_c = {o.r, o.g, o.b};
                        }
                        if (!(alpha > 0)) continue;
                        Rgb c = stiff_tau >= 0 ? stiff_c : v.tf.color_at(s);
                        c.r = std::clamp(c.r, 0.0, 1.0);
                        c.g = std::clamp(c.g, 0.0, 1.0);
                        c.b = std::clamp(c.b, 0.0, 1.0);
                        any = true;
                        if (st.overlap == OverlapMode::Sequential) {
                            compositeFrontToBack(q[0], q[1], q[2], q[3], c.r, c.g, c.b, alpha);
                        } else {
                            double w = st.overlap == OverlapMode::Weighted ? alpha
                                       : stiff_tau >= 0                         ? stiff_tau
                                           : (a >= 1.0 ? double(kTauMax)
                                                       : std::min<double>(kTauMax, -(len / v.tf.unit_distance) * std::log1p(-a)));
                            sr += w * c.r;
                            sg += w * c.g;
                            sb += w * c.b;
                            sw += w;
                            trans *= 1 - alpha;
                        }
                    }
                    if (!any) continue;
                    if (st.overlap == OverlapMode::Sequential) {
                        double w = 1 - C[3];
                        for (int c = 0; c < 4; ++c) C[c] += w * q[c];
                    } else if (sw > 0) {
                        compositeFrontToBack(C[0], C[1], C[2], C[3], sr / sw, sg / sw, sb / sw,
                                             1 - trans);
                    }
                    if (ref.early_termination && C[3] >= st.termination) break;
                }
                float* out = img.pixel(x, y);
                for (int c = 0; c < 4; ++c) out[c] = static_cast<float>(std::clamp(C[c], 0.0, 1.0));
                for (int c = 0; c < 3; ++c) out[c] = std::min(out[c], out[3]);
            }
        },
        {});
    return img;
}

}  // namespace mvr
