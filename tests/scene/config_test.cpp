// Scene configs: every sample config loads; bad configs fail with "file:line: message".
#include <gtest/gtest.h>

#include <filesystem>

#include "plugin/base/error.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

using namespace mvr;
namespace tu = mvr::testing;
namespace fs = std::filesystem;

namespace {

// Parses `text` as a config in a fresh folder and returns the error message ("" if none).
std::string config_error(const std::string& text, const std::string& name = "scene.json") {
    std::string dir = tu::temp_dir("config");
    std::string path = dir + "/" + name;
    tu::write_text(path, text);
    try {
        SceneDesc d = parse_scene(path);
        (void)d;
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

const char* kGood = R"({
  "data": {"ct": "phantom", "phantom": {"size": 48}},
  "tissues": [
    {"name": "bone", "labels": [31, 32, 33, 34, 35, 36, 37], "transfer_function": "preset:ct-bone"}
  ]
})";

}  // namespace

TEST(Config, EverySampleConfigParsesAndBuilds) {
    int n = 0;
    for (const auto& e : fs::directory_iterator(tu::source_path("sample_configs"))) {
        if (e.path().extension() != ".json") continue;
        SCOPED_TRACE(e.path().string());
        SceneDesc d = parse_scene(e.path().string());
        if (d.data.kind == DataDesc::Kind::Phantom) d.data.phantom.size = 48;  // keep tests fast
        if (d.data.kind == DataDesc::Kind::Cubes) d.data.cubes.size = 20;
        Scene s = build_scene(d);
        EXPECT_FALSE(s.plan.volumes.empty());
        ++n;
    }
    EXPECT_GE(n, 6);
}

TEST(Config, DefaultSceneIsTheSampleConfig) {
    SceneDesc a = default_scene();
    SceneDesc b = parse_scene(tu::source_path("sample_configs/default.json"));
    ASSERT_EQ(a.tissues.size(), b.tissues.size());
    for (size_t i = 0; i < a.tissues.size(); ++i) {
        EXPECT_EQ(a.tissues[i].name, b.tissues[i].name);
        EXPECT_EQ(a.tissues[i].labels, b.tissues[i].labels);
    }
    EXPECT_EQ(a.render.resolve().width, b.render.resolve().width);
    EXPECT_EQ(a.camera.elevation, b.camera.elevation);
}

TEST(Config, GoodConfigHasNoError) { EXPECT_EQ(config_error(kGood), ""); }

TEST(Config, UnknownKeyNamesFileAndLine) {
    std::string e = config_error(R"({
  "data": {"ct": "phantom"},
  "render": {
    "size": [64, 64],
    "smaple_distance": 1
  }
})");
    EXPECT_NE(e.find("scene.json:5:"), std::string::npos) << e;
    EXPECT_NE(e.find("smaple_distance"), std::string::npos) << e;
}

TEST(Config, WrongTypeNamesFileAndLine) {
    std::string e = config_error("{\n  \"data\": {\"ct\": \"phantom\"},\n  \"render\": {\"subspace_length\": \"32\"}\n}");
    EXPECT_NE(e.find("scene.json:3:"), std::string::npos) << e;
    EXPECT_NE(e.find("must be a number"), std::string::npos) << e;
}

TEST(Config, MissingFileNamesFileAndLine) {
    std::string e = config_error("{\n  \"data\": {\n    \"ct\": \"no_such_ct.nii.gz\"\n  }\n}");
    EXPECT_NE(e.find("scene.json:3:"), std::string::npos) << e;
    EXPECT_NE(e.find("no_such_ct.nii.gz"), std::string::npos) << e;
}

TEST(Config, BadOverlapModeAndPreset) {
    std::string e = config_error("{\"data\": {\"ct\": \"phantom\"},\n \"render\": {\"overlap\": \"average\"}}");
    EXPECT_NE(e.find(":2:"), std::string::npos) << e;
    EXPECT_NE(e.find("sequential, weighted, extinction"), std::string::npos) << e;
    e = config_error("{\"data\": {\"ct\": \"phantom\"},\n \"tissues\": [\n {\"name\": \"x\", \"labels\": [1],\n  \"transfer_function\": \"preset:ct-nonsense\"}]}");
    EXPECT_NE(e.find(":4:"), std::string::npos) << e;
    EXPECT_NE(e.find("ct-bone"), std::string::npos) << "lists the known presets: " << e;
}

