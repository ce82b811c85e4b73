// The reference renderer (raycaster.h, render_reference): a plain per-sample loop in double
// precision, written independently of the subspace machinery (only the slab test is shared),
// so that tests comparing the two check the subspace bookkeeping, the tables and the float
// arithmetic.
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>

#include "plugin/base/error.h"
#include "plugin/core/kernel.h"
#include "plugin/core/ray_interval_internal.h"
#include "plugin/core/raycaster.h"
#include "plugin/core/tf_table.h"
#include "plugin/core/worker_pool_internal.h"
#include "transfer_functions/transfer_function.h"

namespace mvr {

using kernel::kTauMax;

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
    st.validate("render");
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
    detail::parallel_rows(
        st.height, detail::thread_count(st.threads),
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
                        double len = detail::segment_length(k, ds, iv[i].t_in, iv[i].t_out);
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
