#include "plugin/core/tf_table.h"

#include <algorithm>
#include <cmath>

namespace mvr {

TfTable sample_tf_table(const TransferFunction& tf, double slope, double intercept, double ds, int n) {
    TfTable t;
    tf.range(&t.lo, &t.hi);
    if (!(t.hi > t.lo)) n = 1;
    t.n = std::max(1, n);
    t.ds = ds;
    t.unit = tf.unit_distance;
    t.sigma_cap = kOpaqueDepth / ds;
    if (t.n > 1) {
        const double k = (t.n - 1) / (t.hi - t.lo);
        t.k = slope * k;
        t.k0 = (intercept - t.lo) * k;
    }
    const size_t N = static_cast<size_t>(t.n);
    t.r.resize(N), t.g.resize(N), t.b.resize(N);
    t.opacity.resize(N), t.alpha.resize(N), t.tau.resize(N);
    t.prefix.assign(N, 0.0);
    t.opaque.assign(N, 0.0);
    for (auto* q : {&t.qr, &t.qg, &t.qb}) q->assign(N, 0.0);
    for (int i = 0; i < t.n; ++i) {
        const double s = t.n == 1 ? t.lo : t.lo + (t.hi - t.lo) * i / (t.n - 1);
        const Rgb c = tf.color_at(s);
        const double a = std::clamp(tf.opacity_at(s), 0.0, 1.0);
        t.r[i] = static_cast<float>(std::clamp(c.r, 0.0, 1.0));
        t.g[i] = static_cast<float>(std::clamp(c.g, 0.0, 1.0));
        t.b[i] = static_cast<float>(std::clamp(c.b, 0.0, 1.0));
        t.opacity[i] = a;
        t.alpha[i] = static_cast<float>(alphaFromOpacity(a, ds, tf.unit_distance));
        t.tau[i] = static_cast<float>(
            a >= 1.0 ? kOpaqueDepth : std::min(kOpaqueDepth, -(ds / tf.unit_distance) * std::log1p(-a)));
        if (i == 0) continue;
        const double m = mean_log_transmittance(t.opacity[i - 1], a);
        const double w = std::isfinite(m) ? m / tf.unit_distance : 0.0;
        t.prefix[i] = t.prefix[i - 1] + w;
        t.opaque[i] = t.opaque[i - 1] + (std::isfinite(m) ? 0.0 : 1.0);
        t.qr[i] = t.qr[i - 1] + w * 0.5 * (t.r[i - 1] + t.r[i]);
        t.qg[i] = t.qg[i - 1] + w * 0.5 * (t.g[i - 1] + t.g[i]);
        t.qb[i] = t.qb[i - 1] + w * 0.5 * (t.b[i - 1] + t.b[i]);
    }
    t.any_opaque = t.opaque.back() > 0 || t.opacity.front() >= 1.0 || t.opacity.back() >= 1.0;
    auto opaque_cell = [&](int j) { return j >= 0 && j + 1 < t.n && t.opaque[j + 1] > t.opaque[j]; };
    t.next_opaque.assign(N, t.n);
    t.prev_opaque.assign(N, -1);
    for (int i = t.n - 1, next = t.n; i >= 0; --i) t.next_opaque[i] = next = opaque_cell(i) ? i : next;
    for (int i = 0, prev = -1; i < t.n; ++i) t.prev_opaque[i] = prev = opaque_cell(i - 1) ? i : prev;
    for (int i = 0; i < t.n; ++i) {
        if (!(t.opacity[i] >= kStiffOpacity)) continue;
        t.any_stiff = true;
        t.alpha_stiff = std::min(t.alpha_stiff, t.alpha[i]);
        t.tau_stiff = std::min(t.tau_stiff, t.tau[i]);
    }
    return t;
}

double TfTable::coord(double stored) const {
    if (n == 1) return 0.0;
    return std::clamp(stored * k + k0, 0.0, static_cast<double>(n - 1));
}

void TfTable::prefix_at(double x, double* finite, double* opaque_cells, double q[3]) const {
    *finite = *opaque_cells = 0;
    double qq[3] = {0, 0, 0};
    auto put = [&]() {
        if (q) std::copy(qq, qq + 3, q);
    };
    if (n == 1) return put();
    // Outside [0, n - 1] the TF is its end value: the end's extinction times the distance.
    auto beyond = [&](int i, double dist) {
        if (opacity[i] >= 1.0) {
            *opaque_cells += dist;
        } else {
            const double w = dist * -std::log1p(-opacity[i]) / unit;
            *finite += w;
            qq[0] += w * r[i], qq[1] += w * g[i], qq[2] += w * b[i];
        }
    };
    if (x < 0) {
        beyond(0, x);
        return put();
    }
    const double top = static_cast<double>(n - 1);
    const auto node = [&](int i) {
        *finite = prefix[i];
        *opaque_cells = opaque[i];
        qq[0] = qr[i], qq[1] = qg[i], qq[2] = qb[i];
    };
    if (x > top) {
        node(n - 1);
        beyond(n - 1, x - top);
        return put();
    }
    const int i = std::min(static_cast<int>(x), n - 2);
    const double f = x - i;
    node(i);
    if (f > 0) {
        // Within cell i the opacity and the colour are linear from node i to node i + 1.
        const double a0 = opacity[i], a1 = a0 + f * (opacity[i + 1] - a0);
        const double m = mean_log_transmittance(a0, a1);
        if (std::isfinite(m)) {
            const double w = f * m / unit, h = 0.5 * f;
            *finite += w;
            qq[0] += w * (r[i] + h * (r[i + 1] - r[i]));
            qq[1] += w * (g[i] + h * (g[i + 1] - g[i]));
            qq[2] += w * (b[i] + h * (b[i + 1] - b[i]));
        } else {
            *opaque_cells += f;
        }
    }
    put();
}

double TfTable::segment_depth(double sf, double sb, double len) const {
    if (!(len > 0) || sf != sf || sb != sb) return 0.0;
    // Unclamped coordinates: prefix_at continues P outside the range with the end values.
    const double xf = n == 1 ? 0.0 : sf * k + k0, xb = n == 1 ? 0.0 : sb * k + k0;
    double tau;
    if (!(std::abs(xb - xf) >= 1e-6)) {
        // No change along the segment: the extinction at the point.
        const double x = std::clamp(0.5 * (xf + xb), 0.0, static_cast<double>(n - 1));
        const int i = std::min(static_cast<int>(x), std::max(0, n - 2));
        const double a = n == 1 ? opacity[0] : opacity[i] + (x - i) * (opacity[i + 1] - opacity[i]);
        tau = a >= 1.0 ? kOpaqueDepth : -std::log1p(-a) * len / unit;
    } else {
        double pf, of, pb, ob;
        prefix_at(xf, &pf, &of);
        prefix_at(xb, &pb, &ob);
        tau = len * ((pb - pf) + (ob - of) * sigma_cap) / (xb - xf);
    }
    return std::clamp(tau, 0.0, kOpaqueDepth);
}

int TfTable::nearest(double stored) const {
    return std::clamp(static_cast<int>(std::floor(coord(stored) + 0.5)), 0, n - 1);
}

Rgb TfTable::color(double stored) const {
    const int j = nearest(stored);
    return {r[j], g[j], b[j]};
}

double TfTable::opaque_at(double x) const {
    if (n == 1) return 0;
    const double top = static_cast<double>(n - 1);
    if (x < 0) return opacity[0] >= 1.0 ? x : 0.0;
    if (x > top) return opaque[n - 1] + (opacity[n - 1] >= 1.0 ? x - top : 0.0);
    const int i = std::min(static_cast<int>(x), n - 2);
    return opaque[i] + (opacity[i] >= 1.0 && opacity[i + 1] >= 1.0 ? x - i : 0.0);
}

double TfTable::opaque_entry(double xf, double xb) const {
    if (!any_opaque || n == 1 || !(std::abs(xb - xf) > 0)) return NAN;
    if (!(std::abs(opaque_at(xb) - opaque_at(xf)) > 0)) return NAN;
    const double top = static_cast<double>(n - 1);
    if (xb > xf) {
        if (xf < 0 && opacity[0] >= 1.0) return xf;  // the constant opaque part below the range
        const int e = next_opaque[std::clamp(static_cast<int>(std::floor(xf)), 0, n - 1)];
        return std::max(xf, e < n ? static_cast<double>(e) : top);  // none in range: beyond the top
    }
    if (xf > top && opacity[n - 1] >= 1.0) return xf;
    const int e = prev_opaque[std::clamp(static_cast<int>(std::ceil(xf)), 0, n - 1)];
    return std::min(xf, e >= 0 ? static_cast<double>(e) : 0.0);
}

StiffSegment stiff_segment(const TfTable& t, double sf, double sb, double len) {
    StiffSegment out;
    if (!(len > 0) || sf != sf || sb != sb) return out;
    const double xf = t.n == 1 ? 0.0 : sf * t.k + t.k0, xb = t.n == 1 ? 0.0 : sb * t.k + t.k0;
    // Where the segment enters an opaque stretch (a = 1 over a cell) it ends: the part in
    // front of it (no opaque cell in it) in one piece, its optical depth exact from P and its
    // colour the extinction-weighted mean (Q / P); the rest takes the remaining light in the
    // stretch's colour.
    double end = 1.0;
    if (std::abs(xb - xf) >= 1e-6) {
        const double xe = t.opaque_entry(xf, xb);
        if (xe == xe) end = std::clamp((xe - xf) / (xb - xf), 0.0, 1.0);
    }
    const double xe = xf + (xb - xf) * end;
    double tau = 0, C[3] = {0, 0, 0};
    if (end > 0) {
        Rgb c = t.color(0.5 * (sf + sb));
        if (std::abs(xe - xf) >= 1e-6) {
            double pf, of, qf[3], pb, ob, qb[3];
            t.prefix_at(xf, &pf, &of, qf);
            t.prefix_at(xe, &pb, &ob, qb);
            tau = std::clamp(len * end * (pb - pf) / (xe - xf), 0.0, kOpaqueDepth);
            const double dp = pb - pf;
            if (std::abs(dp) > 1e-300)
                c = {std::clamp((qb[0] - qf[0]) / dp, 0.0, 1.0), std::clamp((qb[1] - qf[1]) / dp, 0.0, 1.0),
                     std::clamp((qb[2] - qf[2]) / dp, 0.0, 1.0)};
        } else {
            tau = t.segment_depth(sf, sf + (sb - sf) * end, len * end);
        }
        const double a = -std::expm1(-tau);
        C[0] = a * c.r, C[1] = a * c.g, C[2] = a * c.b;
    }
    if (end < 1.0) {
        // The colour of the opaque cell's node on the side the segment enters from.
        const double x = std::clamp(xe + (xb > xf ? 0.5 : -0.5), 0.0, static_cast<double>(t.n - 1));
        const int j = std::clamp(static_cast<int>(xb > xf ? std::floor(x) : std::ceil(x)), 0, t.n - 1);
        const double T = std::exp(-tau);
        C[0] += T * t.r[j], C[1] += T * t.g[j], C[2] += T * t.b[j];
        tau = kOpaqueDepth;
    }
    out.tau = std::min(tau, kOpaqueDepth);
    const double alpha = -std::expm1(-out.tau);
    if (alpha > 1e-30) {
        out.r = static_cast<float>(std::clamp(C[0] / alpha, 0.0, 1.0));
        out.g = static_cast<float>(std::clamp(C[1] / alpha, 0.0, 1.0));
        out.b = static_cast<float>(std::clamp(C[2] / alpha, 0.0, 1.0));
    } else {
        const Rgb c = t.color(0.5 * (sf + sb));
        out.r = static_cast<float>(c.r), out.g = static_cast<float>(c.g), out.b = static_cast<float>(c.b);
    }
    return out;
}

double masked_depth(double tau, double m, double len, double u) {
    if (!(m < 1.0) || !(tau > 0) || !(len > 0)) return tau;
    const double a = std::min(-std::expm1(-tau * u / len) * m, 1.0 - 1e-16);
    return -std::log1p(-a) * len / u;
}

std::string tf_table_key(const std::string& tf_key, double slope, double intercept, double ds, int n) {
    std::string key = tf_key;
    for (double x : {slope, intercept, ds, static_cast<double>(n)})
        key.append(reinterpret_cast<const char*>(&x), sizeof x);
    return key;
}

}  // namespace mvr
