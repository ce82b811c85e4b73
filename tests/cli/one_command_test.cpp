// `mvr render --ct CT --labels LABELS` (no config), --view, --save-scene, --help on every
// subcommand, and the phantom's label file read back.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>

#include "loaders/image_io.h"
#include "loaders/labels/labels.h"
#include "loaders/phantom/phantom.h"
#include "tests/test_util.h"
#include "ui/scene/png.h"

namespace tu = mvr::testing;
namespace fs = std::filesystem;
using namespace mvr;

namespace {

struct Result {
    int code = -1;
    std::string out, err;
};

Result mvr_run(const std::string& args) {
    std::string dir = tu::temp_dir("cli1");
    std::string cmd = std::string(MVR_BINARY_DIR) + "/mvr " + args + " >" + dir + "/out 2>" + dir + "/err";
    int st = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.out = tu::read_text(dir + "/out");
    r.err = tu::read_text(dir + "/err");
    return r;
}

double max_diff(const Image& a, const Image& b) {
    if (a.width != b.width || a.height != b.height) return 1e9;
    double m = 0;
    for (size_t i = 0; i < a.rgba.size(); ++i) m = std::max(m, double(std::fabs(a.rgba[i] - b.rgba[i])));
    return m;
}

// The fraction of pixels that are not the black background (a PNG read back is opaque).
double coverage(const Image& im) {
    size_t n = 0;
    for (size_t i = 0; i < im.rgba.size(); i += 4) n += im.rgba[i] + im.rgba[i + 1] + im.rgba[i + 2] > 0.05;
    return double(n) / (im.width * im.height);
}

// The phantom written as NIfTI: CT, labels and the label description file.
std::string phantom_files(const std::string& dir) {
    Result r = mvr_run("phantom -o " + dir + "/ph.nii.gz --size 48");
    EXPECT_EQ(r.code, 0) << r.err;
    return dir + "/ph";
}

}  // namespace

TEST(OneCommand, RenderFromFilesAndSaveScene) {
    std::string dir = tu::temp_dir("one_cmd");
    std::string ph = phantom_files(dir);
    // TotalSegmentator-style class names for the phantom's labels come from its label file.
    Result r = mvr_run("render --ct " + ph + ".nii.gz --labels " + ph + "_labels.nii.gz --label-names " + ph +
                       "_labels.txt -o " + dir + "/a.png --size 96x64 --save-scene " + dir + "/s.json");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("wrote " + dir + "/s.json"), std::string::npos) << r.out;
    Image a = read_png(dir + "/a.png");
    EXPECT_EQ(a.width, 96);
    EXPECT_GT(coverage(a), 0.2);
    // The saved config reproduces the picture.
    std::string cfg = tu::read_text(dir + "/s.json");
    EXPECT_NE(cfg.find("\"tissues\": \"auto\""), std::string::npos) << cfg;
    EXPECT_NE(cfg.find("\"size\": [96, 64]"), std::string::npos) << cfg;
    r = mvr_run("render " + dir + "/s.json -o " + dir + "/b.png");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(max_diff(a, read_png(dir + "/b.png")), 0.0);
    // Never overwritten silently; a failed run leaves no file behind.
    r = mvr_run("render --ct " + ph + ".nii.gz --labels " + ph + "_labels.nii.gz -o " + dir +
                "/c.png --save-scene " + dir + "/s.json");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("s.json: exists; not overwriting it (use --force)"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/c.png"));
    EXPECT_EQ(tu::read_text(dir + "/s.json"), cfg);
    r = mvr_run("render --ct " + ph + ".nii.gz --labels " + dir + "/missing.nii.gz -o " + dir +
                "/d.png --save-scene " + dir + "/t.json");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("--labels: label map not found: " + dir + "/missing.nii.gz"), std::string::npos) << r.err;
    EXPECT_FALSE(fs::exists(dir + "/t.json"));
    EXPECT_FALSE(fs::exists(dir + "/t.json.tmp"));
    // mvr plan takes the same options and lists the grouping.
    r = mvr_run("plan --ct " + ph + ".nii.gz --labels " + ph + "_labels.nii.gz --label-names " + ph + "_labels.txt");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("34 femur_left -> bone: name \"femur_left\""), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("2 subcutaneous_fat -> skip"), std::string::npos) << r.out;
}

TEST(OneCommand, SixViews) {
    std::string dir = tu::temp_dir("one_views");
    std::string ph = phantom_files(dir);
    std::map<std::string, Image> im;
    for (const char* v : {"anterior", "posterior", "left", "right", "superior", "inferior"}) {
        Result r = mvr_run("render --ct " + ph + ".nii.gz --labels " + ph + "_labels.nii.gz -o " + dir + "/" + v +
                           ".png --size 48x48 --view " + v);
        ASSERT_EQ(r.code, 0) << v << ": " << r.err;
        im[v] = read_png(dir + "/" + v + ".png");
        EXPECT_GT(coverage(im[v]), 0.1) << v;
    }
    // Opposite views see the same silhouette mirrored, never the same picture.
    EXPECT_GT(max_diff(im["anterior"], im["posterior"]), 0.05);
    EXPECT_GT(max_diff(im["left"], im["right"]), 0.05);
    EXPECT_GT(max_diff(im["superior"], im["inferior"]), 0.05);
    Result r = mvr_run("render --ct " + ph + ".nii.gz -o " + dir + "/x.png --view front");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("--view must be anterior, posterior, left, right, superior or inferior"), std::string::npos)
        << r.err;
}

