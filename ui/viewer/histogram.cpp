#include "ui/viewer/histogram.h"

#include <algorithm>
#include <cmath>
#include <opencv2/core.hpp>
#include <opencv2/imgproc.hpp>

namespace mvr::viewer {

Histogram tissue_histogram(const RenderVolume& v, int bins, double lo, double hi) {
    Histogram h;
    bins = std::max(bins, 1);
    if (!v.grid || v.crop.empty()) {
        h.counts.assign(bins, 0.0);
        h.log_norm.assign(bins, 0.0f);
        return h;
    }
    const Grid& g = *v.grid;
    const auto size = v.crop.size();
    std::vector<float> values;
    values.reserve(v.crop.voxel_count() / 2);
    size_t m = 0;
    for (int k = v.crop.lo[2]; k <= v.crop.hi[2]; ++k)
        for (int j = v.crop.lo[1]; j <= v.crop.hi[1]; ++j)
            for (int i = v.crop.lo[0]; i <= v.crop.hi[0]; ++i, ++m) {
                if (v.mask && (*v.mask)[m] < 128) continue;
                double x = g.value(g.index(i, j, k));
                if (std::isfinite(x)) values.push_back(static_cast<float>(x));
            }
    (void)size;
    h.voxels = values.size();
    if (!values.empty()) {
        auto [a, b] = std::minmax_element(values.begin(), values.end());
        h.data_lo = *a;
        h.data_hi = *b;
    }
    if (!(hi > lo)) {
        lo = h.data_lo;
        hi = h.data_hi > h.data_lo ? h.data_hi : h.data_lo + 1;
    }
    h.lo = lo;
    h.hi = hi;
    h.counts.assign(bins, 0.0);
    h.log_norm.assign(bins, 0.0f);
    if (values.empty()) return h;
    cv::Mat src(1, static_cast<int>(values.size()), CV_32F, values.data());
    cv::Mat hist;
    const int channels[] = {0};
    const int sizes[] = {bins};
    // calcHist's upper bound is exclusive: values equal to hi go to the last bin here.
    const float range[] = {static_cast<float>(lo), static_cast<float>(hi)};
    const float* ranges[] = {range};
    cv::calcHist(&src, 1, channels, cv::Mat(), hist, 1, sizes, ranges, true, false);
    const float top = static_cast<float>(hi);
    const double at_top = static_cast<double>(std::count(values.begin(), values.end(), top));
    double mx = 0;
    for (int b = 0; b < bins; ++b) {
        h.counts[b] = hist.at<float>(b) + (b == bins - 1 ? at_top : 0.0);
        mx = std::max(mx, h.counts[b]);
    }
    for (int b = 0; b < bins; ++b)
        h.log_norm[b] =
            mx > 0 ? static_cast<float>(std::log1p(h.counts[b]) / std::log1p(mx)) : 0.0f;
    return h;
}

}  // namespace mvr::viewer
