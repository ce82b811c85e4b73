// `mvr view` run as a user runs it, under the X display the test suite runs in (xvfb-run):
// scripted sessions (--replay), screenshots compared in pixels with `mvr render` and with each
// other. VTK only logs shader errors, so every check looks at the picture.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "plugin/base/json.h"
#include "plugin/core/image.h"
#include "tests/test_util.h"
#include "ui/scene/png.h"

namespace tu = mvr::testing;
namespace fs = std::filesystem;

namespace {

struct Result {
    int code = -1;
    std::string out, err;
};

Result run(const std::string& args, const std::string& env = "") {
    std::string dir = tu::temp_dir("viewer_run");
    std::string cmd = env + " " + std::string(MVR_BINARY_DIR) + "/mvr " + args + " >" + dir +
                      "/out 2>" + dir + "/err";
    int st = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.out = tu::read_text(dir + "/out");
    r.err = tu::read_text(dir + "/err");
    return r;
}

bool have_display() { return std::getenv("DISPLAY") != nullptr; }

// A viewer session without panels: the window shows the volumes only.
constexpr const char* kSize = "160x160";

mvr::Image view(const std::string& dir, const std::string& name, const std::string& replay_text,
                Result* res = nullptr, const std::string& extra = "") {
    std::string shot = dir + "/" + name + ".png";
    std::string args =
        "view --size " + std::string(kSize) + " --no-ui --frames 3 --screenshot " + shot;
    if (!replay_text.empty()) {
        tu::write_text(dir + "/" + name + ".replay", replay_text);
        args += " --replay " + dir + "/" + name + ".replay";
    }
    Result r = run(args + " " + extra);
    if (res) *res = r;
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(shot)) << r.err;
    if (!fs::exists(shot)) return mvr::Image();
    return mvr::read_png(shot);
}

double mean_rgb(const mvr::Image& im) {
    double s = 0;
    for (size_t i = 0; i < im.rgba.size(); i += 4)
        s += im.rgba[i] + im.rgba[i + 1] + im.rgba[i + 2];
    return s / (3.0 * im.width * im.height);
}

}  // namespace

#define REQUIRE_DISPLAY() \
    ASSERT_TRUE(have_display()) << "the viewer tests need an X display: run ctest under xvfb-run"

TEST(ViewerRun, NoDisplayIsOneClearMessage) {
    Result r = run("view", "env -u DISPLAY");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("cannot open a window"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("DISPLAY"), std::string::npos) << r.err;
}

TEST(ViewerRun, ScreenshotMatchesMvrRender) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_match");
    mvr::Image v = view(dir, "view", "");
    Result r = run("render --size " + std::string(kSize) + " -o " + dir + "/render.png");
    ASSERT_EQ(r.code, 0) << r.err;
    mvr::Image ref = mvr::read_png(dir + "/render.png");
    ASSERT_EQ(v.width, ref.width);
    ASSERT_EQ(v.height, ref.height);
    // Not blank: the phantom covers a good part of the view.
    EXPECT_GT(mean_rgb(v), 0.08);
    // The same CPU kernel and camera: the window's 8-bit pixels differ from the PNG's by the
    // rounding of the blend into the framebuffer (measured at 160x160: max 1/255, RMSE 2.1e-5;
    // up to 2/255 at 1100x760).
    mvr::ImageError e = mvr::image_error(v, ref);
    std::printf("mvr view against mvr render (%s): %s\n", kSize, e.str().c_str());
    EXPECT_LT(e.rmse, 1e-3) << e.str();
    EXPECT_LE(e.max_abs, 3.0 / 255) << e.str();
}

