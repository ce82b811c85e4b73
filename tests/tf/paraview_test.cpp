// ParaView preset JSON import, on files written here in the layout of ParaView's
// "Save as preset" (vtkSMTransferFunctionProxy::ExportTransferFunction: an array of objects).
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <string>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "transfer_functions/tf_io.h"

namespace mvr {
namespace {

template <typename F>
std::string error_of(F f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "<no error>";
}

std::string write(const std::string& name, const std::string& text) {
    std::string path = testing::temp_dir("tf_paraview") + "/" + name;
    testing::write_text(path, text);
    return path;
}

const char* const kSingle = R"([
   {
      "ColorSpace" : "RGB",
      "Name" : "Test CT",
      "NanColor" : [ 1, 1, 0 ],
      "Points" : [
         -1000, 0, 0.5, 0,
         200, 0.25, 0.5, 0,
         1000, 0.75, 0.5, 0
      ],
      "RGBPoints" : [
         -1000, 0, 0, 0,
         0, 1, 0.5, 0.25,
         1000, 1, 1, 1
      ]
   }
]
)";

TEST(TfParaView, ImportsPointsAsStored) {
    std::string path = write("ct.json", kSingle);
    TfImport im = load_paraview_json(path);
    EXPECT_EQ(im.format, TfFormat::ParaView);
    EXPECT_EQ(im.tf.name, "Test CT");
    EXPECT_EQ(im.color_space, "RGB");
    ASSERT_TRUE(im.nan_color.has_value());
    EXPECT_EQ(im.nan_color->r, 1.0);
    EXPECT_EQ(im.nan_color->b, 0.0);
    ASSERT_EQ(im.tf.color.size(), 3u);
    EXPECT_EQ(im.tf.color[1].x, 0.0);
    EXPECT_EQ(im.tf.color[1].r, 1.0);
    EXPECT_EQ(im.tf.color[1].g, 0.5);
    EXPECT_EQ(im.tf.color[1].b, 0.25);
    ASSERT_EQ(im.tf.opacity.size(), 3u);  // midpoint 0.5, sharpness 0: nothing added
    EXPECT_EQ(im.tf.opacity[1].x, 200.0);
    EXPECT_EQ(im.tf.opacity[1].a, 0.25);
    EXPECT_EQ(im.tf.opacity[2].a, 0.75);
    EXPECT_EQ(im.tf.unit_distance, 1.0);
    EXPECT_TRUE(im.notes.empty());
    // Format detection picks ParaView for an array.
    TfImport auto_im = import_transfer_function(path);
    EXPECT_EQ(auto_im.format, TfFormat::ParaView);
    EXPECT_EQ(load_transfer_function(path).opacity.size(), 3u);
}

TEST(TfParaView, ASingleObjectIsAccepted) {
    std::string path = write("one.json", R"({
  "Name": "Normalised",
  "RGBPoints": [-1, 0.2, 0.3, 0.4, 1, 0.7, 0.0, 0.1],
  "Points": [-1, 0, 0.5, 0, 1, 1, 0.5, 0]
})");
    TfImport im = import_transfer_function(path);
    EXPECT_EQ(im.format, TfFormat::ParaView);
    EXPECT_EQ(im.tf.name, "Normalised");
    // A normalised range stays normalised: mvr does not guess a data range.
    EXPECT_EQ(im.tf.color.front().x, -1.0);
    EXPECT_EQ(im.tf.color.back().x, 1.0);
    EXPECT_DOUBLE_EQ(im.tf.opacity_at(0), 0.5);
}

const char* const kMulti = R"([
  { "Name": "A",
    "RGBPoints": [0, 1, 0, 0, 1, 1, 0, 0], "Points": [0, 0.1, 0.5, 0, 1, 0.1, 0.5, 0] },
  { "Name": "B",
    "RGBPoints": [0, 0, 1, 0, 1, 0, 1, 0], "Points": [0, 0.2, 0.5, 0, 1, 0.2, 0.5, 0] },
  { "Name": "C",
    "RGBPoints": [0, 0, 0, 1, 1, 0, 0, 1], "Points": [0, 0.3, 0.5, 0, 1, 0.3, 0.5, 0] }
]
)";

TEST(TfParaView, MultiPresetFileByName) {
    std::string path = write("multi.json", kMulti);
    EXPECT_EQ(paraview_preset_names(path), (std::vector<std::string>{"A", "B", "C"}));
    TfImport first = load_paraview_json(path);
    EXPECT_EQ(first.tf.name, "A");
    EXPECT_EQ(first.tf.opacity[0].a, 0.1);
    TfImport b = load_paraview_json(path, "B");
    EXPECT_EQ(b.tf.name, "B");
    EXPECT_EQ(b.tf.opacity[0].a, 0.2);
    EXPECT_EQ(b.tf.color[0].g, 1.0);
    EXPECT_EQ(load_paraview_json(path, "C").tf.color[1].b, 1.0);
    EXPECT_EQ(error_of([&] { load_paraview_json(path, "Z"); }),
              path + ": no ParaView preset named \"Z\" (presets in the file: \"A\", \"B\", \"C\")");
}

