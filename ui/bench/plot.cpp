#include "ui/bench/plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <opencv2/imgcodecs.hpp>
#include <opencv2/imgproc.hpp>

#include "plugin/base/error.h"

namespace mvr {

namespace {

std::string tick_label(double v) {
    char buf[32];
    if (v != 0 && (std::fabs(v) >= 1e4 || std::fabs(v) < 1e-2))
        std::snprintf(buf, sizeof buf, "%.0e", v);
    else
        std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

std::vector<double> ticks(double lo, double hi, bool log) {
    std::vector<double> t;
    if (log) {
        if (!(lo > 0 && hi > lo && std::isfinite(hi))) return {lo, hi};
        // Powers of ten; over less than three decades also 2 and 5 times them.
        bool fine = std::log10(hi / lo) < 3;
        for (double e = std::floor(std::log10(lo)); e <= std::ceil(std::log10(hi)); e += 1)
            for (double m : fine ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
                double v = m * std::pow(10.0, e);
                if (v >= lo * 0.999 && v <= hi * 1.001) t.push_back(v);
            }
        if (t.size() < 2) t = {lo, hi};
        return t;
    }
    double span = hi - lo, step = std::pow(10.0, std::floor(std::log10(span / 5)));
    if (span / step > 10) step *= 2;
    if (span / step > 10) step *= 2.5;
    if (!(step > 0) || !std::isfinite(step)) return {lo, hi};
    const double first = std::ceil(lo / step) * step;
    for (int i = 0; i < 64; ++i) {  // at most about 10 by the steps above
        const double v = first + i * step;
        if (v > hi + 1e-9 * span) break;
        t.push_back(v);
    }
    return t;
}

}  // namespace

void write_plot(const Plot& p, const std::string& path) {
    cv::Mat img(p.height, p.width, CV_8UC3, cv::Scalar(255, 255, 255));
    // The legend's column is as wide as its longest name.
    int legend = 0;
    for (const auto& s : p.series) {
        int base = 0;
        legend = std::max(legend, cv::getTextSize(s.name, cv::FONT_HERSHEY_SIMPLEX, 0.42, 1, &base).width);
    }
    const int left = 80, right = std::max(190, 42 + legend + 12), top = 50, bottom = 60;
    const int pw = p.width - left - right, ph = p.height - top - bottom;
    double xlo = INFINITY, xhi = -INFINITY, ylo = INFINITY, yhi = -INFINITY;
    for (const auto& s : p.series)
        for (auto [x, y] : s.points) {
            if ((p.log_x && !(x > 0)) || (p.log_y && !(y > 0)) || !std::isfinite(x) || !std::isfinite(y)) continue;
            xlo = std::min(xlo, x), xhi = std::max(xhi, x), ylo = std::min(ylo, y), yhi = std::max(yhi, y);
        }
    // No point to show: an empty frame of 0..1 (1..10 on a log axis).
    if (!(xlo <= xhi)) xlo = p.log_x ? 1 : 0, xhi = p.log_x ? 10 : 1;
    if (!(ylo <= yhi)) ylo = p.log_y ? 1 : 0, yhi = p.log_y ? 10 : 1;
    auto widen = [](double& lo, double& hi, bool log) {
        if (log) {
            lo /= 1.3, hi *= 1.3;
        } else {
            // A range of one value (or one that rounding made a hair wide) gets a margin
            // of its own size: else the ticks' step would be below the values' resolution.
            const double scale = std::max({1.0, std::fabs(lo), std::fabs(hi)});
            double m = (hi - lo) * 0.06;
            if (!(m > 1e-9 * scale)) m = 0.05 * scale;
            lo -= m, hi += m;
        }
    };
    widen(xlo, xhi, p.log_x);
    widen(ylo, yhi, p.log_y);
    auto X = [&](double x) {
        double f = p.log_x ? (std::log10(x) - std::log10(xlo)) / (std::log10(xhi) - std::log10(xlo))
                           : (x - xlo) / (xhi - xlo);
        return left + static_cast<int>(std::lround(f * pw));
    };
    auto Y = [&](double y) {
        double f = p.log_y ? (std::log10(y) - std::log10(ylo)) / (std::log10(yhi) - std::log10(ylo))
                           : (y - ylo) / (yhi - ylo);
        return top + ph - static_cast<int>(std::lround(f * ph));
    };
    const auto font = cv::FONT_HERSHEY_SIMPLEX;
    const cv::Scalar grey(200, 200, 200), black(0, 0, 0);
    for (double t : ticks(xlo, xhi, p.log_x)) {
        cv::line(img, {X(t), top}, {X(t), top + ph}, grey, 1);
        cv::putText(img, tick_label(t), {X(t) - 14, top + ph + 18}, font, 0.42, black, 1, cv::LINE_AA);
    }
    for (double t : ticks(ylo, yhi, p.log_y)) {
        cv::line(img, {left, Y(t)}, {left + pw, Y(t)}, grey, 1);
        cv::putText(img, tick_label(t), {8, Y(t) + 4}, font, 0.42, black, 1, cv::LINE_AA);
    }
    cv::rectangle(img, {left, top}, {left + pw, top + ph}, black, 1);
    cv::putText(img, p.title, {left, 18}, font, 0.5, black, 1, cv::LINE_AA);
    cv::putText(img, p.xlabel, {left + pw / 2 - 60, p.height - 15}, font, 0.5, black, 1, cv::LINE_AA);
    cv::putText(img, p.ylabel, {8, top - 12}, font, 0.45, black, 1, cv::LINE_AA);
    int ly = top + 10;
    for (const auto& s : p.series) {
        cv::Scalar c(s.rgb[2], s.rgb[1], s.rgb[0]);
        std::vector<cv::Point> pts;
        for (auto [x, y] : s.points) {
            if ((p.log_x && !(x > 0)) || (p.log_y && !(y > 0)) || !std::isfinite(x) || !std::isfinite(y)) continue;
            pts.push_back({X(x), Y(y)});
        }
        if (s.lines)
            for (size_t i = 1; i < pts.size(); ++i) {
                if (s.dashed) {
                    cv::Point a = pts[i - 1], b = pts[i];
                    int n = std::max(1, static_cast<int>(cv::norm(b - a) / 8));
                    for (int k = 0; k < n; k += 2)
                        cv::line(img, a + (b - a) * k / n, a + (b - a) * std::min(k + 1, n) / n, c, 2, cv::LINE_AA);
                } else {
                    cv::line(img, pts[i - 1], pts[i], c, 2, cv::LINE_AA);
                }
            }
        if (s.markers)
            for (auto q : pts) cv::circle(img, q, 4, c, cv::FILLED, cv::LINE_AA);
        cv::line(img, {left + pw + 12, ly}, {left + pw + 36, ly}, c, 2, cv::LINE_AA);
        cv::circle(img, {left + pw + 24, ly}, 4, c, cv::FILLED, cv::LINE_AA);
        cv::putText(img, s.name, {left + pw + 42, ly + 5}, font, 0.42, black, 1, cv::LINE_AA);
        ly += 20;
    }
    if (!cv::imwrite(path, img)) fail(path + ": cannot write plot");
}

}  // namespace mvr
