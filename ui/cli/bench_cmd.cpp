// mvr bench: runs the benchmark and writes its CSV, plots and table.
//   mvr bench [--quick] [--out DIR] [--frames N] [--size WxH] [--no-vtk]
//   mvr bench --error-vs-time SCENE [--quick] [--out DIR] [--size WxH]
//   mvr bench --work-precision [--quick] [--out DIR] [--figures DIR] [--size WxH] [--scene NAME]...
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <string>

#include "plugin/base/error.h"
#include "ui/bench/bench.h"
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
            std::string s = value();
            if (std::sscanf(s.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width < 8 || o.height < 8)
                fail("--size must be WxH");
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

// mvr bench --work-precision: error against run time of every integrator (work_precision.h).
int cmd_work_precision(int argc, char** argv) {
    WpOptions o;
    bool size_given = false;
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
        } else if (a == "--scene") {
            o.only.push_back(value());
        } else if (a == "--no-convergence") {
            o.convergence = false;
        } else if (a == "--size") {
            std::string s = value();
            if (std::sscanf(s.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width < 8 || o.height < 8)
                fail("--size must be WxH");
            size_given = true;
        } else {
            fail("unknown option " + a +
                 " for --work-precision (--quick, --out DIR, --figures DIR, --size WxH, --scene NAME, "
                 "--configs DIR, --no-convergence)");
        }
    }
    if (o.quick && !size_given) o.width = o.height = 64;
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

int cmd_bench(int argc, char** argv) {
    for (int i = 2; i < argc; ++i) {
        if (std::string(argv[i]) == "--error-vs-time") return cmd_error_vs_time(argc, argv);
        if (std::string(argv[i]) == "--work-precision") return cmd_work_precision(argc, argv);
    }
    BenchOptions o;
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
            std::string s = value();
            if (std::sscanf(s.c_str(), "%dx%d", &o.width, &o.height) != 2 || o.width < 8 || o.height < 8)
                fail("--size must be WxH");
        } else if (a == "--no-vtk") {
            o.vtk = false;
        } else {
            fail("unknown bench option " + a +
                 " (--quick, --out DIR, --frames N, --size WxH, --no-vtk)");
        }
    }
    if (o.quick) {
        // CI: every code path, small and fast; figures from it are not benchmark results.
        o.width = o.height = 96;
        o.frames = std::min(o.frames, 3);
        o.cube_size = 32;
        o.gaps = {-0.5, 0.0, 2.0};
        o.ks = {10, 40};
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
