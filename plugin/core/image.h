// An RGBA image in linear, premultiplied floats, row 0 at the top, and the error measures
// that every speed figure is reported with (linear RGBA against a reference).
#pragma once

#include <string>
#include <vector>

namespace mvr {

struct Image {
    int width = 0, height = 0;
    std::vector<float> rgba;  // premultiplied, 4 floats per pixel, row-major from the top

    Image() = default;
    Image(int w, int h) : width(w), height(h), rgba(static_cast<size_t>(w) * h * 4, 0.0f) {}
    float* pixel(int x, int y) { return &rgba[(static_cast<size_t>(y) * width + x) * 4]; }
    const float* pixel(int x, int y) const {
        return &rgba[(static_cast<size_t>(y) * width + x) * 4];
    }
    size_t pixel_count() const { return static_cast<size_t>(width) * height; }
};

// The premultiplied image over an opaque background colour: rgb = C + (1 - A) bg, alpha 1.
Image over_background(const Image& im, const float background[3]);

struct ImageError {
    double rmse = 0;     // over all four channels of all pixels
    double max_abs = 0;  // largest channel difference
    double psnr = 0;     // 20 log10(1 / rmse) dB; infinite for identical images
    size_t nan_count = 0;  // non-finite values in either image
    std::string str() const;
};
// Error of `im` against `ref` in linear RGBA; images must have the same size.
ImageError image_error(const Image& im, const Image& ref);

// Counts NaN / Inf channel values and values outside [lo, hi].
size_t count_non_finite(const Image& im);
size_t count_outside(const Image& im, float lo, float hi);

}  // namespace mvr
