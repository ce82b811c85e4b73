// mvr: the command line.
//   mvr render [SCENE] -o out.png [--size WxH] [...]   render a scene (default: the phantom)
//   mvr plan [SCENE]                                     what is kept, left out, and memory
//   mvr info FILE|phantom                                geometry, range, labels of an image
//   mvr phantom -o PATH [--size N]                       write the phantom in any format
// Errors go to stderr with a non-zero exit code.
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <map>
#include <string>
#include <vector>

#include "loaders/dicom/dicom.h"
#include "loaders/image_io.h"
#include "loaders/labels/labels.h"
#include "loaders/phantom/phantom.h"
#include "plugin/base/error.h"
#include "plugin/vtk/gl/gl_renderer.h"
#include "ui/cli/args.h"
#include "ui/cli/progress.h"
#include "ui/cli/render_gl.h"
#include "ui/scene/png.h"
#include "ui/scene/scene.h"

namespace fs = std::filesystem;
using namespace mvr;

namespace mvr {
int cmd_bench(int argc, char** argv);  // bench_cmd.cpp
int cmd_check(int argc, char** argv);  // check_cmd.cpp
}

namespace {

const char* kUsage =
    "usage:\n"
    "  mvr render [SCENE] -o OUT.png [--size WxH] [--overlap sequential|weighted|extinction]\n"
    "             [--view anterior|posterior|left|right|superior|inferior]\n"
    "             [--sample-distance MM] [--subspace K] [--sample-array] [--threads N] [--reference]\n"
    "             [--stats] [--backend cpu|gl|auto]\n"
    "             [--integrator exponential|preintegrated|trapezoid|adaptive] [--tolerance E]\n"
    "  mvr render --ct CT [--labels LABELS] [--label-names FILE|totalsegmentator] -o OUT.png\n"
    "             [--view V] [--save-scene SCENE.json] [--force] [any option above]\n"
    "                  no config: the labels grouped into muscle, bone, organs, ... by\n"
    "                  data/label_groups.tsv; --save-scene writes the config that reproduces it\n"
    "  mvr plan [SCENE | --ct CT --labels LABELS ...] [--size WxH] [--backend cpu|gl|auto]\n"
    "  mvr info FILE | phantom [--size N]\n"
    "  mvr phantom -o PATH [--size N] [--no-noise] [--force] [--masks]\n"
    "                  --masks: also PATH's name + _segmentations/, one NIfTI mask per label\n"
    "                  named by class (TotalSegmentator's folder layout)\n"
    "  mvr bench [--quick] [--out DIR] [--frames N] [--size WxH] [--no-vtk]\n"
    "            [--backends B,..] [--cubes N,..] [--gaps G,..] [--ks K,..|none] [--sample-array]\n"
    "  mvr bench --error-vs-time SCENE [--out DIR] [--size WxH]\n"
    "  mvr bench --work-precision [--quick] [--out DIR] [--figures DIR] [--size WxH]\n"
    "            [--scene NAME] [--configs DIR] [--no-convergence]\n"
    "  mvr check [--quick] [--case NAME] [--gl] [--no-convergence]\n"
    "                  the stability suite (stiff and extreme cases) and the convergence orders\n"
    "SCENE is a JSON scene config (see sample_configs/) or \"default\" (the embedded pelvis\n"
    "phantom, also what you get without SCENE). PATH's extension picks the format: .nii,\n"
    ".nii.gz, .nrrd, .nhdr, .mha, .mhd, .vti, .seg.nrrd (labels), or a folder for PNG slices.\n";

// The usage lines of one command ("mvr CMD ..." and the indented lines that follow), and
// the closing paragraph; "" for an unknown command.
std::string command_usage(const std::string& cmd) {
    std::string out, line, tail;
    bool mine = false, in_tail = false;
    for (const char* p = kUsage; *p; ++p) {
        line += *p;
        if (*p != '\n') continue;
        if (line.rfind("  mvr ", 0) == 0) {
            mine = line.rfind("  mvr " + cmd + " ", 0) == 0 || line == "  mvr " + cmd + "\n";
        } else if (line.rfind("  ", 0) != 0 && line != "usage:\n") {
            in_tail = true;
            mine = false;
        }
        if (mine) out += line;
        if (in_tail) tail += line;
        line.clear();
    }
    return out.empty() ? "" : "usage:\n" + out + tail;
}

struct Args {
    std::string command;
    std::vector<std::string> positional;
    std::map<std::string, std::string> options;  // --key value
    std::vector<std::string> flags;

