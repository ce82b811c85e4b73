#include "transfer_functions/tf_io.h"

#include <algorithm>
#include <atomic>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>

#if defined(__unix__) || defined(__APPLE__)
#include <unistd.h>
#define MVR_TF_HAVE_POSIX 1
#endif

#include "plugin/base/error.h"

namespace mvr {

namespace {

using json::Value;

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%g", v);
    return buf;
}

std::string in_quotes(const std::string& s) { return "\"" + s + "\""; }

std::string read_file_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path + ": cannot open file");
    std::stringstream ss;
    ss << in.rdbuf();
    std::string text = ss.str();
    // A UTF-8 byte order mark (some Windows editors write one) is not content.
    if (text.compare(0, 3, "\xEF\xBB\xBF") == 0) text.erase(0, 3);
    return text;
}

// ---- point checks with the line of every point --------------------------------------------
// TransferFunction::validate checks the same rules but knows no lines; the readers check here
// first so that the message points into the file, and call validate afterwards as a net.

void check_opacity_points(const std::vector<OpacityPoint>& pts, const std::vector<int>& lines,
                          const std::string& file, const std::string& ctx) {
    for (size_t i = 0; i < pts.size(); ++i) {
        const auto& p = pts[i];
        int line = i < lines.size() ? lines[i] : 0;
        std::string id = ctx + "opacity point " + std::to_string(i) + " (x=" + fmt(p.x) + ")";
        if (!std::isfinite(p.x)) fail_at(file, line, id + ": scalar value is not a finite number");
        if (!std::isfinite(p.a)) fail_at(file, line, id + ": opacity is not a finite number");
        if (p.a < 0.0 || p.a > 1.0)
            fail_at(file, line, id + ": opacity " + fmt(p.a) + " is outside [0, 1]");
        if (i > 0 && p.x < pts[i - 1].x)
            fail_at(file, line,
                    id + ": points are not sorted (x=" + fmt(p.x) +
                        " after x=" + fmt(pts[i - 1].x) + ")");
    }
}

void check_color_points(const std::vector<ColorPoint>& pts, const std::vector<int>& lines,
                        const std::string& file, const std::string& ctx) {
    static const char* const names[3] = {"red", "green", "blue"};
    for (size_t i = 0; i < pts.size(); ++i) {
        const auto& p = pts[i];
        int line = i < lines.size() ? lines[i] : 0;
        std::string id = ctx + "colour point " + std::to_string(i) + " (x=" + fmt(p.x) + ")";
        if (!std::isfinite(p.x)) fail_at(file, line, id + ": scalar value is not a finite number");
        const double c[3] = {p.r, p.g, p.b};
        for (int k = 0; k < 3; ++k) {
            if (!std::isfinite(c[k]))
                fail_at(file, line, id + ": " + names[k] + " is not a finite number");
            if (c[k] < 0.0 || c[k] > 1.0)
                fail_at(file, line, id + ": " + names[k] + " " + fmt(c[k]) + " is outside [0, 1]");
        }
        if (i > 0 && p.x < pts[i - 1].x)
            fail_at(file, line,
                    id + ": points are not sorted (x=" + fmt(p.x) +
                        " after x=" + fmt(pts[i - 1].x) + ")");
    }
}

// ---- unknown keys, with a suggestion for near misses --------------------------------------

std::string normalise_key(const std::string& k) {
    std::string out;
    for (char c : k) {
        if (c == '_' || c == '-' || c == ' ') continue;
        out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    }
    // British spelling of the one key that has two: "colour" -> "color".
    for (size_t p; (p = out.find("colour")) != std::string::npos;) out.replace(p, 6, "color");
    return out;
}

size_t edit_distance(const std::string& a, const std::string& b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
        size_t diag = row[0];
        row[0] = i;
        for (size_t j = 1; j <= b.size(); ++j) {
            size_t up = row[j];
            row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (a[i - 1] != b[j - 1] ? 1 : 0)});
            diag = up;
        }
    }
    return row[b.size()];
}

// "opacities" -> "opacity", "colors" -> "color".
std::string singular(std::string k) {
    if (k.size() > 4 && k.compare(k.size() - 3, 3, "ies") == 0)
        return k.replace(k.size() - 3, 3, "y");
    if (k.size() > 3 && k.back() == 's') k.pop_back();
    return k;
}

