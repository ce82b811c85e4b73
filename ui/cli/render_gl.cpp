#include "ui/cli/render_gl.h"

#include <vtkCamera.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkObjectFactory.h>
#include <vtkOutputWindow.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
#include <vtkVolume.h>
#include <vtkWindowToImageFilter.h>

#include <chrono>
#include <cstdio>

#include "plugin/base/error.h"
#include "plugin/vtk/gl/gl_info.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"

namespace mvr::cli {

namespace {

// Keeps what VTK logs during the render: VTK reports a failed shader only there and goes on,
// so the CLI turns a logged error into a failure instead of writing a blank picture.
class CollectingOutput : public vtkOutputWindow {
  public:
    static CollectingOutput* New();
    vtkTypeMacro(CollectingOutput, vtkOutputWindow);
    void DisplayErrorText(const char* t) override {
        if (errors.empty()) errors = t;
    }
    void DisplayWarningText(const char* t) override { std::fprintf(stderr, "mvr: VTK: %s\n", t); }
    void DisplayGenericWarningText(const char* t) override { DisplayWarningText(t); }
    std::string errors;
};
vtkStandardNewMacro(CollectingOutput);

// Restores VTK's own output window whatever happens.
struct OutputScope {
    vtkSmartPointer<CollectingOutput> out = vtkSmartPointer<CollectingOutput>::New();
    OutputScope() { vtkOutputWindow::SetInstance(out); }
    ~OutputScope() { vtkOutputWindow::SetInstance(nullptr); }
};

}  // namespace

std::string choose_backend(const std::string& requested, std::string* note, std::string* reason) {
    if (note) note->clear();
    auto said = [&](const std::string& backend, const std::string& why) {
        if (reason) *reason = why;
        return backend;
    };
    if (requested == "cpu") return said("cpu", "requested");
    if (requested != "gl" && requested != "auto")
        fail("unknown backend \"" + requested + "\" (cpu, gl, auto)");
    std::string why;
    if (!gl::gl_context_available(&why)) {
        if (requested == "gl") fail("the gl backend needs OpenGL: " + why);
        if (note) *note = "auto backend: using cpu (" + why + ")";
        return said("cpu", "auto: no OpenGL (" + why + ")");
    }
    if (requested == "gl") return said("gl", "requested");
    std::string auto_why;
    const std::string backend = gl::auto_backend(gl::query_gl_info(), &auto_why);
    return said(backend, "auto: " + auto_why);
}

Image render_scene_gl(const Scene& s, std::string* stats) {
    std::string why;
    if (!gl::gl_context_available(&why)) fail("the gl backend needs OpenGL: " + why);
    const RenderSettings& st = s.plan.settings;
    OutputScope log;
    vtkNew<vtkRenderWindow> win;
    win->SetOffScreenRendering(1);
    win->SetMultiSamples(0);
    win->SetSize(st.width, st.height);
    vtkNew<vtkRenderer> ren;
    ren->SetBackground(s.desc.background[0], s.desc.background[1], s.desc.background[2]);
    win->AddRenderer(ren);
    auto mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    mapper->SetBackendToGL();
    mapper->SetRenderSettings(st);  // every setting, the integrator and the table sizes included
    mapper->SetVolumes(s.plan.volumes);  // the scene's own volumes: nothing converted to VTK
    vtkNew<vtkVolume> holder;
    holder->SetMapper(mapper);
    ren->AddVolume(holder);
    vtkconv::camera_to_vtk(s.camera, ren->GetActiveCamera());
    ren->ResetCameraClippingRange();

    auto frame = [&] {
        auto t0 = std::chrono::steady_clock::now();
        win->Render();
        win->WaitForCompletion();
        return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    };
    double first = frame();
    if (!log.out->errors.empty()) fail("gl backend: " + log.out->errors);
    vtkNew<vtkWindowToImageFilter> grab;
    grab->SetInput(win);
    grab->SetInputBufferTypeToRGB();
    grab->ReadFrontBufferOff();
    grab->ShouldRerenderOff();
    grab->Update();
    vtkImageData* im = grab->GetOutput();
    int dims[3];
    im->GetDimensions(dims);
    if (dims[0] != st.width || dims[1] != st.height)
        fail("gl backend: the window is " + std::to_string(dims[0]) + "x" +
             std::to_string(dims[1]) + ", not the requested size");
    Image out(dims[0], dims[1]);
    const auto* p = static_cast<const unsigned char*>(im->GetScalarPointer());
    for (int y = 0; y < dims[1]; ++y)
        for (int x = 0; x < dims[0]; ++x) {
            const unsigned char* src = p + (static_cast<size_t>(y) * dims[0] + x) * 3;
            float* d = out.pixel(x, dims[1] - 1 - y);  // VTK's rows go up
            for (int c = 0; c < 3; ++c) d[c] = src[c] / 255.0f;
            d[3] = 1.0f;
        }
    if (stats) {
        double second = frame();
        char buf[512];
        std::snprintf(buf, sizeof buf,
                      "gl: first frame %.1f ms (program build, uploads), second frame %.1f ms; "
                      "%d program(s) compiled; drew %.0f%% of the viewport (the tiles the volumes "
                      "project to)",
                      first * 1e3, second * 1e3, mapper->GetNumberOfShaderCompiles(),
                      100.0 * mapper->GetLastDrawnFraction());
        *stats = buf;
        if (mapper->GetNumberOfSubsetCompiles() > 0) {
            std::snprintf(buf, sizeof buf,
                          "; %.0f%% of that by programs of fewer volumes (%d compiled; the volumes "
                          "a tile's rays can meet)",
                          100.0 * mapper->GetLastSubsetFraction(), mapper->GetNumberOfSubsetCompiles());
            *stats += buf;
        }
    }
    if (!log.out->errors.empty()) fail("gl backend: " + log.out->errors);
    return out;
}

}  // namespace mvr::cli
