// What the benchmarks share to time VTK windows: an off-screen window with one renderer, the
// turning camera of frame f, frame timing, and the read-back picture.
#pragma once

#include <vtkNew.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>

#include <string>
#include <vector>

#include "plugin/core/camera.h"
#include "plugin/core/image.h"

namespace mvr {

// The camera of frame f: the base camera turned about its view up around the focal point,
// 1.5 degrees per frame, so every frame sees the scene from a new angle.
Camera frame_camera(const Camera& base, int f);

// An off-screen window of w x h (black background, no multisampling) with one renderer.
struct VtkRig {
    vtkNew<vtkRenderWindow> win;
    vtkNew<vtkRenderer> ren;
    VtkRig(int w, int h);
    // Renders one frame seen by `c` and waits for the GL to finish.
    void frame(const Camera& c);
    // The window's pixels (opaque linear RGB, alpha 1), row 0 at the top.
    Image grab();
    // "renderer string, version string" of the window's OpenGL.
    std::string renderer();
};

// Milliseconds of each of `frames` frames of the rig, the camera turning (frame_camera).
std::vector<double> time_vtk_frames(VtkRig& rig, const Camera& base, int frames);

// A premultiplied image over black, as a window shows it.
Image opaque(const Image& premult);

}  // namespace mvr
