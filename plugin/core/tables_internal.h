// Internal to plugin/core's CPU backend (not a public header: no client outside plugin/core
// includes it).
// The tables a volume's set-up takes from the transfer function, and the bricks of empty-space
// skipping: built on a change of their inputs only, kept in the caches of runtime_internal.h.
#pragma once

#include <array>
#include <cstdint>
#include <initializer_list>
#include <memory>
#include <string>
#include <tuple>
#include <vector>

#include "plugin/core/kernel.h"
#include "plugin/core/volume.h"

namespace mvr::detail {

// The kernel's table of a transfer function (kernel.h, Lut): the entries of sample_tf_table
// laid out as the kernel reads them.
// premultiplied: also the packets' premultiplied copy (Lut::pm), which only volumes without a
// mask read (a masked volume's packets classify from the entries and the mask).
kernel::Lut build_lut(const TransferFunction& tf, const Grid& g, double ds, int n, bool premultiplied);

// Tables are rebuilt only when their inputs change (a transfer-function edit, a new step):
// building one costs 4096 evaluations of the piecewise-linear functions and of log/exp, which
// would dominate the frame time of small or distant volumes.
// A cache key: the transfer function's (TransferFunction::cache_key) and the numbers a table
// built from it depends on.
std::string table_key(const std::string& tf_key, std::initializer_list<double> extra);

// The tables of a volume by key (a cache hit shares the table, never copies it).
std::shared_ptr<const kernel::Lut> cached_lut(const TransferFunction& tf, const std::string& tf_key, const Grid& g,
                                              double ds, int n, bool premultiplied);
// Pre-integration tables likewise: n^2 segment integrals, rebuilt on a TF edit or a new step.
std::shared_ptr<const PreintegrationTable> cached_preintegration(const TransferFunction& tf,
                                                                 const std::string& tf_key, double ds, int n);

// Per-brick scalar range and mask maximum of a volume's crop box (each brick's voxels plus
// the one-voxel border that trilinear samples inside it can reach). Depends only on the data,
// so it is computed once per (grid, mask, crop) and kept; the transfer function decides per
// render which bricks are visible.
struct BrickData {
    int bdims[3];
    std::vector<float> lo, hi;   // stored values
    std::vector<uint8_t> mmax;   // mask maximum (255 without a mask)
};

struct BrickKey {
    const void* grid;
    const void* mask;
    std::array<int, 3> lo, hi;
    bool operator<(const BrickKey& o) const {
        return std::tie(grid, mask, lo, hi) < std::tie(o.grid, o.mask, o.lo, o.hi);
    }
};

struct BrickEntry {
    std::weak_ptr<const std::vector<uint8_t>> grid_data, mask_data;  // detect reuse of addresses
    std::shared_ptr<const BrickData> data;
};

// Which bricks can show anything under the volume's transfer function.
// Visibility depends on the bricks and the transfer function only, so it is kept per (bricks,
// TF) and recomputed when the TF is edited, not every frame.
struct VisEntry {
    std::shared_ptr<const BrickData> bricks;  // keeps the address from being reused
    std::shared_ptr<const std::vector<uint8_t>> visible;
    size_t count = 0;
};

// The volume's bricks (kept per grid, mask and crop box).
std::shared_ptr<const BrickData> bricks_for(const RenderVolume& v);
// The bricks of s that are visible under v's transfer function (s.brick_visible, s.bdims,
// s.crop_lo), and whether s skips the others (s.skip).
void brick_visibility(const RenderVolume& v, const std::string& tf_key, kernel::VolumeSetup& s);

}  // namespace mvr::detail