    bool flag(const std::string& f) const {
        return std::find(flags.begin(), flags.end(), f) != flags.end();
    }
    const std::string* opt(const std::string& k) const {
        auto it = options.find(k);
        return it == options.end() ? nullptr : &it->second;
    }
};

Args parse_args(int argc, char** argv) {
    static const std::vector<std::string> with_value = {
        "-o", "--size", "--overlap", "--sample-distance", "--subspace", "--threads", "--backend",
        "--integrator", "--tolerance", "--ct", "--labels", "--label-names", "--view",
        "--save-scene"};
    static const std::vector<std::string> flags = {"--reference", "--stats", "--force",
                                                   "--no-noise", "--sample-array", "--help", "-h", "--masks"};
    Args a;
    if (argc < 2) return a;
    a.command = argv[1];
    for (int i = 2; i < argc; ++i) {
        std::string s = argv[i];
        if (std::find(with_value.begin(), with_value.end(), s) != with_value.end()) {
            if (i + 1 >= argc) fail(s + " needs a value");
            a.options[s] = argv[++i];
        } else if (std::find(flags.begin(), flags.end(), s) != flags.end()) {
            a.flags.push_back(s);
        } else if (s.size() > 1 && s[0] == '-') {
            fail("unknown option " + s + "\n" + kUsage);
        } else {
            a.positional.push_back(s);
        }
    }
    return a;
}

int to_int(const std::string& s, const std::string& what) {
    char* end = nullptr;
    long v = std::strtol(s.c_str(), &end, 10);
    if (s.empty() || *end) fail(what + " must be an integer, got \"" + s + "\"");
    return static_cast<int>(v);
}

// The render options of the command line, merged over the scene config's settings; each
// value is checked by the settings' one rule (plugin/core/render_settings.h) and reported by
// its option.
void apply_render_options(const Args& a, SceneDesc& d) {
    RenderSettingsInput in;
    if (const auto* s = a.opt("--size")) {
        int w = 0, h = 0;
        cli::parse_size(*s, "--size", &w, &h);
        in.width = w;
        in.height = h;
    }
    if (const auto* o = a.opt("--overlap")) {
        OverlapMode m;
        if (!parse_overlap(*o, &m))
            fail("--overlap must be sequential, weighted or extinction, got \"" + *o + "\"");
        in.overlap = m;
    }
    if (const auto* s = a.opt("--sample-distance")) in.sample_distance = cli::to_double(*s, "--sample-distance");
    if (const auto* k = a.opt("--subspace")) in.subspace_length = to_int(*k, "--subspace");
    // The CPU backend's rays all through the paper's subspaces and sample array (no packets).
    if (a.flag("--sample-array")) in.sample_array = true;
    if (const auto* t = a.opt("--threads")) in.threads = to_int(*t, "--threads");
    if (const auto* i = a.opt("--integrator")) {
        Integrator v;
        if (!parse_integrator(*i, &v))
            fail("--integrator must be exponential, preintegrated, trapezoid or adaptive, got \"" + *i + "\"");
        in.integrator = v;
    }
    if (const auto* t = a.opt("--tolerance")) in.tolerance = cli::to_double(*t, "--tolerance");
    if (auto p = in.problem()) {
        static const std::map<std::string, std::string> option = {
            {"size", "--size"},        {"sample_distance", "--sample-distance"},
            {"subspace_length", "--subspace"}, {"threads", "--threads"},
            {"tolerance", "--tolerance"}};
        auto it = option.find(p->key);
        fail((it != option.end() ? it->second : p->key) + " " + p->message);
    }
    d.render.merge(in);
}

std::string scene_arg(const Args& a) {
    if (a.positional.size() > 1) fail("expected one SCENE, got " + std::to_string(a.positional.size()));
    return a.positional.empty() ? "default" : a.positional[0];
}

// SCENE, or --ct/--labels/--label-names (no config); --view for either.
SceneDesc scene_desc(const Args& a) {
    SceneDesc d;
    const std::string* ct = a.opt("--ct");
    if (ct) {
        if (!a.positional.empty()) fail("give a SCENE or --ct, not both");
        const std::string* l = a.opt("--labels");
        const std::string* n = a.opt("--label-names");
        d = scene_from_files(*ct, l ? *l : "", n ? *n : "");
    } else {
        for (const char* o : {"--labels", "--label-names"})
            if (a.opt(o)) fail(std::string(o) + " needs --ct (or put it in the scene config)");
        d = load_scene_desc(scene_arg(a));
    }
    if (const auto* v = a.opt("--view")) {
        if (!is_standard_view(*v))
            fail("--view must be anterior, posterior, left, right, superior or inferior, got \"" + *v + "\"");
        d.camera.view = *v;
        d.camera.explicit_pose = false;
    }
    return d;
}

// The "render" object of --save-scene: the render options given on the command line, as the
// config spells them.
std::string render_json_of(const Args& a) {
    std::string s;
    auto add = [&](const std::string& kv) { s += (s.empty() ? "" : ", ") + kv; };
    if (const auto* v = a.opt("--size")) {
        int w = 0, h = 0;
        cli::parse_size(*v, "--size", &w, &h);
        add("\"size\": [" + std::to_string(w) + ", " + std::to_string(h) + "]");
    }
    if (const auto* v = a.opt("--overlap")) add("\"overlap\": \"" + *v + "\"");
    if (const auto* v = a.opt("--sample-distance")) add("\"sample_distance\": " + *v);
    if (const auto* v = a.opt("--subspace")) add("\"subspace_length\": " + *v);
    if (a.flag("--sample-array")) add("\"sample_array\": true");
    if (const auto* v = a.opt("--integrator")) add("\"integrator\": \"" + *v + "\"");
    if (const auto* v = a.opt("--tolerance")) add("\"tolerance\": " + *v);
    if (const auto* v = a.opt("--backend")) add("\"backend\": \"" + *v + "\"");
    return s.empty() ? "" : "{" + s + "}";
}

// Writes `text` to `path` through a temporary file and a rename: all or nothing. An existing
// file is replaced only with --force.
void write_file_atomically(const std::string& path, const std::string& text, bool force) {
    if (fs::exists(path) && !force) fail(path + ": exists; not overwriting it (use --force)");
    std::string tmp = path + ".tmp";
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) fail(path + ": cannot write (" + std::strerror(errno) + ")");
    bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    ok = std::fclose(f) == 0 && ok;
    std::error_code ec;
    if (ok) fs::rename(tmp, path, ec);
    if (!ok || ec) {
        fs::remove(tmp, ec);
        fail(path + ": write failed");
    }
}

