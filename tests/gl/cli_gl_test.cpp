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
        "camera": {"view": "anterior", "azimuth": 30, "elevation": 20},
        "render": {"size": [96, 96], "overlap": "sequential"%s}})";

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
