// PNG slice stacks: directory, printf pattern and glob forms, 8 and 16 bit, and the errors
// for colour and mismatched slices.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;
using namespace mvr;
namespace mt = mvr::testing;

namespace {

Grid make_stack_grid(ScalarType type, int nx, int ny, int nz) {
    Grid g;
    g.dims = {nx, ny, nz};
    g.type = type;
    g.allocate();
    double top = type == ScalarType::UInt8 ? 255 : 65535;
    for (size_t v = 0; v < g.voxel_count(); ++v) g.set_stored(v, std::fmod(v * 97.0, top + 1));
    g.set_stored(g.voxel_count() - 1, top);
    return g;
}

std::string error_of(const std::string& path) {
    try {
        load_image(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

}  // namespace

TEST(Stack, EightAndSixteenBitDirectory) {
    for (ScalarType t : {ScalarType::UInt8, ScalarType::UInt16}) {
        SCOPED_TRACE(scalar_name(t));
        Grid g = make_stack_grid(t, 9, 7, 12);
        std::string dir = mt::temp_dir("stack_bits") + "/s";
        save_image(g, dir);
        std::vector<double> progress;
        LoadOptions lo;
        lo.stack.spacing = {0.5, 0.5, 2.5};
        lo.stack.origin = {1, 2, 3};
        lo.stack.rescale_slope = 2;
        lo.stack.rescale_intercept = -10;
        lo.progress = [&](double x) { progress.push_back(x); };
        LoadedImage li = load_image(dir, lo);
        EXPECT_EQ(li.grid.type, t);
        EXPECT_EQ(*li.grid.data, *g.data);
        EXPECT_EQ(li.grid.spacing().z, 2.5);
        EXPECT_EQ(li.grid.origin().x, 1);
        EXPECT_EQ(li.grid.rescale_slope, 2);
        EXPECT_EQ(li.grid.rescale_intercept, -10);
        // One report per slice (12), then load_image's final 1.0.
        EXPECT_GE(progress.size(), 12u);
        EXPECT_DOUBLE_EQ(progress[0], 1.0 / 12);
        EXPECT_EQ(progress.back(), 1.0);
    }
}

TEST(Stack, PatternAndGlobAndNaturalOrder) {
    Grid g = make_stack_grid(ScalarType::UInt8, 4, 3, 11);
    std::string base = mt::temp_dir("stack_forms");
    std::string dir = base + "/s";
    save_image(g, dir);

    // Pattern from 0.
    LoadedImage a = load_image(dir + "/slice_%04d.png");
    EXPECT_EQ(*a.grid.data, *g.data);
    // Glob.
    LoadedImage b = load_image(dir + "/slice_*.png");
    EXPECT_EQ(*b.grid.data, *g.data);

    // Unpadded names numbered from 1 must sort naturally (img2 before img10), and a
    // pattern starts at 1 when there is no 0, stopping at the first gap.
    std::string un = base + "/unpadded";
    fs::create_directories(un);
    for (int k = 0; k < 11; ++k) {
        char from[64];
        std::snprintf(from, sizeof from, "/slice_%04d.png", k);
        fs::copy_file(dir + from, un + "/img" + std::to_string(k + 1) + ".png");
    }
    mt::write_text(un + "/notes.txt", "not an image");  // ignored in a directory
    LoadedImage c = load_image(un);
    EXPECT_EQ(*c.grid.data, *g.data);
    LoadedImage d = load_image(un + "/img%d.png");
    EXPECT_EQ(*d.grid.data, *g.data);
    fs::remove(un + "/img6.png");
    LoadedImage e = load_image(un + "/img%d.png");
    EXPECT_EQ(e.grid.dims[2], 5);
}

TEST(Stack, ColourSliceIsAnError) {
    std::string colour = mt::itk_data("BrainT1Slice.png");  // 181 x 217 RGB
    if (!mt::require_file(colour, "insighttoolkit5-examples")) return;
    std::string dir = mt::temp_dir("stack_colour") + "/s";
    save_image(make_stack_grid(ScalarType::UInt8, 181, 217, 2), dir);
    fs::copy_file(colour, dir + "/slice_0002.png");
    std::string e = error_of(dir);
    EXPECT_NE(e.find("slice_0002.png: colour image"), std::string::npos) << e;
}

TEST(Stack, SizeMismatchNamesTheSlice) {
    std::string base = mt::temp_dir("stack_size");
    std::string dir = base + "/s";
    save_image(make_stack_grid(ScalarType::UInt16, 8, 8, 3), dir);
    save_image(make_stack_grid(ScalarType::UInt16, 8, 5, 1), base + "/other");
    fs::copy_file(base + "/other/slice_0000.png", dir + "/slice_0003.png");
    std::string e = error_of(dir);
    EXPECT_NE(e.find("slice_0003.png: slice 3 is 8x5"), std::string::npos) << e;
}

TEST(Stack, BitDepthMismatchAndEmpty) {
    std::string base = mt::temp_dir("stack_depth");
    std::string dir = base + "/s";
    save_image(make_stack_grid(ScalarType::UInt8, 4, 4, 2), dir);
    save_image(make_stack_grid(ScalarType::UInt16, 4, 4, 1), base + "/deep");
    fs::copy_file(base + "/deep/slice_0000.png", dir + "/slice_0002.png");
    EXPECT_NE(error_of(dir).find("slice_0002.png: slice 2 has a different bit depth"),
              std::string::npos);
    fs::create_directories(base + "/empty");
    EXPECT_NE(error_of(base + "/empty").find("no image files"), std::string::npos);
    EXPECT_NE(error_of(base + "/empty/x_%03d.png").find("no slice found"), std::string::npos);
    // A pattern must have one integer conversion and nothing printf could misuse.
    EXPECT_NE(error_of(base + "/empty/x_%s.png").find("only an integer conversion"),
              std::string::npos);
    // A file that is not an image.
    mt::write_text(base + "/empty/slice_0000.png", "not a png");
    EXPECT_NE(error_of(base + "/empty").find("slice_0000.png: cannot read image"),
              std::string::npos);
}

TEST(Stack, OverwriteRemovesStaleSlices) {
    std::string dir = mt::temp_dir("stack_stale") + "/s";
    save_image(make_stack_grid(ScalarType::UInt8, 4, 4, 5), dir);
    save_image(make_stack_grid(ScalarType::UInt8, 4, 4, 2), dir, {}, true);
    EXPECT_EQ(load_image(dir).grid.dims[2], 2);
}
