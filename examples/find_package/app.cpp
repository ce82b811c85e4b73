// The smallest VTK program with mvr's mapper, built against the installed package: a 48^3
// sphere of rising density in a vtkVolume drawn off-screen by vtkMvrSubspaceMapper (CPU, or
// GL with --gl). It reads the pixels back and exits 0 when the sphere shows in the middle of
// the picture and the corners stay background, 1 otherwise (VTK only logs its errors).
#include <vtkColorTransferFunction.h>
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPiecewiseFunction.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>

#include <cmath>
#include <cstdio>
#include <cstring>

#include "plugin/vtk/vtkMvrSubspaceMapper.h"

int main(int argc, char** argv) {
    const bool gl = argc > 1 && !std::strcmp(argv[1], "--gl");
    const int n = 48;
    vtkNew<vtkImageData> image;
    image->SetDimensions(n, n, n);
    image->AllocateScalars(VTK_UNSIGNED_CHAR, 1);
    auto* p = static_cast<unsigned char*>(image->GetScalarPointer());
    for (int k = 0; k < n; ++k)
        for (int j = 0; j < n; ++j)
            for (int i = 0; i < n; ++i) {
                const double r = std::sqrt((i - 23.5) * (i - 23.5) + (j - 23.5) * (j - 23.5) +
                                           (k - 23.5) * (k - 23.5));
                *p++ = r < 20 ? static_cast<unsigned char>(255 - r * 10) : 0;
            }

    vtkNew<vtkMvrSubspaceMapper> mapper;
    mapper->SetInputData(image);
    mapper->SetSampleDistance(0.5);
    if (gl) mapper->SetBackendToGL();
    vtkNew<vtkColorTransferFunction> color;
    color->AddRGBPoint(0, 1, 0.8, 0.6);
    color->AddRGBPoint(255, 1, 1, 1);
    vtkNew<vtkPiecewiseFunction> opacity;
    opacity->AddPoint(0, 0);
    opacity->AddPoint(50, 0.05);
    opacity->AddPoint(255, 0.3);
    vtkNew<vtkVolumeProperty> prop;
    prop->SetColor(color);
    prop->SetScalarOpacity(opacity);
    prop->SetInterpolationTypeToLinear();
    vtkNew<vtkVolume> volume;
    volume->SetMapper(mapper);
    volume->SetProperty(prop);

    vtkNew<vtkRenderer> ren;
    ren->AddVolume(volume);
    ren->SetBackground(0, 0, 0);
    ren->ResetCamera();
    vtkNew<vtkRenderWindow> win;
    win->SetOffScreenRendering(1);
    win->SetSize(64, 64);
    win->AddRenderer(ren);
    win->Render();

    vtkNew<vtkWindowToImageFilter> grab;
    grab->SetInput(win);
    grab->SetInputBufferTypeToRGB();
    grab->ReadFrontBufferOff();
    grab->Update();
    const auto* rgb = static_cast<const unsigned char*>(grab->GetOutput()->GetScalarPointer());
    auto at = [&](int x, int y) { return static_cast<int>(rgb[(y * 64 + x) * 3]); };  // red
    const int centre = at(32, 32), corner = at(1, 1);
    std::printf("backend %s: centre %d, corner %d\n", mapper->GetLastBackend() == 1 ? "gl" : "cpu",
                centre, corner);
    return centre > 60 && corner < 5 ? 0 : 1;
}