std::string suggest_key(const std::string& key, const std::vector<std::string>& known) {
    std::string nk = singular(normalise_key(key));
    for (const auto& k : known)
        if (singular(normalise_key(k)) == nk) return k;
    // Typos ("colr", "opactiy"): a small edit distance on the normalised names.
    std::string best;
    size_t best_d = 3;
    for (const auto& k : known) {
        std::string n = singular(normalise_key(k));
        size_t d = edit_distance(nk, n);
        if (d < best_d && d < n.size() / 2 + 1) best = k, best_d = d;
    }
    return best;
}

// Fails on the first key of object `v` not in `known`, suggesting the intended key. Done
// before reading, so that "Opacity" says "did you mean opacity" rather than "needs opacity".
void check_keys(const Value& v, const std::string& file, const std::string& what,
                std::vector<std::string> known) {
    std::sort(known.begin(), known.end());
    for (const auto& kv : v.object) {
        if (std::find(known.begin(), known.end(), kv.first) != known.end()) continue;
        std::string list;
        for (const auto& k : known) list += (list.empty() ? "" : ", ") + k;
        std::string hint = suggest_key(kv.first, known);
        fail_at(file, kv.second.line,
                "unknown key " + in_quotes(kv.first) + " in " + what +
                    (hint.empty() ? "" : ": did you mean " + in_quotes(hint) + "?") +
                    " (known keys: " + list + ")");
    }
}

// ---- mvr JSON -----------------------------------------------------------------------------

// One point: an array of exactly n numbers.
std::vector<double> point_numbers(const Value& p, size_t n, const std::string& file,
                                  const std::string& what, const char* shape) {
    if (!p.is_array())
        fail_at(file, p.line, what + " must be an array " + shape + ", not " + type_name(p.type));
    if (p.array.size() != n)
        fail_at(file, p.line,
                what + " must have " + std::to_string(n) + " numbers " + shape + ", not " +
                    std::to_string(p.array.size()));
    std::vector<double> out;
    for (size_t j = 0; j < n; ++j) {
        const Value& e = p.array[j];
        if (!e.is_number())
            fail_at(file, e.line,
                    what + ": value " + std::to_string(j) + " must be a number, not " +
                        type_name(e.type));
        out.push_back(e.number);
    }
    return out;
}

json::Value to_json_unchecked(const TransferFunction& tf) {
    Value o = Value::make_object();
    if (!tf.name.empty()) o.set("name", Value::make_string(tf.name));
    o.set("unit_distance", Value::make_number(tf.unit_distance));
    Value c = Value::make_array();
    for (const auto& p : tf.color) {
        Value q = Value::make_array();
        for (double d : {p.x, p.r, p.g, p.b}) q.push(Value::make_number(d));
        c.push(std::move(q));
    }
    o.set("color", std::move(c));
    Value a = Value::make_array();
    for (const auto& p : tf.opacity) {
        Value q = Value::make_array();
        q.push(Value::make_number(p.x));
        q.push(Value::make_number(p.a));
        a.push(std::move(q));
    }
    o.set("opacity", std::move(a));
    return o;
}

// ---- ParaView -------------------------------------------------------------------------------

struct PvNode {
    double x, y, midpoint, sharpness;
    int line;
};

// A flat array of numbers whose length is a non-zero multiple of `group`.
std::vector<double> flat_numbers(const Value& v, size_t group, const std::string& file,
                                 const std::string& what, const char* shape,
                                 std::vector<int>* lines) {
    if (!v.is_array())
        fail_at(file, v.line,
                what + " must be a flat array of numbers " + shape + ", not " + type_name(v.type));
    if (v.array.empty()) fail_at(file, v.line, what + " has no points");
    if (v.array.size() % group != 0)
        fail_at(file, v.line,
                what + " must have a multiple of " + std::to_string(group) + " numbers " + shape +
                    ", not " + std::to_string(v.array.size()));
    std::vector<double> out;
    for (size_t j = 0; j < v.array.size(); ++j) {
        const Value& e = v.array[j];
        if (!e.is_number())
            fail_at(file, e.line,
                    what + ": point " + std::to_string(j / group) + ": value " +
                        std::to_string(j % group) + " must be a number, not " + type_name(e.type));
        out.push_back(e.number);
        if (j % group == 0) lines->push_back(e.line);
    }
    return out;
}

