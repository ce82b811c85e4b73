// Atlas-like scenes: one volume per label of the label map (and optionally per parcel of a
// label, along z), for scenes with 100+ volumes. Used by `"data": {"atlas": {...}}`.
#pragma once

#include <vector>

#include "loaders/image_io.h"
#include "plugin/core/grid.h"
#include "ui/scene/scene.h"

namespace mvr {

// One tissue per non-zero label present in `labels` (for the phantom: the labels of its
// muscle, bone and organ groups), with the group's transfer function in the label's colour.
std::vector<TissueDesc> atlas_tissues(const Grid& labels, const std::vector<LabelInfo>& names,
                                      bool phantom);

// Splits every kept masked volume of the plan into `parcels` slabs along the grid's z axis,
// each with its own crop box (bounding box of its mask voxels + 1) and mask.
void split_into_parcels(RenderPlan& plan, int parcels);

}  // namespace mvr
