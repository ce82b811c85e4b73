#include "raycaster.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>

#include "plugin/base/error.h"

namespace mvr {

const char* overlap_name(OverlapMode m) {
    switch (m) {
        case OverlapMode::Sequential: return "sequential";
        case OverlapMode::Weighted: return "weighted";
        case OverlapMode::Extinction: return "extinction";
    }
    return "?";
}

bool parse_overlap(const std::string& s, OverlapMode* out) {
    for (OverlapMode m : {OverlapMode::Sequential, OverlapMode::Weighted, OverlapMode::Extinction})
        if (s == overlap_name(m)) {
            *out = m;
            return true;
        }
    return false;
}

std::string RenderStats::str() const {
    char buf[256];
    std::snprintf(buf, sizeof buf,
                  "%.1f ms, %llu rays, %llu samples (%.1f per ray), %llu subspaces, %llu skipped, "
                  "%llu rays terminated early",
                  seconds * 1e3, static_cast<unsigned long long>(rays),
                  static_cast<unsigned long long>(samples),
                  rays ? static_cast<double>(samples) / rays : 0.0,
                  static_cast<unsigned long long>(subspaces),
                  static_cast<unsigned long long>(subspaces_skipped),
                  static_cast<unsigned long long>(terminated));
    return buf;
}

RayInterval intersect_volume(const Mat4& world_to_index, const double lo[3], const double hi[3],
                             Vec3 origin, Vec3 dir, double ds, double t_min, double t_max) {
    RayInterval iv;
    Vec3 o = world_to_index.point(origin);
    Vec3 d = world_to_index.vector(dir);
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

namespace {

// Optical depth that stands for an opaque sample: exp(-kTauMax) is 0 in float, and the finite
// value keeps colour weights (tau_v / sum tau) defined when a sample is fully opaque.
constexpr float kTauMax = 1e4f;

// Length of sample k's segment inside [t0, t1].
inline double segment_length(int64_t k, double ds, double t0, double t1) {
    double a = std::max(t0, (static_cast<double>(k) - 0.5) * ds);
    double b = std::min(t1, (static_cast<double>(k) + 0.5) * ds);
    return std::max(0.0, b - a);
}

// Transfer-function table over the TF's own point range (outside it the TF is constant, so
// clamping the index is exact). Entry i holds colour, step opacity for a full step, the
// opacity per unit distance and the optical depth of a full step.
struct Lut {
    int n = 1;
    float scale = 0, bias = 0.5f;  // entry = stored * scale + bias, truncated
    std::vector<float> rgba;       // r, g, b, alpha(ds)
    std::vector<float> opacity;    // a per unit distance
    std::vector<float> tau;        // optical depth of a full step (capped)
};

Lut build_lut(const TransferFunction& tf, const Grid& g, double ds, int n) {
    Lut L;
    double lo, hi;
    tf.range(&lo, &hi);
    if (!(hi > lo)) n = 1;
    L.n = std::max(1, n);
    L.rgba.resize(static_cast<size_t>(L.n) * 4);
    L.opacity.resize(L.n);
    L.tau.resize(L.n);
    for (int i = 0; i < L.n; ++i) {
        double s = L.n == 1 ? lo : lo + (hi - lo) * i / (L.n - 1);
        Rgb c = tf.color_at(s);
        double a = std::clamp(tf.opacity_at(s), 0.0, 1.0);
        double alpha = alphaFromOpacity(a, ds, tf.unit_distance);
        double tau = a >= 1.0 ? kTauMax : std::min<double>(kTauMax, -(ds / tf.unit_distance) * std::log1p(-a));
        L.rgba[i * 4 + 0] = static_cast<float>(std::clamp(c.r, 0.0, 1.0));
        L.rgba[i * 4 + 1] = static_cast<float>(std::clamp(c.g, 0.0, 1.0));
        L.rgba[i * 4 + 2] = static_cast<float>(std::clamp(c.b, 0.0, 1.0));
        L.rgba[i * 4 + 3] = static_cast<float>(alpha);
        L.opacity[i] = static_cast<float>(a);
        L.tau[i] = static_cast<float>(tau);
    }
    if (L.n > 1) {
        double k = (L.n - 1) / (hi - lo);
        L.scale = static_cast<float>(g.rescale_slope * k);
        L.bias = static_cast<float>((g.rescale_intercept - lo) * k + 0.5);
    }
    return L;
}

struct VolumeSetup;

// One contiguous run of samples of one volume within a subspace.
struct Run {
    double p[3];      // index-space position of the run's first sample
    double step[3];   // index-space step per sample
    int64_t k0;       // global sample index of the first sample
    int n;            // samples in the run
    int slot0;        // slot of the first sample
    int64_t kb, ke;   // the volume's first and last sample on this ray
    float len_b, len_e;  // partial segment lengths of samples kb and ke
};

// Sample array of one subspace, structure of arrays. Sequential mode keeps premultiplied
// colour in r,g,b and opacity in w. Weighted/extinction keep sum(w_v c_v) in r,g,b, sum(w_v)
// in w and prod(1 - alpha_v) in t, with w_v = alpha_v (weighted) or tau_v (extinction).
struct Slots {
    std::vector<float> r, g, b, w, t;
    explicit Slots(int K) : r(K, 0.f), g(K, 0.f), b(K, 0.f), w(K, 0.f), t(K, 1.f) {}
    void reset(int n) {
        std::fill_n(r.begin(), n, 0.f);
        std::fill_n(g.begin(), n, 0.f);
        std::fill_n(b.begin(), n, 0.f);
        std::fill_n(w.begin(), n, 0.f);
        std::fill_n(t.begin(), n, 1.f);
    }
};

using SampleFn = void (*)(const VolumeSetup&, const Run&, Slots&);

struct VolumeSetup {
    Mat4 world_to_index;
    double lo[3], hi[3];
    float flo[3], fhi[3];
    const uint8_t* voxels = nullptr;
    int dims[3];
    size_t sy, sz;
    const uint8_t* mask = nullptr;
    int mdims[3] = {0, 0, 0};
    size_t msy = 0, msz = 0;
    float mlo[3] = {0, 0, 0};
    Lut lut;
    float ds = 1, inv_unit = 1;
    SampleFn fn = nullptr;
};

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
inline float trilinear(const T* d, size_t sy, size_t sz, const int dims[3], float x, float y,
                       float z) {
    int i0, i1, j0, j1, k0, k1;
    float fx, fy, fz;
    cell(x, dims[0], i0, i1, fx);
    cell(y, dims[1], j0, j1, fy);
    cell(z, dims[2], k0, k1, fz);
    const T* p00 = d + k0 * sz + j0 * sy;
    const T* p01 = d + k0 * sz + j1 * sy;
    const T* p10 = d + k1 * sz + j0 * sy;
    const T* p11 = d + k1 * sz + j1 * sy;
    float c00 = static_cast<float>(p00[i0]) + fx * (static_cast<float>(p00[i1]) - static_cast<float>(p00[i0]));
    float c01 = static_cast<float>(p01[i0]) + fx * (static_cast<float>(p01[i1]) - static_cast<float>(p01[i0]));
    float c10 = static_cast<float>(p10[i0]) + fx * (static_cast<float>(p10[i1]) - static_cast<float>(p10[i0]));
    float c11 = static_cast<float>(p11[i0]) + fx * (static_cast<float>(p11[i1]) - static_cast<float>(p11[i0]));
    float c0 = c00 + fy * (c01 - c00);
    float c1 = c10 + fy * (c11 - c10);
    return c0 + fz * (c1 - c0);
}

template <typename T>
inline float nearest(const T* d, size_t sy, size_t sz, const int dims[3], float x, float y,
                     float z) {
    int i = std::clamp(static_cast<int>(std::floor(x + 0.5f)), 0, dims[0] - 1);
    int j = std::clamp(static_cast<int>(std::floor(y + 0.5f)), 0, dims[1] - 1);
    int k = std::clamp(static_cast<int>(std::floor(z + 0.5f)), 0, dims[2] - 1);
    return static_cast<float>(d[k * sz + j * sy + i]);
}

template <typename T, bool kLinear, bool kMask, OverlapMode kMode>
void sample_run(const VolumeSetup& v, const Run& run, Slots& s) {
    const T* vox = reinterpret_cast<const T*>(v.voxels);
    const Lut& L = v.lut;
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
        float x = std::clamp(px + fi * sx, v.flo[0], v.fhi[0]);
        float y = std::clamp(py + fi * sy, v.flo[1], v.fhi[1]);
        float z = std::clamp(pz + fi * sz, v.flo[2], v.fhi[2]);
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
        float e = std::clamp(val * L.scale + L.bias, 0.0f, maxi);
        const int idx = static_cast<int>(e);
        const float* c = &L.rgba[static_cast<size_t>(idx) * 4];
        float len = v.ds;
        bool partial = false;
        if (k == run.kb) len = run.len_b, partial = true;
        if (k == run.ke) len = run.len_e, partial = true;
        const int j = run.slot0 + i;
        float alpha, tau = 0;
        if (!partial && (!kMask || m >= 1.0f)) {
            alpha = c[3];
            if constexpr (kMode == OverlapMode::Extinction) tau = L.tau[idx];
        } else {
            float a = L.opacity[idx] * std::min(m, 1.0f);
            if (a >= 1.0f) {
                alpha = len > 0 ? 1.0f : 0.0f;
                tau = len > 0 ? kTauMax : 0.0f;
            } else {
                tau = std::min(kTauMax, -(len * v.inv_unit) * std::log1p(-a));
                alpha = -std::expm1(-tau);
            }
        }
        if (!(alpha > 0.0f)) continue;
        if constexpr (kMode == OverlapMode::Sequential) {
            float w = (1.0f - s.w[j]) * alpha;
            s.r[j] += w * c[0];
            s.g[j] += w * c[1];
            s.b[j] += w * c[2];
            s.w[j] += w;
        } else {
            float w = kMode == OverlapMode::Weighted ? alpha : tau;
            s.r[j] += w * c[0];
            s.g[j] += w * c[1];
            s.b[j] += w * c[2];
            s.w[j] += w;
            s.t[j] *= 1.0f - alpha;
        }
    }
}

template <typename T, OverlapMode kMode>
SampleFn pick3(bool linear, bool mask) {
    if (linear) return mask ? &sample_run<T, true, true, kMode> : &sample_run<T, true, false, kMode>;
    return mask ? &sample_run<T, false, true, kMode> : &sample_run<T, false, false, kMode>;
}

template <OverlapMode kMode>
SampleFn pick2(ScalarType t, bool linear, bool mask) {
    switch (t) {
        case ScalarType::UInt8: return pick3<uint8_t, kMode>(linear, mask);
        case ScalarType::Int8: return pick3<int8_t, kMode>(linear, mask);
        case ScalarType::UInt16: return pick3<uint16_t, kMode>(linear, mask);
        case ScalarType::Int16: return pick3<int16_t, kMode>(linear, mask);
        case ScalarType::UInt32: return pick3<uint32_t, kMode>(linear, mask);
        case ScalarType::Int32: return pick3<int32_t, kMode>(linear, mask);
        case ScalarType::Float32: return pick3<float, kMode>(linear, mask);
        case ScalarType::Float64: return pick3<double, kMode>(linear, mask);
    }
    return nullptr;
}

SampleFn pick(OverlapMode m, ScalarType t, bool linear, bool mask) {
    switch (m) {
        case OverlapMode::Sequential: return pick2<OverlapMode::Sequential>(t, linear, mask);
        case OverlapMode::Weighted: return pick2<OverlapMode::Weighted>(t, linear, mask);
        case OverlapMode::Extinction: return pick2<OverlapMode::Extinction>(t, linear, mask);
    }
    return nullptr;
}

// Composites slots [0, n) front to back onto acc and resets them. True when the ray's
// opacity reached the termination threshold.
template <OverlapMode kMode>
bool composite(Slots& s, int n, float acc[4], float term) {
    bool done = false;
    for (int j = 0; j < n; ++j) {
        if constexpr (kMode == OverlapMode::Sequential) {
            float a = s.w[j];
            if (!(a > 0.0f)) continue;
            float w = 1.0f - acc[3];
            acc[0] += w * s.r[j];
            acc[1] += w * s.g[j];
            acc[2] += w * s.b[j];
            acc[3] += w * a;
        } else {
            float alpha = 1.0f - s.t[j];
            if (!(alpha > 0.0f) || !(s.w[j] > 0.0f)) continue;
            float inv = 1.0f / s.w[j];
            compositeFrontToBack(acc[0], acc[1], acc[2], acc[3], s.r[j] * inv, s.g[j] * inv,
                                 s.b[j] * inv, alpha);
        }
        if (acc[3] >= term) {
            done = true;
            break;
        }
    }
    s.reset(n);
    return done;
}

using CompositeFn = bool (*)(Slots&, int, float*, float);

CompositeFn pick_composite(OverlapMode m) {
    switch (m) {
        case OverlapMode::Sequential: return &composite<OverlapMode::Sequential>;
        case OverlapMode::Weighted: return &composite<OverlapMode::Weighted>;
        case OverlapMode::Extinction: return &composite<OverlapMode::Extinction>;
    }
    return nullptr;
}

void check_settings(const RenderSettings& st) {
    if (st.width <= 0 || st.height <= 0 || st.width > 16384 || st.height > 16384)
        fail("render: image size " + std::to_string(st.width) + "x" + std::to_string(st.height) +
             " is out of range (1..16384)");
    if (!(st.sample_distance > 0) || !std::isfinite(st.sample_distance))
        fail("render: sample distance must be a positive number");
    if (st.subspace_length < 1 || st.subspace_length > 4096)
        fail("render: subspace length K must be 1..4096, got " +
             std::to_string(st.subspace_length));
}

std::vector<VolumeSetup> setup_volumes(const std::vector<RenderVolume>& volumes,
                                       const RenderSettings& st) {
    std::vector<VolumeSetup> out;
    for (const auto& v : volumes) {
        if (!v.grid || !v.grid->data) fail("render: volume \"" + v.name + "\" has no voxels");
        if (v.crop.empty()) continue;
        const Grid& g = *v.grid;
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
        s.sy = static_cast<size_t>(g.dims[0]);
        s.sz = static_cast<size_t>(g.dims[0]) * g.dims[1];
        if (v.mask) {
            auto cs = v.crop.size();
            if (v.mask->size() != v.crop.voxel_count())
                fail("render: mask of volume \"" + v.name + "\" does not match its crop box");
            s.mask = v.mask->data();
            for (int a = 0; a < 3; ++a) {
                s.mdims[a] = cs[a];
                s.mlo[a] = static_cast<float>(v.crop.lo[a]);
            }
            s.msy = static_cast<size_t>(cs[0]);
            s.msz = static_cast<size_t>(cs[0]) * cs[1];
        }
        s.lut = build_lut(v.tf, g, st.sample_distance, st.lut_size);
        s.ds = static_cast<float>(st.sample_distance);
        s.inv_unit = static_cast<float>(1.0 / v.tf.unit_distance);
        s.fn = pick(st.overlap, g.type, v.interpolation == Interpolation::Linear, s.mask != nullptr);
        out.push_back(std::move(s));
    }
    return out;
}

struct Active {
    const VolumeSetup* v;
    RayInterval iv;
    Vec3 p0;    // index position of sample kb
    Vec3 step;  // index step per sample
    float len_b, len_e;
};

struct Tracer {
    const std::vector<VolumeSetup>& vs;
    const RenderSettings& st;
    CompositeFn comp;
    Slots slots;
    std::vector<Active> act;
    RenderStats stats;

    Tracer(const std::vector<VolumeSetup>& v, const RenderSettings& s)
        : vs(v), st(s), comp(pick_composite(s.overlap)), slots(s.subspace_length) {}

    void trace(const Ray& ray, double t_max, float out[4]) {
        out[0] = out[1] = out[2] = out[3] = 0.0f;
        const double ds = st.sample_distance;
        act.clear();
        int64_t kmin = std::numeric_limits<int64_t>::max(), kmax = std::numeric_limits<int64_t>::min();
        for (const auto& v : vs) {
            RayInterval iv = intersect_volume(v.world_to_index, v.lo, v.hi, ray.origin, ray.dir,
                                              ds, 0.0, t_max);
            if (iv.empty()) continue;
            Active a;
            a.v = &v;
            a.iv = iv;
            a.p0 = v.world_to_index.point(ray.origin + ray.dir * (static_cast<double>(iv.k_begin) * ds));
            a.step = v.world_to_index.vector(ray.dir * ds);
            a.len_b = static_cast<float>(segment_length(iv.k_begin, ds, iv.t_in, iv.t_out));
            a.len_e = static_cast<float>(segment_length(iv.k_end, ds, iv.t_in, iv.t_out));
            act.push_back(a);
            kmin = std::min(kmin, iv.k_begin);
            kmax = std::max(kmax, iv.k_end);
        }
        if (act.empty()) return;
        ++stats.rays;
        const int K = st.subspace_length;
        const float term = static_cast<float>(st.termination);
        int64_t s0 = kmin;
        while (s0 <= kmax) {
            const int64_t s1 = s0 + K - 1;
            bool any = false;
            int64_t next = std::numeric_limits<int64_t>::max();
            for (const auto& a : act) {
                if (a.iv.k_end < s0) continue;
                if (a.iv.k_begin > s1) {
                    next = std::min(next, a.iv.k_begin);
                    continue;
                }
                int64_t ka = std::max(a.iv.k_begin, s0), kb = std::min(a.iv.k_end, s1);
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
                a.v->fn(*a.v, r, slots);
                stats.samples += static_cast<uint64_t>(r.n);
                any = true;
            }
            if (!any) {
                if (next == std::numeric_limits<int64_t>::max()) break;
                stats.subspaces_skipped += static_cast<uint64_t>((next - s0) / K);
                s0 = next;  // jump over the empty stretch
                continue;
            }
            ++stats.subspaces;
            int n = static_cast<int>(std::min<int64_t>(K, kmax - s0 + 1));
            if (comp(slots, n, out, term)) {
                ++stats.terminated;
                break;
            }
            s0 += K;
        }
        for (int c = 0; c < 4; ++c) out[c] = std::clamp(out[c], 0.0f, 1.0f);
        // Premultiplied colour never exceeds opacity.
        for (int c = 0; c < 3; ++c) out[c] = std::min(out[c], out[3]);
    }
};

int thread_count(int requested) {
    if (requested > 0) return requested;
    unsigned h = std::thread::hardware_concurrency();
    return h ? static_cast<int>(h) : 1;
}

template <typename RowFn>
void parallel_rows(int height, int threads, RowFn&& fn, const RenderProgress& progress) {
    std::atomic<int> next{0}, done{0};
    constexpr int kChunk = 2;
    auto worker = [&](int id) {
        for (;;) {
            int y0 = next.fetch_add(kChunk);
            if (y0 >= height) break;
            int y1 = std::min(height, y0 + kChunk);
            for (int y = y0; y < y1; ++y) fn(id, y);
            int d = done.fetch_add(y1 - y0) + (y1 - y0);
            if (id == 0 && progress) progress(static_cast<double>(d) / height);
        }
    };
    std::vector<std::thread> pool;
    for (int i = 1; i < threads; ++i) pool.emplace_back(worker, i);
    worker(0);
    for (auto& t : pool) t.join();
    if (progress) progress(1.0);
}

}  // namespace

Image render_cpu(const std::vector<RenderVolume>& volumes, const Camera& camera,
                 const RenderSettings& st, RenderStats* stats, DepthLimit depth,
                 const RenderProgress& progress) {
    auto t0 = std::chrono::steady_clock::now();
    check_settings(st);
    std::vector<VolumeSetup> vs = setup_volumes(volumes, st);
    Image img(st.width, st.height);
    RayGenerator rays(camera, st.width, st.height);
    int threads = thread_count(st.threads);
    std::vector<Tracer> tracers;
    tracers.reserve(threads);
    for (int i = 0; i < threads; ++i) tracers.emplace_back(vs, st);
    if (!vs.empty()) {
        parallel_rows(
            st.height, threads,
            [&](int id, int y) {
                for (int x = 0; x < st.width; ++x) {
                    double tmax = depth.t_max
                                      ? depth.t_max[static_cast<size_t>(y) * st.width + x]
                                      : std::numeric_limits<double>::infinity();
                    tracers[id].trace(rays.pixel_ray(x, y), tmax, img.pixel(x, y));
                }
            },
            progress);
    }
    if (stats) {
        *stats = RenderStats{};
        for (const auto& t : tracers) {
            stats->rays += t.stats.rays;
            stats->samples += t.stats.samples;
            stats->subspaces += t.stats.subspaces;
            stats->subspaces_skipped += t.stats.subspaces_skipped;
            stats->terminated += t.stats.terminated;
        }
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
    double v = 0;
    for (int c = 0; c < 8; ++c) {
        double w = (c & 1 ? fx : 1 - fx) * (c & 2 ? fy : 1 - fy) * (c & 4 ? fz : 1 - fz);
        if (w == 0) continue;
        v += w * get(c & 1 ? i1 : i0, c & 2 ? j1 : j0, c & 4 ? k1 : k0);
    }
    return v;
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
    };
    std::vector<RefVol> rv;
    for (const auto& v : volumes) {
        if (v.crop.empty()) continue;
        RefVol r;
        r.v = &v;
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
                        if (!(alpha > 0)) continue;
                        Rgb c = v.tf.color_at(s);
                        c.r = std::clamp(c.r, 0.0, 1.0);
                        c.g = std::clamp(c.g, 0.0, 1.0);
                        c.b = std::clamp(c.b, 0.0, 1.0);
                        any = true;
                        if (st.overlap == OverlapMode::Sequential) {
                            compositeFrontToBack(q[0], q[1], q[2], q[3], c.r, c.g, c.b, alpha);
                        } else {
                            double w = st.overlap == OverlapMode::Weighted
                                           ? alpha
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
