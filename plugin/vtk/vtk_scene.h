// Hands mvr volumes to VTK: one vtkImageData (the crop box), vtkVolumeProperty and vtkVolume
// per volume, gathered in a vtkMultiVolume on a given vtkGPUVolumeRayCastMapper (mvr's
// vtkMvrSubspaceMapper, or VTK's own for comparison).
#pragma once

#include <vtkSmartPointer.h>

#include <vector>

#include "plugin/core/volume.h"

class vtkGPUVolumeRayCastMapper;
class vtkImageData;
class vtkMultiVolume;
class vtkVolume;

namespace mvr::vtkconv {

struct VtkVolumes {
    vtkSmartPointer<vtkMultiVolume> multi;
    std::vector<vtkSmartPointer<vtkVolume>> volumes;   // port i
    std::vector<vtkSmartPointer<vtkImageData>> images;  // port i's input
    std::vector<vtkSmartPointer<vtkImageData>> masks;   // port i's mask (or null)
};

// Volumes sharing one grid and crop box share one vtkImageData. Masks are set on the mapper
// when it is a vtkMvrSubspaceMapper (VTK's own mapper has no masks).
VtkVolumes make_vtk_volumes(const std::vector<RenderVolume>& volumes,
                            vtkGPUVolumeRayCastMapper* mapper);

}  // namespace mvr::vtkconv
