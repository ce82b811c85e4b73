// 3D Slicer volume property (.vp) import, in the exact format that
// vtkMRMLVolumePropertyStorageNode::WriteDataInternal writes.
#include <gtest/gtest.h>

#include <sstream>
#include <string>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "transfer_functions/presets.h"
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

// Slicer's own example (Docs/developer_guide/modules/volumerendering.md, "Format of Volume
// Property (.vp) file"), which is the CT-Cardiac3 preset.
const char* const kCardiac3 =
    "1\n"
    "1\n"
    "0.9\n"
    "0.1\n"
    "0.2\n"
    "10\n"
    "14 -3024 0 -86.9767 0 45.3791 0.169643 139.919 0.589286 347.907 0.607143 1224.16 0.607143 "
    "3071 0.616071\n"
    "4 0 1 255 1\n"
    "28 -3024 0 0 0 -86.9767 0 0.25098 1 45.3791 1 0 0 139.919 1 0.894893 0.894893 347.907 1 1 "
    "0.25098 1224.16 1 1 1 3071 0.827451 0.658824 1\n";

TEST(TfSlicerVp, ReadsTheDocumentedExample) {
    std::string path = testing::temp_dir("tf_vp") + "/cardiac3.vp";
    testing::write_text(path, kCardiac3);
    TfImport im = load_slicer_vp(path);
    EXPECT_EQ(im.format, TfFormat::SlicerVp);
    EXPECT_EQ(im.tf.name, "cardiac3");
    ASSERT_EQ(im.tf.opacity.size(), 7u);
    EXPECT_EQ(im.tf.opacity[0].x, -3024.0);
    EXPECT_EQ(im.tf.opacity[1].x, -86.9767);
    EXPECT_EQ(im.tf.opacity[1].a, 0.0);
    EXPECT_EQ(im.tf.opacity[3].x, 139.919);
    EXPECT_EQ(im.tf.opacity[3].a, 0.589286);
    EXPECT_EQ(im.tf.opacity[6].a, 0.616071);
    ASSERT_EQ(im.tf.color.size(), 7u);
    EXPECT_EQ(im.tf.color[1].x, -86.9767);
    EXPECT_EQ(im.tf.color[1].r, 0.0);
    EXPECT_EQ(im.tf.color[1].g, 0.25098);
    EXPECT_EQ(im.tf.color[1].b, 1.0);
    EXPECT_EQ(im.tf.color[6].r, 0.827451);
    EXPECT_EQ(im.tf.color[6].g, 0.658824);
    ASSERT_TRUE(im.volume_property.has_value());
    const VolumePropertyExtras& x = *im.volume_property;
    EXPECT_EQ(x.interpolation, 1);
    EXPECT_TRUE(x.shade);
    EXPECT_EQ(x.diffuse, 0.9);  // line 3 is diffuse, line 4 ambient (not the other way round)
    EXPECT_EQ(x.ambient, 0.1);
    EXPECT_EQ(x.specular, 0.2);
    EXPECT_EQ(x.specular_power, 10.0);
    ASSERT_EQ(x.gradient_opacity.size(), 2u);
    EXPECT_EQ(x.gradient_opacity[1].x, 255.0);
    EXPECT_EQ(x.gradient_opacity[1].a, 1.0);
    EXPECT_TRUE(im.notes.empty());  // constant gradient opacity 1 loses nothing
    // It is the same as mvr's copy of the preset.
    TransferFunction p = preset("ct-cardiac3");
    ASSERT_EQ(p.opacity.size(), im.tf.opacity.size());
    for (size_t i = 0; i < p.opacity.size(); ++i) {
        EXPECT_EQ(p.opacity[i].x, im.tf.opacity[i].x);
        EXPECT_EQ(p.opacity[i].a, im.tf.opacity[i].a);
    }
    // Detection by content.
    EXPECT_EQ(import_transfer_function(path).format, TfFormat::SlicerVp);
    EXPECT_EQ(load_transfer_function(path).color.size(), 7u);
}

TEST(TfSlicerVp, WindowsLineEndingsAndTrailingBlankLines) {
    std::string text;
    for (char c : std::string(kCardiac3))
        text += c == '\n' ? std::string("\r\n") : std::string(1, c);
    TfImport im = slicer_vp_from_text(text + "\r\n\r\n", "crlf.vp");
    EXPECT_EQ(im.tf.opacity.size(), 7u);
    EXPECT_EQ(im.tf.color[6].b, 1.0);
    EXPECT_TRUE(im.notes.empty());
}

TEST(TfSlicerVp, NonTrivialGradientOpacityIsKeptAndNoted) {
    std::string text = kCardiac3;
    text.replace(text.find("4 0 1 255 1"), 11, "6 0 0 50 0.5 200 1");
    TfImport im = slicer_vp_from_text(text, "g.vp");
    ASSERT_EQ(im.volume_property->gradient_opacity.size(), 3u);
    EXPECT_EQ(im.volume_property->gradient_opacity[1].x, 50.0);
    EXPECT_EQ(im.volume_property->gradient_opacity[1].a, 0.5);
    ASSERT_EQ(im.notes.size(), 1u);
    EXPECT_EQ(im.notes[0].substr(0, 14), "g.vp:8: gradie");
}

TEST(TfSlicerVp, ExtraLinesAreNoted) {
    TfImport im = slicer_vp_from_text(std::string(kCardiac3) + "\n0 1\n", "extra.vp");
    ASSERT_EQ(im.notes.size(), 1u);
    EXPECT_EQ(im.notes[0].substr(0, 12), "extra.vp:11:");
}

