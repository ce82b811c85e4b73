// The `mvr` command line, run as a user runs it: exit codes, messages on stderr, outputs.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "tests/test_util.h"
#include "ui/scene/png.h"

namespace tu = mvr::testing;
namespace fs = std::filesystem;

namespace {

struct Result {
    int code = -1;
    std::string out, err;
};

Result run(const std::string& args) {
    std::string dir = tu::temp_dir("cli");
    std::string cmd = std::string(MVR_BINARY_DIR) + "/mvr " + args + " >" + dir + "/out 2>" + dir + "/err";
    int st = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.out = tu::read_text(dir + "/out");
    r.err = tu::read_text(dir + "/err");
    return r;
}

}  // namespace

TEST(Cli, UsageAndUnknownCommand) {
    Result r = run("");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("usage"), std::string::npos);
    r = run("frobnicate");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("unknown command"), std::string::npos);
    r = run("render --bogus");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("unknown option --bogus"), std::string::npos) << r.err;
}

TEST(Cli, RenderWritesAPng) {
    std::string dir = tu::temp_dir("cli_render");
    std::string cfg = dir + "/s.json";
    tu::write_text(cfg, R"({"data": {"ct": "phantom", "phantom": {"size": 48}}, "render": {"size": [40, 30]}})");
    Result r = run("render " + cfg + " -o " + dir + "/x.png --size 64x48");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("wrote "), std::string::npos);
    mvr::Image im = mvr::read_png(dir + "/x.png");
    EXPECT_EQ(im.width, 64);
    EXPECT_EQ(im.height, 48);
    // Not a progress bar in a file: stderr is not a terminal here.
    EXPECT_EQ(r.err.find('['), std::string::npos) << r.err;
}

// --sample-array (and "sample_array" in a config) sends every CPU ray through the paper's
// subspace array: the statistics show subspaces and no packets; without it, packets. The
// pictures agree (PNG, 8 bits).
TEST(Cli, SampleArrayChoosesThePaperPathWithTheSamePicture) {
    std::string dir = tu::temp_dir("cli_sample_array");
    std::string cfg = dir + "/s.json";
    tu::write_text(cfg, R"({"data": {"cubes": {"count": 2, "size": 24, "gap": -0.5}}, "render": {"size": [64, 64]}})");
    Result packets = run("render " + cfg + " -o " + dir + "/p.png --stats");
    ASSERT_EQ(packets.code, 0) << packets.err;
    EXPECT_NE(packets.out.find("rays in packets"), std::string::npos) << packets.out;
    Result array = run("render " + cfg + " -o " + dir + "/a.png --stats --sample-array");
    ASSERT_EQ(array.code, 0) << array.err;
    EXPECT_EQ(array.out.find("rays in packets"), std::string::npos) << array.out;
    EXPECT_EQ(array.out.find(" 0 subspaces"), std::string::npos) << array.out;
    std::string cfg2 = dir + "/s2.json";
    tu::write_text(cfg2, R"({"data": {"cubes": {"count": 2, "size": 24, "gap": -0.5}}, "render": {"size": [64, 64], "sample_array": true}})");
    Result from_config = run("render " + cfg2 + " -o " + dir + "/c.png --stats");
    ASSERT_EQ(from_config.code, 0) << from_config.err;
    EXPECT_EQ(from_config.out.find("rays in packets"), std::string::npos) << from_config.out;
    mvr::Image p = mvr::read_png(dir + "/p.png"), a = mvr::read_png(dir + "/a.png");
    ASSERT_EQ(p.rgba.size(), a.rgba.size());
    float worst = 0;
    for (size_t i = 0; i < p.rgba.size(); ++i) worst = std::max(worst, std::abs(p.rgba[i] - a.rgba[i]));
    EXPECT_LE(worst, 2.5f / 255.0f);
    // A flag, not an option: it takes no value, so "yes" is a second scene and an error.
    Result bad = run("render " + cfg + " -o " + dir + "/b.png --sample-array yes");
    EXPECT_NE(bad.code, 0);
}

