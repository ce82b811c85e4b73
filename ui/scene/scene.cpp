#include "ui/scene/scene.h"

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <map>
#include <set>

#include "loaders/labels/labels.h"
#include "loaders/tissue_split.h"
#include "plugin/base/error.h"
#include "plugin/base/json.h"
#include "transfer_functions/presets.h"
#include "transfer_functions/tf_io.h"
#include "ui/scene/atlas.h"
#include "ui/scene/builders.h"
#include "ui/scene/embedded.h"  // generated: kDefaultSceneJson, kBuiltinTfs

namespace fs = std::filesystem;

namespace mvr {

Mat4 TransformDesc::to_matrix(Vec3 volume_center) const {
    if (has_matrix) return matrix;
    Vec3 c = has_center ? center : volume_center;
    Mat4 rs = Mat4::rotate(rotate_degrees, rotate_axis) * Mat4::scale(scale);
    return Mat4::translate(translate) * Mat4::translate(c) * rs * Mat4::translate(-c);
}

namespace {

using json::ObjectReader;
using json::Value;

std::string resolve(const std::string& dir, const std::string& p) {
    if (p.empty() || fs::path(p).is_absolute()) return p;
    return (fs::path(dir) / p).lexically_normal().string();
}

std::string require_existing(const ObjectReader& r, const Value& at, const std::string& dir,
                             const std::string& rel, const std::string& what) {
    std::string p = resolve(dir, rel);
    // Patterns (image stacks) are checked by the loader; "DIR#series=UID" picks a DICOM series.
    bool pattern = p.find('%') != std::string::npos || p.find('*') != std::string::npos;
    std::string file = p.substr(0, p.find("#series="));
    if (!pattern && !fs::exists(file)) r.error(at, what + " not found: " + file);
    return p;
}

Vec3 vec3(ObjectReader& r, const std::string& key, Vec3 fallback) {
    auto v = r.numbers(key, 3, {fallback.x, fallback.y, fallback.z});
    return {v[0], v[1], v[2]};
}

// "mvr-muscle", "mvr-bone", ... (sample_configs/transfer_functions/, compiled in) or one of
// the published presets of transfer_functions/presets.h.
TransferFunction named_tf(const std::string& name, const std::string& file, int line) {
    for (const auto& b : kBuiltinTfs)
        if (name == b.name) return transfer_function_from_json(json::parse(b.json, b.name), b.name);
    try {
        return preset(name);
    } catch (const Error& e) {
        std::string mine;
        for (const auto& b : kBuiltinTfs) mine += std::string(", ") + b.name;
        fail_at(file, line, std::string(e.what()) + "; mvr's own" + mine);
    }
}

TransferFunction parse_tf(const Value& v, const std::string& file, const std::string& dir,
                          std::string* source) {
    if (v.is_object()) {
        *source = "inline";
        return transfer_function_from_json(v, file);
    }
    const std::string& s = json::as_string(v, file, "\"transfer_function\"");
    if (s.rfind("preset:", 0) == 0) {
        *source = s;
        return named_tf(s.substr(7), file, v.line);
    }
    std::string p = resolve(dir, s);
    if (!fs::exists(p))
        fail_at(file, v.line,
                "transfer function file not found: " + p + " (use \"preset:NAME\" for a preset)");
    *source = p;
    return load_transfer_function(p);
}

TransformDesc parse_transform(const Value& v, const std::string& file) {
    ObjectReader r(v, file, "\"transform\"");
    TransformDesc t;
    if (const Value* m = r.get("matrix")) {
        auto n = json::as_numbers(*m, file, "\"matrix\"", 16);
        t.has_matrix = true;
        t.matrix = Mat4::from_row_major(n.data());
        bool ok = true;
        inverse(t.matrix, &ok);
        if (!ok) r.error(*m, "\"matrix\" is singular");
        if (!t.matrix.is_affine()) r.error(*m, "\"matrix\" must be affine (last row 0 0 0 1)");
        for (const char* k : {"translate", "rotate", "scale", "center"})
            if (r.has(k)) r.error(*m, std::string("\"matrix\" cannot be combined with \"") + k + "\"");
    }
    t.translate = vec3(r, "translate", {0, 0, 0});
    if (const Value* s = r.get("scale")) {
        if (s->is_number()) {
            t.scale = {s->number, s->number, s->number};
        } else {
            auto n = json::as_numbers(*s, file, "\"scale\"", 3);
            t.scale = {n[0], n[1], n[2]};
        }
        if (!(t.scale.x > 0 && t.scale.y > 0 && t.scale.z > 0))
            r.error(*s, "\"scale\" factors must be positive");
    }
    if (const Value* rot = r.get("rotate")) {
        ObjectReader rr(*rot, file, "\"rotate\"");
        t.rotate_degrees = rr.number_required("degrees");
        t.rotate_axis = vec3(rr, "axis", {0, 0, 1});
        if (length(t.rotate_axis) == 0) rr.error(*rot, "\"axis\" must not be zero");
        rr.finish();
    }
    if (r.has("center")) {
        t.has_center = true;
        t.center = vec3(r, "center", {0, 0, 0});
    }
    r.finish();
    return t;
}

void parse_data(const Value& v, const std::string& file, const std::string& dir, DataDesc& d) {
    ObjectReader r(v, file, "\"data\"");
    if (const Value* c = r.get("cubes")) {
        d.kind = DataDesc::Kind::Cubes;
        ObjectReader cr(*c, file, "\"cubes\"");
        d.cubes.count = cr.integer("count", 2);
        d.cubes.size = cr.integer("size", 100);
        d.cubes.gap = cr.number("gap", 0.0);
        if (const Value* cols = cr.get("colors")) {
            if (!cols->is_array()) cr.error(*cols, "\"colors\" must be an array of [r, g, b]");
            for (const auto& e : cols->array) {
                auto n = json::as_numbers(e, file, "colour", 3);
                d.cubes.colors.push_back({n[0], n[1], n[2]});
            }
        }
        if (d.cubes.count < 1 || d.cubes.count > 1000)
            cr.error(*c, "\"count\" must be 1..1000");
        if (d.cubes.size < 2 || d.cubes.size > 1024) cr.error(*c, "\"size\" must be 2..1024");
        if (!(d.cubes.gap > -1.0)) cr.error(*c, "\"gap\" must be greater than -1 (cube sizes)");
        cr.finish();
        for (const char* k : {"ct", "labels", "phantom"})
            if (r.has(k)) r.error(*c, std::string("\"cubes\" cannot be combined with \"") + k + "\"");
    }
    std::string ct = r.string("ct", d.kind == DataDesc::Kind::Cubes ? "" : "phantom");
    if (const Value* p = r.get("phantom")) {
        if (ct != "phantom") r.error(*p, "\"phantom\" options need \"ct\": \"phantom\"");
        ObjectReader pr(*p, file, "\"phantom\"");
        d.phantom.size = pr.integer("size", d.phantom.size);
        d.phantom.noise = pr.boolean("noise", d.phantom.noise);
        d.phantom.seed = static_cast<unsigned>(pr.integer("seed", static_cast<int>(d.phantom.seed)));
        if (d.phantom.size < 32 || d.phantom.size > 512)
            pr.error(*p, "phantom \"size\" must be 32..512");
        pr.finish();
    }
    if (const Value* a = r.get("atlas")) {
        ObjectReader ar(*a, file, "\"atlas\"");
        d.atlas_parcels = ar.integer("parcels", 1);
        if (d.atlas_parcels < 1 || d.atlas_parcels > 64) ar.error(*a, "\"parcels\" must be 1..64");
        ar.finish();
    }
    if (const Value* s = r.get("stack")) {
        ObjectReader sr(*s, file, "\"stack\"");
        d.stack.spacing = vec3(sr, "spacing", d.stack.spacing);
        d.stack.origin = vec3(sr, "origin", d.stack.origin);
        d.stack.rescale_slope = sr.number("rescale_slope", 1.0);
        d.stack.rescale_intercept = sr.number("rescale_intercept", 0.0);
        if (!(d.stack.spacing.x > 0 && d.stack.spacing.y > 0 && d.stack.spacing.z > 0))
            sr.error(*s, "stack \"spacing\" must be positive");
        sr.finish();
    }
    if (d.kind != DataDesc::Kind::Cubes) {
        if (ct == "phantom") {
            d.kind = DataDesc::Kind::Phantom;
        } else {
            d.kind = DataDesc::Kind::Files;
            d.ct = require_existing(r, *v.find("ct"), dir, ct, "CT");
        }
        if (const Value* l = r.get("labels")) {
            if (d.kind == DataDesc::Kind::Phantom)
                r.error(*l, "the phantom brings its own labels; remove \"labels\"");
            d.labels = require_existing(r, *l, dir, json::as_string(*l, file, "\"labels\""),
                                        "label map");
        }
        if (const Value* n = r.get("label_names")) {
            const std::string& name = json::as_string(*n, file, "\"label_names\"");
            d.label_names = is_builtin_label_names(name)
                                ? name
                                : require_existing(r, *n, dir, name, "label description file");
        }
    }
    r.finish();
}

void parse_camera(const Value& v, const std::string& file, CameraDesc& c) {
    ObjectReader r(v, file, "\"camera\"");
    c.view = r.string("view", c.view);
    static const std::set<std::string> views = {"anterior", "posterior", "left",
                                                "right",    "superior",  "inferior"};
    if (!views.count(c.view))
        r.error(*v.find("view"), "unknown view \"" + c.view +
                                     "\" (anterior, posterior, left, right, superior, inferior)");
    c.azimuth = r.number("azimuth", 0);
    c.elevation = r.number("elevation", 0);
    c.roll = r.number("roll", 0);
    c.zoom = r.number("zoom", 1);
    if (!(c.zoom > 0)) r.error(v, "\"zoom\" must be positive");
    c.view_angle = r.number("view_angle", 30);
    if (!(c.view_angle > 0 && c.view_angle < 180)) r.error(v, "\"view_angle\" must be in (0, 180)");
    c.parallel = r.boolean("parallel", false);
    if (r.has("position") || r.has("focal_point")) {
        c.explicit_pose = true;
        c.position = vec3(r, "position", {0, 0, 0});
        c.focal_point = vec3(r, "focal_point", {0, 0, 0});
        c.view_up = vec3(r, "view_up", {0, 0, 1});
        if (length(c.position - c.focal_point) == 0)
            r.error(v, "camera \"position\" and \"focal_point\" must differ");
    } else if (r.has("view_up")) {
        c.view_up = vec3(r, "view_up", {0, 0, 1});
    }
    r.finish();
}

void parse_render(const Value& v, const std::string& file, SceneDesc& s) {
    ObjectReader r(v, file, "\"render\"");
    RenderSettingsInput& in = s.render;
    if (const Value* size = r.get("size")) {
        auto n = json::as_numbers(*size, file, "\"size\"", 2);
        for (double d : n)
            if (d != std::floor(d) || !(std::fabs(d) < 1e9))
                r.error(*size, "\"size\" must be two integers in 1.." +
                                   std::to_string(SettingLimits::kMaxImageSize));
        in.width = static_cast<int>(n[0]);
        in.height = static_cast<int>(n[1]);
    }
    auto number = [&](const char* key, std::optional<double>& out) {
        if (r.has(key)) out = r.number(key, 0);
    };
    auto integer = [&](const char* key, std::optional<int>& out) {
        if (r.has(key)) out = r.integer(key, 0);
    };
    number("sample_distance", in.sample_distance);
    integer("subspace_length", in.subspace_length);
    if (r.has("sample_array")) in.sample_array = r.boolean("sample_array", false);
    if (const Value* o = r.get("overlap")) {
        OverlapMode m;
        if (!parse_overlap(json::as_string(*o, file, "\"overlap\""), &m))
            r.error(*o, "unknown overlap mode \"" + o->string +
                            "\" (sequential, weighted, extinction)");
        in.overlap = m;
    }
    number("termination", in.termination);
    if (const Value* iv = r.get("integrator")) {
        Integrator i;
        if (!parse_integrator(json::as_string(*iv, file, "\"integrator\""), &i))
            r.error(*iv, "unknown integrator \"" + iv->string +
                             "\" (exponential, preintegrated, trapezoid, adaptive)");
        in.integrator = i;
    }
    number("tolerance", in.tolerance);
    integer("preintegration_size", in.preintegration_size);
    integer("threads", in.threads);
    integer("lut_size", in.lut_size);
    // The one rule of every setting (plugin/core/render_settings.h), reported at its value.
    if (auto p = in.problem()) {
        const Value* at = v.find(p->key);
        r.error(at ? *at : v, "\"" + p->key + "\" " + p->message);
    }
    auto bg = r.numbers("background", 3, {0, 0, 0});
    for (int i = 0; i < 3; ++i) {
        if (!(bg[i] >= 0 && bg[i] <= 1)) r.error(*v.find("background"), "\"background\" components must be in [0, 1]");
        s.background[i] = static_cast<float>(bg[i]);
    }
    s.backend = r.string("backend", "cpu");
    if (s.backend != "cpu" && s.backend != "gl" && s.backend != "auto")
        r.error(*v.find("backend"), "unknown backend \"" + s.backend + "\" (cpu, gl, auto)");
    r.finish();
}

TissueDesc parse_tissue(const Value& v, const std::string& file, const std::string& dir) {
    ObjectReader r(v, file, "tissue");
    TissueDesc t;
    t.line = v.line;
    t.name = r.string_required("name");
    if (t.name.empty()) r.error(v, "tissue \"name\" must not be empty");
    if (const Value* l = r.get("labels")) {
        if (!l->is_array()) r.error(*l, "\"labels\" must be an array of label values or names");
        for (const auto& e : l->array) {
            if (e.is_string())
                t.label_names.push_back(e.string);
            else
                t.labels.push_back(json::as_integer(e, file, "label value"));
        }
        if (l->array.empty()) r.error(*l, "\"labels\" is empty");
    }
    if (const Value* tf = r.get("transfer_function")) {
        t.tf = parse_tf(*tf, file, dir, &t.tf_source);
    } else {
        r.error(v, "tissue \"" + t.name + "\" needs a \"transfer_function\" (e.g. \"preset:ct-bone\")");
    }
    if (const Value* tr = r.get("transform")) t.transform = parse_transform(*tr, file);
    t.visible = r.boolean("visible", true);
    t.preintegrated = r.boolean("preintegrated", false);
    std::string interp = r.string("interpolation", "linear");
    if (interp == "linear")
        t.interpolation = Interpolation::Linear;
    else if (interp == "nearest")
        t.interpolation = Interpolation::Nearest;
    else
        r.error(*v.find("interpolation"), "unknown interpolation \"" + interp + "\" (linear, nearest)");
    r.finish();
    return t;
}

std::vector<TissueDesc> default_phantom_tissues() {
    std::vector<TissueDesc> out;
    const std::map<std::string, std::string> presets = {
        {"muscle", "mvr-muscle"}, {"bone", "mvr-bone"}, {"organs", "mvr-organs"}};
    for (const auto& g : phantom_label_groups()) {
        TissueDesc t;
        t.name = g.name;
        t.labels = g.labels;
        auto it = presets.find(g.name);
        t.tf_source = "preset:" + (it != presets.end() ? it->second : std::string("ct-soft-tissue"));
        t.tf = named_tf(t.tf_source.substr(7), "<default tissues>", 0);
        out.push_back(t);
    }
    return out;
}

}  // namespace

namespace {

SceneDesc parse_scene_value(const Value& root, const std::string& path, const std::string& dir) {
    SceneDesc s;
    s.file = path;
    ObjectReader r(root, path, "the scene");
    r.string("description", "");
    if (const Value* d = r.get("data"))
        parse_data(*d, path, dir, s.data);
    else
        r.error(root, "the scene needs \"data\" (e.g. {\"ct\": \"phantom\"})");
    const Value* t = r.get("tissues");
    if (t && (t->is_string() || t->is_object())) {
        // Automatic tissues: "auto" or {"auto": true, "move": {"LABEL": "GROUP", ...}}.
        s.tissues_line = t->line;
        if (t->is_string() && t->string != "auto")
            r.error(*t, "\"tissues\" must be an array of tissues or \"auto\", got \"" + t->string + "\"");
        if (t->is_object()) {
            ObjectReader tr(*t, path, "\"tissues\"");
            if (!tr.boolean("auto", false))
                tr.error(*t, "\"tissues\" as an object needs \"auto\": true (or give an array)");
            if (const Value* mv = tr.get("move")) {
                if (!mv->is_object()) tr.error(*mv, "\"move\" must be an object {\"LABEL\": \"GROUP\"}");
                std::set<std::string> groups;
                for (const auto& g : label_groups()) groups.insert(g.name);
                for (const auto& kv : mv->object) {
                    const std::string& g = json::as_string(kv.second, path, "a group name");
                    if (!groups.count(g)) {
                        std::string list;
                        for (const auto& x : label_groups()) list += (list.empty() ? "" : ", ") + x.name;
                        fail_at(path, kv.second.line, "unknown group \"" + g + "\" (" + list + ")");
                    }
                    s.auto_moves[kv.first] = g;
                }
            }
            tr.finish();
        }
        if (s.data.kind == DataDesc::Kind::Cubes)
            r.error(*t, "a \"cubes\" scene takes no \"tissues\" (its volumes are the cubes)");
        s.tissues_auto = true;
        t = nullptr;
    }
    if (t) {
        if (!t->is_array()) r.error(*t, "\"tissues\" must be an array or \"auto\"");
        if (s.data.kind == DataDesc::Kind::Cubes)
            r.error(*t, "a \"cubes\" scene takes no \"tissues\" (its volumes are the cubes)");
        s.tissues_given = true;
        std::set<std::string> names;
        for (const auto& e : t->array) {
            s.tissues.push_back(parse_tissue(e, path, dir));
            if (!names.insert(s.tissues.back().name).second)
                fail_at(path, e.line, "two tissues are called \"" + s.tissues.back().name + "\"");
        }
    }
    if (const Value* c = r.get("camera")) parse_camera(*c, path, s.camera);
    if (const Value* re = r.get("render")) parse_render(*re, path, s);
    r.finish();
    if (!s.tissues_given && !s.tissues_auto && s.data.kind == DataDesc::Kind::Phantom)
        s.tissues = default_phantom_tissues();
    // A label map and no tissues: grouped automatically (data/label_groups.tsv).
    if (!s.tissues_given && s.data.kind == DataDesc::Kind::Files && !s.data.labels.empty() &&
        s.data.atlas_parcels == 0)
        s.tissues_auto = true;
    if (s.tissues_auto && s.data.atlas_parcels > 0)
        fail_at(path, s.tissues_line, "\"atlas\" makes one volume per label; it takes no \"tissues\"");
    if (s.tissues_auto && s.data.kind == DataDesc::Kind::Files && s.data.labels.empty())
        fail_at(path, s.tissues_line, "\"tissues\": \"auto\" needs a label map (\"labels\")");
    return s;
}

}  // namespace

SceneDesc parse_scene(const std::string& path) {
    return parse_scene_value(json::parse_file(path), path, fs::path(path).parent_path().string());
}

SceneDesc default_scene() {
    // sample_configs/default.json, embedded at build time: the default is that file.
    return parse_scene_value(json::parse(kDefaultSceneJson, "<default>"), "<default>", ".");
}

SceneDesc load_scene_desc(const std::string& p) {
    if (p.empty() || p == "default") return default_scene();
    return parse_scene(p);
}

// ---------------------------------------------------------------------------------------------

namespace {

std::string mb(size_t bytes) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.1f MB", bytes / 1e6);
    return buf;
}

std::string label_list(const std::vector<int>& v) {
    std::vector<int> s = v;
    std::sort(s.begin(), s.end());
    std::string out;
    for (size_t i = 0; i < s.size();) {
        size_t j = i;
        while (j + 1 < s.size() && s[j + 1] == s[j] + 1) ++j;
        if (!out.empty()) out += ",";
        out += std::to_string(s[i]);
        if (j > i) out += "-" + std::to_string(s[j]);
        i = j + 1;
    }
    return out;
}

// Float label maps with integral values (common in NIfTI) become int32; others are refused.
Grid integer_labels(Grid g, const std::string& file, std::vector<std::string>& notes) {
    if (scalar_is_integer(g.type)) return g;
    Grid out = g;
    out.type = ScalarType::Int32;
    out.rescale_slope = 1;
    out.rescale_intercept = 0;
    out.allocate();
    for (size_t v = 0; v < g.voxel_count(); ++v) {
        double x = g.value(v);
        if (!(x == std::floor(x)) || std::fabs(x) > 2147483647.0)
            fail(file + ": label map holds a non-integer value (" + std::to_string(x) +
                 ") at voxel " + std::to_string(v) + "; labels must be integers");
        out.set_stored(v, x);
    }
    notes.push_back(file + ": " + scalar_name(g.type) + " label map converted to int32");
    return out;
}

// "segmentations.nii.gz" and other names TotalSegmentator gives its multi-label output.
bool looks_like_totalseg_file(const std::string& path) {
    std::string f = fs::path(path).filename().string();
    for (char& c : f) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return f == "segmentations.nii.gz" || f == "segmentations.nii" ||
           f.find("totalseg") != std::string::npos;
}

// The automatic tissues: one per group of data/label_groups.tsv that has labels in the map,
// in the table's order, with the group's preset; "skip" labels are not rendered. Which label
// went where, and why, goes to plan.grouping.
std::vector<TissueDesc> auto_tissues(const Grid& labels, const std::vector<LabelInfo>& names,
                                     const SceneDesc& desc, RenderPlan& plan) {
    std::vector<LabelAssignment> as;
    try {
        as = group_labels(label_values_present(labels), names, desc.auto_moves);
    } catch (const Error& e) {
        fail_at(desc.file, desc.tissues_line, e.what());
    }
    // An unnamed label in all eight corners of the grid is the background around the body
    // (k-means and other unnamed segmentations label it too): not rendered, unless moved.
    {
        std::set<int64_t> corner;
        bool first = true;
        for (int c = 0; c < 8; ++c) {
            size_t v = labels.index((c & 1) ? labels.dims[0] - 1 : 0, (c & 2) ? labels.dims[1] - 1 : 0,
                                    (c & 4) ? labels.dims[2] - 1 : 0);
            int64_t l = static_cast<int64_t>(labels.stored(v));
            if (first || corner.count(l)) corner = {l};
            else corner.clear();
            first = false;
            if (corner.empty()) break;
        }
        for (auto& a : as)
            if (a.name.empty() && corner.count(a.value) && !desc.auto_moves.count(std::to_string(a.value))) {
                a.group = "skip";
                a.why = "no name, and it fills all eight corners of the grid: background";
            }
    }
    std::vector<TissueDesc> out;
    size_t unnamed = 0;
    for (const auto& g : label_groups()) {
        std::vector<const LabelAssignment*> mine;
        for (const auto& a : as)
            if (a.group == g.name) mine.push_back(&a);
        if (mine.empty()) continue;
        for (const auto* a : mine) {
            std::string label = std::to_string(a->value) + (a->name.empty() ? "" : " " + a->name);
            plan.grouping.push_back(label + " -> " + g.name + ": " + a->why);
            unnamed += a->name.empty();
        }
        if (g.name == "skip") continue;
        TissueDesc t;
        t.name = g.name;
        t.line = desc.tissues_line;
        for (const auto* a : mine) t.labels.push_back(a->value);
        t.tf_source = "preset:" + g.preset;
        t.tf = named_tf(g.preset, label_groups_source(), 0);
        out.push_back(t);
    }
    if (unnamed)
        plan.notes.push_back(std::to_string(unnamed) +
                             " label(s) have no name, so they went to \"other\"; give the names "
                             "with \"label_names\" (a label description file)");
    return out;
}

}  // namespace

