// mvr bench: runs the benchmark and writes its CSV, plots and table.
//   mvr bench [--quick] [--out DIR] [--frames N] [--size WxH] [--no-vtk]
//             [--backends B,..] [--cubes N,..] [--gaps G,..] [--ks K,..|none]   (a part of it)
//   mvr bench --error-vs-time SCENE [--quick] [--out DIR] [--size WxH]
//   mvr bench --work-precision [--quick] [--out DIR] [--figures DIR] [--size WxH] [--scene NAME]...
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>

#include "plugin/base/error.h"
#include "ui/cli/args.h"
#include "ui/bench/bench.h"
#include "ui/bench/scene_bench.h"
#include "ui/bench/error_vs_time.h"
#include "ui/bench/work_precision.h"

namespace mvr {

// mvr bench --error-vs-time SCENE [--quick] [--out DIR] [--size WxH]
int cmd_error_vs_time(int argc, char** argv) {
    EvtOptions o;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) fail(a + " needs a value");
            return argv[++i];
        };
        if (a == "--error-vs-time") {
            o.scene = value();
        } else if (a == "--quick") {
            o.quick = true;
            o.width = o.height = 96;
            o.repeats = 1;
            o.reference_refine = 4;
        } else if (a == "--out") {
            o.out_dir = value();
        } else if (a == "--size") {
            cli::parse_size(value(), "--size", &o.width, &o.height, 8);
        } else {
            fail("unknown option " + a + " for --error-vs-time (--quick, --out DIR, --size WxH)");
        }
    }
    std::filesystem::create_directories(o.out_dir);
    EvtReport r = run_error_vs_time(o, std::cerr);
    std::string stem = std::filesystem::path(o.scene).stem().string();
    write_evt_csv(r, o.out_dir + "/error_vs_time_" + stem + ".csv");
    plot_evt(r, o.out_dir + "/error_vs_time_" + stem + ".png");
    std::string t = r.table();
    std::fputs(t.c_str(), stdout);
    std::printf("wrote %s/error_vs_time_%s.csv and .png\n", o.out_dir.c_str(), stem.c_str());
    return 0;
}

namespace {

// The repository's sample_configs/ for a run from anywhere: the working directory's, else the
// one beside the build folder holding this binary (build/mvr -> sample_configs/).
std::string find_sample_configs() {
    namespace fs = std::filesystem;
    std::vector<fs::path> tried = {fs::path("sample_configs")};
    std::error_code ec;
    fs::path exe = fs::read_symlink("/proc/self/exe", ec);
    if (!ec) {
        tried.push_back(exe.parent_path() / "sample_configs");
        tried.push_back(exe.parent_path().parent_path() / "sample_configs");
    }
    for (const auto& d : tried)
        if (fs::exists(d / "overlapped.json", ec)) return d.lexically_normal().string();
    std::string list;
    for (const auto& d : tried) list += (list.empty() ? "" : ", ") + fs::absolute(d).lexically_normal().string();
    fail("--work-precision: sample_configs/overlapped.json not found (looked in " + list +
         "); give the folder with --configs DIR");
}

}  // namespace

// mvr bench --work-precision: error against run time of every integrator (work_precision.h).
int cmd_work_precision(int argc, char** argv) {
    WpOptions o;
    bool size_given = false, configs_given = false;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) fail(a + " needs a value");
            return argv[++i];
        };
        if (a == "--work-precision") {
        } else if (a == "--quick") {
            o.quick = true;
        } else if (a == "--out") {
            o.out_dir = value();
        } else if (a == "--figures") {
            o.figures_dir = value();
        } else if (a == "--configs") {
            o.configs_dir = value();
            configs_given = true;
        } else if (a == "--scene") {
            o.only.push_back(value());
        } else if (a == "--no-convergence") {
            o.convergence = false;
        } else if (a == "--size") {
            cli::parse_size(value(), "--size", &o.width, &o.height, 8);
            size_given = true;
        } else {
            fail("unknown option " + a +
                 " for --work-precision (--quick, --out DIR, --figures DIR, --size WxH, --scene NAME, "
                 "--configs DIR, --no-convergence)");
        }
    }
    if (o.quick && !size_given) o.width = o.height = 64;
    if (!configs_given) o.configs_dir = find_sample_configs();
    std::filesystem::create_directories(o.out_dir);
    WpReport r = run_work_precision(o, std::cerr);
    std::vector<std::string> pngs = write_work_precision(r, o);
    std::string t = r.table() + "\n" + r.summary() + "\n" + r.pre_table() + "\n" + r.tolerance_table();
    std::fputs(t.c_str(), stdout);
    std::printf("\nwrote %s/work_precision.csv, preintegration.csv, work_precision.md, work_precision.txt\n",
                o.out_dir.c_str());
    for (const auto& p : pngs) std::printf("wrote %s\n", p.c_str());
    return 0;
}

namespace {

// "a,b,c" as numbers; anything else is an error naming the option.
std::vector<double> double_list(const std::string& opt, const std::string& v) {
    std::vector<double> out;
    std::stringstream ss(v);
    std::string item;
    while (std::getline(ss, item, ',')) out.push_back(cli::to_double(item, opt));
    if (out.empty()) fail(opt + " needs a comma-separated list");
    return out;
}

std::vector<int> int_list(const std::string& opt, const std::string& v) {
    std::vector<int> out;
    for (double x : double_list(opt, v)) {
        if (x != std::floor(x) || x < 1 || x > 1000) fail(opt + ": " + v + " must be whole numbers from 1 to 1000");
        out.push_back(static_cast<int>(x));
    }
    return out;
}

}  // namespace

