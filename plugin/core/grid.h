// A regular grid of voxels and where it lies in the world.
//
// World convention (all loaders): LPS patient coordinates in millimetres, as DICOM and ITK use
// (x grows to the patient's Left, y to Posterior, z to Superior). `index_to_world` maps a
// continuous voxel index (i, j, k) -- voxel centres at integers -- to world: its columns are
// the direction cosines times the spacing, its last column the origin (centre of voxel 0,0,0).
// NIfTI (RAS) and NRRD files in other spaces are converted into this convention on load.
#pragma once

#include <array>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "plugin/base/math.h"

namespace mvr {

enum class ScalarType : uint8_t { UInt8, Int8, UInt16, Int16, UInt32, Int32, Float32, Float64 };

size_t scalar_size(ScalarType t);
const char* scalar_name(ScalarType t);  // "uint8", "int16", ...
bool scalar_is_integer(ScalarType t);

struct Grid {
    std::array<int, 3> dims{0, 0, 0};
    Mat4 index_to_world;
    ScalarType type = ScalarType::Int16;
    // Stored value v means v * rescale_slope + rescale_intercept (NIfTI scl_*, DICOM rescale).
    double rescale_slope = 1.0;
    double rescale_intercept = 0.0;
    // Voxels, x fastest, then y, then z. Shared, never copied per tissue.
    std::shared_ptr<std::vector<uint8_t>> data;

    size_t voxel_count() const {
        return static_cast<size_t>(dims[0]) * static_cast<size_t>(dims[1]) *
               static_cast<size_t>(dims[2]);
    }
    size_t bytes() const { return voxel_count() * scalar_size(type); }
    size_t index(int i, int j, int k) const {
        return (static_cast<size_t>(k) * dims[1] + j) * dims[0] + i;
    }

    template <typename T>
    T* as() {
        return reinterpret_cast<T*>(data->data());
    }
    template <typename T>
    const T* as() const {
        return reinterpret_cast<const T*>(data->data());
    }

    // Allocates zeroed storage for dims and type.
    void allocate();
    // Stored value at a voxel as double (slow; for tools and tests). Rescale not applied.
    double stored(size_t voxel) const;
    // Rescaled value at a voxel.
    double value(size_t voxel) const { return stored(voxel) * rescale_slope + rescale_intercept; }
    void set_stored(size_t voxel, double v);

    Vec3 spacing() const;  // length of each index_to_world column
    Vec3 origin() const { return {index_to_world(0, 3), index_to_world(1, 3), index_to_world(2, 3)}; }
    // Direction cosines as a 3x3 row-major array (columns are the axis directions).
    std::array<double, 9> direction() const;
    // Sets index_to_world from origin, spacing and direction cosines (row-major 3x3,
    // columns = axes).
    void set_geometry(Vec3 origin, Vec3 spacing, const std::array<double, 9>& direction);

    // Range of rescaled values; NaN voxels (float data) are skipped and counted.
    void value_range(double* lo, double* hi, size_t* nan_count = nullptr) const;
};

// True when both grids have the same dims and their index_to_world matrices agree within
// `tol` (relative to the spacing for the linear part, millimetres for the origin).
bool same_geometry(const Grid& a, const Grid& b, double tol = 1e-4);

}  // namespace mvr
