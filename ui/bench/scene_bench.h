// `mvr bench --scene SCENE`: mvr's backends against VTK's own GPU ray caster on any scene
// config (the phantom, a real CT and its label map, the atlas), in one process and on one GL.
// Rows: mvr-cpu; mvr-gl (the mapper given the scene's volumes); vtk-multivolume (VTK's
// vtkMultiVolume with one input per tissue, cut to the tissue: the voxels outside its mask set
// below the data, where the tissue's opacity is 0); vtk-labelmap (one VTK volume of the CT with
// the label map as a label-map mask and one transfer function per label; only where the
// tissues are not moved). Every backend renders the same frames, the camera turning between
// them, in interleaved rounds; each row gives the median frame, the spread over the rounds'
// medians, and frame 0's error against the double-precision reference.
#pragma once

#include <iosfwd>
#include <string>
#include <utility>
#include <vector>

#include "plugin/core/image.h"

namespace mvr {

struct SceneBenchOptions {
    std::string scene = "default";
    int width = 0, height = 0;  // 0: the scene's image size
    int frames = 10;            // frames per backend and round
    int rounds = 3;             // rounds, each backend in turn
    int reference_refine = 2;   // the reference's step: the scene's / refine
    std::vector<std::string> backends;  // of mvr-cpu, mvr-gl, vtk-multivolume, vtk-labelmap; empty: all
    std::string out_dir = "bench_out";
};

struct SceneBenchRow {
    std::string backend;
    double median_ms = 0, fps = 0;
    double lo_ms = 0, hi_ms = 0;  // the lowest and highest of the rounds' medians
    double first_ms = 0;          // the first frame (set-up: tables, uploads, programs)
    ImageError error;             // frame 0 against the reference
    std::string note;             // why a row did not run, or what it leaves out
    bool ran = false;
};

struct SceneBenchReport {
    std::string scene, machine;
    int width = 0, height = 0, frames = 0, rounds = 0;
    size_t volumes = 0;
    double reference_seconds = 0;
    std::vector<SceneBenchRow> rows;
    std::vector<std::pair<std::string, Image>> pictures;  // frame 0: the reference and each backend's
    std::string table() const;  // the report, ratios against each VTK row included
};

SceneBenchReport run_scene_bench(const SceneBenchOptions& options, std::ostream& log);
// bench_scene_<stem>.csv, .txt and frame 0 of each backend and the reference as
// bench_scene_<stem>_<backend>.png in options.out_dir.
void write_scene_bench(const SceneBenchReport& report, const SceneBenchOptions& options);

}  // namespace mvr