// mvr bench --scene SCENE: mvr against VTK on a scene config (scene_bench.h).
int cmd_scene_bench(int argc, char** argv) {
    SceneBenchOptions o;
    bool scene_given = false;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) fail(a + " needs a value");
            return argv[++i];
        };
        if (a == "--scene") {
            o.scene = value();
            scene_given = true;
        } else if (a == "--size") {
            cli::parse_size(value(), "--size", &o.width, &o.height, 8);
        } else if (a == "--frames") {
            o.frames = int_list(a, value()).at(0);
            if (o.frames < 1) fail("--frames must be at least 1");
        } else if (a == "--rounds") {
            o.rounds = int_list(a, value()).at(0);
            if (o.rounds < 1) fail("--rounds must be at least 1");
        } else if (a == "--refine") {
            o.reference_refine = int_list(a, value()).at(0);
            if (o.reference_refine < 1) fail("--refine must be at least 1");
        } else if (a == "--out") {
            o.out_dir = value();
        } else if (a == "--backends") {
            std::stringstream ss(value());
            std::string b;
            while (std::getline(ss, b, ',')) {
                if (b != "mvr-cpu" && b != "mvr-gl" && b != "vtk-multivolume" && b != "vtk-labelmap")
                    fail("--backends: unknown backend '" + b + "' (mvr-cpu, mvr-gl, vtk-multivolume, vtk-labelmap)");
                o.backends.push_back(b);
            }
        } else {
            fail("unknown option " + a +
                 " for --scene (--size WxH, --frames N, --rounds N, --refine N, --backends LIST, --out DIR)");
        }
    }
    if (!scene_given) fail("--scene needs a value");
    SceneBenchReport r = run_scene_bench(o, std::cerr);
    write_scene_bench(r, o);
    std::fputs(r.table().c_str(), stdout);
    return 0;
}

int cmd_bench(int argc, char** argv) {
    for (int i = 2; i < argc; ++i) {
        if (std::string(argv[i]) == "--scene") return cmd_scene_bench(argc, argv);
        if (std::string(argv[i]) == "--error-vs-time") return cmd_error_vs_time(argc, argv);
        if (std::string(argv[i]) == "--work-precision") return cmd_work_precision(argc, argv);
    }
    BenchOptions o;
    bool gaps_given = false, ks_given = false;
    for (int i = 2; i < argc; ++i) {
        std::string a = argv[i];
        auto value = [&]() -> std::string {
            if (i + 1 >= argc) fail(a + " needs a value");
            return argv[++i];
        };
        if (a == "--quick") {
            o.quick = true;
        } else if (a == "--out") {
            o.out_dir = value();
        } else if (a == "--frames") {
            o.frames = std::stoi(value());
        } else if (a == "--size") {
            cli::parse_size(value(), "--size", &o.width, &o.height, 8);
        } else if (a == "--no-vtk") {
            o.vtk = false;
        } else if (a == "--sample-array") {
            o.sample_array = true;
        } else if (a == "--backends") {
            std::stringstream ss(value());
            std::string b;
            while (std::getline(ss, b, ',')) {
                if (b != "mvr-cpu" && b != "mvr-gl" && b != "vtk-multivolume" && b != "vtk-separate")
                    fail("--backends: unknown backend '" + b + "' (mvr-cpu, mvr-gl, vtk-multivolume, vtk-separate)");
                o.backends.push_back(b);
            }
        } else if (a == "--cubes") {
            o.counts = int_list(a, value());
        } else if (a == "--gaps") {
            o.gaps = double_list(a, value());
            gaps_given = true;
        } else if (a == "--ks") {
            std::string v = value();
            o.ks = v == "none" ? std::vector<int>{} : int_list(a, v);
            ks_given = true;
        } else {
            fail("unknown bench option " + a +
                 " (--quick, --out DIR, --frames N, --size WxH, --no-vtk, --sample-array, --backends B,.., --cubes N,.., --gaps G,.., --ks K,..|none)");
        }
    }
    if (o.quick) {
        // CI: every code path, small and fast; figures from it are not benchmark results.
        o.width = o.height = 96;
        o.frames = std::min(o.frames, 3);
        o.cube_size = 32;
        if (!gaps_given) o.gaps = {-0.5, 0.0, 2.0};
        if (!ks_given) o.ks = {10, 40};
        o.reference_refine = 2;
    }
    std::filesystem::create_directories(o.out_dir);
    BenchReport r = run_bench(o, std::cerr);
    write_bench_csv(r, o.out_dir + "/bench.csv");
    plot_bench(r, o.out_dir);
    std::string table = r.table();
    std::ofstream(o.out_dir + "/bench.txt") << table;
    std::fputs(table.c_str(), stdout);
    std::printf("\nwrote %s/bench.csv, bench.txt and plots (fps_vs_distance_*.png, fps_vs_k.png)\n",
                o.out_dir.c_str());
    return 0;
}

}  // namespace mvr
