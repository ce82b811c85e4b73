// Conversions between VTK objects and mvr's plain types, used by vtkMvrSubspaceMapper and by
// programs that hand an mvr scene to VTK (vtkMultiVolume with one port per tissue).
#pragma once

#include <vtkSmartPointer.h>

#include <memory>
#include <string>

#include "plugin/core/camera.h"
#include "plugin/core/grid.h"
#include "plugin/core/volume.h"
#include "transfer_functions/transfer_function.h"

class vtkCamera;
class vtkImageData;
class vtkMatrix4x4;
class vtkVolumeProperty;

namespace mvr::vtkconv {

// Copies a single-component vtkImageData's point scalars into a Grid (index 0 at the
// extent's first voxel; origin, spacing, direction and extent folded into index_to_world).
// Throws mvr::Error for multi-component or missing scalars and unsupported types.
Grid grid_from_vtk(vtkImageData* image);
// A vtkImageData holding the `crop` part of a grid (a copy), with the same world placement.
vtkSmartPointer<vtkImageData> grid_to_vtk(const Grid& grid, const IndexBox& crop);
// A uint8 vtkImageData of a crop-sized mask placed like grid_to_vtk(grid, crop).
vtkSmartPointer<vtkImageData> mask_to_vtk(const Grid& grid, const IndexBox& crop,
                                          const std::vector<uint8_t>& mask);

// The scalar colour and opacity functions of component 0, with the unit distance. Nodes are
// taken as they are when every midpoint is 0.5, sharpness 0 and colour space RGB (then the
// functions are piecewise linear, like mvr's); otherwise both are sampled at `samples` points
// over the node range. `note` (optional) says which.
TransferFunction tf_from_vtk(vtkVolumeProperty* property, int samples = 1024,
                             std::string* note = nullptr);
// Fills the property's colour and scalar opacity functions and unit distance from tf.
void tf_to_vtk(const TransferFunction& tf, vtkVolumeProperty* property);

Mat4 mat_from_vtk(vtkMatrix4x4* m);
void mat_to_vtk(const Mat4& m, vtkMatrix4x4* out);

Camera camera_from_vtk(vtkCamera* cam);
void camera_to_vtk(const Camera& c, vtkCamera* cam);

}  // namespace mvr::vtkconv
