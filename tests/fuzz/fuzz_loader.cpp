// One libFuzzer target per loader and for the scene config parser (tests/fuzz/CMakeLists.txt
// builds this file once per target with MVR_FUZZ_TARGET set). Each input is written to a file
// of the loader's kind in a private folder and read by the same entry point the CLI uses. A
// clean mvr::Error is the expected answer to bad input; anything else -- a crash, a sanitizer
// report, another exception escaping, a hang, unbounded memory -- is a finding.
#include <unistd.h>

#include <cstddef>
#include <cstdint>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <string>

#include "loaders/dicom/dicom.h"
#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "transfer_functions/tf_io.h"
#include "ui/scene/scene.h"

namespace fs = std::filesystem;

namespace {

const std::string& work_dir() {
    static const std::string d = [] {
        fs::path p = fs::temp_directory_path() / ("mvr_fuzz_" + std::to_string(::getpid()));
        fs::create_directories(p);
        return p.string();
    }();
    return d;
}

void write_file(const std::string& path, const uint8_t* data, size_t size) {
    std::ofstream out(path, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(data), static_cast<std::streamsize>(size));
}

// Reads the input as the target's kind of file.
void run(const uint8_t* data, size_t size) {
    const std::string target = MVR_FUZZ_TARGET;
    const std::string dir = work_dir();
    auto file = [&](const std::string& name) {
        std::string p = dir + "/" + name;
        write_file(p, data, size);
        return p;
    };
    if (target == "nifti") {
        mvr::load_image(file("input.nii"));
    } else if (target == "nifti_gz") {
        mvr::load_image(file("input.nii.gz"));
    } else if (target == "nrrd") {
        mvr::load_image(file("input.nrrd"));
    } else if (target == "seg_nrrd") {
        mvr::load_image(file("input.seg.nrrd"));
    } else if (target == "metaimage") {
        mvr::load_image(file("input.mha"));
    } else if (target == "vti") {
        mvr::load_image(file("input.vti"));
    } else if (target == "stack_png" || target == "stack_tiff") {
        // A folder of two slices, the input and a copy of it.
        const std::string ext = target == "stack_png" ? ".png" : ".tif";
        const std::string sd = dir + "/stack";
        fs::create_directories(sd);
        write_file(sd + "/slice_000" + ext, data, size);
        write_file(sd + "/slice_001" + ext, data, size);
        mvr::load_image(sd);
    } else if (target == "dicom") {
        mvr::load_image(file("input.dcm"));
    } else if (target == "dicom_seg") {
        mvr::dicom::load_seg(file("input.dcm"));
    } else if (target == "labels") {
        mvr::load_label_descriptions(file("input.txt"));
    } else if (target == "tf") {
        mvr::import_transfer_function(file("input.json"));
    } else if (target == "scene") {
        mvr::parse_scene(file("input.json"));
    } else {
        std::fprintf(stderr, "fuzz_loader: unknown MVR_FUZZ_TARGET %s\n", target.c_str());
        std::abort();
    }
}

}  // namespace

extern "C" int LLVMFuzzerTestOneInput(const uint8_t* data, size_t size) {
    try {
        run(data, size);
    } catch (const mvr::Error&) {
        // The clean answer to bad input.
    }
    return 0;
}