// kCardiac3 with line `line` (1-based) replaced.
std::string with_line(int line, const std::string& replacement) {
    std::string t = kCardiac3;
    size_t start = 0;
    for (int i = 1; i < line; ++i) start = t.find('\n', start) + 1;
    size_t end = t.find('\n', start);
    return t.replace(start, end - start, replacement);
}

std::string vp_error(const std::string& text) {
    return error_of([&] { slicer_vp_from_text(text, "p.vp"); });
}

TEST(TfSlicerVp, Errors) {
    EXPECT_EQ(vp_error(with_line(7,
                                 "13 -3024 0 -86.9767 0 45.3791 0.169643 139.919 0.589286 "
                                 "347.907 0.607143 1224.16 0.607143 3071")),
              "p.vp:7: scalar opacity: the count 13 is not a multiple of 2 (the count is of "
              "values, 2 per point: x opacity pairs)");
    EXPECT_EQ(vp_error(with_line(7, "14 -3024 0 -86.9767 0 45.3791 0.169643")),
              "p.vp:7: scalar opacity: the count says 14 values but the line has 6");
    EXPECT_EQ(vp_error(with_line(7, "4 -3024 0 100 1.5")),
              "p.vp:7: scalar opacity: opacity point 1 (x=100): opacity 1.5 is outside [0, 1]");
    EXPECT_EQ(vp_error(with_line(7, "4 -3024 0 -4000 1")),
              "p.vp:7: scalar opacity: opacity point 1 (x=-4000): points are not sorted "
              "(x=-4000 after x=-3024)");
    EXPECT_EQ(vp_error(with_line(7, "4 -3024 0 nan 1")),
              "p.vp:7: scalar opacity: opacity point 1 (x=nan): scalar value is not a finite "
              "number");
    EXPECT_EQ(vp_error(with_line(7, "0")), "p.vp:7: scalar opacity has no points (count 0)");
    EXPECT_EQ(vp_error(with_line(9, "8 0 0 0 0 100 abc 1 1")),
              "p.vp:9: colour transfer function: value 6 \"abc\" (point 1) is not a number");
    EXPECT_EQ(vp_error(with_line(9, "8 0 0 0 0 100 1 2 1")),
              "p.vp:9: colour transfer function: colour point 1 (x=100): green 2 is outside "
              "[0, 1]");
    EXPECT_EQ(vp_error(with_line(9, "6 0 0 0 0 100 1")),
              "p.vp:9: colour transfer function: the count 6 is not a multiple of 4 (the count is "
              "of values, 4 per point: x r g b quadruples)");
    EXPECT_EQ(vp_error(with_line(4, "ambient")), "p.vp:4: ambient: \"ambient\" is not a number");
    EXPECT_EQ(vp_error(with_line(3, "1.5")), "p.vp:3: diffuse 1.5 is outside [0, 1]");
    EXPECT_EQ(vp_error(with_line(2, "0.5")), "p.vp:2: shade must be an integer, not 0.5");
    EXPECT_EQ(vp_error(with_line(8, "x 0 1")),
              "p.vp:8: gradient opacity: the line must start with the number of values, not "
              "\"x\"");
    std::string e = vp_error("1\n1\n0.9\n0.1\n0.2\n10\n4 0 0 1 1\n4 0 1 255 1\n");
    EXPECT_EQ(e.substr(0, 40), "p.vp:8: the file ends after line 8; a vo");
    e = vp_error(with_line(5, "0.2 0.3"));
    EXPECT_EQ(e.substr(0, 47), "p.vp:5: specular: expected one number, found 2 ");
}

// A .vp file written from mvr's copy of each preset (the writer's format) reads back as the
// preset: the table and the reader agree on the layout.
TEST(TfSlicerVp, PresetsRoundTripThroughTheFormat) {
    for (const std::string& name : preset_names()) {
        TransferFunction tf = preset(name);
        VolumePropertyExtras x = preset_volume_property(name);
        std::ostringstream s;
        s.precision(17);
        s << x.interpolation << "\n"
          << (x.shade ? 1 : 0) << "\n"
          << x.diffuse << "\n"
          << x.ambient << "\n"
          << x.specular << "\n"
          << x.specular_power << "\n";
        s << tf.opacity.size() * 2;
        for (const auto& p : tf.opacity) s << " " << p.x << " " << p.a;
        s << "\n" << x.gradient_opacity.size() * 2;
        for (const auto& p : x.gradient_opacity) s << " " << p.x << " " << p.a;
        s << "\n" << tf.color.size() * 4;
        for (const auto& p : tf.color) s << " " << p.x << " " << p.r << " " << p.g << " " << p.b;
        s << "\n";
        TfImport im = slicer_vp_from_text(s.str(), name + ".vp");
        EXPECT_EQ(im.tf.name, name);
        ASSERT_EQ(im.tf.opacity.size(), tf.opacity.size()) << name;
        for (size_t i = 0; i < tf.opacity.size(); ++i) {
            EXPECT_EQ(im.tf.opacity[i].x, tf.opacity[i].x) << name;
            EXPECT_EQ(im.tf.opacity[i].a, tf.opacity[i].a) << name;
        }
        ASSERT_EQ(im.tf.color.size(), tf.color.size()) << name;
        for (size_t i = 0; i < tf.color.size(); ++i) EXPECT_EQ(im.tf.color[i].g, tf.color[i].g);
        EXPECT_EQ(im.volume_property->ambient, x.ambient) << name;
        EXPECT_EQ(im.volume_property->diffuse, x.diffuse) << name;
    }
}

}  // namespace
}  // namespace mvr