Scene load(const Args& a, ProgressBar& bar) {
    SceneDesc d = scene_desc(a);
    apply_render_options(a, d);
    Scene s = build_scene(d, [&](const std::string& st, double f) { bar.update(st, f); });
    bar.finish();
    return s;
}

// Where a backend asked for by name came from, for `backend: X (why)`.
std::string requested_by(const std::string* option) {
    return option ? "--backend " + *option : "the scene's render.backend";
}

int cmd_render(const Args& a) {
    const std::string* out = a.opt("-o");
    if (!out) fail("mvr render needs -o OUT.png");
    if (fs::exists(*out) && fs::path(*out).extension() != ".png")
        fail(*out + ": exists and is not a .png; not overwriting it");
    const std::string* save = a.opt("--save-scene");
    if (save && !a.opt("--ct")) fail("--save-scene writes the config of a --ct render (a SCENE is its own config)");
    if (save && a.flag("--reference"))
        fail("--save-scene: a config cannot ask for --reference; render without it, or drop --save-scene");
    // Checked before the (long) render; written after it succeeded.
    if (save && fs::exists(*save) && !a.flag("--force"))
        fail(*save + ": exists; not overwriting it (use --force)");
    ProgressBar bar(ProgressBar::stderr_is_terminal());
    Scene s = load(a, bar);
    if (s.plan.volumes.empty())
        std::fprintf(stderr, "mvr: warning: nothing to render (see `mvr plan`); writing an empty image\n");
    RenderStats stats;
    Image im;
    // --backend overrides the scene's render.backend; gl needs an X display (see render_gl.h).
    const std::string* be = a.opt("--backend");
    if (be && a.flag("--reference") && *be != "cpu") fail("--reference is computed on the CPU");
    std::string note, gl_stats, reason = "--reference is computed on the CPU";
    const std::string backend = a.flag("--reference")
                                    ? "cpu"
                                    : cli::choose_backend(be ? *be : s.desc.backend, &note, &reason);
    if (reason == "requested") reason = requested_by(be);
    if (!note.empty()) std::fprintf(stderr, "mvr: %s\n", note.c_str());
    std::string used = backend;
    if (backend == "gl" && !gl::supports_integrator(s.plan.settings.integrator)) {
        std::fprintf(stderr, "mvr: the GL backend has no %s integrator; rendering on the CPU\n",
                     integrator_name(s.plan.settings.integrator));
        used = "cpu";
        reason += std::string("; the GL backend has no ") +
                  integrator_name(s.plan.settings.integrator) + " integrator";
    }
    if (a.flag("--reference")) {
        im = render_reference(s.plan.volumes, s.camera, s.plan.settings);
    } else if (used == "gl") {
        im = cli::render_scene_gl(s, a.flag("--stats") ? &gl_stats : nullptr);
    } else {
        im = render_scene(s, &stats, [&](double f) { bar.update("render", f); });
    }
    bar.finish();
    size_t bad = count_non_finite(im);
    if (bad) fail("render produced " + std::to_string(bad) + " non-finite values (a bug)");
    write_png(im, s.desc.background.data(), *out);
    std::printf("wrote %s (%dx%d)\n", fs::absolute(*out).lexically_normal().c_str(), im.width,
                im.height);
    if (save) {
        write_file_atomically(*save, scene_files_json(s.desc, render_json_of(a)), a.flag("--force"));
        std::printf("wrote %s (renders the same with: mvr render %s -o OUT.png)\n",
                    fs::absolute(*save).lexically_normal().c_str(), save->c_str());
    }
    if (a.flag("--stats") && !a.flag("--reference")) {
        std::printf("backend: %s (%s)\n", used.c_str(), reason.c_str());
        std::printf("%s\n", used == "gl" ? gl_stats.c_str() : stats.str().c_str());
    }
    return 0;
}

