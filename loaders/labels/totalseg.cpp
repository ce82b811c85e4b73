// TotalSegmentator's output as mvr label maps: its v2 "total" class list (the multi-label
// file's values) and its default output, a folder of one NIfTI mask per class.
#include <algorithm>
#include <filesystem>
#include <map>
#include <type_traits>

#include "loaders/labels/labels.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr {

const std::vector<std::string>& totalseg_total_classes() {
    // TotalSegmentator v2, task "total" (totalsegmentator/map_to_binary.py, class_map
    // "total"): value i + 1 is element i.
    static const std::vector<std::string> classes = [] {
        std::vector<std::string> c = {
            "spleen", "kidney_right", "kidney_left", "gallbladder", "liver", "stomach",
            "pancreas", "adrenal_gland_right", "adrenal_gland_left", "lung_upper_lobe_left",
            "lung_lower_lobe_left", "lung_upper_lobe_right", "lung_middle_lobe_right",
            "lung_lower_lobe_right", "esophagus", "trachea", "thyroid_gland", "small_bowel",
            "duodenum", "colon", "urinary_bladder", "prostate", "kidney_cyst_left",
            "kidney_cyst_right", "sacrum", "vertebrae_S1", "vertebrae_L5", "vertebrae_L4",
            "vertebrae_L3", "vertebrae_L2", "vertebrae_L1"};
        for (int t = 12; t >= 1; --t) c.push_back("vertebrae_T" + std::to_string(t));
        for (int v = 7; v >= 1; --v) c.push_back("vertebrae_C" + std::to_string(v));
        for (const char* n :
             {"heart", "aorta", "pulmonary_vein", "brachiocephalic_trunk",
              "subclavian_artery_right", "subclavian_artery_left", "common_carotid_artery_right",
              "common_carotid_artery_left", "brachiocephalic_vein_left",
              "brachiocephalic_vein_right", "atrial_appendage_left", "superior_vena_cava",
              "inferior_vena_cava", "portal_vein_and_splenic_vein", "iliac_artery_left",
              "iliac_artery_right", "iliac_vena_left", "iliac_vena_right", "humerus_left",
              "humerus_right", "scapula_left", "scapula_right", "clavicula_left",
              "clavicula_right", "femur_left", "femur_right", "hip_left", "hip_right",
              "spinal_cord", "gluteus_maximus_left", "gluteus_maximus_right",
              "gluteus_medius_left", "gluteus_medius_right", "gluteus_minimus_left",
              "gluteus_minimus_right", "autochthon_left", "autochthon_right", "iliopsoas_left",
              "iliopsoas_right", "brain", "skull"})
            c.push_back(n);
        for (const char* side : {"left", "right"})
            for (int r = 1; r <= 12; ++r)
                c.push_back(std::string("rib_") + side + "_" + std::to_string(r));
        c.push_back("sternum");
        c.push_back("costal_cartilages");
        return c;
    }();
    return classes;
}

std::vector<LabelInfo> totalseg_total_labels() {
    std::vector<LabelInfo> out;
    const auto& c = totalseg_total_classes();
    for (size_t i = 0; i < c.size(); ++i) {
        LabelInfo L;
        L.value = static_cast<int>(i + 1);
        L.name = c[i];
        out.push_back(L);
    }
    return out;
}

bool is_builtin_label_names(const std::string& name) {
    return name == "totalsegmentator" || name == "totalsegmentator:total";
}

std::vector<LabelInfo> builtin_label_names(const std::string& name) {
    if (is_builtin_label_names(name)) return totalseg_total_labels();
    return {};
}

namespace {

// "liver.nii.gz" -> "liver"; "" when not a NIfTI name.
std::string nifti_stem(const std::string& file) {
    for (const char* ext : {".nii.gz", ".nii"}) {
        std::string e = ext;
        if (file.size() > e.size() && file.compare(file.size() - e.size(), e.size(), e) == 0)
            return file.substr(0, file.size() - e.size());
    }
    return "";
}

std::vector<std::pair<std::string, std::string>> mask_files(const std::string& dir) {
    std::vector<std::pair<std::string, std::string>> out;  // (class name, path)
    std::error_code ec;
    if (!fs::is_directory(dir, ec)) return out;
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        std::string f = e.path().filename().string();
        if (f.empty() || f[0] == '.') continue;
        if (!e.is_regular_file(ec)) continue;
        std::string stem = nifti_stem(f);
        if (stem.empty()) return {};  // something else in the folder: not a mask folder
        out.emplace_back(stem, e.path().string());
    }
    std::sort(out.begin(), out.end());
    return out;
}

}  // namespace

