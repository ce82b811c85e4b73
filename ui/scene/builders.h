// Scene builders shared by the configs, the tests and the benchmarks: the paper's cube
// experiment (and, later, the stability cases).
#pragma once

#include <memory>
#include <vector>

#include "plugin/core/volume.h"
#include "ui/scene/scene.h"

namespace mvr {

struct CubesScene {
    std::shared_ptr<Grid> grid;  // one size^3 ramp grid shared by every cube
    std::vector<RenderVolume> volumes;
};

// `count` cubes of size^3 voxels (spacing 1 mm) whose scalar ramps from 0 to 1 along x, with
// an opacity ramp 0..1 (unit distance 1 mm) and one colour each, placed along the diagonal
// (1,1,1): cube i is shifted by i * (size - 1) * (1 + gap) mm on every axis, so gap 0 makes
// neighbouring boxes touch at a corner edge and gap -0.5 overlaps them by half.
CubesScene make_cubes(const CubesDesc& d);

}  // namespace mvr
