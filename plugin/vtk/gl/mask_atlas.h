// Packing of many small 3D masks into few 3D textures (atlas pages), so that the number of
// volumes is not bounded by the 32 texture units of a stage: a page costs one unit whatever
// the number of masks in it. Pure arithmetic, no GL.
#pragma once

#include <array>
#include <string>
#include <vector>

namespace mvr::gl {

struct AtlasPlacement {
    int page = 0;
    std::array<int, 3> offset{0, 0, 0};  // voxel where the box starts in its page
};

struct AtlasLayout {
    std::vector<std::array<int, 3>> pages;   // size of each page, voxels
    std::vector<AtlasPlacement> placements;  // one per box, in input order
    std::string str() const;
};

// Packs boxes of the given sizes into pages no larger than max_size on any axis: layers along
// z (as deep as their deepest box), rows along y within a layer, boxes along x within a row,
// boxes taken deepest first. Boxes never overlap; a box of a page's size gets a page of its
// own. Throws mvr::Error when a box is larger than max_size or has a size below 1.
AtlasLayout pack_atlas(const std::vector<std::array<int, 3>>& sizes, int max_size);

}  // namespace mvr::gl