TEST(Cli, RenderRefusesToOverwriteNonPng) {
    std::string dir = tu::temp_dir("cli_nopng");
    tu::write_text(dir + "/precious.nii", "data");
    Result r = run("render default -o " + dir + "/precious.nii");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("not overwriting"), std::string::npos) << r.err;
    EXPECT_EQ(tu::read_text(dir + "/precious.nii"), "data");
}

TEST(Cli, BadConfigGivesFileLineAndNonZeroExit) {
    std::string dir = tu::temp_dir("cli_bad");
    tu::write_text(dir + "/bad.json", "{\n  \"data\": {\"ct\": \"phantom\"},\n  \"camera\": {\"veiw\": \"left\"}\n}");
    Result r = run("plan " + dir + "/bad.json");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("bad.json:3:"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("veiw"), std::string::npos) << r.err;
    r = run("render " + dir + "/missing.json -o " + dir + "/m.png");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("missing.json"), std::string::npos) << r.err;
}

TEST(Cli, PlanSaysWhatIsLeftOut) {
    std::string dir = tu::temp_dir("cli_plan");
    tu::write_text(dir + "/s.json", R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
      "tissues": [{"name": "bone", "labels": [31, 32, 33, 34, 35], "transfer_function": "preset:ct-bone"},
                  {"name": "organs", "labels": [41, 42, 43], "transfer_function": "preset:ct-soft-tissue", "visible": false}]})");
    Result r = run("plan " + dir + "/s.json");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("kept (1 of 2 volumes)"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("organs: invisible"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("crop ["), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("memory:"), std::string::npos) << r.out;
    // Which path the rays take (one CPU frame): the bone's are in packets.
    EXPECT_NE(r.out.find("paths (one CPU frame"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find(" 0 rays:"), std::string::npos) << r.out;
    EXPECT_EQ(r.out.find(": 0 in packets"), std::string::npos) << r.out;
}

TEST(Cli, InfoOnARealFileAndOnThePhantom) {
    std::string f = tu::itk_data("KmeansTest_T1KmeansPrelimSegmentation.nii.gz");
    if (!tu::require_file(f, "insighttoolkit5-examples")) return;
    Result r = run("info " + f);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("dims:"), std::string::npos);
    EXPECT_NE(r.out.find("spacing:"), std::string::npos);
    EXPECT_NE(r.out.find("labels ("), std::string::npos) << r.out;
    r = run("info phantom --size 48");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("femur_left"), std::string::npos) << r.out;
    r = run("info /no/such/file.nii");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("/no/such/file.nii"), std::string::npos) << r.err;
}

TEST(Cli, PhantomWritesEveryFormatAndRefusesToOverwrite) {
    std::string dir = tu::temp_dir("cli_phantom");
    for (const char* name : {"p.nii.gz", "p.nii", "p.nrrd", "p.nhdr", "p.mha", "p.mhd", "p.vti", "stack"}) {
        Result r = run(std::string("phantom --size 32 -o ") + dir + "/" + name);
        ASSERT_EQ(r.code, 0) << name << ": " << r.err;
        Result info = run("info " + dir + "/" + (std::string(name) == "stack" ? "stack/ct" : name));
        EXPECT_EQ(info.code, 0) << name << ": " << info.err;
        EXPECT_NE(info.out.find("dims: 32 x"), std::string::npos) << info.out;
    }
    std::string seg = tu::temp_dir("cli_seg");
    Result r = run("phantom --size 32 -o " + seg + "/p.seg.nrrd");
    ASSERT_EQ(r.code, 0) << r.err;
    Result info = run("info " + seg + "/p.seg.nrrd");
    EXPECT_NE(info.out.find("segments ("), std::string::npos) << info.out;
    EXPECT_NE(info.out.find("urinary_bladder"), std::string::npos) << info.out;
    Result again = run("phantom --size 32 -o " + dir + "/p.nii.gz");
    EXPECT_NE(again.code, 0);
    EXPECT_NE(again.err.find("exist"), std::string::npos) << again.err;
}
