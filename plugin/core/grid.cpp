#include "grid.h"

#include <algorithm>
#include <cmath>
#include <limits>

namespace mvr {

size_t scalar_size(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8:
        case ScalarType::Int8: return 1;
        case ScalarType::UInt16:
        case ScalarType::Int16: return 2;
        case ScalarType::UInt32:
        case ScalarType::Int32:
        case ScalarType::Float32: return 4;
        case ScalarType::Float64: return 8;
    }
    return 1;
}

const char* scalar_name(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8: return "uint8";
        case ScalarType::Int8: return "int8";
        case ScalarType::UInt16: return "uint16";
        case ScalarType::Int16: return "int16";
        case ScalarType::UInt32: return "uint32";
        case ScalarType::Int32: return "int32";
        case ScalarType::Float32: return "float32";
        case ScalarType::Float64: return "float64";
    }
    return "?";
}

bool scalar_is_integer(ScalarType t) {
    return t != ScalarType::Float32 && t != ScalarType::Float64;
}

void Grid::allocate() { data = std::make_shared<std::vector<uint8_t>>(bytes(), uint8_t{0}); }

double Grid::stored(size_t v) const {
    const uint8_t* p = data->data();
    switch (type) {
        case ScalarType::UInt8: return p[v];
        case ScalarType::Int8: return reinterpret_cast<const int8_t*>(p)[v];
        case ScalarType::UInt16: return reinterpret_cast<const uint16_t*>(p)[v];
        case ScalarType::Int16: return reinterpret_cast<const int16_t*>(p)[v];
        case ScalarType::UInt32: return reinterpret_cast<const uint32_t*>(p)[v];
        case ScalarType::Int32: return reinterpret_cast<const int32_t*>(p)[v];
        case ScalarType::Float32: return reinterpret_cast<const float*>(p)[v];
        case ScalarType::Float64: return reinterpret_cast<const double*>(p)[v];
    }
    return 0;
}

void Grid::set_stored(size_t v, double x) {
    uint8_t* p = data->data();
    switch (type) {
        case ScalarType::UInt8: p[v] = static_cast<uint8_t>(x); break;
        case ScalarType::Int8: reinterpret_cast<int8_t*>(p)[v] = static_cast<int8_t>(x); break;
        case ScalarType::UInt16: reinterpret_cast<uint16_t*>(p)[v] = static_cast<uint16_t>(x); break;
        case ScalarType::Int16: reinterpret_cast<int16_t*>(p)[v] = static_cast<int16_t>(x); break;
        case ScalarType::UInt32: reinterpret_cast<uint32_t*>(p)[v] = static_cast<uint32_t>(x); break;
        case ScalarType::Int32: reinterpret_cast<int32_t*>(p)[v] = static_cast<int32_t>(x); break;
        case ScalarType::Float32: reinterpret_cast<float*>(p)[v] = static_cast<float>(x); break;
        case ScalarType::Float64: reinterpret_cast<double*>(p)[v] = x; break;
    }
}

Vec3 Grid::spacing() const {
    Vec3 s;
    for (int c = 0; c < 3; ++c)
        s[c] = length({index_to_world(0, c), index_to_world(1, c), index_to_world(2, c)});
    return s;
}

std::array<double, 9> Grid::direction() const {
    Vec3 s = spacing();
    std::array<double, 9> d{};
    for (int r = 0; r < 3; ++r)
        for (int c = 0; c < 3; ++c) d[r * 3 + c] = s[c] > 0 ? index_to_world(r, c) / s[c] : 0;
    return d;
}

void Grid::set_geometry(Vec3 origin, Vec3 spacing, const std::array<double, 9>& dir) {
    index_to_world = Mat4{};
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) index_to_world(r, c) = dir[r * 3 + c] * spacing[c];
        index_to_world(r, 3) = origin[r];
    }
}

void Grid::value_range(double* lo, double* hi, size_t* nan_count) const {
    double a = std::numeric_limits<double>::infinity(), b = -a;
    size_t nans = 0;
    size_t n = voxel_count();
    for (size_t v = 0; v < n; ++v) {
        double x = stored(v);
        if (std::isnan(x)) {
            ++nans;
            continue;
        }
        a = std::min(a, x);
        b = std::max(b, x);
    }
    if (a > b) a = b = 0;
    double ra = a * rescale_slope + rescale_intercept, rb = b * rescale_slope + rescale_intercept;
    *lo = std::min(ra, rb);
    *hi = std::max(ra, rb);
    if (nan_count) *nan_count = nans;
}

bool same_geometry(const Grid& a, const Grid& b, double tol) {
    if (a.dims != b.dims) return false;
    Vec3 s = a.spacing();
    double scale = std::max({s.x, s.y, s.z, 1e-12});
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c)
            if (std::fabs(a.index_to_world(r, c) - b.index_to_world(r, c)) > tol * scale)
                return false;
        if (std::fabs(a.index_to_world(r, 3) - b.index_to_world(r, 3)) > tol * scale) return false;
    }
    return true;
}

}  // namespace mvr