Camera scene_camera(const CameraDesc& c, const std::vector<RenderVolume>& volumes, double aspect) {
    Camera cam;
    if (c.explicit_pose) {
        cam.position = c.position;
        cam.focal_point = c.focal_point;
        cam.view_up = c.view_up;
        cam.view_angle = c.view_angle;
        cam.parallel = c.parallel;
        cam.parallel_scale = length(c.position - c.focal_point) * std::tan(c.view_angle * M_PI / 360);
        return cam;
    }
    Vec3 lo{-1, -1, -1}, hi{1, 1, 1};
    bool first = true;
    for (const auto& v : volumes) {
        Vec3 a, b;
        v.world_bounds(&a, &b);
        if (first) {
            lo = a, hi = b, first = false;
            continue;
        }
        for (int i = 0; i < 3; ++i) lo[i] = std::min(lo[i], a[i]), hi[i] = std::max(hi[i], b[i]);
    }
    // LPS: anterior is -y, so a camera in front of the patient looks along +y.
    Vec3 dir{0, 1, 0}, up{0, 0, 1};
    if (c.view == "posterior") dir = {0, -1, 0};
    if (c.view == "left") dir = {-1, 0, 0};   // camera on the patient's left (+x)
    if (c.view == "right") dir = {1, 0, 0};
    if (c.view == "superior") dir = {0, 0, -1}, up = {0, -1, 0};
    if (c.view == "inferior") dir = {0, 0, 1}, up = {0, -1, 0};
    if (length(cross(dir, c.view_up)) > 1e-9 && c.view_up.z != 1.0) up = c.view_up;
    // vtkCamera's Azimuth, then Elevation, then Roll (tests/vtk/camera_angles_test.cpp checks
    // against VTK): Azimuth(a) turns the position about the view up by +a, Elevation(e) about
    // the camera's left (-right) by +e, so a positive elevation raises the camera towards the
    // view up and it looks down. The direction of projection turns with the position: about up
    // by +a, about right by -e.
    dir = Mat4::rotate(c.azimuth, up).vector(dir);
    Vec3 right = normalize(cross(dir, up));
    dir = Mat4::rotate(-c.elevation, right).vector(dir);
    up = normalize(cross(right, dir));
    up = Mat4::rotate(c.roll, dir).vector(up);
    cam = fit_camera(lo, hi, dir, up, c.view_angle, c.zoom, aspect);
    cam.parallel = c.parallel;
    return cam;
}