TEST(ViewerRun, ToggledTissueAndEditedTfChangeThePicture) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_toggle");
    mvr::Image base = view(dir, "base", "");
    // F2 toggles the second tissue (bone) as the "toggle" command does.
    mvr::Image key = view(dir, "key", "1 key f2\n");
    mvr::Image cmd = view(dir, "cmd", "1 do toggle bone\n");
    mvr::Image back = view(dir, "back", "1 key f2\n3 key f2\n");
    mvr::Image tf = view(dir, "tf", "1 do tf-wl muscle 300 1\n");
    EXPECT_GT(mvr::image_error(key, base).rmse, 0.02);
    EXPECT_LT(mvr::image_error(key, cmd).rmse, 1e-6);
    EXPECT_LT(mvr::image_error(back, base).rmse, 1e-6);
    EXPECT_GT(mvr::image_error(tf, base).rmse, 0.02);
    // Undo brings the edited function back.
    mvr::Image undo = view(dir, "undo", "1 do tf-wl muscle 300 1\n3 do tf-undo muscle\n");
    EXPECT_LT(mvr::image_error(undo, base).rmse, 1e-6);
}

TEST(ViewerRun, DragRotatesAndResetComesBack) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_drag");
    mvr::Image base = view(dir, "base", "");
    const std::string drag =
        "1 mouse 80 80 0\n2 mouse 80 80 1\n3 mouse 95 80 1\n4 mouse 110 82 1\n5 mouse 120 85 1\n"
        "6 mouse 120 85 0\n";
    mvr::Image rotated = view(dir, "rot", drag);
    EXPECT_GT(mvr::image_error(rotated, base).rmse, 0.02);
    mvr::Image reset = view(dir, "reset", drag + "8 key r\n");
    EXPECT_LT(mvr::image_error(reset, base).rmse, 1e-6);
    // Shift + drag pans, ctrl + drag spins: both move the picture, differently from a
    // rotation and from each other; r brings each back.
    auto with = [&](const std::string& mod) {
        std::string s;
        for (const char* l : {"1 mouse 80 80 0", "2 mouse 80 80 1", "3 mouse 95 80 1",
                              "4 mouse 110 82 1", "5 mouse 120 85 1", "6 mouse 120 85 0"})
            s += std::string(l) + " " + mod + "\n";
        return s;
    };
    mvr::Image panned = view(dir, "pan", with("shift"));
    mvr::Image spun = view(dir, "spin", with("ctrl"));
    EXPECT_GT(mvr::image_error(panned, base).rmse, 0.02);
    EXPECT_GT(mvr::image_error(spun, base).rmse, 0.02);
    EXPECT_GT(mvr::image_error(panned, rotated).rmse, 0.02);
    EXPECT_GT(mvr::image_error(spun, rotated).rmse, 0.02);
    EXPECT_GT(mvr::image_error(spun, panned).rmse, 0.02);
    EXPECT_LT(mvr::image_error(view(dir, "pan_reset", with("shift") + "8 key r\n"), base).rmse,
              1e-6);
    // The posterior view (key 2) is the anterior one seen from behind: different.
    mvr::Image post = view(dir, "post", "1 key 2\n");
    EXPECT_GT(mvr::image_error(post, base).rmse, 0.02);
}

TEST(ViewerRun, BadSceneAndTfShowFileLineAndKeepTheView) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_bad");
    tu::write_text(
        dir + "/bad_scene.json",
        "{\n  \"data\": {\"ct\": \"phantom\"},\n  \"camera\": {\"view\": \"sideways\"}\n}\n");
    tu::write_text(dir + "/bad_tf.json", "{\n  \"opacity\": [[0, 0],\n    [100, 2]]\n}\n");
    mvr::Image base = view(dir, "base", "");
    Result r;
    mvr::Image after = view(
        dir, "after",
        "1 do open " + dir + "/bad_scene.json\n2 do tf-load muscle " + dir + "/bad_tf.json\n", &r);
    EXPECT_NE(r.err.find("bad_scene.json:3"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("bad_tf.json:3"), std::string::npos) << r.err;
    // Still the scene it had, unchanged.
    EXPECT_LT(mvr::image_error(after, base).rmse, 1e-6);
}

