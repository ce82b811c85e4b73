#include "image.h"

#include <cmath>
#include <cstdio>
#include <limits>

#include "plugin/base/error.h"

namespace mvr {

Image over_background(const Image& im, const float bg[3]) {
    Image out(im.width, im.height);
    for (size_t p = 0; p < im.pixel_count(); ++p) {
        const float* s = &im.rgba[p * 4];
        float* d = &out.rgba[p * 4];
        float t = 1.0f - s[3];
        for (int c = 0; c < 3; ++c) d[c] = s[c] + t * bg[c];
        d[3] = 1.0f;
    }
    return out;
}

std::string ImageError::str() const {
    char buf[160];
    std::snprintf(buf, sizeof buf, "rmse %.3g, max abs %.3g, psnr %.1f dB%s", rmse, max_abs, psnr,
                  nan_count ? " (non-finite values!)" : "");
    return buf;
}

ImageError image_error(const Image& im, const Image& ref) {
    if (im.width != ref.width || im.height != ref.height)
        fail("image_error: sizes differ (" + std::to_string(im.width) + "x" +
             std::to_string(im.height) + " vs " + std::to_string(ref.width) + "x" +
             std::to_string(ref.height) + ")");
    ImageError e;
    double sum = 0;
    for (size_t i = 0; i < im.rgba.size(); ++i) {
        double a = im.rgba[i], b = ref.rgba[i];
        if (!std::isfinite(a) || !std::isfinite(b)) {
            ++e.nan_count;
            continue;
        }
        double d = std::fabs(a - b);
        sum += d * d;
        e.max_abs = std::max(e.max_abs, d);
    }
    e.rmse = im.rgba.empty() ? 0.0 : std::sqrt(sum / static_cast<double>(im.rgba.size()));
    e.psnr = e.rmse > 0 ? 20.0 * std::log10(1.0 / e.rmse) : std::numeric_limits<double>::infinity();
    return e;
}

size_t count_non_finite(const Image& im) {
    size_t n = 0;
    for (float v : im.rgba) n += !std::isfinite(v);
    return n;
}

size_t count_outside(const Image& im, float lo, float hi) {
    size_t n = 0;
    for (float v : im.rgba) n += !(v >= lo && v <= hi);
    return n;
}

}  // namespace mvr
