// An RGBA image in linear, premultiplied floats, row 0 at the top, and the error measures
// that every speed figure is reported with (linear RGBA against a reference).
#pragma once

#include <memory>
#include <new>
#include <string>
#include <utility>
#include <vector>

namespace mvr {

// An allocator whose blocks start on a cache line (64 bytes) and fill whole lines: nothing
// else shares a line with them. For what the CPU backend's threads write while the others
// read or write next to it: its per-thread scratch (packets, box tests, lane lists), small
// blocks that malloc can put on one line with other small blocks (the other thread's
// scratch); at three cubes 8 apart the tile loop and the slab tests took twice their
// one-thread time on two threads before.
template <typename T>
struct LineAllocator : std::allocator<T> {
    static constexpr size_t kLine = 64;
    template <typename U>
    struct rebind {
        using other = LineAllocator<U>;
    };
    LineAllocator() = default;
    template <typename U>
    LineAllocator(const LineAllocator<U>&) {}
    T* allocate(size_t n) {
        const size_t bytes = (n * sizeof(T) + kLine - 1) / kLine * kLine;
        return static_cast<T*>(::operator new(bytes, std::align_val_t{kLine}));
    }
    void deallocate(T* p, size_t) noexcept { ::operator delete(p, std::align_val_t{kLine}); }
};
template <typename T>
using LineVector = std::vector<T, LineAllocator<T>>;

// A LineAllocator whose elements are default-initialised: a vector resized with it leaves
// floats unwritten (Image's kUninitialised), where std::allocator would zero them. The CPU
// backend's threads write the pixels of neighbouring 16-pixel tiles (256 bytes a row), and
// with malloc's 16-byte alignment each tile row shared a cache line with the next tile's,
// which another thread was writing.
template <typename T>
struct DefaultInitAllocator : LineAllocator<T> {
    template <typename U>
    struct rebind {
        using other = DefaultInitAllocator<U>;
    };
    DefaultInitAllocator() = default;
    template <typename U>
    DefaultInitAllocator(const DefaultInitAllocator<U>&) {}
    template <typename U>
    void construct(U* p) {
        ::new (static_cast<void*>(p)) U;
    }
    template <typename U, typename... Args>
    void construct(U* p, Args&&... args) {
        ::new (static_cast<void*>(p)) U(std::forward<Args>(args)...);
    }
};

struct Image {
    int width = 0, height = 0;
    // premultiplied, 4 floats per pixel, row-major from the top
    std::vector<float, DefaultInitAllocator<float>> rgba;

    Image() = default;
    Image(int w, int h) : width(w), height(h), rgba(static_cast<size_t>(w) * h * 4, 0.0f) {}
    // Pixels left unwritten, for a renderer that writes every one (the CPU backend: clearing
    // 4 MB first cost a tenth of a small frame).
    struct Uninitialised {};
    static constexpr Uninitialised kUninitialised{};
    Image(int w, int h, Uninitialised) : width(w), height(h) { rgba.resize(static_cast<size_t>(w) * h * 4); }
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