Scene build_scene(const SceneDesc& desc, const LoadProgress& progress) {
    Scene scene;
    std::vector<RenderVolume> framing;  // what the automatic camera fits: every non-empty tissue
    scene.desc = desc;
    RenderPlan& plan = scene.plan;
    plan.settings = desc.render.resolve();  // the defaults, then what the config and CLI set
    plan.backend = desc.backend;
    auto report = [&](const std::string& stage, double f) {
        if (progress) progress(stage, f);
    };

    if (desc.data.kind == DataDesc::Kind::Cubes) {
        CubesScene cs = make_cubes(desc.data.cubes);
        scene.ct = cs.grid;
        plan.ct_bytes = cs.grid->bytes();
        plan.ct_description = "cubes: " + std::to_string(desc.data.cubes.count) + " of " +
                              std::to_string(desc.data.cubes.size) + "^3, gap " +
                              std::to_string(desc.data.cubes.gap) + " cube sizes (shared voxels)";
        for (const auto& v : cs.volumes) {
            PlanEntry e;
            e.name = v.name;
            e.kept = true;
            e.crop = v.crop;
            e.tf_source = "ramp 0..1";
            v.world_bounds(&e.world_lo, &e.world_hi);
            plan.entries.push_back(e);
            plan.volumes.push_back(v);
        }
    } else {
        Grid labels;
        bool have_labels = false;
        std::vector<LabelInfo> names;
        auto ct = std::make_shared<Grid>();
        if (desc.data.kind == DataDesc::Kind::Phantom) {
            report("phantom", 0);
            Phantom ph = make_pelvis_phantom(desc.data.phantom);
            report("phantom", 1);
            *ct = std::move(ph.ct);
            labels = std::move(ph.labels);
            names = ph.labels_info;
            have_labels = true;
            plan.ct_description = "phantom (pelvis and thighs), size " +
                                  std::to_string(desc.data.phantom.size);
        } else {
            LoadOptions lo;
            lo.stack = desc.data.stack;
            lo.progress = [&](double f) { report("CT", f); };
            LoadedImage img = load_image(desc.data.ct, lo);
            *ct = std::move(img.grid);
            for (const auto& n : img.notes) plan.notes.push_back(desc.data.ct + ": " + n);
            plan.ct_description = desc.data.ct;
            if (!desc.data.labels.empty()) {
                LoadOptions ll;
                ll.stack = desc.data.stack;
                ll.progress = [&](double f) { report("labels", f); };
                LoadedImage li = load_image(desc.data.labels, ll);
                for (const auto& n : li.notes) plan.notes.push_back(desc.data.labels + ": " + n);
                names = li.segments;
                labels = integer_labels(std::move(li.grid), desc.data.labels, plan.notes);
                if (!same_geometry(labels, *ct)) {
                    plan.notes.push_back(
                        desc.data.labels + ": label map grid differs from the CT grid (" +
                        std::to_string(labels.dims[0]) + "x" + std::to_string(labels.dims[1]) + "x" +
                        std::to_string(labels.dims[2]) + " vs " + std::to_string(ct->dims[0]) + "x" +
                        std::to_string(ct->dims[1]) + "x" + std::to_string(ct->dims[2]) +
                        "): resampled onto the CT grid, nearest neighbour through world space");
                    labels = resample_labels_nearest(labels, *ct);
                }
                have_labels = true;
            }
            if (!desc.data.label_names.empty()) {
                names = load_label_descriptions(desc.data.label_names);
            } else if (have_labels && names.empty() && looks_like_totalseg_file(desc.data.labels)) {
                names = totalseg_total_labels();
                plan.notes.push_back(desc.data.labels +
                                     ": no label names given; TotalSegmentator's output name, so "
                                     "its \"total\" class order is assumed (set \"label_names\" "
                                     "to say otherwise)");
            }
        }
        scene.ct = ct;
        plan.ct_bytes = ct->bytes();
        {
            char buf[200];
            Vec3 sp = ct->spacing();
            std::snprintf(buf, sizeof buf, " -- %dx%dx%d %s, spacing %.4g x %.4g x %.4g mm",
                          ct->dims[0], ct->dims[1], ct->dims[2], scalar_name(ct->type), sp.x, sp.y,
                          sp.z);
            plan.ct_description += buf;
        }

        // Resolve label names and decide which tissues need a mask.
        std::vector<TissueDesc> tissues = desc.tissues;
        if (desc.tissues_auto) {
            if (!have_labels) fail(desc.file + ": \"tissues\": \"auto\" needs a label map");
            tissues = auto_tissues(labels, names, desc, plan);
        }
        if (desc.data.atlas_parcels > 0) {
            if (!have_labels) fail(desc.file + ": \"atlas\" needs a label map");
            if (desc.tissues_given) fail(desc.file + ": \"atlas\" replaces \"tissues\"; give one or the other");
            tissues = atlas_tissues(labels, names, desc.data.kind == DataDesc::Kind::Phantom);
        }
        if (tissues.empty() && !desc.tissues_auto) {
            TissueDesc t;
            t.name = "ct";
            t.tf_source = "preset:ct-bone";
            t.tf = preset("ct-bone");
            tissues.push_back(t);
        }
        std::map<std::string, int> by_name;
        for (const auto& n : names) by_name[n.name] = n.value;
        std::vector<TissueLabels> requests;
        for (auto& t : tissues) {
            for (const auto& n : t.label_names) {
                auto it = by_name.find(n);
                if (it == by_name.end())
                    fail_at(desc.file, t.line,
                            "tissue \"" + t.name + "\": no label is called \"" + n + "\"" +
                                (names.empty() ? " (the scene has no label names)" : ""));
                t.labels.push_back(it->second);
            }
            if (!t.labels.empty() && !have_labels)
                fail_at(desc.file, t.line,
                        "tissue \"" + t.name + "\" lists labels, but the scene has no label map");
            if (t.labels.empty() && have_labels && (desc.tissues_given || desc.tissues_auto))
                fail_at(desc.file, t.line, "tissue \"" + t.name + "\" needs \"labels\"");
            if (!t.labels.empty()) requests.push_back({t.name, t.labels, t.visible});
        }
        SplitResult split;
        if (!requests.empty()) {
            report("tissues", 0);
            try {
                split = split_tissues(labels, requests);
            } catch (const Error& e) {
                fail(desc.file + ": " + e.what());
            }
            report("tissues", 1);
            plan.label_bytes = labels.bytes();
        }
        double ct_lo, ct_hi;
        ct->value_range(&ct_lo, &ct_hi);
        size_t ri = 0;
        framing.clear();
        for (const auto& t : tissues) {
            PlanEntry e;
            e.name = t.name;
            e.labels = t.labels;
            e.tf_source = t.tf_source;
            RenderVolume v;
            v.name = t.name;
            v.grid = ct;
            v.tf = t.tf;
            v.interpolation = t.interpolation;
            v.preintegrated = t.preintegrated;
            if (!t.labels.empty()) {
                const TissueSplit& s = split.tissues[ri++];
                e.label_voxels = s.voxels;
                e.absent_labels = s.absent_labels;
                e.crop = s.crop;
                v.crop = s.crop;
                v.mask = s.mask;
            } else {
                v.crop = IndexBox::whole(*ct);
                e.crop = v.crop;
                e.label_voxels = ct->voxel_count();
            }
            Vec3 centre{0, 0, 0};
            if (!v.crop.empty()) {
                centre = ct->index_to_world.point(
                    {(v.crop.lo[0] + v.crop.hi[0]) * 0.5, (v.crop.lo[1] + v.crop.hi[1]) * 0.5,
                     (v.crop.lo[2] + v.crop.hi[2]) * 0.5});
            }
            v.transform = t.transform.to_matrix(centre);
            // Every tissue with voxels frames the automatic camera, visible or not, so that
            // renders of subsets of one scene line up.
            if (!v.crop.empty() && (e.label_voxels > 0 || t.labels.empty())) framing.push_back(v);
            if (!t.visible) {
                e.reason = "invisible (\"visible\": false): no mask built, never sampled";
            } else if (e.label_voxels == 0) {
                e.reason = "empty: labels " + label_list(t.labels) +
                           " have no voxels in the label map; nothing to render";
            } else if (t.tf.max_opacity(ct_lo, ct_hi) <= 0) {
                char buf[160];
                std::snprintf(buf, sizeof buf,
                              "transparent: transfer function opacity is 0 over the CT range "
                              "[%g, %g]; never sampled",
                              ct_lo, ct_hi);
                e.reason = buf;
            } else {
                e.kept = true;
                e.mask_bytes = v.mask ? v.mask->size() : 0;
                plan.mask_bytes += e.mask_bytes;
                plan.volumes.push_back(v);
            }
            if (!v.crop.empty()) v.world_bounds(&e.world_lo, &e.world_hi);
            plan.entries.push_back(e);
        }
        if (!split.unassigned.empty()) {
            std::map<int, std::string> label_name;
            for (const auto& n : names) label_name[n.value] = n.name;
            std::string s = "labels in no tissue, not rendered:";
            for (int64_t l : split.unassigned) {
                s += " " + std::to_string(l);
                auto it = label_name.find(static_cast<int>(l));
                if (it != label_name.end()) s += " (" + it->second + ")";
                s += " " + std::to_string(split.histogram[l]) + " voxels;";
            }
            s.pop_back();
            plan.notes.push_back(s);
        }
        // The label map is not kept: masks hold what rendering needs.
        if (desc.data.atlas_parcels > 1) split_into_parcels(plan, desc.data.atlas_parcels);
    }
    if (!desc.render.sample_distance && scene.ct) {  // the scene's default step
        Vec3 sp = scene.ct->spacing();
        // Half a voxel: at one voxel, thin opaque layers (cortical bone) alias into moire.
        plan.settings.sample_distance = 0.5 * std::min({sp.x, sp.y, sp.z});
    }
    // What the core keeps for each volume (its tables as the kernel lays them out, the
    // bricks): the core says, the plan reports. (The tables built here are the ones the first
    // frame takes from the cache.)
    plan.table_bytes = volumes_memory(plan.volumes, plan.settings).total();
    for (size_t a = 0; a < plan.volumes.size(); ++a)
        for (size_t b = a + 1; b < plan.volumes.size(); ++b)
            if (volumes_overlap(plan.volumes[a], plan.volumes[b]))
                plan.overlaps.emplace_back(plan.volumes[a].name, plan.volumes[b].name);
    if (desc.data.kind == DataDesc::Kind::Cubes || desc.data.atlas_parcels > 1) framing = plan.volumes;
    scene.camera = scene_camera(desc.camera, framing,
                                static_cast<double>(plan.settings.width) / plan.settings.height);
    return scene;
}