TEST(TfParaView, VtkSegmentRule) {
    // Linear, and the midpoint moves where the curve passes the mean value.
    EXPECT_DOUBLE_EQ(vtk_piecewise_segment(0, 1, 0.5, 0, 0.3), 0.3);
    EXPECT_DOUBLE_EQ(vtk_piecewise_segment(0, 1, 0.25, 0, 0.25), 0.5);
    EXPECT_DOUBLE_EQ(vtk_piecewise_segment(0, 1, 0.25, 0, 0.625), 0.75);
    // Sharpness 1: a step at the midpoint.
    EXPECT_EQ(vtk_piecewise_segment(0.2, 0.8, 0.4, 1.0, 0.399), 0.2);
    EXPECT_EQ(vtk_piecewise_segment(0.2, 0.8, 0.4, 1.0, 0.4), 0.8);
    // In between: VTK's modified Hermite curve (values worked out from GetTable by hand).
    EXPECT_NEAR(vtk_piecewise_segment(0, 1, 0.5, 0.5, 0.25), 0.003997325897216797, 1e-12);
    EXPECT_NEAR(vtk_piecewise_segment(0, 1, 0.5, 0.5, 0.75), 0.9960026741027832, 1e-12);
    EXPECT_NEAR(vtk_piecewise_segment(0.2, 0.8, 0.3, 0.2, 0.1), 0.2090108215211096, 1e-12);
}

TEST(TfParaView, MidpointAndSharpnessAreDensified) {
    std::string path = write("shape.json", R"([{
  "Name": "shape",
  "RGBPoints": [0, 1, 1, 1, 300, 1, 1, 1],
  "Points": [
    0, 0, 0.25, 0,
    100, 1, 0.4, 1,
    200, 0.2, 0.5, 0.5,
    300, 0.9, 0.5, 0
  ]
}])");
    TfImport im = load_paraview_json(path);
    ASSERT_EQ(im.notes.size(), 1u);
    EXPECT_NE(im.notes[0].find(path + ":4: ParaView preset 0 (\"shape\"): opacity midpoint"),
              std::string::npos)
        << im.notes[0];
    const auto& o = im.tf.opacity;
    // Segment 0 (midpoint 0.25, linear): one extra point at x=25 with the mean value.
    ASSERT_GE(o.size(), 6u);
    EXPECT_EQ(o[0].x, 0.0);
    EXPECT_EQ(o[1].x, 25.0);
    EXPECT_EQ(o[1].a, 0.5);
    EXPECT_EQ(o[2].x, 100.0);
    // Segment 1 (sharpness 1): a step at x = 100 + 0.4 * 100.
    EXPECT_EQ(o[3].x, 140.0);
    EXPECT_EQ(o[3].a, 1.0);
    EXPECT_EQ(o[4].x, 140.0);
    EXPECT_EQ(o[4].a, 0.2);
    EXPECT_EQ(o[5].x, 200.0);
    EXPECT_EQ(o.back().x, 300.0);
    EXPECT_EQ(o.back().a, 0.9);
    // Everywhere, the piecewise-linear result follows VTK's curve.
    struct Node {
        double x, y, m, s;
    };
    const Node n[4] = {{0, 0, 0.25, 0}, {100, 1, 0.4, 1}, {200, 0.2, 0.5, 0.5}, {300, 0.9, 0.5, 0}};
    double worst = 0;
    for (int k = 0; k <= 30000; ++k) {
        double x = k * 0.01;
        int i = std::min(2, static_cast<int>(x / 100));
        double t = (x - n[i].x) / (n[i + 1].x - n[i].x);
        double vtk = vtk_piecewise_segment(n[i].y, n[i + 1].y, n[i].m, n[i].s, t);
        if (i == 1 && std::fabs(x - 140.0) < 1e-9) continue;  // the step itself
        worst = std::max(worst, std::fabs(im.tf.opacity_at(x) - vtk));
    }
    EXPECT_LE(worst, kParaViewOpacityTolerance);
    EXPECT_LT(o.size(), 200u);  // adaptive, not thousands of points
}

