// Work-precision diagrams of the CPU integrators (issue 6): error against run time, one curve
// per integrator, on stability cases, the two convergence scenes and sample configs.
//
// For every scene: exponential, trapezoid and preintegrated over a sweep of sample distances
// (multiples of the scene's default step), adaptive over a sweep of tolerances (from the
// scene's default step); each setting timed (median of several warm renders after one cold
// render, all in this process, RenderSettings::threads = 0: every hardware thread) and
// compared with one reference image per scene (a closed form where the case has one, else
// the double-precision path at a fine step, whose own error is estimated and reported).
// No early ray termination anywhere (termination 1): the diagrams measure the integrators,
// not the termination threshold.
//
// From the same rows: the pre-integration comparison (exponential against preintegrated at
// the default step and 2x / 4x coarser: error ratio, cost ratio, and whether ">= 10x lower
// error at < 1.5x the cost" is met), the adaptive integrator's requested tolerance against
// its measured max error, and the convergence plot of measure_convergence().
#pragma once

#include <cstdint>
#include <iosfwd>
#include <string>
#include <vector>

#include "plugin/core/image.h"
#include "plugin/core/raycaster.h"
#include "ui/scene/convergence.h"

namespace mvr {

struct WpOptions {
    bool quick = false;        // CI: fewer scenes' settings, smaller images, one timed render
    int width = 192, height = 192;
    int repeats = 5;           // warm timed renders per setting (median); fewer past ~3 s
    std::string out_dir = "bench_out";  // CSV, markdown, table
    std::string figures_dir;   // PNGs; empty: out_dir
    std::string configs_dir = "sample_configs";  // where overlapped.json and exploded.json are
    bool convergence = true;   // also measure_convergence() / measure_adaptive() (8x8 scenes)
    // Only these scenes (names as in the report: step_tf, camera_inside, anisotropic_spacing,
    // convergence_smooth, convergence_step, default, overlapped, exploded); empty: all.
    std::vector<std::string> only;
};

struct WpScene {
    std::string name;
    std::string kind;         // "stability", "convergence" or "config"
    int width = 0, height = 0;
    double default_ds = 0;    // mm: the scene's own step (sweeps are multiples of it)
    std::string reference;    // how the reference was made
    double reference_ds = 0;  // mm; 0 for a closed form
    double reference_error = 0;  // estimated max abs error of the reference itself
    double reference_rmse = 0;   // ... and its RMSE
    double reference_seconds = 0;
};

struct WpRow {
    std::string scene;
    Integrator integrator = Integrator::Exponential;
    double factor = 0;        // fixed steps: ds / default ds; adaptive: 0
    double ds = 0;            // mm (adaptive: its base step)
    double tolerance = 0;     // adaptive only
    double seconds = 0;       // median of the warm renders
    double first_seconds = 0; // the cold render (tables built)
    int repeats = 0;
    ImageError error;
    uint64_t samples = 0;
    bool on_front = false;    // Pareto front of the scene (all integrators, 20% time tolerance)
    std::string setting() const;  // "ds=0.5" or "tol=0.001"
};

// Exponential against preintegrated at one step of one scene.
struct PreComparison {
    std::string scene;
    double factor = 0, ds = 0;
    double rmse_exp = 0, rmse_pre = 0, max_exp = 0, max_pre = 0;
    double t_exp = 0, t_pre = 0;            // warm medians
    double t_exp_cold = 0, t_pre_cold = 0;  // first render (pre-integration table built)
    double error_ratio() const;  // rmse_exp / rmse_pre
    double cost_ratio() const;   // t_pre / t_exp
    bool met() const;            // error_ratio >= 10 and cost_ratio < 1.5
    std::string verdict() const;
};

struct WpReport {
    std::string machine;  // CPU model, threads, SIMD
    int threads = 0;
    std::vector<WpScene> scenes;
    std::vector<WpRow> rows;
    std::vector<PreComparison> pre;
    std::vector<ConvergenceCurve> convergence;   // measure_convergence() (8x8 scenes)
    std::vector<ToleranceRow> adaptive_8x8;      // measure_adaptive() (8x8 scenes)
    double seconds = 0;  // the whole run

    std::string table() const;          // every row, per scene
    std::string summary() const;        // fastest integrator to reach each error level
    std::string pre_table() const;      // the pre-integration comparison
    std::string tolerance_table() const;  // adaptive: requested tolerance against measured error
    std::string markdown() const;       // all of it, for docs/integrators.md
};

WpReport run_work_precision(const WpOptions& o, std::ostream& log);
// work_precision.csv, preintegration.csv, work_precision.md, work_precision.txt in out_dir;
// wp_<scene>.png, wp_tolerance.png, wp_convergence.png in figures_dir. Returns the PNG paths.
std::vector<std::string> write_work_precision(const WpReport& r, const WpOptions& o);

}  // namespace mvr