int cmd_plan(const Args& a) {
    ProgressBar bar(ProgressBar::stderr_is_terminal());
    Scene s = load(a, bar);
    std::printf("scene: %s\n%s", s.desc.file.c_str(), s.plan.str().c_str());
    // The backend `mvr render` would take for this scene (its render.backend, or --backend).
    {
        const std::string* be = a.opt("--backend");
        const std::string requested = be ? *be : s.desc.backend;
        std::string note, reason, backend;
        try {
            backend = cli::choose_backend(requested, &note, &reason);
        } catch (const Error& e) {
            if (requested != "gl") throw;  // a bad name
            backend = "none";
            reason = e.what();
        }
        if (reason == "requested") reason = requested_by(be);
        std::printf("backend: %s (%s)\n", backend.c_str(), reason.c_str());
    }
    // Which path the rays take, counted on one frame of the CPU backend at the plan's settings.
    if (!s.plan.volumes.empty()) {
        RenderStats st;
        render_cpu(s.plan.volumes, s.camera, s.plan.settings, &st);
        std::printf("paths (one CPU frame at these settings, %s): %s\n", st.simd.c_str(), st.paths().c_str());
    }
    return 0;
}

void print_info(const Grid& g, const std::string& name, const std::vector<LabelInfo>& segments,
                const std::vector<std::string>& notes, const std::vector<LabelInfo>& names) {
    std::printf("file: %s\n", name.c_str());
    std::printf("dims: %d x %d x %d (%zu voxels), %s, %.1f MB\n", g.dims[0], g.dims[1], g.dims[2],
                g.voxel_count(), scalar_name(g.type), g.bytes() / 1e6);
    Vec3 sp = g.spacing(), o = g.origin();
    auto d = g.direction();
    std::printf("spacing: %.6g x %.6g x %.6g mm\n", sp.x, sp.y, sp.z);
    std::printf("origin (LPS): %.6g %.6g %.6g mm\n", o.x, o.y, o.z);
    std::printf("direction: [%.6g %.6g %.6g; %.6g %.6g %.6g; %.6g %.6g %.6g]\n", d[0], d[1], d[2],
                d[3], d[4], d[5], d[6], d[7], d[8]);
    std::printf("index_to_world (LPS mm): %s\n", g.index_to_world.str().c_str());
    if (g.rescale_slope != 1.0 || g.rescale_intercept != 0.0)
        std::printf("rescale: value = stored * %g + %g\n", g.rescale_slope, g.rescale_intercept);
    double lo, hi;
    size_t nans = 0;
    g.value_range(&lo, &hi, &nans);
    std::printf("scalar range: [%g, %g]%s\n", lo, hi,
                nans ? (" (" + std::to_string(nans) + " NaN voxels)").c_str() : "");
    for (const auto& n : notes) std::printf("note: %s\n", n.c_str());
    // Integer images with few distinct values are listed as label maps; rescaled values
    // (Enhanced CT, slope or intercept) are intensities, never labels.
    const bool rescaled = g.rescale_slope != 1.0 || g.rescale_intercept != 0.0;
    if (scalar_is_integer(g.type) && rescaled) {
        std::printf("labels: none (the values are rescaled intensities, not a label map)\n");
    } else if (scalar_is_integer(g.type)) {
        std::map<int64_t, size_t> hist;
        bool many = false;
        for (size_t v = 0; v < g.voxel_count() && !many; ++v) {
            ++hist[static_cast<int64_t>(g.stored(v))];
            many = hist.size() > 256;
        }
        if (!many) {
            std::map<int, const LabelInfo*> by_value;
            for (const auto& s : segments) by_value[s.value] = &s;
            for (const auto& s : names) by_value[s.value] = &s;
            std::printf("labels (%zu values):\n", hist.size());
            for (const auto& kv : hist) {
                auto it = by_value.find(static_cast<int>(kv.first));
                std::string group;  // what "tissues": "auto" would do with it
                if (kv.first != 0 && it != by_value.end()) group = "  -> " + group_label(*it->second).group;
                std::printf("  %6lld %12zu voxels  %s%s\n", static_cast<long long>(kv.first), kv.second,
                            it != by_value.end() ? it->second->name.c_str() : "", group.c_str());
            }
        } else {
            std::printf("labels: more than 256 distinct values; not a label map\n");
        }
    }
    if (!segments.empty()) {
        std::printf("segments (%zu):\n", segments.size());
        for (const auto& s : segments)
            std::printf("  %3d %-30s colour %.3f %.3f %.3f%s\n", s.value, s.name.c_str(), s.color[0],
                        s.color[1], s.color[2],
                        s.code.empty() ? "" : ("  code " + s.code + " (" + s.code_meaning + ")").c_str());
    }
}