TEST(ViewerRun, RefusesToOverwriteAScreenshot) {
    std::string dir = tu::temp_dir("viewer_overwrite");
    tu::write_text(dir + "/mine.png", "not yours");
    Result r = run("view --frames 1 --screenshot " + dir + "/mine.png");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("exists"), std::string::npos) << r.err;
    EXPECT_EQ(tu::read_text(dir + "/mine.png"), "not yours");
}

TEST(ViewerRun, BadReplayNamesFileAndLine) {
    std::string dir = tu::temp_dir("viewer_replay");
    tu::write_text(dir + "/r.replay", "# ok\n1 mouse 10 10 0\n2 jump 3\n");
    Result r = run("view --frames 1 --replay " + dir + "/r.replay");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("r.replay:3"), std::string::npos) << r.err;
}

namespace {

// A part of the default 1100x760 window that neither panel covers, even the main panel
// dragged 60 px to the right (a drag on a panel moves it: ImGui has the input).
double region_rmse(const mvr::Image& a, const mvr::Image& b) {
    double s = 0;
    size_t n = 0;
    for (int y = 20; y < 420; ++y)
        for (int x = 420; x < 610; ++x)
            for (int c = 0; c < 3; ++c, ++n) {
                double d = a.pixel(x, y)[c] - b.pixel(x, y)[c];
                s += d * d;
            }
    return std::sqrt(s / n);
}

mvr::Image view_ui(const std::string& dir, const std::string& name,
                   const std::string& replay_text) {
    std::string shot = dir + "/" + name + ".png";
    tu::write_text(dir + "/" + name + ".replay", replay_text);
    Result r =
        run("view --frames 3 --screenshot " + shot + " --replay " + dir + "/" + name + ".replay");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_TRUE(fs::exists(shot)) << r.err;
    if (!fs::exists(shot)) return mvr::Image();
    return mvr::read_png(shot);
}

}  // namespace

TEST(ViewerRun, InputGoesToTheUiOverAPanelAndToTheCameraElsewhere) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_capture");
    // The pointer parked outside the window's panels, so no tooltip differs.
    mvr::Image base = view_ui(dir, "base", "0 mouse 1090 20 0\n");
    auto drag = [](int x0, int y0) {
        std::string s;
        s += "0 mouse " + std::to_string(x0) + " " + std::to_string(y0) + " 0\n";
        s += "1 mouse " + std::to_string(x0) + " " + std::to_string(y0) + " 1\n";
        for (int k = 1; k <= 4; ++k)
            s += std::to_string(1 + k) + " mouse " + std::to_string(x0 + 15 * k) + " " +
                 std::to_string(y0) + " 1\n";
        s += "6 mouse " + std::to_string(x0 + 60) + " " + std::to_string(y0) + " 0\n";
        s += "7 mouse 1090 20 0\n";
        return s;
    };
    // Over the main panel's empty lower part: ImGui takes it, the camera stays.
    mvr::Image over_panel = view_ui(dir, "panel", drag(60, 730));
    EXPECT_LT(region_rmse(over_panel, base), 1e-6);
    // Over the volumes: the camera turns.
    mvr::Image over_view = view_ui(dir, "view", drag(420, 200));
    EXPECT_GT(region_rmse(over_view, base), 0.02);
    // A click into the TF editor's canvas adds an opacity point to the selected tissue
    // (muscle): the volumes change, the camera does not turn.
    mvr::Image tf = view_ui(
        dir, "tf", "0 mouse 700 490 0\n1 mouse 700 490 1\n2 mouse 700 490 0\n3 mouse 1090 20 0\n");
    EXPECT_GT(region_rmse(tf, base), 0.01);
    // Ctrl + drag in the canvas is a window/level of the whole function: the picture changes,
    // and one undo takes the whole drag back.
    const std::string wl =
        "0 mouse 700 540 0\n1 mouse 700 540 1 ctrl\n2 mouse 720 530 1 ctrl\n3 mouse 740 520 1 "
        "ctrl\n"
        "4 mouse 760 510 1 ctrl\n5 mouse 760 510 0\n6 mouse 1090 20 0\n";
    mvr::Image leveled = view_ui(dir, "wl", wl);
    EXPECT_GT(region_rmse(leveled, base), 0.01);
    mvr::Image undone = view_ui(dir, "wl_undo", wl + "7 do tf-undo muscle\n");
    EXPECT_LT(region_rmse(undone, base), 1e-6);
}

