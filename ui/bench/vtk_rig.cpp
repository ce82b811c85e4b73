#include "ui/bench/vtk_rig.h"

#include <vtkCamera.h>
#include <vtkImageData.h>
#include <vtkOpenGLRenderWindow.h>
#include <vtkWindowToImageFilter.h>

#include <chrono>

#include "plugin/vtk/vtk_convert.h"

namespace mvr {

Camera frame_camera(const Camera& base, int f) {
    Camera c = base;
    Mat4 r = Mat4::translate(base.focal_point) * Mat4::rotate(1.5 * f, base.view_up) *
             Mat4::translate(-base.focal_point);
    c.position = r.point(base.position);
    return c;
}

VtkRig::VtkRig(int w, int h) {
    win->SetOffScreenRendering(1);
    win->SetSize(w, h);
    win->SetMultiSamples(0);
    ren->SetBackground(0, 0, 0);
    win->AddRenderer(ren);
}

void VtkRig::frame(const Camera& c) {
    vtkconv::camera_to_vtk(c, ren->GetActiveCamera());
    ren->ResetCameraClippingRange();
    win->Render();
    win->WaitForCompletion();
}

Image VtkRig::grab() {
    vtkNew<vtkWindowToImageFilter> f;
    f->SetInput(win);
    f->SetInputBufferTypeToRGB();
    f->ReadFrontBufferOff();
    f->ShouldRerenderOff();
    f->Update();
    vtkImageData* im = f->GetOutput();
    int d[3];
    im->GetDimensions(d);
    Image out(d[0], d[1]);
    auto* p = static_cast<unsigned char*>(im->GetScalarPointer());
    for (int y = 0; y < d[1]; ++y)
        for (int x = 0; x < d[0]; ++x) {
            const unsigned char* s = p + (static_cast<size_t>(y) * d[0] + x) * 3;
            float* o = out.pixel(x, d[1] - 1 - y);
            for (int c = 0; c < 3; ++c) o[c] = s[c] / 255.0f;
            o[3] = 1;
        }
    return out;
}

std::string VtkRig::renderer() {
    auto* gl = vtkOpenGLRenderWindow::SafeDownCast(win);
    if (!gl) return "unknown GL";
    std::string caps = gl->ReportCapabilities();
    auto line = [&](const std::string& key) {
        auto p = caps.find(key);
        if (p == std::string::npos) return std::string();
        auto e = caps.find('\n', p);
        return caps.substr(p + key.size(), e - p - key.size());
    };
    return line("OpenGL renderer string:  ") + ", " + line("OpenGL version string:  ");
}

std::vector<double> time_vtk_frames(VtkRig& rig, const Camera& base, int frames) {
    std::vector<double> ms;
    for (int f = 0; f < frames; ++f) {
        const auto t0 = std::chrono::steady_clock::now();
        rig.frame(frame_camera(base, f));
        ms.push_back(std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    }
    return ms;
}

Image opaque(const Image& premult) {
    const float black[3] = {0, 0, 0};
    return over_background(premult, black);
}

}  // namespace mvr