bool truthy(const Value& v, const std::string& file, const std::string& what) {
    if (v.is_bool()) return v.boolean;
    if (v.is_number()) return v.number != 0;
    fail_at(file, v.line, what + " must be true/false or a number, not " + type_name(v.type));
}

// Appends the points that make the linear interpolation of VTK's segment curve follow it
// within `tol` (the end point is not appended). Subdivision is adaptive because sharp
// curves are steep near the midpoint and flat elsewhere.
void refine_segment(const PvNode& a, const PvNode& b, double ta, double ga, double tb, double gb,
                    int depth, double tol, std::vector<OpacityPoint>* out) {
    double err = 0;
    for (double f : {0.25, 0.5, 0.75}) {
        double t = ta + f * (tb - ta);
        double g = vtk_piecewise_segment(a.y, b.y, a.midpoint, a.sharpness, t);
        err = std::max(err, std::fabs(g - (ga + f * (gb - ga))));
    }
    if (err <= tol || depth >= 24) return;
    double tm = 0.5 * (ta + tb);
    double gm = vtk_piecewise_segment(a.y, b.y, a.midpoint, a.sharpness, tm);
    refine_segment(a, b, ta, ga, tm, gm, depth + 1, tol, out);
    out->push_back({a.x + tm * (b.x - a.x), gm});
    refine_segment(a, b, tm, gm, tb, gb, depth + 1, tol, out);
}

// The opacity points that reproduce VTK's piecewise function with midpoints and sharpness.
std::vector<OpacityPoint> densify(const std::vector<PvNode>& nodes, double tol, bool* changed) {
    std::vector<OpacityPoint> out;
    *changed = false;
    if (nodes.empty()) return out;
    out.push_back({nodes[0].x, nodes[0].y});
    for (size_t i = 0; i + 1 < nodes.size(); ++i) {
        const PvNode& a = nodes[i];
        const PvNode& b = nodes[i + 1];
        bool linear = a.sharpness < 0.01 && a.midpoint == 0.5;
        if (!linear && b.x > a.x && a.y != b.y) {
            *changed = true;
            // VTK keeps the midpoint away from the ends to avoid dividing by zero.
            double mid = std::min(std::max(a.midpoint, 0.00001), 0.99999);
            double xm = a.x + mid * (b.x - a.x);
            if (a.sharpness > 0.99) {
                // Piecewise constant: a's value below the midpoint, b's from it on.
                out.push_back({xm, a.y});
                out.push_back({xm, b.y});
            } else if (a.sharpness < 0.01) {
                // Linear on each side of the midpoint, through the mean value there.
                out.push_back({xm, 0.5 * (a.y + b.y)});
            } else {
                const int n = 8;  // initial knots per side of the midpoint, then adaptive
                double tprev = 0, gprev = a.y;
                for (int side = 0; side < 2; ++side) {
                    for (int k = 1; k <= n; ++k) {
                        double t = side == 0 ? mid * k / n : mid + (1 - mid) * k / n;
                        double g = vtk_piecewise_segment(a.y, b.y, a.midpoint, a.sharpness, t);
                        refine_segment(a, b, tprev, gprev, t, g, 0, tol, &out);
                        if (!(side == 1 && k == n)) out.push_back({a.x + t * (b.x - a.x), g});
                        tprev = t, gprev = g;
                    }
                }
            }
        }
        out.push_back({b.x, b.y});
    }
    return out;
}

std::string preset_label(size_t index, const Value& entry) {
    std::string s = "ParaView preset " + std::to_string(index);
    if (entry.is_object()) {
        const Value* n = entry.find("Name");
        if (n && n->is_string()) s += " (" + in_quotes(n->string) + ")";
    }
    return s;
}

