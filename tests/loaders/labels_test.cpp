// Label description files and nearest-neighbour label resampling.
#include <gtest/gtest.h>

#include <chrono>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

using namespace mvr;
namespace mt = mvr::testing;

namespace {

std::string error_of_labels(const std::string& path) {
    try {
        load_label_descriptions(path);
    } catch (const Error& e) {
        return e.what();
    }
    return "(no error)";
}

}  // namespace

TEST(LabelDescriptions, ItkSnap) {
    std::string path = mt::temp_dir("itksnap") + "/labels.txt";
    mt::write_text(path,
                   "################################################\n"
                   "# ITK-SnAP Label Description File\n"
                   "# IDX   -R-  -G-  -B-  -A--  VIS MSH  LABEL\n"
                   "################################################\n"
                   "    0     0    0    0        0  0  0    \"Clear Label\"\n"
                   "    1   255    0    0        1  1  1    \"Label 1\"\r\n"
                   "\n"
                   "   17     0  255   51      0.5  0  1    \"femur \\\"left\\\" side\"\n");
    auto labels = load_label_descriptions(path);
    ASSERT_EQ(labels.size(), 3u);
    EXPECT_EQ(labels[0].value, 0);
    EXPECT_EQ(labels[0].name, "Clear Label");
    EXPECT_FALSE(labels[0].visible);
    EXPECT_EQ(labels[1].value, 1);
    EXPECT_EQ(labels[1].name, "Label 1");
    EXPECT_DOUBLE_EQ(labels[1].color[0], 1.0);
    EXPECT_DOUBLE_EQ(labels[1].color[1], 0.0);
    EXPECT_TRUE(labels[1].visible);
    EXPECT_EQ(labels[2].value, 17);
    EXPECT_DOUBLE_EQ(labels[2].color[2], 51 / 255.0);
    EXPECT_DOUBLE_EQ(labels[2].opacity, 0.5);
    EXPECT_FALSE(labels[2].visible);
    // The name runs from the first to the last quote.
    EXPECT_EQ(labels[2].name, "femur \\\"left\\\" side");
}

TEST(LabelDescriptions, SlicerColourTable) {
    std::string path = mt::temp_dir("ctbl") + "/colors.ctbl";
    mt::write_text(path,
                   "# Color table file /tmp/GenericAnatomyColors.ctbl\n"
                   "# 3 values\n"
                   "0 Background 0 0 0 0\n"
                   "1 tissue 128 174 128 255\n"
                   "2 bone 241 214 145 255\n");
    auto labels = load_label_descriptions(path);
    ASSERT_EQ(labels.size(), 3u);
    EXPECT_EQ(labels[1].value, 1);
    EXPECT_EQ(labels[1].name, "tissue");
    EXPECT_DOUBLE_EQ(labels[1].color[0], 128 / 255.0);
    EXPECT_DOUBLE_EQ(labels[1].opacity, 1.0);
    EXPECT_DOUBLE_EQ(labels[0].opacity, 0.0);
    EXPECT_EQ(labels[2].name, "bone");
}

TEST(LabelDescriptions, ErrorsNameFileAndLine) {
    std::string dir = mt::temp_dir("label_errors");
    mt::write_text(dir + "/a.txt", "# x\n    1   300    0    0        1  1  1    \"L\"\n");
    EXPECT_NE(error_of_labels(dir + "/a.txt").find("a.txt:2: colour component 300"),
              std::string::npos)
        << error_of_labels(dir + "/a.txt");
    mt::write_text(dir + "/b.ctbl", "1 a 1 2 3 4\n2 b 1 2 3\n");
    EXPECT_NE(error_of_labels(dir + "/b.ctbl").find("b.ctbl:2: expected \"value name r g b a\""),
              std::string::npos);
    mt::write_text(dir + "/c.txt", "1 0 0 0 1 1 1 \"a\"\n1 0 0 0 1 1 1 \"b\"\n");
    EXPECT_NE(error_of_labels(dir + "/c.txt").find("c.txt:2: label value 1 listed twice"),
              std::string::npos);
    mt::write_text(dir + "/d.txt", "1 0 0 0 1.5 1 1 \"a\"\n");
    EXPECT_NE(error_of_labels(dir + "/d.txt").find("d.txt:1: opacity 1.5"), std::string::npos);
    mt::write_text(dir + "/e.txt", "# only comments\n");
    EXPECT_NE(error_of_labels(dir + "/e.txt").find("no label descriptions"), std::string::npos);
    EXPECT_NE(error_of_labels(dir + "/missing.txt").find("missing.txt: cannot open"),
              std::string::npos);
}

namespace {

Grid labels_grid() {
    // 4 x 3 x 2 labels, 2 mm voxels, origin (10, 20, 30); label = 1 + i + 4 j + 12 k.
    Grid g;
    g.dims = {4, 3, 2};
    g.type = ScalarType::UInt8;
    g.set_geometry({10, 20, 30}, {2, 2, 2}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.allocate();
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 3; ++j)
            for (int i = 0; i < 4; ++i) g.set_stored(g.index(i, j, k), 1 + i + 4 * j + 12 * k);
    return g;
}

}  // namespace

