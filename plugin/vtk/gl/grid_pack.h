// Packing of the CT boxes of many volumes into few 3D textures, for scenes with more distinct
// grids than a fragment stage has texture units: a vtkMultiVolume of 100 inputs hands the
// GL backend 100 vtkImageData, one grid each, and llvmpipe has 32 units.
//
// Each source grid's box (the union of the crop boxes of the volumes on it) is copied with a
// border of one voxel: its real neighbours where the grid has them, else the edge repeated,
// which is what a texture of that grid alone gives with ClampToEdge. So every texel a sample
// of the volume can read (trilinear or nearest, samples clamped into the crop box, a
// one-voxel axis reaching half a voxel out) holds the same value as in the grid's own
// texture. Boxes of one scalar type and rescale sit side by side in packed grids
// (pack_atlas's layout, mask_atlas.h); the volumes are rewritten to index into them: the crop
// box moves to the box's place, the transform takes the old index_to_world and the offset,
// so world positions, masks (crop-sized), tables and rescale are unchanged. Host code only.
#pragma once

#include <array>
#include <map>
#include <memory>
#include <vector>

#include "plugin/core/volume.h"

namespace mvr::gl {

class GridPacker {
  public:
    // `vols` with the grids of at most max_size - 2 voxels per axis packed into grids of at
    // most max_size per axis (larger grids stay as they are). The packed grids are kept and
    // reused while the source grids (by address, kept alive here) and their boxes stay the
    // same, so a cache keyed by Grid (the renderer's textures) uploads them once. The result
    // lives until the next pack() or clear().
    const std::vector<const RenderVolume*>& pack(const std::vector<const RenderVolume*>& vols,
                                                 int max_size);
    void clear();
    // Of the last pack(): source grids packed, packed grids made.
    int packed_sources() const { return static_cast<int>(sources_.size()); }
    int packed_grids() const { return static_cast<int>(packed_.size()); }

  private:
    struct Source {
        std::shared_ptr<const Grid> grid;  // kept alive: its address is the key
        IndexBox box;                      // the union of its volumes' crop boxes
        int packed = -1;                   // packed grid, or -1: left as it is
        std::array<int, 3> shift{0, 0, 0};  // packed index = source index + shift
    };
    std::vector<std::pair<const Grid*, std::array<int, 6>>> key_;  // source grids and boxes
    int key_max_ = 0;
    std::map<const Grid*, Source> sources_;
    std::vector<std::shared_ptr<const Grid>> packed_;
    std::vector<RenderVolume> volumes_;
    std::vector<const RenderVolume*> out_;
};

}  // namespace mvr::gl