TfImport paraview_entry(const Value& e, size_t index, const std::string& file) {
    const std::string label = preset_label(index, e);
    if (!e.is_object())
        fail_at(file, e.line, label + " must be an object, not " + type_name(e.type));
    const std::string ctx = label + ": ";
    TfImport out;
    out.format = TfFormat::ParaView;
    auto note = [&](int line, const std::string& msg) {
        out.notes.push_back(located(file, line, ctx + msg));
    };

    if (const Value* n = e.find("Name")) out.tf.name = json::as_string(*n, file, ctx + "\"Name\"");
    if (const Value* cs = e.find("ColorSpace")) {
        out.color_space = json::as_string(*cs, file, ctx + "\"ColorSpace\"");
    }
    if (const Value* nc = e.find("NanColor")) {
        auto c = json::as_numbers(*nc, file, ctx + "\"NanColor\"", 0);
        if (c.size() != 3 && c.size() != 4)
            fail_at(file, nc->line, ctx + "\"NanColor\" must have 3 numbers [r, g, b]");
        out.nan_color = Rgb{c[0], c[1], c[2]};
    }

    const Value* rgb = e.find("RGBPoints");
    const Value* pts = e.find("Points");
    if (!rgb && e.find("IndexedColors"))
        fail_at(file, e.find("IndexedColors")->line,
                ctx +
                    "indexed (categorical) colour maps are not supported; mvr needs "
                    "\"RGBPoints\" and \"Points\"");
    if (!rgb && !pts)
        fail_at(file, e.line, ctx + "has neither \"RGBPoints\" (colours) nor \"Points\" (opacity)");

    std::vector<int> color_lines, opacity_lines;
    if (rgb) {
        auto v =
            flat_numbers(*rgb, 4, file, ctx + "\"RGBPoints\"", "(x, r, g, b, ...)", &color_lines);
        for (size_t i = 0; i < v.size(); i += 4)
            out.tf.color.push_back({v[i], v[i + 1], v[i + 2], v[i + 3]});
        check_color_points(out.tf.color, color_lines, file, ctx + "\"RGBPoints\": ");
        if (!out.color_space.empty() && out.color_space != "RGB") {
            note(e.find("ColorSpace")->line,
                 "colour space " + in_quotes(out.color_space) +
                     " is not RGB: mvr interpolates the same colour points linearly in RGB, so "
                     "colours between points differ from ParaView's");
        }
    }

    std::vector<PvNode> nodes;
    if (pts) {
        auto v = flat_numbers(*pts, 4, file, ctx + "\"Points\"",
                              "(x, opacity, midpoint, sharpness, ...)", &opacity_lines);
        std::vector<OpacityPoint> raw;
        for (size_t i = 0; i < v.size(); i += 4) {
            nodes.push_back({v[i], v[i + 1], v[i + 2], v[i + 3], opacity_lines[i / 4]});
            raw.push_back({v[i], v[i + 1]});
        }
        check_opacity_points(raw, opacity_lines, file, ctx + "\"Points\": ");
        for (size_t i = 0; i < nodes.size(); ++i) {
            const PvNode& n = nodes[i];
            std::string id =
                ctx + "\"Points\": opacity point " + std::to_string(i) + " (x=" + fmt(n.x) + ")";
            // vtkPiecewiseFunction::AddPoint rejects these too.
            if (!(n.midpoint >= 0.0 && n.midpoint <= 1.0))
                fail_at(file, n.line, id + ": midpoint " + fmt(n.midpoint) + " is outside [0, 1]");
            if (!(n.sharpness >= 0.0 && n.sharpness <= 1.0))
                fail_at(file, n.line,
                        id + ": sharpness " + fmt(n.sharpness) + " is outside [0, 1]");
        }
        bool changed = false;
        out.tf.opacity = densify(nodes, kParaViewOpacityTolerance, &changed);
        if (changed)
            note(pts->line, "opacity midpoint/sharpness other than 0.5/0 reproduced with " +
                                std::to_string(out.tf.opacity.size()) +
                                " piecewise-linear points following VTK's curve (within " +
                                fmt(kParaViewOpacityTolerance) + ")");
    } else {
        // ParaView's opacity function for a new colour map: 0 -> 1 over its range.
        out.tf.opacity = {{out.tf.color.front().x, 0.0}, {out.tf.color.back().x, 1.0}};
        note(rgb->line, "no \"Points\" (opacity): using ParaView's default ramp, opacity 0 at x=" +
                            fmt(out.tf.color.front().x) +
                            " to 1 at x=" + fmt(out.tf.color.back().x));
    }

    if (const Value* log = e.find("UseLogScale")) {
        if (truthy(*log, file, ctx + "\"UseLogScale\""))
            note(log->line,
                 "\"UseLogScale\": ParaView interpolates in log(x); mvr interpolates linearly in "
                 "x between the same points");
    }
    out.tf.validate(file);
    return out;
}