TEST(Config, IntegratorSettings) {
    std::string dir = tu::temp_dir("config_integrator");
    std::string path = dir + "/scene.json";
    tu::write_text(path, R"({
  "data": {"ct": "phantom", "phantom": {"size": 48}},
  "tissues": [
    {"name": "bone", "labels": [31, 32, 33, 34, 35, 36, 37], "transfer_function": "preset:ct-bone",
     "preintegrated": true},
    {"name": "organs", "labels": [41, 42, 43], "transfer_function": "preset:ct-soft-tissue"}
  ],
  "render": {"integrator": "adaptive", "tolerance": 0.002, "preintegration_size": 128}
})");
    SceneDesc d = parse_scene(path);
    EXPECT_EQ(*d.render.integrator, Integrator::Adaptive);
    EXPECT_DOUBLE_EQ(*d.render.tolerance, 0.002);
    EXPECT_EQ(*d.render.preintegration_size, 128);
    d.render.integrator = Integrator::Exponential;
    Scene s = build_scene(d);
    ASSERT_EQ(s.plan.volumes.size(), 2u);
    EXPECT_TRUE(s.plan.volumes[0].preintegrated);
    EXPECT_FALSE(s.plan.volumes[1].preintegrated);
    EXPECT_NE(s.plan.str().find("pre-integrated (128^2 table): bone"), std::string::npos) << s.plan.str();

    std::string e = config_error("{\"data\": {\"ct\": \"phantom\"},\n \"render\": {\"integrator\": \"rk4\"}}");
    EXPECT_NE(e.find(":2:"), std::string::npos) << e;
    EXPECT_NE(e.find("exponential, preintegrated, trapezoid, adaptive"), std::string::npos) << e;
    e = config_error("{\"data\": {\"ct\": \"phantom\"},\n \"render\": {\"tolerance\": 0}}");
    EXPECT_NE(e.find("\"tolerance\" must be in (0, 1)"), std::string::npos) << e;
    e = config_error("{\"data\": {\"ct\": \"phantom\"},\n \"tissues\": [\n {\"name\": \"x\", \"labels\": [1],\n  \"transfer_function\": \"preset:ct-bone\", \"preintegrated\": 1}]}");
    EXPECT_NE(e.find(":4: \"preintegrated\" must be true or false"), std::string::npos) << e;
}

TEST(Config, InlineTransferFunctionErrorsPointAtThePoint) {
    std::string e = config_error(R"({
  "data": {"ct": "phantom"},
  "tissues": [{"name": "m", "labels": [11],
    "transfer_function": {"opacity": [
      [0, 0.1],
      [100, 1.5]
    ]}}]
})");
    EXPECT_NE(e.find("scene.json:6:"), std::string::npos) << e;
    EXPECT_NE(e.find("outside [0, 1]"), std::string::npos) << e;
}

TEST(Config, TransformsAreParsed) {
    std::string dir = tu::temp_dir("transform");
    tu::write_text(dir + "/s.json", R"({
  "data": {"ct": "phantom", "phantom": {"size": 48}},
  "tissues": [
    {"name": "a", "labels": [31], "transfer_function": "preset:ct-bone",
     "transform": {"translate": [10, 20, 30]}},
    {"name": "b", "labels": [34], "transfer_function": "preset:ct-bone",
     "transform": {"matrix": [1,0,0,5, 0,1,0,6, 0,0,1,7, 0,0,0,1]}},
    {"name": "c", "labels": [35], "transfer_function": "preset:ct-bone",
     "transform": {"rotate": {"axis": [0, 0, 1], "degrees": 90}, "center": [0, 0, 0]}}
  ]
})");
    Scene s = build_scene(parse_scene(dir + "/s.json"));
    ASSERT_EQ(s.plan.volumes.size(), 3u);
    EXPECT_EQ(s.plan.volumes[0].transform.point({0, 0, 0}).z, 30);
    EXPECT_EQ(s.plan.volumes[1].transform.point({1, 1, 1}).y, 7);
    Vec3 r = s.plan.volumes[2].transform.point({1, 0, 0});
    EXPECT_NEAR(r.x, 0, 1e-12);
    EXPECT_NEAR(r.y, 1, 1e-12);
    std::string e = config_error(R"({"data": {"ct": "phantom"}, "tissues": [{"name": "a", "labels": [31],
  "transfer_function": "preset:ct-bone", "transform": {"matrix": [1,0,0,0, 0,1,0,0, 0,0,0,0, 0,0,0,1]}}]})");
    EXPECT_NE(e.find("singular"), std::string::npos) << e;
}

TEST(Config, CubesScene) {
    std::string dir = tu::temp_dir("cubes");
    tu::write_text(dir + "/c.json", R"({"data": {"cubes": {"count": 3, "size": 16, "gap": 2}}})");
    Scene s = build_scene(parse_scene(dir + "/c.json"));
    ASSERT_EQ(s.plan.volumes.size(), 3u);
    EXPECT_TRUE(s.plan.overlaps.empty());
    // Shared voxels: one grid for all cubes.
    EXPECT_EQ(s.plan.volumes[0].grid, s.plan.volumes[2].grid);
    Vec3 lo, hi;
    s.plan.volumes[2].world_bounds(&lo, &hi);
    EXPECT_NEAR(lo.x, 2 * 15 * 3.0, 1e-9);
    tu::write_text(dir + "/o.json", R"({"data": {"cubes": {"count": 2, "size": 16, "gap": -0.5}}})");
    EXPECT_EQ(build_scene(parse_scene(dir + "/o.json")).plan.overlaps.size(), 1u);
}
