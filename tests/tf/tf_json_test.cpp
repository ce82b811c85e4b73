// mvr's own transfer-function JSON: round trip, saving, and the file:line of every error.
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "plugin/base/error.h"
#include "plugin/base/json.h"
#include "tests/test_util.h"
#include "transfer_functions/tf_io.h"

namespace mvr {
namespace {

namespace fs = std::filesystem;

template <typename F>
std::string error_of(F f) {
    try {
        f();
    } catch (const Error& e) {
        return e.what();
    }
    return "<no error>";
}

// The error from reading `text` as a transfer function named tf.json.
std::string parse_error(const std::string& text) {
    return error_of([&] { transfer_function_from_json(json::parse(text, "tf.json"), "tf.json"); });
}

TransferFunction sample() {
    TransferFunction tf;
    tf.name = "bone";
    tf.unit_distance = 0.5;
    tf.color = {{-1000, 0, 0, 0}, {1.0 / 3.0, 0.1, 0.2, 0.3}, {300, 1, 0.9, 0.85}};
    tf.opacity = {{-1000, 0}, {150, 0}, {150, 0.123456789012345}, {1e4, 1}};
    return tf;
}

void expect_equal(const TransferFunction& a, const TransferFunction& b) {
    EXPECT_EQ(a.name, b.name);
    EXPECT_EQ(a.unit_distance, b.unit_distance);
    ASSERT_EQ(a.color.size(), b.color.size());
    for (size_t i = 0; i < a.color.size(); ++i) {
        EXPECT_EQ(a.color[i].x, b.color[i].x) << i;
        EXPECT_EQ(a.color[i].r, b.color[i].r) << i;
        EXPECT_EQ(a.color[i].g, b.color[i].g) << i;
        EXPECT_EQ(a.color[i].b, b.color[i].b) << i;
    }
    ASSERT_EQ(a.opacity.size(), b.opacity.size());
    for (size_t i = 0; i < a.opacity.size(); ++i) {
        EXPECT_EQ(a.opacity[i].x, b.opacity[i].x) << i;
        EXPECT_EQ(a.opacity[i].a, b.opacity[i].a) << i;
    }
}

TEST(TfJson, RoundTripThroughTextIsExact) {
    TransferFunction tf = sample();
    std::string text = json::dump(transfer_function_to_json(tf));
    expect_equal(transfer_function_from_json(json::parse(text, "x.json"), "x.json"), tf);
}

TEST(TfJson, SaveThenLoadIsExact) {
    std::string dir = testing::temp_dir("tf_json");
    std::string path = dir + "/bone.json";
    save_transfer_function(sample(), path);
    expect_equal(load_transfer_function(path), sample());
    TfImport im = import_transfer_function(path);
    EXPECT_EQ(im.format, TfFormat::Mvr);
    EXPECT_TRUE(im.notes.empty());
    // One point per line, so that errors in a hand-edited file point at the point.
    std::string text = testing::read_text(path);
    EXPECT_NE(text.find("\n    [150, 0.123456789012345],\n"), std::string::npos) << text;
}

TEST(TfJson, SaveRefusesToOverwriteUnlessTold) {
    std::string dir = testing::temp_dir("tf_json");
    std::string path = dir + "/tf.json";
    save_transfer_function(sample(), path);
    TransferFunction other = sample();
    other.name = "other";
    EXPECT_EQ(error_of([&] { save_transfer_function(other, path); }),
              path + ": file exists; not replacing it (save with overwrite to replace it)");
    EXPECT_EQ(load_transfer_function(path).name, "bone");
    save_transfer_function(other, path, /*overwrite=*/true);
    EXPECT_EQ(load_transfer_function(path).name, "other");
    // No temporary files are left behind.
    int files = 0;
    for (const auto& e : fs::directory_iterator(dir)) {
        ++files;
        EXPECT_EQ(e.path().filename(), "tf.json");
    }
    EXPECT_EQ(files, 1);
}

TEST(TfJson, SaveRefusesAnInvalidFunctionAndWritesNothing) {
    std::string dir = testing::temp_dir("tf_json");
    std::string path = dir + "/bad.json";
    TransferFunction tf = sample();
    tf.opacity[1].a = 2;
    std::string e = error_of([&] { save_transfer_function(tf, path); });
    EXPECT_NE(e.find("opacity point 1 (x=150): opacity 2 is outside [0, 1]"), std::string::npos)
        << e;
    EXPECT_FALSE(fs::exists(path));
    EXPECT_TRUE(fs::is_empty(dir));
    EXPECT_NE(error_of([&] {
                  save_transfer_function(sample(), dir + "/no/such/dir/x.json");
              }).find("cannot create"),
              std::string::npos);
}

TEST(TfJson, OptionalKeysHaveDefaults) {
    TransferFunction tf = transfer_function_from_json(
        json::parse(R"({"opacity": [[0, 0], [1, 1]]})", "m.json"), "m.json");
    EXPECT_EQ(tf.name, "");
    EXPECT_EQ(tf.unit_distance, 1.0);
    EXPECT_TRUE(tf.color.empty());
    EXPECT_EQ(tf.opacity.size(), 2u);
}

TEST(TfJson, EmbeddedInAConfigKeepsTheFileLines) {
    const std::string text = R"({
  "volumes": [
    { "label": 3,
      "transfer_function": {
        "opacity": [
          [0, 0],
          [10, -0.5]
        ]
      }
    }
  ]
})";
    json::Value cfg = json::parse(text, "scene.json");
    const json::Value& v = *cfg.find("volumes")->array[0].find("transfer_function");
    EXPECT_EQ(error_of([&] { transfer_function_from_json(v, "scene.json"); }),
              "scene.json:7: opacity point 1 (x=10): opacity -0.5 is outside [0, 1]");
}