TEST(ViewerRun, GlBackendMatchesAndTfEditsCompileNothing) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_gl");
    Result r;
    mvr::Image v = view(dir, "gl", "", &r, "--backend gl");
    EXPECT_NE(r.out.find("backend gl"), std::string::npos) << r.out;
    Result rr =
        run("render --size " + std::string(kSize) + " --backend gl -o " + dir + "/render.png");
    ASSERT_EQ(rr.code, 0) << rr.err;
    mvr::Image ref = mvr::read_png(dir + "/render.png");
    EXPECT_GT(mean_rgb(v), 0.08);
    mvr::ImageError e = mvr::image_error(v, ref);
    std::printf("mvr view --backend gl against mvr render --backend gl: %s\n", e.str().c_str());
    EXPECT_LT(e.rmse, 1e-3) << e.str();
    // Three edits of transfer functions and an explode (transforms), each drawn: new tables,
    // the same one program. (Hiding a tissue does compile another: measured 2.)
    Result ed;
    mvr::Image edited = view(dir, "edit",
                             "1 do tf-wl muscle 100 1\n2 do tf-wl muscle 100 1\n3 do opacity bone "
                             "0.5\n3 do explode 0.5\n",
                             &ed, "--backend gl");
    EXPECT_GT(mvr::image_error(edited, v).rmse, 0.01);
    int frames = 0, compiles = -1, uploads = -1;
    auto at = ed.out.find("frames ");
    ASSERT_NE(at, std::string::npos) << ed.out;
    ASSERT_EQ(std::sscanf(ed.out.c_str() + at,
                          "frames %d, backend gl, GL programs compiled %d, GL table uploads %d",
                          &frames, &compiles, &uploads),
              3)
        << ed.out;
    EXPECT_EQ(compiles, 1) << ed.out;
    EXPECT_GE(uploads, 4) << ed.out;  // the first frame's and one per edit (measured: 4)
}

TEST(ViewerRun, SavedSceneIsWhatMvrRenderAndTheViewerShow) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_save");
    const std::string saved = dir + "/saved.json";
    // Explode, a window/level, a hidden tissue, a turned volume and a turned camera.
    const std::string edits =
        "1 do explode 0.6\n1 do tf-wl muscle 100 1.2\n1 do toggle organs\n1 do opacity bone 0.7\n"
        "2 mouse 80 80 0\n3 mouse 80 80 1\n4 mouse 100 90 1\n5 mouse 100 90 0\n"
        "8 do save " +
        saved + "\n";
    Result r;
    mvr::Image edited = view(dir, "edited", edits, &r);
    ASSERT_TRUE(fs::exists(saved)) << r.err;
    mvr::Image base = view(dir, "base", "");
    EXPECT_GT(mvr::image_error(edited, base).rmse, 0.02);
    Result rr = run("render " + saved + " -o " + dir + "/render.png");
    ASSERT_EQ(rr.code, 0) << rr.err;
    mvr::Image ref = mvr::read_png(dir + "/render.png");
    ASSERT_EQ(ref.width, edited.width);
    mvr::ImageError e = mvr::image_error(edited, ref);
    std::printf("edited view against mvr render of the saved scene: %s\n", e.str().c_str());
    EXPECT_LT(e.rmse, 1e-3) << e.str();
    EXPECT_LE(e.max_abs, 3.0 / 255) << e.str();
    // Reloaded in the viewer: the same picture.
    Result rv;
    mvr::Image reloaded = view(dir, "reloaded", "", &rv, saved);
    EXPECT_LT(mvr::image_error(reloaded, edited).rmse, 1e-3) << rv.err;
    // Saving again over it is refused (the file stays), and allowed when asked.
    const std::string before = tu::read_text(saved);
    Result again;
    view(dir, "again", "1 do explode 1.5\n2 do save " + saved + "\n", &again);
    EXPECT_NE(again.err.find("exists"), std::string::npos) << again.err;
    EXPECT_EQ(tu::read_text(saved), before);
    view(dir, "forced", "1 do explode 1.5\n2 do save " + saved + " overwrite\n", &again);
    EXPECT_NE(tu::read_text(saved), before);
}

