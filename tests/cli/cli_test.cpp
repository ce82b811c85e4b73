// The `mvr` command line, run as a user runs it: exit codes, messages on stderr, outputs.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <array>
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
