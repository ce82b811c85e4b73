// The histogram of one tissue's CT values inside its mask, for the TF editor's background.
// OpenCV's calcHist over the voxels of the volume's crop box whose mask is at least one half
// (all of the crop box for a volume without a mask). No VTK, no ImGui.
#pragma once

#include <cstddef>
#include <vector>

#include "plugin/core/volume.h"

namespace mvr::viewer {

struct Histogram {
    double lo = 0, hi = 1;            // the value range the bins cover
    std::vector<double> counts;       // voxels per bin
    std::vector<float> log_norm;      // log(1 + count) / log(1 + max count): 0..1, for drawing
    size_t voxels = 0;                // voxels counted (inside the mask)
    double data_lo = 0, data_hi = 0;  // smallest and largest value counted
};

// `bins` bins over [lo, hi]; lo >= hi: over the range of the values inside the mask.
Histogram tissue_histogram(const RenderVolume& v, int bins = 256, double lo = 0, double hi = 0);

}  // namespace mvr::viewer