TEST(ViewerRun, RealXInputReachesTheWindow) {
    REQUIRE_DISPLAY();
    ASSERT_EQ(std::system("command -v xdotool >/dev/null"), 0)
        << "xdotool is missing (scripts/install_deps.sh installs it)";
    std::string dir = tu::temp_dir("viewer_xdotool");
    // A display of its own: the pointer and the keyboard focus are the X server's, and other
    // tests (ctest -j) open windows on the suite's display.
    ASSERT_EQ(std::system("command -v xvfb-run >/dev/null"), 0) << "xvfb-run is missing";
    std::string cmd = "xvfb-run -a -s '-screen 0 1280x1024x24' bash " +
                      std::string(MVR_SOURCE_DIR) + "/tests/viewer/xdotool_session.sh " + dir +
                      " " + std::string(MVR_BINARY_DIR) + "/mvr";
    ASSERT_EQ(std::system(cmd.c_str()), 0) << tu::read_text(dir + "/err");
    ASSERT_TRUE(fs::exists(dir + "/x.png")) << tu::read_text(dir + "/err");
    ASSERT_TRUE(fs::exists(dir + "/saved.json")) << tu::read_text(dir + "/err");
    // Each input did what it should: the TF click added a muscle point, F2 hid the bone.
    mvr::json::Value saved = mvr::json::parse_file(dir + "/saved.json");
    mvr::json::Value muscle_default =
        mvr::json::parse_file(tu::source_path("sample_configs/transfer_functions/muscle.json"));
    const mvr::json::Value* tissues = saved.find("tissues");
    ASSERT_TRUE(tissues && tissues->is_array());
    bool saw_muscle = false, saw_bone = false;
    for (const auto& t : tissues->array) {
        const std::string name = t.find("name")->string;
        if (name == "muscle") {
            saw_muscle = true;
            EXPECT_EQ(t.find("transfer_function")->find("opacity")->array.size(),
                      muscle_default.find("opacity")->array.size() + 1);
            EXPECT_TRUE(t.find("visible")->boolean);
        }
        if (name == "bone") {
            saw_bone = true;
            EXPECT_FALSE(t.find("visible")->boolean);
        }
    }
    EXPECT_TRUE(saw_muscle && saw_bone);
    // The last frame (panels hidden by h) against mvr render of the saved scene; and not the
    // default view (the drag turned the camera).
    mvr::Image shot = mvr::read_png(dir + "/x.png");
    Result r = run("render " + dir + "/saved.json -o " + dir + "/render.png");
    ASSERT_EQ(r.code, 0) << r.err;
    mvr::Image ref = mvr::read_png(dir + "/render.png");
    ASSERT_EQ(shot.width, ref.width);
    ASSERT_EQ(shot.height, ref.height);
    mvr::ImageError e = mvr::image_error(shot, ref);
    std::printf("after real X input, the window against mvr render of the saved scene: %s\n",
                e.str().c_str());
    EXPECT_LT(e.rmse, 1e-3) << e.str();
    EXPECT_LE(e.max_abs, 3.0 / 255) << e.str();
    r = run("render --size 1100x760 -o " + dir + "/default.png");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_GT(mvr::image_error(shot, mvr::read_png(dir + "/default.png")).rmse, 0.02);
}