std::vector<std::pair<size_t, const Value*>> paraview_entries(const Value& v,
                                                              const std::string& file) {
    std::vector<std::pair<size_t, const Value*>> out;
    if (v.is_array()) {
        if (v.array.empty()) fail_at(file, v.line, "ParaView preset file has no presets");
        for (size_t i = 0; i < v.array.size(); ++i) out.push_back({i, &v.array[i]});
    } else if (v.is_object()) {
        out.push_back({0, &v});
    } else {
        fail_at(file, v.line,
                std::string("a ParaView preset file must be an array of presets or one preset "
                            "object, not ") +
                    type_name(v.type));
    }
    return out;
}

// ---- Slicer .vp -------------------------------------------------------------------------------

std::vector<std::string> split_lines(const std::string& text) {
    std::vector<std::string> lines;
    std::string cur;
    for (char c : text) {
        if (c == '\n') {
            if (!cur.empty() && cur.back() == '\r') cur.pop_back();
            lines.push_back(cur);
            cur.clear();
        } else {
            cur += c;
        }
    }
    if (!cur.empty() && cur.back() == '\r') cur.pop_back();
    if (!cur.empty()) lines.push_back(cur);
    return lines;
}

std::vector<std::string> tokens(const std::string& line) {
    std::istringstream ss(line);
    std::vector<std::string> out;
    for (std::string t; ss >> t;) out.push_back(t);
    return out;
}

bool parse_double(const std::string& t, double* d) {
    const char* s = t.c_str();
    char* end = nullptr;
    errno = 0;
    *d = std::strtod(s, &end);
    return end != s && *end == '\0' && errno != ERANGE;
}

const char* const kVpLines[9] = {"interpolation type",
                                 "shade",
                                 "diffuse",
                                 "ambient",
                                 "specular",
                                 "specular power",
                                 "scalar opacity",
                                 "gradient opacity",
                                 "colour transfer function"};

std::string vp_expected() {
    std::string s;
    for (int i = 0; i < 9; ++i) s += (i ? ", " : "") + std::to_string(i + 1) + " " + kVpLines[i];
    return s;
}

double vp_number(const std::vector<std::string>& lines, int lineno, const std::string& file,
                 double lo, double hi) {
    const char* what = kVpLines[lineno - 1];
    auto t = tokens(lines[lineno - 1]);
    if (t.size() != 1)
        fail_at(
            file, lineno,
            std::string(what) + ": expected one number, found " +
                (t.empty() ? std::string("an empty line") : std::to_string(t.size()) + " values") +
                " (a volume property file has 9 lines: " + vp_expected() + ")");
    double d;
    if (!parse_double(t[0], &d) || !std::isfinite(d))
        fail_at(file, lineno, std::string(what) + ": " + in_quotes(t[0]) + " is not a number");
    if (d < lo || d > hi)
        fail_at(
            file, lineno,
            std::string(what) + " " + fmt(d) + " is outside [" + fmt(lo) + ", " + fmt(hi) + "]");
    return d;
}

int vp_integer(const std::vector<std::string>& lines, int lineno, const std::string& file, int lo,
               int hi) {
    double d = vp_number(lines, lineno, file, lo, hi);
    if (d != std::floor(d))
        fail_at(file, lineno,
                std::string(kVpLines[lineno - 1]) + " must be an integer, not " + fmt(d));
    return static_cast<int>(d);
}

