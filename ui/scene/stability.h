// The named suite of stiff and extreme cases (issue 6), built in one place for the tests, the
// bench and `mvr check`: each case has its volumes, camera and settings, an expected image
// (closed form, or the double-precision reference) and the tolerance the check applies.
#pragma once

#include <functional>
#include <string>
#include <vector>

#include "plugin/core/camera.h"
#include "plugin/core/raycaster.h"
#include "plugin/core/volume.h"

namespace mvr {

struct StabilityCase {
    std::string name;
    std::string expectation;  // "closed form: ..." or "reference"
    std::vector<RenderVolume> volumes;
    Camera camera;
    RenderSettings settings;
    double tolerance = 1e-4;  // max abs error in linear RGBA against the expectation
    // The expected image; empty: the double-precision reference at an 8x finer step.
    std::function<Image()> closed_form;
    // Cases whose overlap mode must not depend on the order of the volumes.
    bool check_order_independence = false;
};

// Transfer functions whose opacity reaches 1 (at a face, at an interior point, over a long
// stretch), for every integrator, at several steps and unit distances, with samples on and
// off the singular points, with and without a label mask: each against its closed form.
// Part of stability_suite.
std::vector<StabilityCase> opacity_one_cases();

// All cases; `quick` shrinks the slow ones (CI).
std::vector<StabilityCase> stability_suite(bool quick = false);

struct CheckResult {
    std::string name, backend, expectation, note;
    double max_error = 0, rmse = 0, tolerance = 0;
    size_t non_finite = 0, out_of_range = 0;
    double seconds = 0;
    bool passed = false;
};

// Runs one case on the CPU backend (the GL backend's runner is ui/cli/check_gl.cpp).
CheckResult check_case_cpu(const StabilityCase& c);
// What a case must give: its closed form, or the double-precision reference (8x finer).
Image expected_image(const StabilityCase& c);
// Fills r's errors and counts from a backend's image against the expectation (pixels the
// closed form marks NaN are "don't care") and decides r.passed.
void score(const Image& im, const Image& expected, const StabilityCase& c, CheckResult& r);
// The `mvr check` table.
std::string check_table(const std::vector<CheckResult>& results);

}  // namespace mvr
