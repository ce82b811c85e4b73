#include "transfer_functions/preintegration.h"

#include <algorithm>
#include <atomic>
#include <cmath>
#include <thread>

#include "plugin/base/error.h"

namespace mvr {

namespace {

// Prefix integrals of extinction P(s) = int_lo^s sigma and of colour-weighted extinction
// Q(s) = int_lo^s c sigma over a fine uniform grid of the TF range (trapezoid rule per cell);
// linear in between. A segment's optical depth over a linear scalar is then exact up to the
// fine grid: tau = len (P(sb) - P(sa)) / (sb - sa).
struct Prefix {
    double lo = 0, h = 1;
    int cells = 1;
    std::vector<double> P, Qr, Qg, Qb;
    void at(double s, double* p, double q[3]) const {
        double x = std::clamp((s - lo) / h, 0.0, static_cast<double>(cells));
        int i = std::min(static_cast<int>(x), cells - 1);
        double f = x - i;
        *p = P[i] + f * (P[i + 1] - P[i]);
        q[0] = Qr[i] + f * (Qr[i + 1] - Qr[i]);
        q[1] = Qg[i] + f * (Qg[i + 1] - Qg[i]);
        q[2] = Qb[i] + f * (Qb[i + 1] - Qb[i]);
    }
};

double capped_sigma(const TransferFunction& tf, double s, double sigma_cap) {
    double a = std::clamp(tf.opacity_at(s), 0.0, 1.0);
    if (a >= 1.0) return sigma_cap;
    return std::min(sigma_cap, -std::log1p(-a) / tf.unit_distance);
}

Rgb clamped_color(const TransferFunction& tf, double s) {
    Rgb c = tf.color_at(s);
    c.r = std::clamp(c.r, 0.0, 1.0);
    c.g = std::clamp(c.g, 0.0, 1.0);
    c.b = std::clamp(c.b, 0.0, 1.0);
    return c;
}

// Premultiplied colour and optical depth of a piece, composed front to back onto (C, tau).
struct Acc {
    double C[3] = {0, 0, 0};
    double tau = 0;
    void add(const double c[3], double t) {
        double T = std::exp(-tau);
        double a = -std::expm1(-t);
        for (int k = 0; k < 3; ++k) C[k] += T * a * c[k];
        tau += t;
    }
};

}  // namespace

PreintegrationTable build_preintegration_table(const TransferFunction& tf, double length, int n) {
    if (!(length > 0) || !std::isfinite(length))
        fail("pre-integration: the segment length must be a positive number");
    PreintegrationTable t;
    t.length = length;
    tf.range(&t.lo, &t.hi);
    const double sigma_cap = t.tau_max / length;
    t.sigma_lo = capped_sigma(tf, t.lo, sigma_cap);
    t.sigma_hi = capped_sigma(tf, t.hi, sigma_cap);
    t.color_lo = clamped_color(tf, t.lo);
    t.color_hi = clamped_color(tf, t.hi);
    t.n = t.hi > t.lo ? std::max(2, n) : 1;
    t.e.assign(static_cast<size_t>(t.n) * t.n * 4, 0.0f);
    if (t.n == 1) {
        t.e = {static_cast<float>(t.color_lo.r), static_cast<float>(t.color_lo.g),
               static_cast<float>(t.color_lo.b),
               static_cast<float>(std::min(t.tau_max, t.sigma_lo * length))};
        return t;
    }
    // Fine prefix grid: 2^16 cells (a step in the TF is smeared over one of them: 1.5e-5 of
    // the range), at least 16 per table interval.
    Prefix pf;
    pf.lo = t.lo;
    pf.cells = std::max(65536, 16 * (t.n - 1));
    pf.h = (t.hi - t.lo) / pf.cells;
    pf.P.assign(pf.cells + 1, 0.0);
    pf.Qr = pf.Qg = pf.Qb = pf.P;
    // Each fine cell's extinction integral in closed form, its opacity linear across it: an
    // opacity reaching 1 at a node has a finite integral (mean_log_transmittance), where the
    // trapezoid of the point values would take the capped extinction for half a cell.
    // Cells with opacity 1 at both ends are opaque: sigma_cap.
    double a_prev = std::clamp(tf.opacity_at(t.lo), 0.0, 1.0);
    Rgb c_prev = clamped_color(tf, t.lo);
    for (int i = 1; i <= pf.cells; ++i) {
        double s = t.lo + pf.h * i;
        double a = std::clamp(tf.opacity_at(s), 0.0, 1.0);
        Rgb c = clamped_color(tf, s);
        const double m = mean_log_transmittance(a_prev, a);
        const double w = pf.h * (std::isfinite(m) ? std::min(sigma_cap, m / tf.unit_distance) : sigma_cap);
        pf.P[i] = pf.P[i - 1] + w;
        pf.Qr[i] = pf.Qr[i - 1] + w * 0.5 * (c_prev.r + c.r);
        pf.Qg[i] = pf.Qg[i - 1] + w * 0.5 * (c_prev.g + c.g);
        pf.Qb[i] = pf.Qb[i - 1] + w * 0.5 * (c_prev.b + c.b);
        a_prev = a;
        c_prev = c;
    }
    t.prefix_cells = pf.cells;
    t.prefix_f.assign(static_cast<size_t>(pf.cells + 1) * 4, 0.0f);
    for (int i = 0; i <= pf.cells; ++i) {
        float* q = &t.prefix_f[static_cast<size_t>(i) * 4];
        q[0] = static_cast<float>(pf.P[i]);
        q[1] = static_cast<float>(pf.P[i] - static_cast<double>(q[0]));
        q[2] = i < pf.cells ? static_cast<float>((pf.P[i + 1] - pf.P[i]) / pf.h) : 0.0f;
    }
    const double dx = (t.hi - t.lo) / (t.n - 1);
    auto row = [&](int i) {
        for (int j = 0; j < t.n; ++j) {
            const double sf = t.lo + dx * i, sb = t.lo + dx * j;
            Acc acc;
            double mid_c[3] = {0, 0, 0};  // (set at the middle sub-step: m >= 1)
            // Sub-steps resolve the attenuation inside the segment (each carries its exact
            // optical depth, so a step in the TF inside a sub-step is not lost).
            const int m = std::clamp(std::abs(i - j), 1, 16);
            const double l = length / m;
            double pa, qa[3];
            pf.at(sf, &pa, qa);
            for (int k = 1; k <= m; ++k) {
                double sb_k = sf + (sb - sf) * k / m, sa_k = sf + (sb - sf) * (k - 1) / m;
                double pb, qb[3];
                pf.at(sb_k, &pb, qb);
                double dp = pb - pa, c[3];
                double tau;
                if (std::abs(sb_k - sa_k) > 1e-12 * (t.hi - t.lo)) {
                    tau = l * dp / (sb_k - sa_k);
                } else {
                    tau = l * capped_sigma(tf, sa_k, sigma_cap);
                }
                if (std::abs(dp) > 1e-300) {
                    for (int q = 0; q < 3; ++q) c[q] = std::clamp((qb[q] - qa[q]) / dp, 0.0, 1.0);
                } else {
                    Rgb cc = clamped_color(tf, 0.5 * (sa_k + sb_k));
                    c[0] = cc.r, c[1] = cc.g, c[2] = cc.b;
                }
                if (k == (m + 1) / 2) std::copy(c, c + 3, mid_c);
                acc.add(c, std::max(0.0, tau));
                pa = pb;
                std::copy(qb, qb + 3, qa);
            }
            float* e = &t.e[(static_cast<size_t>(i) * t.n + j) * 4];
            double alpha = -std::expm1(-acc.tau);
            for (int q = 0; q < 3; ++q)
                e[q] = static_cast<float>(alpha > 1e-30 ? std::clamp(acc.C[q] / alpha, 0.0, 1.0) : mid_c[q]);
            e[3] = static_cast<float>(std::min(t.tau_max, acc.tau));
        }
    };
    // Rows are independent: spread them over the hardware threads (a table is rebuilt when a
    // transfer function is edited, so its build time is a pause the user sees).
    const int threads = std::clamp(static_cast<int>(std::thread::hardware_concurrency()), 1, 16);
    std::atomic<int> next{0};
    auto work = [&]() {
        for (int i; (i = next.fetch_add(1)) < t.n;) row(i);
    };
    std::vector<std::thread> pool;
    for (int k = 1; k < threads; ++k) pool.emplace_back(work);
    work();
    for (auto& th : pool) th.join();
    return t;
}

SegmentOptics preintegrated_segment(const PreintegrationTable& t, double sf, double sb, double len) {
    SegmentOptics out;
    if (!(len > 0) || sf != sf || sb != sb) return out;
    Acc acc;
    auto constant = [&](bool high, double frac) {
        if (!(frac > 0)) return;
        const Rgb& c = high ? t.color_hi : t.color_lo;
        const double cc[3] = {c.r, c.g, c.b};
        acc.add(cc, std::min(t.tau_max, (high ? t.sigma_hi : t.sigma_lo) * len * frac));
    };
    double mid_c[3] = {t.color_lo.r, t.color_lo.g, t.color_lo.b};
    auto table = [&](double a, double b, double frac) {
        if (!(frac > 0)) return;
        const double k = (t.n - 1) / (t.hi - t.lo);
        double x = std::clamp((a - t.lo) * k, 0.0, t.n - 1.0);
        double y = std::clamp((b - t.lo) * k, 0.0, t.n - 1.0);
        int i0 = std::min(static_cast<int>(x), t.n - 2), j0 = std::min(static_cast<int>(y), t.n - 2);
        double fx = x - i0, fy = y - j0;
        double v[4] = {0, 0, 0, 0};
        for (int di = 0; di < 2; ++di)
            for (int dj = 0; dj < 2; ++dj) {
                double w = (di ? fx : 1 - fx) * (dj ? fy : 1 - fy);
                const float* e = &t.e[(static_cast<size_t>(i0 + di) * t.n + (j0 + dj)) * 4];
                for (int q = 0; q < 4; ++q) v[q] += w * e[q];
            }
        std::copy(v, v + 3, mid_c);
        double tau = v[3] * len * frac / t.length;
        if (t.prefix_cells > 0) {
            // Exact optical depth from the prefix integral (the table's is bilinear).
            const double h = (t.hi - t.lo) / t.prefix_cells;
            auto P = [&](double s, int* cell) {
                double x = std::clamp((s - t.lo) / h, 0.0, static_cast<double>(t.prefix_cells));
                int i = std::min(static_cast<int>(x), t.prefix_cells - 1);
                *cell = i;
                const float* q = &t.prefix_f[static_cast<size_t>(i) * 4];
                return static_cast<double>(q[0]) + q[1] + (x - i) * h * q[2];
            };
            int ca, cb;
            double pa = P(a, &ca), pb = P(b, &cb);
            double sigma = std::abs(b - a) > 1e-9 * (t.hi - t.lo)
                               ? (pb - pa) / (b - a)
                               : t.prefix_f[static_cast<size_t>(ca) * 4 + 2];
            tau = std::max(0.0, sigma) * len * frac;
        }
        acc.add(v, std::min(t.tau_max, tau));
    };
    if (t.n == 1) {
        constant(false, 1.0);
    } else if (sf == sb || !(std::abs(sb - sf) > 0)) {
        if (sf <= t.lo) constant(false, 1.0);
        else if (sf >= t.hi) constant(true, 1.0);
        else table(sf, sf, 1.0);
    } else {
        // x in [0, 1] along the segment; the in-range part [xa, xb].
        double x_lo = (t.lo - sf) / (sb - sf), x_hi = (t.hi - sf) / (sb - sf);
        double xa = std::clamp(std::min(x_lo, x_hi), 0.0, 1.0);
        double xb = std::clamp(std::max(x_lo, x_hi), 0.0, 1.0);
        // Front piece: on sf's side of the range; back piece: on sb's side.
        constant(sf > t.hi, xa);
        if (xb > xa) {
            double a = std::clamp(sf + (sb - sf) * xa, t.lo, t.hi);
            double b = std::clamp(sf + (sb - sf) * xb, t.lo, t.hi);
            table(a, b, xb - xa);
        }
        constant(sb > t.hi, 1.0 - xb);
    }
    out.tau = std::min(t.tau_max, acc.tau);
    double alpha = -std::expm1(-acc.tau);
    if (alpha > 1e-30) {
        out.r = std::clamp(acc.C[0] / alpha, 0.0, 1.0);
        out.g = std::clamp(acc.C[1] / alpha, 0.0, 1.0);
        out.b = std::clamp(acc.C[2] / alpha, 0.0, 1.0);
    } else {
        out.r = mid_c[0], out.g = mid_c[1], out.b = mid_c[2];
    }
    return out;
}

std::string preintegration_table_key(const std::string& tf_key, double length, int n) {
    std::string key = tf_key + "|pre";
    for (double x : {length, static_cast<double>(n)}) key.append(reinterpret_cast<const char*>(&x), sizeof x);
    return key;
}

}  // namespace mvr