int cmd_info(const Args& a) {
    if (a.positional.size() != 1) fail("mvr info needs one FILE (or \"phantom\")");
    const std::string& f = a.positional[0];
    if (f == "phantom") {
        PhantomOptions po;
        if (const auto* s = a.opt("--size")) po.size = to_int(*s, "--size");
        Phantom p = make_pelvis_phantom(po);
        print_info(p.ct, "phantom CT (size " + std::to_string(po.size) + ")", {}, {}, {});
        std::printf("\n");
        print_info(p.labels, "phantom labels", {}, {}, p.labels_info);
        return 0;
    }
    // DICOM: the series (or SEG segments) found and what could not be read, then the load.
    // A file that cannot even be scanned ("DICOM: <why>") is reported once, by the load below.
    if (format_from_path(f) == ImageFormat::Dicom) {
        std::string d = dicom::describe(f);
        if (d.rfind("DICOM: ", 0) != 0) std::printf("%s\n", d.c_str());
    }
    ProgressBar bar(ProgressBar::stderr_is_terminal());
    LoadOptions lo;
    lo.progress = [&](double x) { bar.update("load", x); };
    LoadedImage img = load_image(f, lo);
    bar.finish();
    print_info(img.grid, f, img.segments, img.notes, {});
    return 0;
}

// Splits "dir/name.nii.gz" into "dir/name" and ".nii.gz" (known image extensions only).
std::pair<std::string, std::string> split_extension(const std::string& path) {
    for (const char* ext : {".seg.nrrd", ".nii.gz", ".nii", ".nrrd", ".nhdr", ".mha", ".mhd", ".vti"}) {
        std::string e = ext;
        if (path.size() > e.size() && path.compare(path.size() - e.size(), e.size(), e) == 0)
            return {path.substr(0, path.size() - e.size()), e};
    }
    return {path, ""};
}

void write_label_descriptions(const std::vector<LabelInfo>& labels, const std::string& path,
                              bool force) {
    // Label 0 is the Clear Label, once (the phantom's table has a "background" 0 too).
    std::string text = itksnap_label_text(labels);
    if (fs::exists(path) && !force) {
        // The same labels written again (another format of the phantom): nothing is lost.
        FILE* f = std::fopen(path.c_str(), "rb");
        std::string old;
        if (f) {
            char buf[4096];
            size_t n;
            while ((n = std::fread(buf, 1, sizeof buf, f)) > 0) old.append(buf, n);
            std::fclose(f);
        }
        if (old == text) return;
        fail(path + ": exists; not overwriting it (use --force)");
    }
    FILE* f = std::fopen(path.c_str(), "w");
    if (!f) fail(path + ": cannot write");
    std::fputs(text.c_str(), f);
    if (std::fclose(f) != 0) fail(path + ": write failed");
}

