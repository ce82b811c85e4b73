// A plain VTK program with a vtkMultiVolume scene: three overlapping ramp cubes and an
// opaque sphere. The only mvr-specific line is the mapper's New(); pass --vtk to render the
// same scene with VTK's own vtkGPUVolumeRayCastMapper instead.
//
//   mvr_multivolume_example [-o out.png] [--vtk] [--interactive]
#include <vtkActor.h>
#include <vtkCamera.h>
#include <vtkColorTransferFunction.h>
#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkImageData.h>
#include <vtkMultiVolume.h>
#include <vtkNew.h>
#include <vtkPNGWriter.h>
#include <vtkPiecewiseFunction.h>
#include <vtkPolyDataMapper.h>
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderWindowInteractor.h>
#include <vtkRenderer.h>
#include <vtkSphereSource.h>
#include <vtkTimerLog.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>
#include <vtkWindowToImageFilter.h>

#include <cstdio>
#include <cstring>
#include <string>

#include "plugin/vtk/vtkMvrSubspaceMapper.h"

int main(int argc, char** argv) {
    std::string out = "multivolume_example.png";
    bool use_vtk = false, interactive = false;
    for (int i = 1; i < argc; ++i) {
        if (!std::strcmp(argv[i], "-o") && i + 1 < argc) out = argv[++i];
        else if (!std::strcmp(argv[i], "--vtk")) use_vtk = true;
        else if (!std::strcmp(argv[i], "--interactive")) interactive = true;
        else {
            std::fprintf(stderr, "usage: %s [-o out.png] [--vtk] [--interactive]\n", argv[0]);
            return 2;
        }
    }

    // One 64^3 ramp image shared by the three volumes.
    vtkNew<vtkImageData> image;
    image->SetDimensions(64, 64, 64);
    image->AllocateScalars(VTK_UNSIGNED_CHAR, 1);
    auto* p = static_cast<unsigned char*>(image->GetScalarPointer());
    for (int k = 0; k < 64; ++k)
        for (int j = 0; j < 64; ++j)
            for (int i = 0; i < 64; ++i) *p++ = static_cast<unsigned char>(i * 255 / 63);

    // The swap: vtkGPUVolumeRayCastMapper::New() -> vtkMvrSubspaceMapper::New().
    vtkSmartPointer<vtkGPUVolumeRayCastMapper> mapper;
    if (use_vtk)
        mapper = vtkSmartPointer<vtkGPUVolumeRayCastMapper>::New();
    else
        mapper = vtkSmartPointer<vtkMvrSubspaceMapper>::New();
    mapper->SetSampleDistance(0.5);

    vtkNew<vtkMultiVolume> multi;
    multi->SetMapper(mapper);
    const double colors[3][3] = {{0.9, 0.3, 0.2}, {0.3, 0.85, 0.3}, {0.3, 0.45, 1.0}};
    vtkSmartPointer<vtkVolume> volumes[3];
    for (int v = 0; v < 3; ++v) {
        mapper->SetInputDataObject(v, image);
        vtkNew<vtkColorTransferFunction> ctf;
        ctf->AddRGBPoint(0, colors[v][0], colors[v][1], colors[v][2]);
        ctf->AddRGBPoint(255, colors[v][0], colors[v][1], colors[v][2]);
        vtkNew<vtkPiecewiseFunction> pwf;
        pwf->AddPoint(0, 0.0);
        pwf->AddPoint(255, 0.15);
        vtkNew<vtkVolumeProperty> prop;
        prop->SetColor(ctf);
        prop->SetScalarOpacity(pwf);
        prop->SetInterpolationTypeToLinear();
        volumes[v] = vtkSmartPointer<vtkVolume>::New();
        volumes[v]->SetProperty(prop);
        volumes[v]->SetPosition(v * 40.0, v * 25.0, v * 20.0);
        multi->SetVolume(volumes[v], v);
    }

    vtkNew<vtkSphereSource> sphere;
    sphere->SetCenter(50, 20, 125);  // in front of the cubes, partly over them
    sphere->SetRadius(18);
    sphere->SetThetaResolution(48);
    sphere->SetPhiResolution(48);
    vtkNew<vtkPolyDataMapper> sm;
    sm->SetInputConnection(sphere->GetOutputPort());
    vtkNew<vtkActor> ball;
    ball->SetMapper(sm);
    ball->GetProperty()->SetColor(0.95, 0.9, 0.6);

    vtkNew<vtkRenderer> ren;
    ren->SetBackground(0.1, 0.1, 0.15);
    ren->AddVolume(multi);
    ren->AddActor(ball);
    vtkNew<vtkRenderWindow> win;
    win->SetSize(480, 400);
    win->SetMultiSamples(0);
    win->AddRenderer(ren);
    if (!interactive) win->SetOffScreenRendering(1);
    ren->ResetCamera();
    ren->GetActiveCamera()->Azimuth(30);
    ren->GetActiveCamera()->Elevation(20);
    ren->ResetCameraClippingRange();

    vtkNew<vtkTimerLog> timer;
    timer->StartTimer();
    win->Render();
    timer->StopTimer();
    std::printf("%s: first frame %.1f ms\n", use_vtk ? "vtkGPUVolumeRayCastMapper" : "vtkMvrSubspaceMapper",
                timer->GetElapsedTime() * 1e3);

    vtkNew<vtkWindowToImageFilter> grab;
    grab->SetInput(win);
    grab->ReadFrontBufferOff();
    vtkNew<vtkPNGWriter> writer;
    writer->SetFileName(out.c_str());
    writer->SetInputConnection(grab->GetOutputPort());
    writer->Write();
    std::printf("wrote %s\n", out.c_str());

    if (interactive) {
        vtkNew<vtkRenderWindowInteractor> iren;
        iren->SetRenderWindow(win);
        iren->Start();
    }
    return 0;
}