// A valid file with the points on known lines; the cases below break one thing each.
const char* const kGood = R"({
  "name": "t",
  "unit_distance": 1.0,
  "color": [
    [0, 0, 0, 0],
    [100, 1, 1, 1]
  ],
  "opacity": [
    [0, 0],
    [100, 0.5],
    [300, 1]
  ]
})";

std::string with(const std::string& from, const std::string& to) {
    std::string s = kGood;
    size_t p = s.find(from);
    EXPECT_NE(p, std::string::npos) << from;
    return s.replace(p, from.size(), to);
}

TEST(TfJson, TheGoodFileIsGood) { EXPECT_EQ(parse_error(kGood), "<no error>"); }

TEST(TfJson, OpacityOutOfRange) {
    EXPECT_EQ(parse_error(with("[300, 1]", "[300, 1.5]")),
              "tf.json:11: opacity point 2 (x=300): opacity 1.5 is outside [0, 1]");
    EXPECT_EQ(parse_error(with("[0, 0],\n    [100, 0.5]", "[0, -0.25],\n    [100, 0.5]")),
              "tf.json:9: opacity point 0 (x=0): opacity -0.25 is outside [0, 1]");
}

TEST(TfJson, ColourOutOfRange) {
    EXPECT_EQ(parse_error(with("[100, 1, 1, 1]", "[100, 1, 1.2, 1]")),
              "tf.json:6: colour point 1 (x=100): green 1.2 is outside [0, 1]");
    EXPECT_EQ(parse_error(with("[0, 0, 0, 0]", "[0, 0, 0, -1]")),
              "tf.json:5: colour point 0 (x=0): blue -1 is outside [0, 1]");
}

TEST(TfJson, UnsortedPoints) {
    EXPECT_EQ(parse_error(with("[300, 1]", "[50, 1]")),
              "tf.json:11: opacity point 2 (x=50): points are not sorted (x=50 after x=100)");
    EXPECT_EQ(parse_error(with("[100, 1, 1, 1]", "[-5, 1, 1, 1]")),
              "tf.json:6: colour point 1 (x=-5): points are not sorted (x=-5 after x=0)");
}

TEST(TfJson, NaNAndInfinityTextGiveAClearError) {
    EXPECT_EQ(parse_error(with("[100, 0.5]", "[100, NaN]")),
              "tf.json:10: NaN and Infinity are not valid JSON numbers");
    EXPECT_EQ(parse_error(with("[300, 1]", "[Infinity, 1]")),
              "tf.json:11: NaN and Infinity are not valid JSON numbers");
    EXPECT_EQ(parse_error(with("[300, 1]", "[1e999, 1]")),
              "tf.json:11: number out of range: 1e999");
}

