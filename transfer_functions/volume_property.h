// What a VTK volume property carries besides the scalar colour and opacity functions, for
// files and presets that come from 3D Slicer. mvr's TransferFunction has no place for it, so
// the importers return it next to the transfer function instead of dropping it unseen; the
// renderer decides what it uses.
#pragma once

#include <vector>

#include "transfer_functions/transfer_function.h"

namespace mvr {

struct VolumePropertyExtras {
    // vtkVolumeProperty's interpolation type: 0 nearest, 1 linear.
    int interpolation = 1;
    // Lighting (vtkVolumeProperty Shade/Ambient/Diffuse/Specular/SpecularPower). The defaults
    // are VTK's.
    bool shade = false;
    double ambient = 0.0;
    double diffuse = 0.7;
    double specular = 0.2;
    double specular_power = 10.0;
    // Gradient opacity: x is the gradient magnitude (scalar units per world unit), a the
    // factor that multiplies the scalar opacity. Empty or all a == 1 means "no effect".
    std::vector<OpacityPoint> gradient_opacity;

    // True when the gradient opacity would change the picture (some factor other than 1).
    bool gradient_opacity_matters() const {
        for (const auto& p : gradient_opacity)
            if (p.a != 1.0) return true;
        return false;
    }
};

}  // namespace mvr
