// Convergence of the fixed-step integrators (issue 6): the error against the step size, for a
// smooth transfer function and for a step transfer function, and the observed order.
//
// What the methods promise (the orders the check expects):
// - exponential (one sample per segment, exact attenuation inside it): a midpoint rule for the
//   optical depth, so second order for a smooth TF; at a step in the TF the sample decides
//   for the whole segment, an optical-depth error up to sigma ds / 2 per crossing: first order.
// - trapezoid (optical depth from the segment's two ends): second order for a smooth TF, first
//   order at a step (the trapezoid over a jump is off by up to sigma ds / 2 as well).
// - preintegrated (segments integrated exactly for a scalar linear between their ends): what
//   is left is the scalar's deviation from linear along the segment, second order for both.
#pragma once

#include <string>
#include <vector>

#include "plugin/core/raycaster.h"

namespace mvr {

struct ConvergenceCurve {
    std::string tf;  // "smooth" or "step"
    Integrator integrator = Integrator::Exponential;
    std::vector<double> steps;    // ds, in voxels (the spacing is 1 mm)
    std::vector<double> errors;   // max abs error in linear RGBA against the reference
    std::vector<double> seconds;  // render time of each step
    double observed = 0;   // least-squares slope of log(error) against log(step)
    double expected = 0;   // the order the method promises (above)
    double tolerance = 0;  // |observed - expected| allowed
    bool passed = false;
};

// The two scenes (a float volume whose scalar varies smoothly and crosses the step several
// times along each ray; an 8x8 parallel view; no early termination) for each of the three
// fixed-step integrators over steps 1, 0.5, 0.25, 0.125 voxels (the asymptotic range: the
// scalar changes little within a step); the reference is the
// double-precision path at 1/64 (step TF: 1/1024) of the finest step.
std::vector<ConvergenceCurve> measure_convergence();
std::string convergence_table(const std::vector<ConvergenceCurve>& curves);

// The two convergence scenes (step = the step TF) and their camera, for other measurements.
std::vector<RenderVolume> convergence_scene(bool step, Camera* camera);

// The adaptive integrator on the two scenes: for each requested tolerance, the max abs error
// against the reference, the render time and the samples taken.
struct ToleranceRow {
    std::string tf;
    double tolerance = 0, error = 0, seconds = 0;
    uint64_t samples = 0;
};
std::vector<ToleranceRow> measure_adaptive(const std::vector<double>& tolerances);
std::string adaptive_table(const std::vector<ToleranceRow>& rows);

}  // namespace mvr
