// Splitting a label map into tissue volumes: each tissue (a named set of label values) gets
// the bounding box of its voxels padded by one voxel (its crop box) and a crop-sized mask.
// The CT voxels are not copied: tissues keep a crop box into the one shared CT grid.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <vector>

#include "plugin/core/grid.h"
#include "plugin/core/volume.h"

namespace mvr {

struct TissueLabels {
    std::string name;
    std::vector<int> labels;
    bool build_mask = true;  // false for invisible tissues: counted, but no mask is built
};

struct TissueSplit {
    std::string name;
    std::vector<int> labels;
    size_t voxels = 0;  // label voxels of this tissue
    IndexBox crop;      // bounding box of those voxels + 1 voxel, clipped to the grid
    std::shared_ptr<std::vector<uint8_t>> mask;  // crop-sized, 255 inside, 0 outside; or null
    std::vector<int> absent_labels;              // labels of this tissue with no voxels
};

struct SplitResult {
    std::vector<TissueSplit> tissues;      // one per request, in order
    std::map<int64_t, size_t> histogram;   // label value -> voxel count (0 included)
    std::vector<int64_t> unassigned;       // non-zero labels present but in no tissue
};

// Labels must be an integer grid. A label listed by two tissues is an error (naming both).
SplitResult split_tissues(const Grid& labels, const std::vector<TissueLabels>& tissues);

}  // namespace mvr