TEST(ResampleLabels, FinerGridShiftedOrigin) {
    Grid labels = labels_grid();
    // 1 mm target starting half a millimetre past the label grid's first centre: target i
    // sits at x = 9.5 + i, label index (x - 10) / 2 = i / 2 - 0.25, never a tie.
    Grid target;
    target.dims = {10, 8, 6};
    target.type = ScalarType::Int16;
    target.set_geometry({9.5, 19.5, 29.5}, {1, 1, 1}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    target.allocate();
    Grid out = resample_labels_nearest(labels, target);
    EXPECT_EQ(out.type, ScalarType::UInt8);
    EXPECT_EQ(out.dims, target.dims);
    EXPECT_EQ(max_abs_diff(out.index_to_world, target.index_to_world), 0.0);
    auto at = [&](int i, int j, int k) { return out.stored(out.index(i, j, k)); };
    // Label index round(t/2 - 0.25): t = 0, 1 -> 0; 2, 3 -> 1; 4, 5 -> 2; ...
    EXPECT_EQ(at(0, 0, 0), 1);
    EXPECT_EQ(at(1, 0, 0), 1);
    EXPECT_EQ(at(2, 0, 0), 2);
    EXPECT_EQ(at(3, 0, 0), 2);
    EXPECT_EQ(at(7, 0, 0), 4);           // label i = 3
    EXPECT_EQ(at(8, 0, 0), 0);           // label i = 3.75 -> 4: outside
    EXPECT_EQ(at(2, 3, 0), 2 + 4);       // label j = 1
    EXPECT_EQ(at(4, 4, 2), 3 + 8 + 12);  // label (2, 2, 1)
    EXPECT_EQ(at(0, 5, 3), 1 + 8 + 12);  // label (0, 2, 1)
    EXPECT_EQ(at(0, 6, 0), 0);           // label j = 2.75 -> 3: outside
    EXPECT_EQ(at(0, 0, 4), 0);           // label k = 1.75 -> 2: outside
}

TEST(ResampleLabels, RotatedTarget) {
    // A target turned 90 degrees about z: its axis i runs along world +y, j along -x.
    Grid labels = labels_grid();
    Grid target;
    target.dims = {3, 4, 2};
    target.type = ScalarType::UInt8;
    // Columns: axis 0 = (0, 1, 0), axis 1 = (-1, 0, 0) (row-major direction below).
    target.set_geometry({16, 20, 30}, {2, 2, 2}, {0, -1, 0, 1, 0, 0, 0, 0, 1});
    target.allocate();
    Grid out = resample_labels_nearest(labels, target);
    // Target (i, j, k) lies at (16 - 2j, 20 + 2i, 30 + 2k) = label (3 - j, i, k).
    for (int k = 0; k < 2; ++k)
        for (int j = 0; j < 4; ++j)
            for (int i = 0; i < 3; ++i)
                EXPECT_EQ(out.stored(out.index(i, j, k)), labels.stored(labels.index(3 - j, i, k)))
                    << i << " " << j << " " << k;
}

TEST(ResampleLabels, IdenticalGeometryIdenticalData) {
    Grid labels = labels_grid();
    labels.type = ScalarType::UInt8;
    Grid target = labels;
    target.type = ScalarType::Float32;
    target.allocate();
    Grid out = resample_labels_nearest(labels, target);
    EXPECT_EQ(*out.data, *labels.data);
    // Also through the general path: a geometry equal up to rounding noise.
    target.index_to_world(0, 3) += 1e-12;
    Grid out2 = resample_labels_nearest(labels, target);
    EXPECT_EQ(*out2.data, *labels.data);
    // Wider label types keep their type and values.
    Grid wide = labels;
    wide.type = ScalarType::UInt16;
    wide.allocate();
    for (size_t v = 0; v < wide.voxel_count(); ++v) wide.set_stored(v, 1000 + v);
    target.dims = {8, 6, 4};
    target.set_geometry({10, 20, 30}, {1, 1, 1}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    Grid out3 = resample_labels_nearest(wide, target);
    EXPECT_EQ(out3.type, ScalarType::UInt16);
    EXPECT_EQ(out3.stored(out3.index(2, 2, 2)), 1000 + wide.index(1, 1, 1));
}

TEST(ResampleLabels, LargeGridIsFast) {
    Grid labels;
    labels.dims = {256, 256, 150};
    labels.type = ScalarType::UInt8;
    labels.set_geometry({0, 0, 0}, {2, 2, 2}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    labels.allocate();
    for (size_t v = 0; v < labels.voxel_count(); ++v) labels.set_stored(v, v % 7);
    Grid target;
    target.dims = {512, 512, 300};
    target.type = ScalarType::Int16;
    target.set_geometry({0.3, 0.3, 0.3}, {1, 1, 1}, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    auto t0 = std::chrono::steady_clock::now();
    Grid out = resample_labels_nearest(labels, target);
    double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    EXPECT_LT(s, 10.0) << "resampling 512x512x300 took " << s << " s";
    // World 510.3 -> label index 255.15 -> 255, the last one.
    EXPECT_EQ(out.stored(out.index(510, 510, 298)), labels.stored(labels.index(255, 255, 149)));
    EXPECT_EQ(out.stored(out.index(511, 0, 0)), 0);  // 255.65 rounds to 256: outside
}