#ifdef MVR_HAVE_VIDEOIO
#include <opencv2/videoio.hpp>

TEST(ViewerRun, TurntableVideoTurnsOnceAroundTheView) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_turntable");
    const std::string avi = dir + "/turn.avi";
    Result r =
        run("view --size " + std::string(kSize) + " --turntable " + avi + " --turntable-frames 8");
    ASSERT_EQ(r.code, 0) << r.err;
    mvr::Image first_view = view(dir, "view", "");
    cv::VideoCapture cap(avi, cv::CAP_OPENCV_MJPEG);
    ASSERT_TRUE(cap.isOpened());
    std::vector<mvr::Image> frames;
    for (cv::Mat m; cap.read(m);) {
        mvr::Image im(m.cols, m.rows);
        for (int y = 0; y < m.rows; ++y)
            for (int x = 0; x < m.cols; ++x) {
                const unsigned char* p = m.ptr<unsigned char>(y) + 3 * x;
                float* d = im.pixel(x, y);
                for (int c = 0; c < 3; ++c) d[c] = p[2 - c] / 255.0f;
                d[3] = 1;
            }
        frames.push_back(im);
    }
    ASSERT_EQ(frames.size(), 8u);
    // Frame 0 is the view (JPEG-compressed), frame 4 the view from behind.
    double e0 = mvr::image_error(frames[0], first_view).rmse;
    double e4 = mvr::image_error(frames[4], first_view).rmse;
    std::printf("turntable frame 0 against the view: RMSE %.4f; frame 4: %.4f\n", e0, e4);
    EXPECT_LT(e0, 0.03);
    EXPECT_GT(e4, 0.05);
    // Never over an existing file.
    r = run("view --size " + std::string(kSize) + " --turntable " + avi + " --turntable-frames 2");
    EXPECT_NE(r.code, 0);
    EXPECT_NE(r.err.find("exists"), std::string::npos) << r.err;
}
#endif

TEST(ViewerRun, AFirstSceneThatFailsShowsItsErrorAndTheDefault) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_first_bad");
    tu::write_text(
        dir + "/bad.json",
        "{\n  \"data\": {\"ct\": \"phantom\"},\n  \"render\": {\"overlap\": \"max\"}\n}\n");
    mvr::Image base = view(dir, "base", "");
    Result r;
    mvr::Image shown = view(dir, "shown", "", &r, dir + "/bad.json");
    EXPECT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("bad.json:3"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("unknown overlap mode"), std::string::npos) << r.err;
    EXPECT_LT(mvr::image_error(shown, base).rmse, 1e-6);
}

TEST(ViewerRun, ErrorEstimateGrowsWithTheStep) {
    REQUIRE_DISPLAY();
    auto estimate = [](const std::string& replay_text) {
        std::string dir = tu::temp_dir("viewer_estimate");
        tu::write_text(dir + "/e.replay", replay_text);
        Result r = run("view --size 200x150 --frames 2 --replay " + dir + "/e.replay");
        EXPECT_EQ(r.code, 0) << r.err;
        double rmse = -1, mx = -1;
        auto at = r.out.find("error estimate: RMSE ");
        EXPECT_NE(at, std::string::npos) << r.out;
        if (at != std::string::npos)
            std::sscanf(r.out.c_str() + at, "error estimate: RMSE %lf, max %lf", &rmse, &mx);
        return rmse;
    };
    double fine = estimate("1 do step 0.5\n1 do estimate-error\n");
    double coarse = estimate("1 do step 4\n1 do estimate-error\n");
    std::printf("error estimate RMSE: step 0.5 mm %.4f, step 4 mm %.4f\n", fine, coarse);
    EXPECT_GT(fine, 0.0);
    EXPECT_LT(fine, 0.02);
    EXPECT_GT(coarse, 2 * fine);
}