// "N v1 v2 ... vN" with N a multiple of `group` (vtkMRMLVolumePropertyNode::DataFromString).
std::vector<double> vp_function(const std::vector<std::string>& lines, int lineno,
                                const std::string& file, int group, const char* shape) {
    const std::string what = kVpLines[lineno - 1];
    auto t = tokens(lines[lineno - 1]);
    if (t.empty())
        fail_at(file, lineno, what + ": empty line; expected the number of values, then " + shape);
    double nd;
    if (!parse_double(t[0], &nd) || nd != std::floor(nd) || nd < 0 || nd > 1e8)
        fail_at(file, lineno,
                what + ": the line must start with the number of values, not " + in_quotes(t[0]));
    size_t n = static_cast<size_t>(nd);
    if (n % group != 0)
        fail_at(file, lineno,
                what + ": the count " + std::to_string(n) + " is not a multiple of " +
                    std::to_string(group) + " (the count is of values, " + std::to_string(group) +
                    " per point: " + shape + ")");
    if (t.size() - 1 != n)
        fail_at(file, lineno,
                what + ": the count says " + std::to_string(n) + " values but the line has " +
                    std::to_string(t.size() - 1));
    std::vector<double> v;
    for (size_t i = 1; i < t.size(); ++i) {
        double d;
        if (!parse_double(t[i], &d))
            fail_at(file, lineno,
                    what + ": value " + std::to_string(i) + " " + in_quotes(t[i]) + " (point " +
                        std::to_string((i - 1) / group) + ") is not a number");
        v.push_back(d);
    }
    return v;
}

}  // namespace

// ---- public -------------------------------------------------------------------------------

const char* format_name(TfFormat f) {
    switch (f) {
        case TfFormat::Mvr:
            return "mvr JSON";
        case TfFormat::ParaView:
            return "ParaView preset JSON";
        case TfFormat::SlicerVp:
            return "3D Slicer volume property (.vp)";
    }
    return "?";
}

TransferFunction transfer_function_from_json(const json::Value& v, const std::string& file) {
    const std::string what = "transfer function";
    if (!v.is_object())
        fail_at(file, v.line, what + " must be an object, not " + type_name(v.type));
    check_keys(v, file, what, {"name", "unit_distance", "color", "opacity"});
    json::ObjectReader r(v, file, what);
    TransferFunction tf;
    tf.name = r.string("name", "");
    if (const Value* u = r.get("unit_distance")) {
        double d = json::as_number(*u, file, "\"unit_distance\"");
        if (!(d > 0.0))
            fail_at(file, u->line,
                    "\"unit_distance\" (world length over which a step has the given opacity) "
                    "must be positive, got " +
                        fmt(d));
        tf.unit_distance = d;
    }
    std::vector<int> color_lines, opacity_lines;
    if (const Value* c = r.get("color")) {
        if (!c->is_array())
            fail_at(file, c->line,
                    std::string("\"color\" must be an array of [x, r, g, b] points, not ") +
                        type_name(c->type));
        for (size_t i = 0; i < c->array.size(); ++i) {
            const Value& p = c->array[i];
            auto n = point_numbers(p, 4, file, "colour point " + std::to_string(i), "[x, r, g, b]");
            tf.color.push_back({n[0], n[1], n[2], n[3]});
            color_lines.push_back(p.line);
        }
    }
    const Value& o = r.require("opacity");
    if (!o.is_array())
        fail_at(file, o.line,
                std::string("\"opacity\" must be an array of [x, opacity] points, not ") +
                    type_name(o.type));
    if (o.array.empty())
        fail_at(file, o.line, "\"opacity\" has no points; a transfer function needs at least one");
    for (size_t i = 0; i < o.array.size(); ++i) {
        const Value& p = o.array[i];
        auto n = point_numbers(p, 2, file, "opacity point " + std::to_string(i), "[x, opacity]");
        tf.opacity.push_back({n[0], n[1]});
        opacity_lines.push_back(p.line);
    }
    r.finish();
    check_color_points(tf.color, color_lines, file, "");
    check_opacity_points(tf.opacity, opacity_lines, file, "");
    tf.validate(file);
    return tf;
}

json::Value transfer_function_to_json(const TransferFunction& tf) {
    tf.validate("transfer function to write");
    return to_json_unchecked(tf);
}

