// Timings of the GL backend next to the CPU backend on the same scenes, same machine, back
// to back (best of a few frames each, so that other load on the machine counts least), with
// the error between the two. Not a pass/fail test: it runs only with MVR_GL_TIMING=1 and
// prints a table (docs/gl_backend.md quotes it). Optional MVR_GL_TIMING_SIZE=N sets the
// image height (default 256), MVR_GL_TIMING_SCENES=a,b the sample configs.
#include <gtest/gtest.h>

#include <chrono>
#include <cstdlib>
#include <string>
#include <vector>

#include "plugin/core/raycaster.h"
#include "tests/gl/gl_testing.h"

using namespace mvr;
using namespace mvr::gltest;

TEST_F(GlTest, TimingAgainstCpu) {
    if (!std::getenv("MVR_GL_TIMING")) GTEST_SKIP() << "set MVR_GL_TIMING=1 to run";
    int height = 256;
    if (const char* h = std::getenv("MVR_GL_TIMING_SIZE")) height = std::atoi(h);
    const int frames = 3;
    std::printf("%-20s %9s %9s %9s %10s %9s\n", "scene", "size", "cpu ms", "gl ms", "gl/cpu",
                "max diff");
    std::vector<std::string> names = {"default", "two_cubes", "two_cubes_overlap",
                                      "real_mr_kmeans"};
    if (const char* only = std::getenv("MVR_GL_TIMING_SCENES")) {  // comma-separated
        names.clear();
        std::string list = only;
        for (size_t a = 0, b; a <= list.size(); a = b + 1) {
            b = list.find(',', a);
            if (b == std::string::npos) b = list.size();
            if (b > a) names.push_back(list.substr(a, b - a));
        }
    }
    for (const std::string& name : names) {
        SceneDesc d = parse_scene(mvr::testing::source_path("sample_configs/" + name + ".json"));
        double aspect = static_cast<double>(d.render.resolve().width) / d.render.resolve().height;
        d.render.height = height;
        d.render.width = static_cast<int>(std::lround(height * aspect));
        Scene s = build_scene(d);
        double cpu_best = 1e30, gl_best = 1e30;
        Image cpu, gl;
        gl::GlRenderer r;
        r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings);  // build, upload
        for (int f = 0; f < frames; ++f) {
            auto t0 = std::chrono::steady_clock::now();
            cpu = render_scene(s);
            cpu_best = std::min(
                cpu_best,
                std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count());
            double g = 0;
            gl = r.render_image(context(), s.plan.volumes, s.camera, s.plan.settings, &g);
            gl_best = std::min(gl_best, g);
        }
        char size[32];
        std::snprintf(size, sizeof size, "%dx%d", *d.render.width, *d.render.height);
        std::printf("%-20s %9s %9.1f %9.1f %10.2f %9.2g\n", name.c_str(), size, cpu_best * 1e3,
                    gl_best * 1e3, gl_best / cpu_best, image_error(gl, cpu).max_abs);
    }
}
