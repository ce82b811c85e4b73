// Empty-space skipping: each volume's bricks (per-brick scalar range and mask maximum) and
// which of them its transfer function makes visible (tables_internal.h).
#include <algorithm>
#include <cmath>

#include "plugin/core/runtime_internal.h"
#include "plugin/core/tables_internal.h"

namespace mvr::detail {

using kernel::kBrick;

namespace {

template <typename T>
void brick_ranges(const Grid& g, const IndexBox& crop, const uint8_t* mask, BrickData& b) {
    const T* d = reinterpret_cast<const T*>(g.data->data());
    auto cs = crop.size();
    for (int a = 0; a < 3; ++a) b.bdims[a] = (cs[a] + kBrick - 1) / kBrick;
    size_t n = static_cast<size_t>(b.bdims[0]) * b.bdims[1] * b.bdims[2];
    b.lo.assign(n, INFINITY);
    b.hi.assign(n, -INFINITY);
    b.mmax.assign(n, mask ? 0 : 255);
    // Each voxel updates the bricks whose extended range [B*i - 1, B*(i+1)] ... holds it:
    // its own brick, and the previous one along an axis when it sits on that brick's border.
    for (int k = 0; k < cs[2]; ++k)
        for (int j = 0; j < cs[1]; ++j) {
            const T* row = d + g.index(crop.lo[0], crop.lo[1] + j, crop.lo[2] + k);
            const uint8_t* mrow = mask ? mask + (static_cast<size_t>(k) * cs[1] + j) * cs[0] : nullptr;
            int bk[2] = {k / kBrick, (k % kBrick == 0 && k > 0) ? k / kBrick - 1 : -1};
            int bj[2] = {j / kBrick, (j % kBrick == 0 && j > 0) ? j / kBrick - 1 : -1};
            for (int i = 0; i < cs[0]; ++i) {
                float v = static_cast<float>(row[i]);
                uint8_t m = mrow ? mrow[i] : 255;
                int bi[2] = {i / kBrick, (i % kBrick == 0 && i > 0) ? i / kBrick - 1 : -1};
                for (int z : bk) {
                    if (z < 0) continue;
                    for (int y : bj) {
                        if (y < 0) continue;
                        for (int x : bi) {
                            if (x < 0) continue;
                            size_t q = (static_cast<size_t>(z) * b.bdims[1] + y) * b.bdims[0] + x;
                            if (v == v) {
                                b.lo[q] = std::min(b.lo[q], v);
                                b.hi[q] = std::max(b.hi[q], v);
                            }
                            b.mmax[q] = std::max(b.mmax[q], m);
                        }
                    }
                }
            }
        }
}

// The bricks of v, computed.
BrickEntry brick_entry(const RenderVolume& v) {
    auto b = std::make_shared<BrickData>();
    const Grid& g = *v.grid;
    const uint8_t* m = v.mask ? v.mask->data() : nullptr;
    switch (g.type) {
        case ScalarType::UInt8: brick_ranges<uint8_t>(g, v.crop, m, *b); break;
        case ScalarType::Int8: brick_ranges<int8_t>(g, v.crop, m, *b); break;
        case ScalarType::UInt16: brick_ranges<uint16_t>(g, v.crop, m, *b); break;
        case ScalarType::Int16: brick_ranges<int16_t>(g, v.crop, m, *b); break;
        case ScalarType::UInt32: brick_ranges<uint32_t>(g, v.crop, m, *b); break;
        case ScalarType::Int32: brick_ranges<int32_t>(g, v.crop, m, *b); break;
        case ScalarType::Float32: brick_ranges<float>(g, v.crop, m, *b); break;
        case ScalarType::Float64: brick_ranges<double>(g, v.crop, m, *b); break;
    }
    BrickEntry e;
    e.grid_data = v.grid->data;
    if (v.mask) e.mask_data = v.mask;
    e.data = b;
    return e;
}

}  // namespace

std::shared_ptr<const BrickData> bricks_for(const RenderVolume& v) {
    BrickKey key{v.grid->data.get(), v.mask ? v.mask.get() : nullptr, v.crop.lo, v.crop.hi};
    // An entry whose grid or mask is gone is stale even where another has come to its address.
    auto valid = [&](const BrickEntry& e) {
        return !e.grid_data.expired() && (!v.mask || !e.mask_data.expired()) && e.grid_data.lock() == v.grid->data &&
               (!v.mask || e.mask_data.lock() == v.mask);
    };
    return runtime().bricks.get(key, valid, [&] { return brick_entry(v); }).data;
}

void brick_visibility(const RenderVolume& v, const std::string& tf_key, kernel::VolumeSetup& s) {
    auto b = bricks_for(v);
    for (int a = 0; a < 3; ++a) {
        s.bdims[a] = b->bdims[a];
        s.crop_lo[a] = v.crop.lo[a];
    }
    const Grid& g = *v.grid;
    auto key = std::make_pair(b.get(), table_key(tf_key, {g.rescale_slope, g.rescale_intercept}));
    const VisEntry e = runtime().visibility.get(key, [&] {
        auto vis = std::make_shared<std::vector<uint8_t>>(b->lo.size(), 0);
        size_t visible = 0;
        for (size_t q = 0; q < b->lo.size(); ++q) {
            if (b->mmax[q] == 0 || !(b->lo[q] <= b->hi[q])) continue;
            double x0 = b->lo[q] * g.rescale_slope + g.rescale_intercept;
            double x1 = b->hi[q] * g.rescale_slope + g.rescale_intercept;
            if (x0 > x1) std::swap(x0, x1);
            if (v.tf.max_opacity(x0, x1) > 0) {
                (*vis)[q] = 1;
                ++visible;
            }
        }
        return VisEntry{b, vis, visible};
    });
    s.brick_visible = e.visible;  // shared, not copied
    // Skipping pays only where a good part of the box is empty.
    s.skip = kernel::skipping_enabled() && e.count < 0.85 * static_cast<double>(b->lo.size());
}

}  // namespace mvr::detail
