#include "plugin/vtk/vtk_scene.h"

#include <vtkGPUVolumeRayCastMapper.h>
#include <vtkImageData.h>
#include <vtkMatrix4x4.h>
#include <vtkMultiVolume.h>
#include <vtkVolume.h>
#include <vtkVolumeProperty.h>

#include <map>
#include <tuple>

#include "plugin/vtk/vtkMvrSubspaceMapper.h"
#include "plugin/vtk/vtk_convert.h"

namespace mvr::vtkconv {

VtkVolumes make_vtk_volumes(const std::vector<RenderVolume>& volumes,
                            vtkGPUVolumeRayCastMapper* mapper) {
    VtkVolumes out;
    out.multi = vtkSmartPointer<vtkMultiVolume>::New();
    out.multi->SetMapper(mapper);
    std::map<std::tuple<const Grid*, std::array<int, 3>, std::array<int, 3>>,
             vtkSmartPointer<vtkImageData>>
        shared;
    auto* mvr_mapper = vtkMvrSubspaceMapper::SafeDownCast(mapper);
    for (size_t i = 0; i < volumes.size(); ++i) {
        const RenderVolume& v = volumes[i];
        auto key = std::make_tuple(v.grid.get(), v.crop.lo, v.crop.hi);
        auto& img = shared[key];
        if (!img) img = grid_to_vtk(*v.grid, v.crop);
        out.images.push_back(img);
        int port = static_cast<int>(i);
        mapper->SetInputDataObject(port, img);
        vtkSmartPointer<vtkImageData> mask;
        if (v.mask) {
            mask = mask_to_vtk(*v.grid, v.crop, *v.mask);
            if (mvr_mapper) mvr_mapper->SetMaskInputData(port, mask);
        }
        if (mvr_mapper && v.preintegrated) mvr_mapper->SetPreintegrated(port, true);
        out.masks.push_back(mask);
        auto prop = vtkSmartPointer<vtkVolumeProperty>::New();
        tf_to_vtk(v.tf, prop);
        prop->SetInterpolationType(v.interpolation == Interpolation::Linear ? VTK_LINEAR_INTERPOLATION
                                                                            : VTK_NEAREST_INTERPOLATION);
        prop->ShadeOff();
        auto vol = vtkSmartPointer<vtkVolume>::New();
        vol->SetProperty(prop);
        auto m = vtkSmartPointer<vtkMatrix4x4>::New();
        mat_to_vtk(v.transform, m);
        vol->SetUserMatrix(m);
        out.multi->SetVolume(vol, port);
        out.volumes.push_back(vol);
    }
    return out;
}

}  // namespace mvr::vtkconv
