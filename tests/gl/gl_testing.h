// Helpers of the GL backend's tests (header only: the test build compiles *_test.cpp files).
// A GL context from an off-screen VTK window, a counter of everything VTK logs (VTK reports
// shader errors only in its log, and the program goes on: every test checks the log and the
// pixels), the sample configs at test sizes, and image comparisons in linear RGBA.
#pragma once

#include <gtest/gtest.h>
#include <vtkObjectFactory.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkOutputWindow.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>

#include <cmath>
#include <cstdio>
#include <string>

#include "plugin/core/image.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "tests/test_util.h"
#include "ui/scene/scene.h"

namespace mvr::gltest {

// Counts VTK errors and warnings and keeps the last error.
class LogCounter : public vtkOutputWindow {
  public:
    static LogCounter* New();
    vtkTypeMacro(LogCounter, vtkOutputWindow);
    void DisplayErrorText(const char* t) override {
        ++errors;
        last = t;
        std::fprintf(stderr, "VTK error: %s\n", t);
    }
    void DisplayWarningText(const char* t) override {
        ++warnings;
        last_warning = t;
        std::fprintf(stderr, "VTK warning: %s\n", t);
    }
    void DisplayGenericWarningText(const char* t) override { DisplayWarningText(t); }
    int errors = 0, warnings = 0;
    std::string last, last_warning;
};
inline vtkStandardNewMacro(LogCounter);

// Installs a LogCounter for the test and checks at the end that VTK logged no error or
// warning (a GL fallback to the CPU is a warning: it must not pass unnoticed).
class GlTest : public ::testing::Test {
  protected:
    void SetUp() override {
        log = vtkSmartPointer<LogCounter>::New();
        vtkOutputWindow::SetInstance(log);
        // Also keeps one X connection open for the whole test program: Xvfb resets when its
        // last client leaves, and a window opened during the reset makes VTK abort.
        std::string why;
        ASSERT_TRUE(gl::gl_context_available(&why)) << why;
    }
    void TearDown() override {
        EXPECT_EQ(log->errors, 0) << "VTK logged errors, last: " << log->last;
        EXPECT_EQ(log->warnings, 0) << "VTK logged warnings, last: " << log->last_warning;
        vtkOutputWindow::SetInstance(nullptr);
    }
    // An initialised off-screen OpenGL window: the context render_image() draws in.
    vtkOpenGLRenderWindow* context() {
        if (!window) {
            window = vtkSmartPointer<vtkRenderWindow>::New();
            window->SetOffScreenRendering(1);
            window->SetMultiSamples(0);
            window->SetSize(16, 16);
            auto ren = vtkSmartPointer<vtkRenderer>::New();
            window->AddRenderer(ren);
            window->Render();  // creates and initialises the context
        }
        auto* gl = vtkOpenGLRenderWindow::SafeDownCast(window);
        EXPECT_NE(gl, nullptr) << "the render window is not an OpenGL window";
        return gl;
    }
    vtkSmartPointer<LogCounter> log;
    vtkSmartPointer<vtkRenderWindow> window;
};

// A sample config at test size: the image `height` pixels high with the config's aspect,
// the phantom at `phantom` voxels, cubes at `cubes` voxels per edge.
inline SceneDesc small_config(const std::string& name, int height = 112, int phantom = 56,
                              int cubes = 36) {
    SceneDesc d = parse_scene(mvr::testing::source_path("sample_configs/" + name + ".json"));
    double aspect = static_cast<double>(d.render.resolve().width) / d.render.resolve().height;
    d.render.height = height;
    d.render.width = static_cast<int>(std::lround(height * aspect));
    if (d.data.kind == DataDesc::Kind::Phantom) d.data.phantom.size = phantom;
    if (d.data.kind == DataDesc::Kind::Cubes) d.data.cubes.size = cubes;
    return d;
}

// Fraction of pixels with opacity above 0.02: a test image must show something.
inline double coverage(const Image& im) {
    size_t n = 0;
    for (size_t p = 0; p < im.pixel_count(); ++p) n += im.rgba[p * 4 + 3] > 0.02f;
    return static_cast<double>(n) / im.pixel_count();
}

// Where the largest difference is, for failure messages.
inline std::string worst_pixel(const Image& a, const Image& b) {
    double worst = -1;
    int wx = 0, wy = 0, wc = 0;
    for (int y = 0; y < a.height; ++y)
        for (int x = 0; x < a.width; ++x)
            for (int c = 0; c < 4; ++c) {
                double d = std::fabs(a.pixel(x, y)[c] - b.pixel(x, y)[c]);
                if (d > worst) worst = d, wx = x, wy = y, wc = c;
            }
    char buf[160];
    std::snprintf(buf, sizeof buf, "worst at pixel (%d, %d) channel %d: %.6f vs %.6f", wx, wy, wc,
                  a.pixel(wx, wy)[wc], b.pixel(wx, wy)[wc]);
    return buf;
}

}  // namespace mvr::gltest