void save_transfer_function(const TransferFunction& tf, const std::string& path, bool overwrite) {
    namespace fs = std::filesystem;
    tf.validate(path);
    const std::string text = json::dump(to_json_unchecked(tf));
    std::error_code ec;
    if (!overwrite && fs::exists(path, ec))
        fail(path + ": file exists; not replacing it (save with overwrite to replace it)");

    // The temporary file is in the same directory so that the rename cannot cross file
    // systems; "x" makes fopen fail rather than reuse a name someone else holds.
    static std::atomic<unsigned> counter{0};
    std::string tmp;
    std::FILE* f = nullptr;
    for (int attempt = 0; attempt < 100 && !f; ++attempt) {
        tmp = path + ".tmp";
#ifdef MVR_TF_HAVE_POSIX
        tmp += "." + std::to_string(::getpid());
#endif
        tmp += "." + std::to_string(counter++);
        f = std::fopen(tmp.c_str(), "wbx");
        if (!f && errno != EEXIST) break;
    }
    if (!f) fail(path + ": cannot create " + tmp + ": " + std::strerror(errno));
    bool ok = std::fwrite(text.data(), 1, text.size(), f) == text.size();
    ok = std::fflush(f) == 0 && ok;
#ifdef MVR_TF_HAVE_POSIX
    ok = ::fsync(::fileno(f)) == 0 && ok;
#endif
    int err = errno;
    ok = std::fclose(f) == 0 && ok;
    if (!ok) {
        std::remove(tmp.c_str());
        fail(path + ": cannot write " + tmp + ": " + std::strerror(err));
    }

    if (!overwrite) {
#ifdef MVR_TF_HAVE_POSIX
        // link() fails if `path` appeared since the check above: no silent replacement.
        if (::link(tmp.c_str(), path.c_str()) == 0) {
            std::remove(tmp.c_str());
            return;
        }
        err = errno;
        if (err == EEXIST) {
            std::remove(tmp.c_str());
            fail(path + ": file exists; not replacing it (save with overwrite to replace it)");
        }
        // File systems without hard links: fall back to check-then-rename below.
#endif
        if (fs::exists(path, ec)) {
            std::remove(tmp.c_str());
            fail(path + ": file exists; not replacing it (save with overwrite to replace it)");
        }
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        err = errno;
        std::remove(tmp.c_str());
        fail(path + ": cannot write (rename from " + tmp + "): " + std::strerror(err));
    }
}

TfImport import_transfer_function(const std::string& path) {
    std::string text = read_file_text(path);
    size_t i = text.find_first_not_of(" \t\r\n");
    if (i == std::string::npos) fail(path + ": file is empty");
    char c = text[i];
    if (c == '[' || c == '{') {
        Value v = json::parse(text, path);
        bool paraview = v.is_array();
        if (v.is_object())
            for (const char* k : {"RGBPoints", "Points", "IndexedColors", "ColorSpace"})
                if (v.find(k)) paraview = true;
        if (paraview) return paraview_from_json(v, path);
        TfImport out;
        out.format = TfFormat::Mvr;
        out.tf = transfer_function_from_json(v, path);
        return out;
    }
    if (std::isdigit(static_cast<unsigned char>(c)) || c == '-' || c == '+' || c == '.')
        return slicer_vp_from_text(text, path);
    fail(path +
         ": not a transfer function file (expected mvr or ParaView JSON, or a 3D Slicer "
         ".vp volume property file)");
}

TransferFunction load_transfer_function(const std::string& path) {
    return import_transfer_function(path).tf;
}

TfImport paraview_from_json(const json::Value& v, const std::string& file,
                            const std::string& name) {
    auto entries = paraview_entries(v, file);
    if (name.empty()) return paraview_entry(*entries[0].second, entries[0].first, file);
    std::string names;
    for (const auto& [index, e] : entries) {
        const Value* n = e->is_object() ? e->find("Name") : nullptr;
        if (!n || !n->is_string()) continue;
        if (n->string == name) return paraview_entry(*e, index, file);
        names += (names.empty() ? "" : ", ") + in_quotes(n->string);
    }
    fail(file + ": no ParaView preset named " + in_quotes(name) + " (presets in the file: " +
         (names.empty() ? std::string("none with a name") : names) + ")");
}

TfImport load_paraview_json(const std::string& path, const std::string& name) {
    std::string text = read_file_text(path);
    return paraview_from_json(json::parse(text, path), path, name);
}

std::vector<std::string> paraview_preset_names(const std::string& path) {
    Value v = json::parse(read_file_text(path), path);
    std::vector<std::string> out;
    for (const auto& [index, e] : paraview_entries(v, path)) {
        const Value* n = e->is_object() ? e->find("Name") : nullptr;
        out.push_back(n && n->is_string() ? n->string : "");
    }
    return out;
}

