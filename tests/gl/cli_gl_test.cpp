// `mvr render --backend gl|auto|cpu` and `render.backend` in a scene, run as a user runs
// them: the GL picture equals the CPU one within the 8-bit rounding, a missing X display is
// a clear error for gl and a fallback for auto.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <string>

#include "plugin/vtk/gl/gl_info.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "tests/test_util.h"
#include "ui/scene/png.h"
#include "ui/scene/scene.h"

namespace tu = mvr::testing;

namespace {

struct Result {
    int code = -1;
    std::string out, err;
};

Result run(const std::string& args, const std::string& env = "") {
    std::string dir = tu::temp_dir("cli_gl");
    std::string cmd = env + " " + std::string(MVR_BINARY_DIR) + "/mvr " + args + " >" + dir +
                      "/out 2>" + dir + "/err";
    int st = std::system(cmd.c_str());
    Result r;
    r.code = WIFEXITED(st) ? WEXITSTATUS(st) : -1;
    r.out = tu::read_text(dir + "/out");
    r.err = tu::read_text(dir + "/err");
    return r;
}

const char* kPhantom =
    R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
        "render": {"size": [96, 80], "background": [0.1, 0.2, 0.3]%s}})";
const char* kCubes =
    R"({"data": {"cubes": {"count": 3, "size": 32, "gap": -0.4}},
        "camera": {"view": "anterior", "azimuth": -30, "elevation": -20},
        "render": {"size": [96, 96], "overlap": "sequential"%s}})";

// Two tissues of low, flat opacity, the bone moved into the muscle: where they overlap, each
// overlap mode mixes them differently (the ramp cubes are opaque before their overlap).
const char* kTissuesOverlap =
    R"({"data": {"ct": "phantom", "phantom": {"size": 48}},
        "tissues": [
          {"name": "muscle", "labels": [11, 12, 13, 14, 15, 16, 17, 18, 19, 20, 21, 22, 23],
           "transfer_function": {"color": [[-1000, 1, 0.2, 0.1], [3000, 1, 0.2, 0.1]],
                                 "opacity": [[-1000, 0.08], [3000, 0.08]]}},
          {"name": "bone", "labels": [31, 32, 33, 34, 35, 36, 37],
           "transfer_function": {"color": [[-1000, 0.1, 0.3, 1], [3000, 0.1, 0.3, 1]],
                                 "opacity": [[-1000, 0.3], [3000, 0.3]]},
           "transform": {"translate": [25, 0, 0]}}],
        "render": {"size": [96, 80]%s}})";

std::string config(const std::string& dir, const char* tmpl, const std::string& extra = "") {
    char buf[1024];
    std::snprintf(buf, sizeof buf, tmpl, extra.c_str());
    std::string path = dir + "/scene.json";
    tu::write_text(path, buf);
    return path;
}

}  // namespace

TEST(CliGl, GlBackendWritesTheCpuPicture) {
    for (const char* tmpl : {kPhantom, kCubes}) {
        std::string dir = tu::temp_dir("cli_gl_png");
        std::string cfg = config(dir, tmpl);
        Result c = run("render " + cfg + " -o " + dir + "/cpu.png --backend cpu");
        ASSERT_EQ(c.code, 0) << c.err;
        Result g = run("render " + cfg + " -o " + dir + "/gl.png --backend gl --stats");
        ASSERT_EQ(g.code, 0) << g.err;
        EXPECT_NE(g.out.find("gl: first frame"), std::string::npos) << g.out;
        EXPECT_EQ(g.err.find("VTK"), std::string::npos) << "VTK logged something: " << g.err;
        mvr::Image a = mvr::read_png(dir + "/cpu.png"), b = mvr::read_png(dir + "/gl.png");
        ASSERT_EQ(a.width, b.width);
        ASSERT_EQ(a.height, b.height);
        mvr::ImageError e = mvr::image_error(b, a);
        std::printf("[ measured ] mvr render gl vs cpu: max %.2f/255 rmse %.3f/255\n",
                    e.max_abs * 255, e.rmse * 255);
        // 8-bit outputs: one step of rounding, plus the 8-bit mask filtering of the phantom.
        EXPECT_LE(e.max_abs, 2.01 / 255) << e.str();
        EXPECT_LE(e.rmse, 0.5 / 255) << e.str();
        // Not blank: the background alone would be one colour.
        double spread = 0;
        for (size_t p = 0; p < b.pixel_count(); ++p)
            spread = std::max(spread, double(std::fabs(b.rgba[p * 4] - b.rgba[0])));
        EXPECT_GT(spread, 0.1);
    }
}