TEST(TfParaView, ColourMapWithoutOpacityGetsParaViewsRamp) {
    std::string path = write("cmap.json", R"([{
  "Name": "Cool to Warm",
  "ColorSpace": "Diverging",
  "RGBPoints": [0, 0.23, 0.299, 0.754, 0.5, 0.865, 0.865, 0.865, 1, 0.706, 0.016, 0.15]
}])");
    TfImport im = load_paraview_json(path);
    ASSERT_EQ(im.tf.opacity.size(), 2u);
    EXPECT_EQ(im.tf.opacity[0].x, 0.0);
    EXPECT_EQ(im.tf.opacity[0].a, 0.0);
    EXPECT_EQ(im.tf.opacity[1].x, 1.0);
    EXPECT_EQ(im.tf.opacity[1].a, 1.0);
    ASSERT_EQ(im.notes.size(), 2u);
    EXPECT_NE(im.notes[0].find("colour space \"Diverging\" is not RGB"), std::string::npos);
    EXPECT_NE(im.notes[1].find("no \"Points\" (opacity)"), std::string::npos);
    EXPECT_EQ(im.color_space, "Diverging");
}

TEST(TfParaView, LogScaleIsNoted) {
    std::string path = write("log.json", R"([{
  "Name": "log", "UseLogScale": 1,
  "RGBPoints": [1, 0, 0, 0, 1000, 1, 1, 1], "Points": [1, 0, 0.5, 0, 1000, 1, 0.5, 0]
}])");
    TfImport im = load_paraview_json(path);
    ASSERT_EQ(im.notes.size(), 1u);
    EXPECT_NE(im.notes[0].find("\"UseLogScale\""), std::string::npos);
}

TEST(TfParaView, ErrorsNameFileLineAndEntry) {
    auto err = [](const std::string& text) {
        std::string path = write("bad.json", text);
        std::string e = error_of([&] { load_paraview_json(path); });
        return e.substr(0, path.size()) == path ? "F" + e.substr(path.size()) : e;
    };
    EXPECT_EQ(err(R"([{
  "Name": "X",
  "RGBPoints": [0, 0, 0, 0, 1, 1, 1]
}])"),
              "F:3: ParaView preset 0 (\"X\"): \"RGBPoints\" must have a multiple of 4 numbers "
              "(x, r, g, b, ...), not 7");
    EXPECT_EQ(err(R"([
  {"Name": "ok", "Points": [0, 0, 0.5, 0]},
  {"Name": "Y",
   "Points": [
     0, 0, 0.5, 0,
     1, 2, 0.5, 0
   ]}
])"),
              "<no error>");  // only the chosen (first) preset is read
    {
        std::string path = write("bad2.json", R"([
  {"Name": "ok", "Points": [0, 0, 0.5, 0]},
  {"Name": "Y",
   "Points": [
     0, 0, 0.5, 0,
     1, 2, 0.5, 0
   ]}
])");
        EXPECT_EQ(error_of([&] { load_paraview_json(path, "Y"); }),
                  path +
                      ":6: ParaView preset 1 (\"Y\"): \"Points\": opacity point 1 (x=1): "
                      "opacity 2 is outside [0, 1]");
    }
    EXPECT_EQ(err(R"([{"Name": "M",
  "Points": [0, 0, 1.5, 0,
             1, 1, 0.5, 0]}])"),
              "F:2: ParaView preset 0 (\"M\"): \"Points\": opacity point 0 (x=0): midpoint 1.5 "
              "is outside [0, 1]");
    EXPECT_EQ(err(R"([{"Name": "U",
  "RGBPoints": [
    5, 0, 0, 0,
    1, 1, 1, 1
  ]}])"),
              "F:4: ParaView preset 0 (\"U\"): \"RGBPoints\": colour point 1 (x=1): points are "
              "not sorted (x=1 after x=5)");
    EXPECT_EQ(err(R"([{"Name": "I", "IndexedColors": [1, 0, 0]}])"),
              "F:1: ParaView preset 0 (\"I\"): indexed (categorical) colour maps are not "
              "supported; mvr needs \"RGBPoints\" and \"Points\"");
    EXPECT_EQ(err(R"([{"Name": "E"}])"),
              "F:1: ParaView preset 0 (\"E\"): has neither \"RGBPoints\" (colours) nor \"Points\" "
              "(opacity)");
    EXPECT_EQ(err(R"([{"Name": "S", "RGBPoints": [0, 0, "a", 0]}])"),
              "F:1: ParaView preset 0 (\"S\"): \"RGBPoints\": point 0: value 2 must be a number, "
              "not a string");
    EXPECT_EQ(err("[]"), "F:1: ParaView preset file has no presets");
    EXPECT_EQ(err("[3]"), "F:1: ParaView preset 0 must be an object, not a number");
    EXPECT_EQ(err("\"x\""),
              "F:1: a ParaView preset file must be an array of presets or one preset object, not "
              "a string");
}

}  // namespace
}  // namespace mvr
