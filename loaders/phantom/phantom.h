// The embedded default scene: a segmented CT phantom of the pelvis and thighs, generated in
// memory, deterministic for given options.
#pragma once

#include <string>
#include <vector>

#include "loaders/image_io.h"  // LabelInfo (header only; mvr_phantom does not link the loaders)
#include "plugin/core/grid.h"

namespace mvr {

struct PhantomOptions {
    // Voxels along the longest axis (left-right); the other axes follow the body's
    // proportions. 32 .. 512.
    int size = 160;
    bool noise = true;     // deterministic quantum-noise-like texture (+-~12 HU)
    unsigned seed = 1;
    // Worker threads; 0 = one per hardware thread. The result does not depend on it.
    int threads = 0;
};

struct Phantom {
    Grid ct;                        // int16 Hounsfield units, LPS
    Grid labels;                    // uint8 label values on the same grid
    std::vector<LabelInfo> labels_info;  // value, name, colour of every label used
};

Phantom make_pelvis_phantom(const PhantomOptions& options = {});

// The label groups of the default tissue table: "muscle", "bone", "organs".
struct LabelGroup {
    std::string name;
    std::vector<int> labels;
};
std::vector<LabelGroup> phantom_label_groups();

}  // namespace mvr