TEST(CliGl, SceneBackendIsUsedAndTheOptionOverridesIt) {
    std::string dir = tu::temp_dir("cli_gl_scene");
    std::string cfg = config(dir, kCubes, R"(, "backend": "gl")");
    Result r = run("render " + cfg + " -o " + dir + "/a.png --stats");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("gl: first frame"), std::string::npos) << r.out;
    r = run("render " + cfg + " -o " + dir + "/b.png --stats --backend cpu");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.out.find("gl: "), std::string::npos) << r.out;
    EXPECT_NE(r.out.find("backend: cpu (--backend cpu)"), std::string::npos) << r.out;
}

// `auto` asks what the OpenGL renderer is: on a software rasterizer (llvmpipe under Xvfb, as
// here) the CPU backend, which is faster there (the atlas at 512x512: 0.11 s on the CPU, 3.2 s
// a frame on llvmpipe); on a GPU, GL. --stats and `mvr plan` say which and why.
TEST(CliGl, AutoChoosesByTheGlRenderer) {
    ASSERT_TRUE(mvr::gl::gl_context_available());
    const mvr::gl::GlInfo& info = mvr::gl::query_gl_info();
    ASSERT_TRUE(info.ok) << info.error;
    std::printf("[ measured ] GL_RENDERER \"%s\"\n", info.renderer.c_str());
    const bool software = mvr::gl::is_software_renderer(info.renderer);
    std::string dir = tu::temp_dir("cli_gl_auto");
    std::string cfg = config(dir, kCubes, R"(, "backend": "auto")");
    Result r = run("render " + cfg + " -o " + dir + "/c.png --stats");
    ASSERT_EQ(r.code, 0) << r.err;
    if (software) {
        EXPECT_EQ(r.out.find("gl: first frame"), std::string::npos) << "auto on " << info.renderer << ": " << r.out;
        EXPECT_NE(r.out.find("backend: cpu (auto: the OpenGL renderer \"" + info.renderer +
                             "\" is a software rasterizer"),
                  std::string::npos)
            << r.out;
    } else {
        EXPECT_NE(r.out.find("gl: first frame"), std::string::npos) << "auto on a GPU: " << r.out;
        EXPECT_NE(r.out.find("backend: gl (auto: the OpenGL renderer \"" + info.renderer + "\""),
                  std::string::npos)
            << r.out;
    }
    EXPECT_EQ(r.err.find("auto backend"), std::string::npos) << "no fallback note: " << r.err;
    r = run("plan " + cfg);
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find(std::string("backend: ") + (software ? "cpu" : "gl") + " (auto: the OpenGL renderer"),
              std::string::npos)
        << r.out;
    r = run("plan " + cfg + " --backend gl");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.out.find("backend: gl (--backend gl)"), std::string::npos) << r.out;
}

TEST(CliGl, SoftwareRenderersAreKnownByName) {
    using mvr::gl::GlInfo;
    auto pick = [](const std::string& renderer) {
        GlInfo i;
        i.ok = true;
        i.renderer = renderer;
        i.vendor = "v";
        std::string why;
        std::string b = mvr::gl::auto_backend(i, &why);
        EXPECT_NE(why.find(renderer), std::string::npos) << why;
        return b;
    };
    EXPECT_EQ(pick("llvmpipe (LLVM 15.0.6, 256 bits)"), "cpu");
    EXPECT_EQ(pick("softpipe"), "cpu");
    EXPECT_EQ(pick("Software Rasterizer"), "cpu");  // Mesa's swrast
    EXPECT_EQ(pick("zink (llvmpipe (LLVM 15.0.6, 256 bits))"), "cpu");
    EXPECT_EQ(pick("Google SwiftShader"), "cpu");
    EXPECT_EQ(pick("GDI Generic"), "cpu");
    EXPECT_EQ(pick("NVIDIA GeForce RTX 3080/PCIe/SSE2"), "gl");
    EXPECT_EQ(pick("AMD Radeon RX 6800 (navi21, LLVM 15.0.6, DRM 3.49, 6.1.0-13-amd64)"), "gl");
    EXPECT_EQ(pick("Mesa Intel(R) UHD Graphics 620 (KBL GT2)"), "gl");
    GlInfo none;
    none.error = "no context";
    std::string why;
    EXPECT_EQ(mvr::gl::auto_backend(none, &why), "cpu");
    EXPECT_NE(why.find("no context"), std::string::npos) << why;
}

