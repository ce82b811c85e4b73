// Nearest-neighbour resampling of label maps through world space.
#include <cmath>
#include <cstring>

#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace mvr {

namespace {

// Copies elements of T (the label type's size; the bit pattern is all that matters).
template <typename T>
void resample_rows(const Grid& labels, const Mat4& A, Grid& out) {
    const T* src = reinterpret_cast<const T*>(labels.data->data());
    T* dst = reinterpret_cast<T*>(out.data->data());
    const int nx = labels.dims[0], ny = labels.dims[1], nz = labels.dims[2];
    // One step along target i moves the label index by A's first column.
    const double sx = A(0, 0), sy = A(1, 0), sz = A(2, 0);
    size_t o = 0;
    for (int k = 0; k < out.dims[2]; ++k) {
        for (int j = 0; j < out.dims[1]; ++j) {
            double x0 = A(0, 1) * j + A(0, 2) * k + A(0, 3);
            double y0 = A(1, 1) * j + A(1, 2) * k + A(1, 3);
            double z0 = A(2, 1) * j + A(2, 2) * k + A(2, 3);
            for (int i = 0; i < out.dims[0]; ++i, ++o) {
                // x0 + i * sx rather than a running sum: no drift along long rows.
                double x = std::floor(x0 + i * sx + 0.5);
                double y = std::floor(y0 + i * sy + 0.5);
                double z = std::floor(z0 + i * sz + 0.5);
                if (x < 0 || y < 0 || z < 0 || x >= nx || y >= ny || z >= nz) {
                    dst[o] = 0;
                    continue;
                }
                dst[o] = src[(static_cast<size_t>(z) * ny + static_cast<size_t>(y)) * nx +
                             static_cast<size_t>(x)];
            }
        }
    }
}

}  // namespace

Grid resample_labels_nearest(const Grid& labels, const Grid& target) {
    if (!labels.data || labels.data->size() != labels.bytes() || labels.voxel_count() == 0)
        fail("resample_labels_nearest: the label grid has no voxel data");
    for (int a = 0; a < 3; ++a)
        if (target.dims[a] <= 0) fail("resample_labels_nearest: the target grid has no voxels");
    bool ok = false;
    Mat4 inv = inverse(labels.index_to_world, &ok);
    if (!ok) fail("resample_labels_nearest: the label grid's geometry is singular");
    // Target index -> label index, composed once.
    Mat4 A = inv * target.index_to_world;

    Grid out;
    out.dims = target.dims;
    out.index_to_world = target.index_to_world;
    out.type = labels.type;
    out.rescale_slope = labels.rescale_slope;
    out.rescale_intercept = labels.rescale_intercept;

    // Same grid: the labels already are the answer; share the voxels, as grids do.
    if (labels.dims == target.dims && max_abs_diff(A, Mat4::identity()) < 1e-9) {
        out.data = labels.data;
        return out;
    }
    out.allocate();
    switch (scalar_size(labels.type)) {
        case 1:
            resample_rows<uint8_t>(labels, A, out);
            break;
        case 2:
            resample_rows<uint16_t>(labels, A, out);
            break;
        case 4:
            resample_rows<uint32_t>(labels, A, out);
            break;
        default:
            resample_rows<uint64_t>(labels, A, out);
            break;
    }
    return out;
}

}  // namespace mvr