Image render_scene(const Scene& scene, RenderStats* stats, const RenderProgress& progress) {
    return render_cpu(scene.plan.volumes, scene.camera, scene.plan.settings, stats, {}, progress);
}

std::string RenderPlan::str() const {
    std::string s;
    char buf[512];
    s += "data: " + ct_description + "\n";
    size_t kept = 0;
    for (const auto& e : entries) kept += e.kept;
    s += "kept (" + std::to_string(kept) + " of " + std::to_string(entries.size()) + " volumes):\n";
    for (const auto& e : entries) {
        if (!e.kept) continue;
        auto sz = e.crop.size();
        std::snprintf(buf, sizeof buf,
                      "  %-14s labels %-12s %10zu voxels  crop [%d..%d, %d..%d, %d..%d] = "
                      "%dx%dx%d  mask %s  tf %s\n",
                      e.name.c_str(), e.labels.empty() ? "-" : label_list(e.labels).c_str(),
                      e.label_voxels, e.crop.lo[0], e.crop.hi[0], e.crop.lo[1], e.crop.hi[1],
                      e.crop.lo[2], e.crop.hi[2], sz[0], sz[1], sz[2],
                      e.mask_bytes ? mb(e.mask_bytes).c_str() : "none", e.tf_source.c_str());
        s += buf;
        std::snprintf(buf, sizeof buf, "  %-14s world box [%.1f, %.1f] x [%.1f, %.1f] x [%.1f, %.1f] mm\n",
                      "", e.world_lo.x, e.world_hi.x, e.world_lo.y, e.world_hi.y, e.world_lo.z,
                      e.world_hi.z);
        s += buf;
        if (!e.absent_labels.empty())
            s += "  " + std::string(14, ' ') + " labels without voxels: " + label_list(e.absent_labels) + "\n";
    }
    size_t left = entries.size() - kept;
    s += "left out (" + std::to_string(left) + "):" + (left ? "\n" : " nothing\n");
    for (const auto& e : entries)
        if (!e.kept) s += "  " + e.name + ": " + e.reason + "\n";
    for (const auto& n : notes) s += "note: " + n + "\n";
    if (!grouping.empty()) {
        s += std::string("grouping (automatic tissues, ") + label_groups_source() + "; move a label with "
             "\"tissues\": {\"auto\": true, \"move\": {\"LABEL\": \"GROUP\"}}):\n";
        for (const auto& g : grouping) s += "  " + g + "\n";
    }
    if (overlaps.empty()) {
        s += "overlaps: none -- no two volume boxes intersect, so no sample ever needs the "
             "overlap combination\n";
    } else {
        s += "overlaps (" + std::to_string(overlaps.size()) + " pairs of boxes intersect; combined by \"" +
             std::string(overlap_name(settings.overlap)) + "\"):";
        const size_t shown = std::min<size_t>(overlaps.size(), 12);
        for (size_t i = 0; i < shown; ++i) s += " " + overlaps[i].first + "/" + overlaps[i].second;
        if (shown < overlaps.size()) s += " ... (" + std::to_string(overlaps.size() - shown) + " more)";
        s += "\n";
    }
    size_t resident = ct_bytes + mask_bytes + table_bytes;
    std::snprintf(buf, sizeof buf,
                  "memory: CT %s (shared by all volumes) + masks %s + tables and bricks %s = %s resident",
                  mb(ct_bytes).c_str(), mb(mask_bytes).c_str(), mb(table_bytes).c_str(),
                  mb(resident).c_str());
    s += buf;
    if (label_bytes) {
        std::snprintf(buf, sizeof buf,
                      "; label map %s read and released after the split; resident / (CT + "
                      "labels) = %.2f",
                      mb(label_bytes).c_str(), double(resident) / double(ct_bytes + label_bytes));
        s += buf;
    }
    s += "\n";
    std::snprintf(buf, sizeof buf,
                  "render: %dx%d, sample distance %.4g mm, K %d%s, overlap %s, termination %.3g, "
                  "backend %s\n",
                  settings.width, settings.height, settings.sample_distance,
                  settings.subspace_length, settings.sample_array ? " (sample array for every CPU ray)" : "",
                  overlap_name(settings.overlap), settings.termination, backend.c_str());
    s += buf;
    std::string pre;
    for (const auto& v : volumes)
        if (v.preintegrated || settings.integrator == Integrator::Preintegrated)
            pre += (pre.empty() ? "" : ", ") + v.name;
    if (settings.integrator == Integrator::Adaptive) {
        std::snprintf(buf, sizeof buf,
                      "integrator: adaptive, tolerance %.3g (steps from 1/256 of the sample distance or "
                      "voxel, whichever is smaller, to half a voxel, at most 4 sample distances)\n",
                      settings.tolerance);
        s += buf;
    } else {
        s += std::string("integrator: ") + integrator_name(settings.integrator == Integrator::Preintegrated
                                                                 ? Integrator::Exponential
                                                                 : settings.integrator);
        if (!pre.empty())
            s += "; pre-integrated (" + std::to_string(settings.preintegration_size) + "^2 table): " + pre;
        else
            s += "; no volume pre-integrated: no tables built, no shader code for it";
        s += "\n";
    }
    if (backend != "cpu" && (settings.integrator == Integrator::Trapezoid ||
                             settings.integrator == Integrator::Adaptive))
        s += std::string("the GL backend has no ") + integrator_name(settings.integrator) +
             " integrator: this scene renders on the CPU\n";
    return s;
}

}  // namespace mvr