TEST(ViewerRun, BenchDragIsCoarseAndTheReleaseRefines) {
    REQUIRE_DISPLAY();
    // Not a timing test: the drag's frames are coarse, one frame after the release is full
    // quality, and the coarse frames are close to the full ones (measured at 128x128 with
    // --coarse 2: RMSE mean 0.036, max 0.043).
    std::string dir = tu::temp_dir("viewer_bench");
    Result r = run("view --bench --no-ui --size 128x128 --coarse 2 --out " + dir + "/bench.txt");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(tu::read_text(dir + "/bench.txt"), r.out);
    int frames = 0, coarse = 0, refine = 0;
    double to_full = 0, mean = -1, mx = -1;
    auto at = r.out.find("drag, ");
    ASSERT_NE(at, std::string::npos) << r.out;
    ASSERT_EQ(std::sscanf(r.out.c_str() + at, "drag, %d frames (%d coarse)", &frames, &coarse), 2)
        << r.out;
    at = r.out.find("release -> full-quality frame on screen: ");
    ASSERT_NE(at, std::string::npos) << r.out;
    ASSERT_EQ(
        std::sscanf(r.out.c_str() + at, "release -> full-quality frame on screen: %lf ms (%d frame",
                    &to_full, &refine),
        2)
        << r.out;
    at = r.out.find("RMSE mean ");
    ASSERT_NE(at, std::string::npos) << r.out;
    ASSERT_EQ(std::sscanf(r.out.c_str() + at, "RMSE mean %lf, max %lf", &mean, &mx), 2) << r.out;
    EXPECT_EQ(frames, 40);
    EXPECT_EQ(coarse, 40);
    EXPECT_EQ(refine, 1);
    EXPECT_GT(mean, 0.0);  // coarse frames are not the full ones
    EXPECT_LT(mx, 0.06);
    EXPECT_NE(r.out.find("image /2"), std::string::npos) << r.out;
}

TEST(ViewerRun, ARecordedSessionReplaysToTheSamePicture) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_record");
    const std::string input =
        "1 mouse 60 60 0\n2 mouse 60 60 1\n3 mouse 75 64 1\n4 mouse 90 70 1\n5 mouse 90 70 0\n"
        "6 key f1\n7 wheel 2\n8 mouse 90 70 1 shift\n9 mouse 100 80 1 shift\n10 mouse 100 80 0\n";
    Result r;
    mvr::Image first = view(dir, "first", input, &r, "--record " + dir + "/rec.replay");
    const std::string rec = tu::read_text(dir + "/rec.replay");
    EXPECT_NE(rec.find(" key f1"), std::string::npos) << rec;
    EXPECT_NE(rec.find(" wheel 2"), std::string::npos) << rec;
    EXPECT_NE(rec.find(" mouse 90 70 1\n"), std::string::npos) << rec;
    EXPECT_NE(rec.find(" mouse 100 80 1 shift\n"), std::string::npos) << rec;
    Result r2;
    std::string args = "view --size " + std::string(kSize) + " --no-ui --frames 3 --screenshot " +
                       dir + "/again.png --replay " + dir + "/rec.replay";
    r2 = run(args);
    ASSERT_EQ(r2.code, 0) << r2.err;
    mvr::Image again = mvr::read_png(dir + "/again.png");
    mvr::Image base = view(dir, "base", "");
    EXPECT_GT(mvr::image_error(first, base).rmse, 0.02);
    EXPECT_LT(mvr::image_error(again, first).rmse, 1e-6);
}

