// Labels beyond the voxels: which names and terminology codes a label map's values carry
// (label description files, TotalSegmentator's classes), TotalSegmentator's folder of
// per-class masks as one label map, and the automatic grouping of labels into tissues
// (data/label_groups.tsv, compiled in). No VTK; the grouping needs no file at run time.
#pragma once

#include <map>
#include <string>
#include <vector>

#include "loaders/image_io.h"

namespace mvr {

// ---- Label description files (label_files.cpp; load_label_descriptions is in image_io.h)

// The format load_label_descriptions found in a file: "ITK-SNAP label description",
// "3D Slicer colour table", "FreeSurfer colour LUT", "index name code (AAL)",
// "index name", or "TotalSegmentator class list".
std::string label_description_format(const std::string& path);

// The text mvr writes for `labels` as an ITK-SNAP label description file (label 0 is the
// "Clear Label" line, written once even when `labels` holds a value 0).
std::string itksnap_label_text(const std::vector<LabelInfo>& labels);

// ---- TotalSegmentator (totalseg.cpp)

// The classes of TotalSegmentator v2's task "total", in its class order: element i is label
// value i + 1 of its multi-label output (117 classes).
const std::vector<std::string>& totalseg_total_classes();
// Those classes as label descriptions (value, name; colours from the group table's presets).
std::vector<LabelInfo> totalseg_total_labels();
// Built-in label name tables usable in place of a file: "totalsegmentator" and
// "totalsegmentator:total" (the same). Empty for any other name.
std::vector<LabelInfo> builtin_label_names(const std::string& name);
bool is_builtin_label_names(const std::string& name);

// A folder holding only NIfTI masks (*.nii, *.nii.gz; TotalSegmentator's default output), at
// least one of them.
bool is_mask_folder(const std::string& dir);
// Reads such a folder as one label map: each file is one class named after the file (without
// .nii/.nii.gz); a class of the "total" task gets its value there, other classes the values
// after 117 in file-name order. Non-zero voxels of a mask are the class. All masks must share
// one grid (an error names the first that does not). A voxel in two masks keeps the class with
// the larger value and is counted in a note. Fills `segments` with the classes found.
LoadedImage load_mask_folder(const std::string& dir, const LoadOptions& options = {});

// ---- Automatic grouping (label_groups.cpp)

struct LabelGroupDef {
    std::string name;         // "muscle", "bone", ..., "skip"
    std::string preset;       // "mvr-muscle"; "-" for skip
    std::string description;
};

struct LabelAssignment {
    int value = 0;
    std::string name;   // the label's name ("" when it has none)
    std::string group;  // a LabelGroupDef name
    std::string why;    // "name \"liver\"", "code SCT:272673000 (Bone)", "word \"bone\"", ...
};

// The groups of the table, in drawing order (skip last).
const std::vector<LabelGroupDef>& label_groups();
// The table's source, for messages ("data/label_groups.tsv").
const char* label_groups_source();
// The group of one label from its name and terminology code; never fails ("other" when
// nothing matches or the label has no name).
LabelAssignment group_label(const LabelInfo& label);
// Groups every value in `values` (the labels present in a label map; 0 is never grouped),
// with `names` describing them. `moves` maps a label name or decimal value to a group and
// wins over the table; a move naming no label or an unknown group throws (the caller adds
// the config's file and line).
std::vector<LabelAssignment> group_labels(const std::vector<int64_t>& values,
                                          const std::vector<LabelInfo>& names,
                                          const std::map<std::string, std::string>& moves = {});

// The distinct non-zero values of an integer label grid, ascending.
std::vector<int64_t> label_values_present(const Grid& labels);

}  // namespace mvr