// More volumes than VTK's 10 ports (the atlas, one vtkImageData and mask per volume): drawn
// by GL through vtkMultiVolume, the CPU's picture, no note and no VTK port errors.
TEST(CliGl, ManyVolumesRenderOnGl) {
    std::string dir = tu::temp_dir("cli_gl_many");
    std::string cfg = dir + "/atlas.json";
    tu::write_text(cfg, R"({"data": {"ct": "phantom", "phantom": {"size": 48}, "atlas": {"parcels": 2}},
        "render": {"size": [64, 64]}})");
    Result r = run("render " + cfg + " -o " + dir + "/gl.png --backend gl --stats");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_EQ(r.err.find("rendering on the CPU"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("VTK"), std::string::npos) << "VTK logged something: " << r.err;
    EXPECT_NE(r.out.find("gl: first frame"), std::string::npos) << r.out;
    Result c = run("render " + cfg + " -o " + dir + "/cpu.png --backend cpu");
    ASSERT_EQ(c.code, 0) << c.err;
    mvr::Image a = mvr::read_png(dir + "/cpu.png"), b = mvr::read_png(dir + "/gl.png");
    ASSERT_EQ(b.width, 64);
    mvr::ImageError e = mvr::image_error(b, a);
    std::printf("[ measured ] mvr render gl vs cpu, 46 volumes: max %.2f/255 rmse %.3f/255\n",
                e.max_abs * 255, e.rmse * 255);
    EXPECT_LE(e.max_abs, 2.01 / 255) << e.str();
    EXPECT_LE(e.rmse, 0.5 / 255) << e.str();
}

TEST(CliGl, BadBackendNames) {
    std::string dir = tu::temp_dir("cli_gl_bad");
    std::string cfg = config(dir, kCubes, R"(, "backend": "vulkan")");
    Result r = run("render " + cfg + " -o " + dir + "/a.png");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("unknown backend \"vulkan\" (cpu, gl, auto)"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("scene.json:"), std::string::npos)
        << "the error names the file: " << r.err;
    cfg = config(dir, kCubes);
    r = run("render " + cfg + " -o " + dir + "/a.png --backend opengl");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("unknown backend \"opengl\""), std::string::npos) << r.err;
    r = run("render " + cfg + " -o " + dir + "/a.png --backend gl --reference");
    EXPECT_EQ(r.code, 1);
    EXPECT_NE(r.err.find("--reference"), std::string::npos) << r.err;
}

// Without X, Debian's VTK would abort the process; mvr asks X first.
TEST(CliGl, WithoutDisplayGlFailsClearlyAndAutoFallsBack) {
    std::string dir = tu::temp_dir("cli_gl_nox");
    std::string cfg = config(dir, kCubes);
    Result r = run("render " + cfg + " -o " + dir + "/a.png --backend gl", "env -u DISPLAY");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find("DISPLAY is not set"), std::string::npos) << r.err;
    EXPECT_NE(r.err.find("xvfb-run"), std::string::npos) << r.err;
    r = run("render " + cfg + " -o " + dir + "/b.png --backend gl", "env DISPLAY=:9999");
    EXPECT_EQ(r.code, 1) << r.err;
    EXPECT_NE(r.err.find("cannot open X display \":9999\""), std::string::npos) << r.err;
    r = run("render " + cfg + " -o " + dir + "/c.png --backend auto --stats", "env -u DISPLAY");
    ASSERT_EQ(r.code, 0) << r.err;
    EXPECT_NE(r.err.find("auto backend: using cpu"), std::string::npos) << r.err;
    EXPECT_EQ(r.out.find("gl: "), std::string::npos);
    EXPECT_EQ(mvr::read_png(dir + "/c.png").width, 96);
}