TEST(TfJson, UnitDistanceMustBePositive) {
    for (const char* u : {"0", "-2"})
        EXPECT_EQ(
            parse_error(with("\"unit_distance\": 1.0", std::string("\"unit_distance\": ") + u)),
            std::string("tf.json:3: \"unit_distance\" (world length over which a step has "
                        "the given opacity) must be positive, got ") +
                u);
    EXPECT_EQ(parse_error(with("\"unit_distance\": 1.0", "\"unit_distance\": \"1\"")),
              "tf.json:3: \"unit_distance\" must be a number, not a string");
}

TEST(TfJson, NoOpacityPoints) {
    EXPECT_EQ(parse_error(R"({
  "color": [[0, 1, 1, 1]],
  "opacity": []
})"),
              "tf.json:3: \"opacity\" has no points; a transfer function needs at least one");
    EXPECT_EQ(parse_error("{\n  \"name\": \"x\"\n}"),
              "tf.json:1: transfer function needs the key \"opacity\"");
}

TEST(TfJson, WrongNumberOfValuesInAPoint) {
    EXPECT_EQ(parse_error(with("[100, 0.5]", "[100, 0.5, 7]")),
              "tf.json:10: opacity point 1 must have 2 numbers [x, opacity], not 3");
    EXPECT_EQ(parse_error(with("[100, 1, 1, 1]", "[100, 1, 1]")),
              "tf.json:6: colour point 1 must have 4 numbers [x, r, g, b], not 3");
}

TEST(TfJson, WrongTypes) {
    EXPECT_EQ(parse_error(with("[100, 0.5]", "[100, \"half\"]")),
              "tf.json:10: opacity point 1: value 1 must be a number, not a string");
    EXPECT_EQ(parse_error(with("[100, 0.5]", "100")),
              "tf.json:10: opacity point 1 must be an array [x, opacity], not a number");
    EXPECT_EQ(parse_error(with("\"name\": \"t\"", "\"name\": 7")),
              "tf.json:2: \"name\" must be a string, not a number");
    EXPECT_EQ(parse_error("{\"opacity\": {\"x\": 1}}"),
              "tf.json:1: \"opacity\" must be an array of [x, opacity] points, not an object");
    EXPECT_EQ(parse_error("[1, 2]"),
              "tf.json:1: transfer function must be an object, not an array");
}

TEST(TfJson, UnknownKeysAreErrorsWithSuggestions) {
    const std::string known = " (known keys: color, name, opacity, unit_distance)";
    EXPECT_EQ(
        parse_error(with("\"color\":", "\"colour\":")),
        "tf.json:4: unknown key \"colour\" in transfer function: did you mean \"color\"?" + known);
    EXPECT_EQ(parse_error(with("\"opacity\":", "\"opacities\":")),
              "tf.json:8: unknown key \"opacities\" in transfer function: did you mean "
              "\"opacity\"?" +
                  known);
    EXPECT_EQ(parse_error(with("\"unit_distance\":", "\"unitDistance\":")),
              "tf.json:3: unknown key \"unitDistance\" in transfer function: did you mean "
              "\"unit_distance\"?" +
                  known);
    EXPECT_EQ(parse_error(with("\"name\": \"t\",", "\"name\": \"t\", \"shading\": true,")),
              "tf.json:2: unknown key \"shading\" in transfer function" + known);
}

TEST(TfJson, LoadNamesTheFile) {
    std::string dir = testing::temp_dir("tf_json");
    std::string path = dir + "/broken.json";
    testing::write_text(path, with("[300, 1]", "[300, 2]"));
    EXPECT_EQ(error_of([&] { load_transfer_function(path); }),
              path + ":11: opacity point 2 (x=300): opacity 2 is outside [0, 1]");
    EXPECT_EQ(error_of([&] { load_transfer_function(dir + "/missing.json"); }),
              dir + "/missing.json: cannot open file");
    testing::write_text(dir + "/empty.json", "  \n");
    EXPECT_EQ(error_of([&] { load_transfer_function(dir + "/empty.json"); }),
              dir + "/empty.json: file is empty");
    testing::write_text(dir + "/what.txt", "hello\n");
    EXPECT_NE(error_of([&] {
                  load_transfer_function(dir + "/what.txt");
              }).find("not a transfer function file"),
              std::string::npos);
}

}  // namespace
}  // namespace mvr