int cmd_phantom(const Args& a) {
    const std::string* out = a.opt("-o");
    if (!out) fail("mvr phantom needs -o PATH");
    PhantomOptions po;
    if (const auto* s = a.opt("--size")) po.size = to_int(*s, "--size");
    if (po.size < 32 || po.size > 512) fail("--size must be 32..512");
    po.noise = !a.flag("--no-noise");
    bool force = a.flag("--force");
    auto [base, ext] = split_extension(*out);
    std::string ct_path, lab_path, desc_path;
    SaveOptions ct_opt, lab_opt;
    if (ext.empty()) {
        // A folder of PNG slices: ct/ and labels/ inside it. PNG holds unsigned values, so the
        // CT is stored as HU + 1024; read it back with "rescale_intercept": -1024.
        ct_path = (fs::path(*out) / "ct").string();
        lab_path = (fs::path(*out) / "labels").string();
        desc_path = (fs::path(*out) / "labels.txt").string();
        ct_opt.stack_offset = 1024;
        fs::create_directories(*out);
    } else if (ext == ".seg.nrrd") {
        // A segmentation file: the CT goes next to it as .nrrd.
        ct_path = base + ".nrrd";
        lab_path = *out;
        desc_path = base + "_labels.txt";
    } else {
        ct_path = *out;
        lab_path = base + "_labels" + ext;
        desc_path = base + "_labels.txt";
    }
    // The folder of -o is made when missing (mvr phantom -o /tmp/new/ct.nii.gz).
    if (fs::path(ct_path).has_parent_path()) fs::create_directories(fs::path(ct_path).parent_path());
    Phantom p = make_pelvis_phantom(po);
    if (ext == ".seg.nrrd") lab_opt.segments = p.labels_info;
    save_image(p.ct, ct_path, ct_opt, force);
    save_image(p.labels, lab_path, lab_opt, force);
    write_label_descriptions(p.labels_info, desc_path, force);
    std::printf("wrote %s\nwrote %s\nwrote %s\n", ct_path.c_str(), lab_path.c_str(), desc_path.c_str());
    if (a.flag("--masks")) {
        // TotalSegmentator's default output: a folder with one 0/1 mask per class.
        std::string dir = (ext.empty() ? (fs::path(*out) / "segmentations").string() : base + "_segmentations");
        fs::create_directories(dir);
        for (const auto& l : p.labels_info) {
            if (l.value == 0) continue;
            Grid m = p.labels;
            m.allocate();
            for (size_t v = 0; v < m.voxel_count(); ++v) m.set_stored(v, p.labels.stored(v) == l.value ? 1 : 0);
            save_image(m, dir + "/" + l.name + ".nii.gz", {}, force);
        }
        std::printf("wrote %s/ (%zu masks)\n", dir.c_str(), p.labels_info.size() - 1);
    }
    if (ext.empty())
        std::printf("(PNG slices store HU + 1024: read them with \"rescale_intercept\": -1024)\n");
    return 0;
}

}  // namespace

int main(int argc, char** argv) {
    try {
        // --help / -h after any command: that command's usage.
        if (argc >= 3)
            for (int i = 2; i < argc; ++i)
                if (std::string(argv[i]) == "--help" || std::string(argv[i]) == "-h") {
                    std::string u = command_usage(argv[1]);
                    if (u.empty()) break;  // unknown command: reported below
                    std::fputs(u.c_str(), stdout);
                    return 0;
                }
        if (argc >= 2 && std::string(argv[1]) == "bench") return cmd_bench(argc, argv);
        if (argc >= 2 && std::string(argv[1]) == "check") return cmd_check(argc, argv);
        Args a = parse_args(argc, argv);
        if (a.command.empty() || a.command == "help" || a.command == "--help" ||
            a.command == "-h") {
            std::fputs(kUsage, a.command.empty() ? stderr : stdout);
            return a.command.empty() ? 2 : 0;
        }
        if (a.command == "render") return cmd_render(a);
        if (a.command == "plan") return cmd_plan(a);
        if (a.command == "info") return cmd_info(a);
        if (a.command == "phantom") return cmd_phantom(a);
        std::fprintf(stderr, "mvr: unknown command \"%s\"\n%s", a.command.c_str(), kUsage);
        return 2;
    } catch (const Error& e) {
        std::fprintf(stderr, "\nmvr: error: %s\n", e.what());
        return 1;
    } catch (const std::exception& e) {
        std::fprintf(stderr, "\nmvr: internal error: %s\n", e.what());
        return 3;
    }
}