TEST(CliGl, SceneConfigAcceptsTheBackends) {
    std::string dir = tu::temp_dir("cli_gl_parse");
    for (const char* b : {"cpu", "gl", "auto"}) {
        std::string cfg = config(dir, kCubes, std::string(", \"backend\": \"") + b + "\"");
        EXPECT_EQ(mvr::parse_scene(cfg).backend, b);
    }
}

// Every render setting that changes the picture reaches the GL backend through
// `mvr render --backend gl` (which hands the scene to the mapper): each one changes the CPU
// picture, changes the GL picture, and the two agree. Before RenderSettings went to the mapper
// whole, the integrator and the pre-integration table size were lost on the way (the GL
// picture did not change).
TEST(CliGl, EverySettingReachesTheGlBackend) {
    struct Setting {
        const char* tmpl;   // a scene template (kPhantom), or nullptr: sample_configs/overlapped.json
                            // (the sample config, its own settings, options on the command line)
        std::string extra;  // render keys, after the template's
        std::string args;   // options of mvr render
        std::string base;   // what the setting is compared with (render keys)
        double max = 2.01 / 255, rmse = 0.5 / 255;
    };
    const std::string pre = R"(, "integrator": "preintegrated")";
    const std::vector<Setting> settings = {
        {kPhantom, pre, "", ""},
        // GL takes a segment's optical depth from the bilinear n x n table, the CPU from the
        // exact prefix integral: at 8 entries a side they differ by up to 7/255.
        {kPhantom, pre + R"(, "preintegration_size": 8)", "", pre, 8.0 / 255, 1.0 / 255},
        {kPhantom, R"(, "sample_distance": 4)", "", ""},
        // Open: at a termination below 0.99 GL and CPU differ at a few pixels (as before).
        {kPhantom, R"(, "termination": 0.9)", "", "", 20.0 / 255, 1.0 / 255},
        {kPhantom, R"(, "lut_size": 8)", "", ""},
        // The overlap mode (it changes the overlapped phantom by only 2/255 at this size).
        {kTissuesOverlap, R"(, "overlap": "sequential")", "", R"(, "overlap": "extinction")"},
        {kTissuesOverlap, R"(, "overlap": "weighted")", "", R"(, "overlap": "sequential")"},
        {nullptr, "", "--integrator preintegrated", ""},
    };
    auto render = [&](const Setting& s, bool changed, const char* backend) {
        std::string dir = tu::temp_dir("cli_gl_setting");
        std::string cfg = s.tmpl ? config(dir, s.tmpl, changed ? s.extra : s.base)
                                 : std::string(MVR_SOURCE_DIR) + "/sample_configs/overlapped.json";
        std::string args = s.tmpl ? "" : " --size 96x80";
        if (changed) args += " " + s.args;
        Result r = run("render " + cfg + " -o " + dir + "/out.png --backend " + backend + args);
        EXPECT_EQ(r.code, 0) << s.extra << s.args << ": " << r.err;
        return mvr::read_png(dir + "/out.png");
    };
    for (const Setting& s : settings) {
        const std::string what = s.extra + s.args;
        mvr::Image cpu0 = render(s, false, "cpu"), gl0 = render(s, false, "gl");
        mvr::Image cpu1 = render(s, true, "cpu"), gl1 = render(s, true, "gl");
        const double cpu_change = mvr::image_error(cpu1, cpu0).max_abs;
        const double gl_change = mvr::image_error(gl1, gl0).max_abs;
        const mvr::ImageError agree = mvr::image_error(gl1, cpu1);
        std::printf("[ measured ] %s: change cpu %.0f/255 gl %.0f/255, gl vs cpu max %.2f/255 rmse %.3f/255\n",
                    what.c_str(), cpu_change * 255, gl_change * 255, agree.max_abs * 255, agree.rmse * 255);
        EXPECT_GT(cpu_change, 4.0 / 255) << what << ": the setting does not change the CPU picture";
        EXPECT_GT(gl_change, 4.0 / 255) << what << ": the setting is lost on the way to GL";
        EXPECT_LE(agree.max_abs, s.max) << what << ": " << agree.str();
        EXPECT_LE(agree.rmse, s.rmse) << what << ": " << agree.str();
    }
}
