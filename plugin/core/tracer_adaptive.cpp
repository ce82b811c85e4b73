// The adaptive integrator of a tracer (tracer_internal.h): error-controlled steps over the
// stretches of a ray where a fixed set of volumes is active.
#include "plugin/core/tracer_internal.h"


namespace mvr::detail {

using kernel::kBrick;
using kernel::kTauMax;
using kernel::Lut;
using kernel::RayAcc;

void Tracer::ad_eval(const AdVol& w, double t, float* sval, float* mval, double* sig, double c[3]) const {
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

double Tracer::hidden_peak(const VolumeSetup& v, float lo, float mid, float hi, float m) {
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

void Tracer::trace_adaptive(float out[4]) {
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


}  // namespace mvr::detail
