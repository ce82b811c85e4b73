// Scenes made from files alone (`mvr render --ct CT --labels LABELS`) and the config that
// reproduces them (`--save-scene`).
#include <cmath>
#include <cstdio>
#include <filesystem>

#include "loaders/labels/labels.h"
#include "plugin/base/error.h"
#include "ui/scene/scene.h"

namespace fs = std::filesystem;

namespace mvr {

namespace {

std::string absolute_existing(const std::string& p, const std::string& what) {
    // "DIR#series=UID" picks a DICOM series; the folder must exist.
    std::string file = p.substr(0, p.find("#series="));
    std::error_code ec;
    if (!fs::exists(file, ec)) fail(what + " not found: " + file);
    std::string tail = p.substr(file.size());
    return fs::absolute(file).lexically_normal().string() + tail;
}

std::string json_string(const std::string& s) {
    std::string out = "\"";
    for (unsigned char c : s) {
        if (c == '"' || c == '\\') {
            out += '\\';
            out += static_cast<char>(c);
        } else if (c < 0x20) {
            char buf[8];
            std::snprintf(buf, sizeof buf, "\\u%04x", c);
            out += buf;
        } else {
            out += static_cast<char>(c);
        }
    }
    return out + "\"";
}

std::string number(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.17g", v);
    return buf;
}

}  // namespace

bool is_standard_view(const std::string& v) {
    return v == "anterior" || v == "posterior" || v == "left" || v == "right" ||
           v == "superior" || v == "inferior";
}

SceneDesc scene_from_files(const std::string& ct, const std::string& labels,
                           const std::string& label_names) {
    SceneDesc d;
    d.file = "<--ct " + ct + (labels.empty() ? "" : " --labels " + labels) + ">";
    d.data.kind = DataDesc::Kind::Files;
    d.data.ct = absolute_existing(ct, "--ct: CT");
    if (!labels.empty()) d.data.labels = absolute_existing(labels, "--labels: label map");
    if (!label_names.empty()) {
        if (labels.empty()) fail("--label-names needs --labels");
        d.data.label_names = is_builtin_label_names(label_names)
                                 ? label_names
                                 : absolute_existing(label_names, "--label-names: label description file");
    }
    d.tissues_auto = !labels.empty();
    return d;
}

std::string scene_files_json(const SceneDesc& d, const std::string& render_json) {
    std::string s = "{\n";
    s += "  \"description\": \"Written by mvr render --save-scene: the CT and its label map, the "
         "labels grouped automatically (data/label_groups.tsv).\",\n";
    s += "  \"data\": {\"ct\": " + json_string(d.data.ct);
    if (!d.data.labels.empty()) s += ", \"labels\": " + json_string(d.data.labels);
    if (!d.data.label_names.empty()) s += ", \"label_names\": " + json_string(d.data.label_names);
    s += "},\n";
    if (d.tissues_auto) {
        if (d.auto_moves.empty()) {
            s += "  \"tissues\": \"auto\",\n";
        } else {
            s += "  \"tissues\": {\"auto\": true, \"move\": {";
            bool first = true;
            for (const auto& [k, g] : d.auto_moves) {
                s += std::string(first ? "" : ", ") + json_string(k) + ": " + json_string(g);
                first = false;
            }
            s += "}},\n";
        }
    }
    const CameraDesc& c = d.camera;
    s += "  \"camera\": {\"view\": " + json_string(c.view);
    if (c.azimuth != 0) s += ", \"azimuth\": " + number(c.azimuth);
    if (c.elevation != 0) s += ", \"elevation\": " + number(c.elevation);
    if (c.roll != 0) s += ", \"roll\": " + number(c.roll);
    if (c.zoom != 1) s += ", \"zoom\": " + number(c.zoom);
    s += "}";
    if (!render_json.empty()) s += ",\n  \"render\": " + render_json;
    s += "\n}\n";
    return s;
}

}  // namespace mvr