TEST(OneCommand, HelpOnEverySubcommand) {
    for (const char* c : {"render", "plan", "info", "phantom", "bench", "check"}) {
        Result r = mvr_run(std::string(c) + " --help");
        EXPECT_EQ(r.code, 0) << c << ": " << r.err;
        EXPECT_NE(r.out.find(std::string("  mvr ") + c + " "), std::string::npos) << c << ": " << r.out;
        // Only its own lines.
        for (const char* other : {"render", "plan", "info", "phantom", "bench", "check"}) {
            if (std::string(other) != c) {
                EXPECT_EQ(r.out.find(std::string("  mvr ") + other + " "), std::string::npos) << c << " shows " << other;
            }
        }
    }
    Result r = mvr_run("bench -h");
    EXPECT_EQ(r.code, 0);
    EXPECT_NE(r.out.find("--work-precision"), std::string::npos);
    r = mvr_run("frobnicate --help");
    EXPECT_EQ(r.code, 2);
    EXPECT_NE(r.err.find("unknown command"), std::string::npos);
}

TEST(OneCommand, PhantomLabelFileReadsBack) {
    std::string dir = tu::temp_dir("one_labels");
    std::string ph = phantom_files(dir);
    auto labels = load_label_descriptions(ph + "_labels.txt");  // threw "listed twice" before
    Phantom p = make_pelvis_phantom({48});
    ASSERT_EQ(labels.size(), p.labels_info.size());
    for (size_t i = 1; i < labels.size(); ++i) {
        EXPECT_EQ(labels[i].value, p.labels_info[i].value);
        EXPECT_EQ(labels[i].name, p.labels_info[i].name);
        EXPECT_NEAR(labels[i].color[1], p.labels_info[i].color[1], 0.5 / 255 + 1e-9);
    }
    EXPECT_EQ(labels[0].value, 0);
    EXPECT_EQ(label_description_format(ph + "_labels.txt"), "ITK-SNAP label description");
    // Written again for another format: the same text, so no refusal.
    Result r = mvr_run("phantom -o " + dir + "/ph.nrrd --size 48");
    EXPECT_EQ(r.code, 0) << r.err;
}

TEST(OneCommand, WorkPrecisionRunsOutsideTheRepository) {
    // It read sample_configs/ from the working directory only.
    std::string dir = tu::temp_dir("wp_outside");
    std::string cmd = "cd " + dir + " && " + std::string(MVR_BINARY_DIR) +
                      "/mvr bench --work-precision --quick --scene overlapped --no-convergence --size 16x16 --out " +
                      dir + "/wp >" + dir + "/out 2>" + dir + "/err";
    int st = std::system(cmd.c_str());
    ASSERT_TRUE(WIFEXITED(st));
    EXPECT_EQ(WEXITSTATUS(st), 0) << tu::read_text(dir + "/err");
    EXPECT_TRUE(fs::exists(dir + "/wp/work_precision.csv"));
    EXPECT_NE(tu::read_text(dir + "/wp/work_precision.csv").find("overlapped"), std::string::npos);
    // A wrong --configs still says what is missing.
    Result r = mvr_run("bench --work-precision --quick --scene overlapped --configs " + dir + "/none --out " + dir + "/wp2");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find(dir + "/none/overlapped.json"), std::string::npos) << r.err;
}

TEST(OneCommand, PhantomMasksAsTotalSegmentatorFolder) {
    // mvr phantom --masks writes TotalSegmentator's layout; one command renders it grouped.
    std::string dir = tu::temp_dir("one_masks");
    Result r = mvr_run("phantom -o " + dir + "/ph.nii.gz --size 48 --masks");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(dir + "/ph_segmentations/femur_left.nii.gz"));
    EXPECT_FALSE(fs::exists(dir + "/ph_segmentations/background.nii.gz"));
    r = mvr_run("plan --ct " + dir + "/ph.nii.gz --labels " + dir + "/ph_segmentations");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("75 femur_left -> bone: name \"femur_left\""), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("80 gluteus_maximus_left -> muscle"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("21 urinary_bladder -> organs"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("kept (3 of 3 volumes)"), std::string::npos) << r.out;
    r = mvr_run("render --ct " + dir + "/ph.nii.gz --labels " + dir + "/ph_segmentations -o " + dir +
                "/x.png --size 64x64");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_GT(coverage(read_png(dir + "/x.png")), 0.2);
}

TEST(OneCommand, RealKmeansHeadWithoutNames) {
    // ITK's T1 head and its k-means classes (Debian insighttoolkit5-examples): no names, so
    // every class is "other", and class 1 (the air, in all corners) is background.
    std::string ct = tu::itk_data("KmeansTest_T1UCharRaw.nii.gz");
    std::string lab = tu::itk_data("KmeansTest_T1KmeansPrelimSegmentation.nii.gz");
    if (!tu::require_file(ct, "insighttoolkit5-examples") || !tu::require_file(lab, "insighttoolkit5-examples"))
        return;
    Result r = mvr_run("plan --ct " + ct + " --labels " + lab);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("1 -> skip: no name, and it fills all eight corners of the grid"), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("kept (1 of 1 volumes)"), std::string::npos) << r.out;
    std::string dir = tu::temp_dir("kmeans_one");
    r = mvr_run("render --ct " + ct + " --labels " + lab + " -o " + dir + "/k.png --size 96x96 --view left");
    ASSERT_EQ(r.code, 0) << r.err;
    Image im = read_png(dir + "/k.png");
    // The head, not a box around it: the image corners stay empty.
    for (int y : {0, 95})
        for (int x : {0, 95}) {
            const float* p = &im.rgba[(static_cast<size_t>(y) * 96 + x) * 4];
            EXPECT_LT(p[0] + p[1] + p[2], 0.01) << x << "," << y;
        }
    EXPECT_GT(coverage(im), 0.2);
}