bool is_mask_folder(const std::string& dir) { return !mask_files(dir).empty(); }

LoadedImage load_mask_folder(const std::string& dir, const LoadOptions& options) {
    auto files = mask_files(dir);
    if (files.empty()) fail(dir + ": not a folder of NIfTI masks (*.nii, *.nii.gz)");
    std::map<std::string, int> total;
    const auto& classes = totalseg_total_classes();
    for (size_t i = 0; i < classes.size(); ++i) total[classes[i]] = static_cast<int>(i + 1);
    // Values: the "total" class value, else 118, 119, ... in file-name order.
    std::vector<int> value(files.size());
    int next = static_cast<int>(classes.size()) + 1;
    size_t extra = 0;
    for (size_t f = 0; f < files.size(); ++f) {
        auto it = total.find(files[f].first);
        value[f] = it != total.end() ? it->second : next++;
        extra += it == total.end();
    }
    LoadedImage out;
    out.format = ImageFormat::Nifti;
    Grid& g = out.grid;
    size_t overlaps = 0;
    std::vector<size_t> counts(files.size(), 0);
    for (size_t f = 0; f < files.size(); ++f) {
        const std::string& path = files[f].second;
        LoadOptions lo;
        LoadedImage m = load_image(path, lo);
        if (f == 0) {
            g = m.grid;
            g.type = next - 1 > 255 ? ScalarType::UInt16 : ScalarType::UInt8;
            g.rescale_slope = 1;
            g.rescale_intercept = 0;
            g.allocate();
        } else if (!same_geometry(m.grid, g)) {
            fail(path + ": mask grid (" + std::to_string(m.grid.dims[0]) + "x" +
                 std::to_string(m.grid.dims[1]) + "x" + std::to_string(m.grid.dims[2]) +
                 ") differs from " + files[0].second + " (" + std::to_string(g.dims[0]) + "x" +
                 std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) +
                 "); the masks of one folder must share one grid");
        }
        const int v = value[f];
        // Masks are 0/1 bytes as a rule (TotalSegmentator writes uint8): a byte loop; any
        // other type through the generic accessors.
        auto merge = [&](auto* out) {
            using O = std::remove_pointer_t<decltype(out)>;
            const size_t n = g.voxel_count();
            if (m.grid.type == ScalarType::UInt8 || m.grid.type == ScalarType::Int8) {
                const uint8_t* in = m.grid.data->data();
                for (size_t i = 0; i < n; ++i) {
                    if (!in[i]) continue;
                    ++counts[f];
                    if (out[i]) {
                        ++overlaps;
                        if (out[i] > v) continue;
                    }
                    out[i] = static_cast<O>(v);
                }
            } else {
                for (size_t i = 0; i < n; ++i) {
                    if (m.grid.stored(i) == 0) continue;
                    ++counts[f];
                    if (out[i]) {
                        ++overlaps;
                        if (out[i] > v) continue;
                    }
                    out[i] = static_cast<O>(v);
                }
            }
        };
        if (g.type == ScalarType::UInt8)
            merge(g.as<uint8_t>());
        else
            merge(g.as<uint16_t>());
        if (options.progress) options.progress(double(f + 1) / files.size());
    }
    for (size_t f = 0; f < files.size(); ++f) {
        LabelInfo L;
        L.value = value[f];
        L.name = files[f].first;
        out.segments.push_back(L);
    }
    std::sort(out.segments.begin(), out.segments.end(),
              [](const LabelInfo& a, const LabelInfo& b) { return a.value < b.value; });
    size_t empty = std::count(counts.begin(), counts.end(), size_t{0});
    out.notes.push_back("folder of " + std::to_string(files.size()) +
                        " NIfTI masks read as one label map (TotalSegmentator class values" +
                        (extra ? "; " + std::to_string(extra) + " classes not in its \"total\" "
                                 "task numbered from " + std::to_string(classes.size() + 1)
                               : std::string()) +
                        ")" +
                        (empty ? "; " + std::to_string(empty) + " mask(s) empty" : std::string()));
    if (overlaps)
        out.notes.push_back(std::to_string(overlaps) +
                            " voxel(s) in more than one mask: the class with the larger value "
                            "kept");
    return out;
}

}  // namespace mvr