double vtk_piecewise_segment(double y1, double y2, double midpoint, double sharpness, double t) {
    // vtkPiecewiseFunction::GetTable, for one sample between two nodes.
    double mid = std::min(std::max(midpoint, 0.00001), 0.99999);
    double s = t < mid ? 0.5 * t / mid : 0.5 + 0.5 * (t - mid) / (1.0 - mid);
    if (sharpness > 0.99) return s < 0.5 ? y1 : y2;
    if (sharpness < 0.01) return (1 - s) * y1 + s * y2;
    if (s < 0.5)
        s = 0.5 * std::pow(s * 2, 1.0 + 10 * sharpness);
    else if (s > 0.5)
        s = 1.0 - 0.5 * std::pow((1.0 - s) * 2, 1 + 10 * sharpness);
    double ss = s * s, sss = ss * s;
    double h1 = 2 * sss - 3 * ss + 1;
    double h2 = -2 * sss + 3 * ss;
    double h3 = sss - 2 * ss + s;
    double h4 = sss - ss;
    double slope = (1.0 - sharpness) * (y2 - y1);
    double v = h1 * y1 + h2 * y2 + h3 * slope + h4 * slope;
    return std::min(std::max(v, std::min(y1, y2)), std::max(y1, y2));
}

TfImport load_slicer_vp(const std::string& path) {
    return slicer_vp_from_text(read_file_text(path), path);
}

TfImport slicer_vp_from_text(const std::string& text, const std::string& file) {
    auto lines = split_lines(text);
    if (lines.size() < 9)
        fail_at(file, static_cast<int>(lines.size()),
                "the file ends after line " + std::to_string(lines.size()) +
                    "; a volume property file has 9 lines: " + vp_expected());
    TfImport out;
    out.format = TfFormat::SlicerVp;
    VolumePropertyExtras x;
    x.interpolation = vp_integer(lines, 1, file, 0, 2);  // nearest, linear, cubic
    x.shade = vp_integer(lines, 2, file, 0, 1) != 0;
    // vtkVolumeProperty clamps these to the same ranges.
    x.diffuse = vp_number(lines, 3, file, 0, 1);
    x.ambient = vp_number(lines, 4, file, 0, 1);
    x.specular = vp_number(lines, 5, file, 0, 1);
    x.specular_power = vp_number(lines, 6, file, 0, 128);

    auto so = vp_function(lines, 7, file, 2, "x opacity pairs");
    if (so.empty()) fail_at(file, 7, "scalar opacity has no points (count 0)");
    for (size_t i = 0; i < so.size(); i += 2) out.tf.opacity.push_back({so[i], so[i + 1]});
    std::vector<int> l7(out.tf.opacity.size(), 7);
    check_opacity_points(out.tf.opacity, l7, file, "scalar opacity: ");

    auto go = vp_function(lines, 8, file, 2, "gradient-magnitude opacity pairs");
    for (size_t i = 0; i < go.size(); i += 2) x.gradient_opacity.push_back({go[i], go[i + 1]});
    std::vector<int> l8(x.gradient_opacity.size(), 8);
    check_opacity_points(x.gradient_opacity, l8, file, "gradient opacity: ");

    auto co = vp_function(lines, 9, file, 4, "x r g b quadruples");
    for (size_t i = 0; i < co.size(); i += 4)
        out.tf.color.push_back({co[i], co[i + 1], co[i + 2], co[i + 3]});
    std::vector<int> l9(out.tf.color.size(), 9);
    check_color_points(out.tf.color, l9, file, "colour transfer function: ");

    if (x.gradient_opacity_matters())
        out.notes.push_back(located(
            file, 8,
            "gradient opacity is not constant 1; it is kept in the volume property extras but "
            "a TransferFunction does not apply it"));
    for (size_t i = 9; i < lines.size(); ++i) {
        if (tokens(lines[i]).empty()) continue;
        out.notes.push_back(located(file, static_cast<int>(i + 1),
                                    "lines after line 9 are not part of the format; ignored"));
        break;
    }
    // The file has no name; the file's stem is what Slicer shows.
    out.tf.name = std::filesystem::path(file).stem().string();
    out.volume_property = x;
    out.tf.validate(file);
    return out;
}

}  // namespace mvr