TEST(ViewerRun, SlicerAndParaViewFunctionsLoadIntoATissue) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_import");
    // Slicer's documented CT-Cardiac3 .vp (Docs/developer_guide/modules/volumerendering.md).
    tu::write_text(dir + "/cardiac3.vp",
                   "1\n1\n0.9\n0.1\n0.2\n10\n"
                   "14 -3024 0 -86.9767 0 45.3791 0.169643 139.919 0.589286 347.907 0.607143 "
                   "1224.16 0.607143 3071 0.616071\n"
                   "4 0 1 255 1\n"
                   "28 -3024 0 0 0 -86.9767 0 0.25098 1 45.3791 1 0 0 139.919 1 0.894893 0.894893 "
                   "347.907 1 1 0.25098 1224.16 1 1 1 3071 0.827451 0.658824 1\n");
    tu::write_text(dir + "/pv.json",
                   "[{\"Name\": \"blue ramp\", \"RGBPoints\": [0, 0, 0, 1, 300, 0, 1, 1],\n"
                   "  \"Points\": [0, 0, 0.5, 0, 300, 0.9, 0.5, 0]}]\n");
    mvr::Image base = view(dir, "base", "");
    Result rv, rp;
    mvr::Image vp = view(dir, "vp", "1 do tf-load muscle " + dir + "/cardiac3.vp\n", &rv);
    mvr::Image pv = view(dir, "pv", "1 do tf-load organs " + dir + "/pv.json\n", &rp);
    EXPECT_EQ(rv.err.find("error"), std::string::npos) << rv.err;
    EXPECT_EQ(rp.err.find("error"), std::string::npos) << rp.err;
    EXPECT_GT(mvr::image_error(vp, base).rmse, 0.02);
    EXPECT_GT(mvr::image_error(pv, base).rmse, 0.005);
    EXPECT_GT(mvr::image_error(pv, vp).rmse, 0.02);
}

TEST(ViewerRun, OpeningScenesOneAfterAnotherOnGl) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_reopen");
    Result r0, r1;
    mvr::Image fresh = view(dir, "fresh", "", &r0, "--backend gl");
    mvr::Image again = view(
        dir, "again",
        "1 do open " + tu::source_path("sample_configs/three_cubes.json") + "\n3 do open default\n",
        &r1, "--backend gl");
    EXPECT_EQ(r1.err.find("error"), std::string::npos) << r1.err;
    EXPECT_NE(r1.err.find("opened default"), std::string::npos) << r1.err;
    EXPECT_LT(mvr::image_error(again, fresh).rmse, 1e-6);
}

TEST(ViewerRun, OneUndoHistoryForPanelsAndTransferFunctions) {
    REQUIRE_DISPLAY();
    std::string dir = tu::temp_dir("viewer_undo");
    mvr::Image base = view(dir, "base", "");
    const std::string edits =
        "1 do toggle bone\n2 do tf-wl muscle 300 1\n3 do opacity organs 0.3\n";
    mvr::Image hidden = view(dir, "hidden", "1 do toggle bone\n");
    mvr::Image two = view(dir, "two", "1 do toggle bone\n2 do tf-wl muscle 300 1\n");
    // Undo goes back through a panel edit, a TF edit and a panel edit, in that order.
    EXPECT_LT(mvr::image_error(view(dir, "u1", edits + "4 key z ctrl\n"), two).rmse, 1e-6);
    EXPECT_LT(
        mvr::image_error(view(dir, "u2", edits + "4 key z ctrl\n5 key z ctrl\n"), hidden).rmse,
        1e-6);
    mvr::Image u3 = view(dir, "u3", edits + "4 key z ctrl\n5 key z ctrl\n6 do undo\n");
    EXPECT_LT(mvr::image_error(u3, base).rmse, 1e-6);
    // Redo forward again; a new edit after an undo drops what could be redone.
    mvr::Image r2 =
        view(dir, "r2", edits + "4 do undo\n5 do undo\n6 do undo\n7 key y ctrl\n8 do redo\n");
    EXPECT_LT(mvr::image_error(r2, two).rmse, 1e-6);
    mvr::Image nr = view(dir, "nr", edits + "4 do undo\n5 do undo\n6 do toggle bone\n7 do redo\n");
    EXPECT_LT(mvr::image_error(nr, base).rmse, 1e-6);
}
