// Reading and writing images: NIfTI-1/2, NRRD (incl. 3D Slicer .seg.nrrd), MetaImage, VTK
// image data and 2D slice stacks. All of them produce a Grid in the one world convention of
// plugin/core/grid.h (LPS millimetres, index_to_world). Errors throw mvr::Error naming the
// file and what is wrong.
#pragma once

#include <array>
#include <functional>
#include <optional>
#include <string>
#include <vector>

#include "plugin/core/grid.h"

namespace mvr {

// Called with a fraction in [0, 1] during long loads; may be empty.
using ProgressFn = std::function<void(double)>;

enum class ImageFormat { Unknown, Nifti, Nrrd, MetaImage, Vti, Stack };
const char* format_name(ImageFormat f);
// From the path: .nii/.nii.gz -> Nifti, .nrrd/.nhdr -> Nrrd, .mha/.mhd -> MetaImage, .vti,
// a directory or a pattern containing '%' or '*' -> Stack.
ImageFormat format_from_path(const std::string& path);

struct StackOptions {
    // Image stacks carry no geometry: spacing (mm) and origin come from the config.
    Vec3 spacing{1, 1, 1};
    Vec3 origin{0, 0, 0};
    double rescale_slope = 1.0;
    double rescale_intercept = 0.0;
};

struct LoadOptions {
    StackOptions stack;
    ProgressFn progress;
};

// A segment of a 3D Slicer .seg.nrrd or a label description entry.
struct LabelInfo {
    int value = 0;
    std::string name;
    std::array<double, 3> color{1, 1, 1};  // in [0, 1]
    double opacity = 1.0;
    bool visible = true;
};

struct LoadedImage {
    Grid grid;
    ImageFormat format = ImageFormat::Unknown;
    std::vector<LabelInfo> segments;  // filled for .seg.nrrd
    std::vector<std::string> notes;   // e.g. "sform used (qform code 0)"
};

LoadedImage load_image(const std::string& path, const LoadOptions& options = {});

struct SaveOptions {
    bool compress = true;  // .nii.gz / gzip NRRD / compressed .mha; ignored where n/a
    // Stacks: slices are written as 16-bit PNG (or 8-bit for uint8 grids) named
    // slice_%04d.png; signed data is shifted by `stack_offset` so it fits uint16.
    double stack_offset = 0.0;
    std::vector<LabelInfo> segments;  // written as .seg.nrrd segment fields when given
};

// Writes by extension (.nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, .vti, or a directory for a
// PNG stack). Refuses to overwrite an existing file unless overwrite is true.
void save_image(const Grid& grid, const std::string& path, const SaveOptions& options = {},
                bool overwrite = false);

// Label description files: ITK-SNAP (.txt, "IDX R G B A VIS MSH "LABEL"") and 3D Slicer colour
// tables (.ctbl / .txt, "value name r g b a", 0-255). The format is detected from the content.
std::vector<LabelInfo> load_label_descriptions(const std::string& path);

// Nearest-neighbour resampling of a label grid onto `target`'s grid through world space.
// Voxels of target outside the label grid get 0. The result has the label grid's type.
Grid resample_labels_nearest(const Grid& labels, const Grid& target);

}  // namespace mvr
