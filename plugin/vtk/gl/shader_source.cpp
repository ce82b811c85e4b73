#include "plugin/vtk/gl/shader_source.h"

#include <cstdio>
#include <map>
#include <utility>

#include "mvr_shader_files.h"
#include "plugin/base/error.h"

namespace mvr::gl {

TexelFormat texel_format(ScalarType t) {
    switch (t) {
        // 8-bit CT goes into a 16-bit normalised texture (the upload converts c / 255 exactly
        // to 257 c): llvmpipe filters 8-bit textures in 8-bit fixed point and returns the
        // filtered value rounded to 1/255, half a stored unit, which moves table lookups by
        // up to scale / 2 entries (docs/gl_backend.md). Masks stay 8 bit (mask_atlas).
        case ScalarType::UInt8:
            return TexelFormat::R16;
        case ScalarType::Int8:
            return TexelFormat::R16Snorm;
        case ScalarType::UInt16:
            return TexelFormat::R16;
        case ScalarType::Int16:
            return TexelFormat::R16Snorm;
        case ScalarType::UInt32:
        case ScalarType::Int32:
        case ScalarType::Float32:
        case ScalarType::Float64:
            return TexelFormat::R32F;
    }
    return TexelFormat::R32F;
}

double texel_to_stored(ScalarType t) {
    // Normalised upload of integer data: unsigned c -> c / (2^n - 1), signed
    // c -> max(c / (2^(n-1) - 1), -1), n the bits of the stored type (not of the texture).
    switch (t) {
        case ScalarType::UInt8:
            return 255.0;
        case ScalarType::Int8:
            return 127.0;
        case ScalarType::UInt16:
            return 65535.0;
        case ScalarType::Int16:
            return 32767.0;
        default:
            return 1.0;
    }
}

const char* texel_format_name(TexelFormat f) {
    switch (f) {
        case TexelFormat::R8:
            return "R8";
        case TexelFormat::R8Snorm:
            return "R8_SNORM";
        case TexelFormat::R16:
            return "R16";
        case TexelFormat::R16Snorm:
            return "R16_SNORM";
        case TexelFormat::R32F:
            return "R32F";
    }
    return "?";
}

bool ProgramPlan::operator==(const ProgramPlan& o) const {
    if (grids != o.grids || mask_pages != o.mask_pages || volumes != o.volumes ||
        table_wrap != o.table_wrap)
        return false;
    if (multi() && (subspace_length != o.subspace_length || overlap != o.overlap ||
                    generic != o.generic))
        return false;
    return true;
}

bool ProgramPlan::stiff() const {
    for (const auto& v : volumes)
        if (v.stiff) return true;
    return false;
}

bool ProgramPlan::preintegration() const {
    for (const auto& v : volumes)
        if (v.preintegrated) return true;
    return false;
}

std::string ProgramPlan::str() const {
    std::string s = "GLSL program: " + std::to_string(volumes.size()) + " volume(s)";
    if (multi())
        s += ", K " + std::to_string(subspace_length) + ", overlap " + overlap_name(overlap) +
             (generic ? ", generic (one loop over the volumes)" : "");
    else
        s += " (no sample array, no overlap code)";
    s += "\n";
    for (size_t g = 0; g < grids.size(); ++g)
        s += "  grid " + std::to_string(g) + ": " + scalar_name(grids[g].type) + " as " +
             texel_format_name(texel_format(grids[g].type)) + (grids[g].nan ? ", with NaN voxels" : "") + "\n";
    if (mask_pages) s += "  mask atlas pages: " + std::to_string(mask_pages) + "\n";
    if (table_wrap) s += "  transfer-function tables wrap over texture rows\n";
    for (size_t v = 0; v < volumes.size(); ++v) {
        const VolumePlan& p = volumes[v];
        s += "  volume " + std::to_string(v) + " \"" + p.name + "\": grid " +
             std::to_string(p.grid) + ", " + (p.linear ? "linear" : "nearest") +
             (p.mask_page >= 0 ? ", mask on page " + std::to_string(p.mask_page) : ", no mask") +
             (p.preintegrated ? ", pre-integrated" : "") +
             (p.stiff ? ", stiff samples (opacity >= 0.75) integrated over their segments" : "") + "\n";
    }
    return s;
}

uint64_t source_hash(const std::string& s) {
    uint64_t h = 1469598103934665603ull;
    for (unsigned char c : s) {
        h ^= c;
        h *= 1099511628211ull;
    }
    return h;
}

namespace {

// A template file split into its sections ("//@section NAME" lines); the text before the
// first section is the file's documentation and is never emitted.
using Sections = std::map<std::string, std::string>;

const std::map<std::string, Sections>& templates() {
    static const std::map<std::string, Sections> all = [] {
        std::map<std::string, Sections> out;
        const std::string marker = "//@section ";
        for (const auto& f : embedded::kShaderFiles) {
            Sections& secs = out[f.name];
            std::string text = f.text, current;
            bool in_section = false;
            size_t pos = 0;
            while (pos < text.size()) {
                size_t end = text.find('\n', pos);
                if (end == std::string::npos) end = text.size();
                std::string line = text.substr(pos, end - pos);
                pos = end + 1;
                if (line.compare(0, marker.size(), marker) == 0) {
                    current = line.substr(marker.size());
                    while (!current.empty() && (current.back() == ' ' || current.back() == '\r'))
                        current.pop_back();
                    secs[current];
                    in_section = true;
                    continue;
                }
                if (in_section) secs[current] += line + "\n";
            }
            // Trailing blank lines of a section are separators in the file, not content.
            for (auto& kv : secs)
                while (kv.second.size() >= 2 &&
                       kv.second.compare(kv.second.size() - 2, 2, "\n\n") == 0)
                    kv.second.pop_back();
        }
        return out;
    }();
    return all;
}

const std::string& section(const std::string& file, const std::string& name) {
    const auto& all = templates();
    auto f = all.find(file);
    if (f == all.end()) fail("GLSL template " + file + " is not embedded");
    auto s = f->second.find(name);
    if (s == f->second.end()) fail("GLSL template " + file + " has no section \"" + name + "\"");
    return s->second;
}

using Values = std::map<std::string, std::string>;

// Fills a section: "{{KEY}}" from `values`, lines "//MVR::SLOT" from `slots` (indented like
// the marker). Anything left unfilled is an error naming the template.
std::string fill(const std::string& where, const std::string& text, const Values& values,
                 const Values& slots = {}) {
    std::string out;
    size_t pos = 0;
    while (pos < text.size()) {
        size_t end = text.find('\n', pos);
        if (end == std::string::npos) end = text.size();
        std::string line = text.substr(pos, end - pos);
        pos = end + 1;
        size_t ind = line.find_first_not_of(' ');
        if (ind != std::string::npos && line.compare(ind, 7, "//MVR::") == 0) {
            std::string name = line.substr(ind + 7);
            while (!name.empty() && (name.back() == ' ' || name.back() == '\r')) name.pop_back();
            auto it = slots.find(name);
            if (it == slots.end())
                fail("GLSL template " + where + ": slot " + name + " not filled");
            const std::string indent = line.substr(0, ind);
            size_t p = 0;
            const std::string& body = it->second;
            while (p < body.size()) {
                size_t e = body.find('\n', p);
                if (e == std::string::npos) e = body.size();
                std::string l = body.substr(p, e - p);
                out += (l.empty() ? l : indent + l) + "\n";
                p = e + 1;
            }
            continue;
        }
        std::string r;
        size_t q = 0;
        while (true) {
            size_t a = line.find("{{", q);
            if (a == std::string::npos) {
                r += line.substr(q);
                break;
            }
            size_t b = line.find("}}", a);
            if (b == std::string::npos)
                fail("GLSL template " + where + ": unclosed {{ in: " + line);
            std::string key = line.substr(a + 2, b - a - 2);
            auto it = values.find(key);
            if (it == values.end())
                fail("GLSL template " + where + ": placeholder {{" + key + "}} has no value");
            r += line.substr(q, a - q) + it->second;
            q = b + 2;
        }
        out += r + "\n";
    }
    return out;
}

std::string literal(double v) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.1f", v);
    return buf;
}

// A volume's grid and mask page exist in the plan.
void check_volume(const ProgramPlan& plan, size_t v) {
    const VolumePlan& vp = plan.volumes[v];
    if (vp.grid < 0 || vp.grid >= static_cast<int>(plan.grids.size()))
        fail("GLSL program: volume " + std::to_string(v) + " has no grid");
    if (vp.mask_page >= plan.mask_pages)
        fail("GLSL program: volume " + std::to_string(v) + " has a mask on a missing page");
}

}  // namespace

std::vector<std::string> shader_file_names() {
    std::vector<std::string> out;
    for (const auto& f : embedded::kShaderFiles) out.push_back(f.name);
    return out;
}

const std::string& shader_file(const std::string& name) {
    static std::map<std::string, std::string> files = [] {
        std::map<std::string, std::string> m;
        for (const auto& f : embedded::kShaderFiles) m[f.name] = f.text;
        return m;
    }();
    auto it = files.find(name);
    if (it == files.end()) fail("GLSL template " + name + " is not embedded");
    return it->second;
}

namespace {

// The expression for the stored CT value of grid g at index position p (GLSL `p`): the
// nearest voxel, the texture unit's trilinear filter, or, for a grid with NaN voxels, the
// hand interpolation that skips them; times the grid's normalisation factor.
std::string grid_fetch(const ProgramPlan& plan, size_t g, bool linear) {
    const std::string G = std::to_string(g);
    std::string f = !linear             ? "mvrFetchNearest(mvrGrid" + G + ", p, mvrGridSize" + G + ")"
                    : plan.grids[g].nan ? "mvrFetchLinearNanSafe(mvrGrid" + G + ", p, mvrGridSize" + G + ")"
                                        : "mvrFetchLinear(mvrGrid" + G + ", p, mvrGridInvSize" + G + ")";
    const double to_stored = texel_to_stored(plan.grids[g].type);
    if (to_stored != 1.0) f += " * " + literal(to_stored);
    return f;
}

// The generic program's volumes section (generic.glsl): per grid a fetch case and per mask
// page a mask case, nothing per volume.
std::string generic_volumes(const ProgramPlan& plan) {
    std::string fetch_cases, mask_cases;
    bool any_linear = false, any_nearest = false;
    for (const VolumePlan& vp : plan.volumes) (vp.linear ? any_linear : any_nearest) = true;
    const bool one_way = !(any_linear && any_nearest);
    for (size_t g = 0; g < plan.grids.size(); ++g) {
        const std::string G = std::to_string(g);
        if (one_way)
            fetch_cases += fill("generic.glsl:fetch_case_one", section("generic.glsl", "fetch_case_one"),
                                {{"G", G},
                                 {"HOW", any_linear ? "trilinear" : "nearest voxel"},
                                 {"FETCH", grid_fetch(plan, g, any_linear)}});
        else
            fetch_cases += fill("generic.glsl:fetch_case", section("generic.glsl", "fetch_case"),
                                {{"G", G},
                                 {"LINEAR", grid_fetch(plan, g, true)},
                                 {"NEAREST", grid_fetch(plan, g, false)}});
    }
    const char* mask_section = !one_way ? "mask_case" : any_linear ? "mask_case_linear" : "mask_case_nearest";
    for (int p = 0; p < plan.mask_pages; ++p)
        mask_cases += fill(std::string("generic.glsl:") + mask_section, section("generic.glsl", mask_section),
                           {{"P", std::to_string(p)}});
    return fill("generic.glsl:volumes", section("generic.glsl", "volumes"), {},
                {{"FETCH_CASES", fetch_cases}, {"MASK_CASES", mask_cases}});
}

// Volume vp's section of a specialised program (volume.glsl): its mask, classification
// (table or pre-integrated, stiff or not) filled with its values.
std::string volume_code(const ProgramPlan& plan, const VolumePlan& vp, const Values& values) {
    // Grids with NaN voxels are interpolated by hand, skipping them (no data).
    const bool nan_grid = plan.grids[vp.grid].nan;
    const bool mask = vp.mask_page >= 0;
    Values slots;
    slots["MASK_DECL"] =
        mask ? fill("volume.glsl:mask_decl", section("volume.glsl", "mask_decl"), values) : "";
    slots["MASK_CALL"] =
        mask ? fill("volume.glsl:mask",
                    section("volume.glsl", vp.linear ? "mask_linear" : "mask_nearest"), values)
             : "";
    Values inner;
    inner["NAN_CHECK"] = nan_grid ? section("volume.glsl", "nan_check") : "";
    const char* opacity = mask ? "opacity" : "opacity_unmasked";
    inner["OPACITY"] = fill(std::string("volume.glsl:") + opacity, section("volume.glsl", opacity), values);
    inner["STIFF"] =
        vp.stiff ? fill("volume.glsl:classify_stiff", section("volume.glsl", "classify_stiff"), values) : "";
    slots["PRE_DECL"] =
        (vp.preintegrated ? fill("volume.glsl:pre_decl", section("volume.glsl", "pre_decl"), values) : "") +
        (vp.stiff ? fill("volume.glsl:stiff_decl", section("volume.glsl", "stiff_decl"), values) : "");
    Values pre_inner;
    const char* pre_call = vp.stiff ? "pre_call_stiff" : "pre_call";
    pre_inner["PRE_CALL"] = fill(std::string("volume.glsl:") + pre_call, section("volume.glsl", pre_call), values);
    slots["CLASSIFY"] =
        vp.preintegrated
            ? fill("volume.glsl:classify_pre", section("volume.glsl", "classify_pre"), values, pre_inner)
            : fill("volume.glsl:classify_table", section("volume.glsl", "classify_table"), values,
                   inner);
    return fill("volume.glsl:volume", section("volume.glsl", "volume"), values, slots);
}

}  // namespace

std::string fragment_source(const ProgramPlan& plan) {
    const size_t n = plan.volumes.size();
    if (n == 0) fail("GLSL program: a plan without volumes has no program");
    const bool multi = plan.multi();
    if (multi && (plan.subspace_length < 1 || plan.subspace_length > 4096))
        fail("GLSL program: K must be 1..4096");

    std::string defines = "#define MVR_NUM_VOLUMES " + std::to_string(n) + "\n" +
                          "#define MVR_FAR 1e30  // no depth limit\n" +
                          "#define MVR_TAU_MAX 1e4  // optical depth of an opaque sample\n";
    if (multi) defines += "#define MVR_K " + std::to_string(plan.subspace_length) + "\n";
    if (plan.table_wrap) defines += "#define MVR_TABLE_WRAP\n";

    std::string grids;
    for (size_t g = 0; g < plan.grids.size(); ++g) {
        TexelFormat f = texel_format(plan.grids[g].type);
        grids += fill("volume.glsl:grid_decl", section("volume.glsl", "grid_decl"),
                      {{"G", std::to_string(g)},
                       {"DESC", std::string(scalar_name(plan.grids[g].type)) + " as " +
                                    texel_format_name(f)}});
    }
    std::string pages;
    for (int p = 0; p < plan.mask_pages; ++p)
        pages += fill("volume.glsl:mask_page_decl", section("volume.glsl", "mask_page_decl"),
                      {{"P", std::to_string(p)}});

    // The overlap sections of the subspace march (specialised and generic alike).
    std::string overlap;
    if (multi) {
        if (plan.overlap == OverlapMode::Sequential) {
            overlap = section("march_subspace.glsl", "sequential");
        } else {
            bool w = plan.overlap == OverlapMode::Weighted;
            overlap = fill("march_subspace.glsl:mixture", section("march_subspace.glsl", "mixture"),
                           {{"MODE", overlap_name(plan.overlap)}, {"WEIGHT", w ? "alpha" : "tau"}});
        }
        overlap += "\n" + section("march_subspace.glsl", "subspace_length");
    }
    const std::string model =
        section("model.glsl", "model") + (plan.stiff() ? "\n" + section("model.glsl", "stiff") : std::string());
    const bool pre = plan.preintegration();
    const std::string pre_code =
        !pre ? ""
             : section("preintegration.glsl", "preintegration") +
                   (plan.stiff() ? "\n" + section("preintegration.glsl", "pre_stiff") : std::string());

    // The main template around a plan's volumes, march and per-ray set-up.
    auto main_source = [&](const std::string& vols, const std::string& march, const std::string& setup) {
        return fill("raycast_fs.glsl:main", section("raycast_fs.glsl", "main"), {},
                    {{"DEFINES", defines},
                     {"MODEL", model},
                     {"PREINTEGRATION", pre_code},
                     {"GRIDS", grids},
                     {"MASKS", pages},
                     {"VOLUMES", vols},
                     {"MARCH", march},
                     {"SETUP", setup}});
    };

    if (plan.is_generic()) {
        // One loop over the volumes (generic.glsl): per grid and per mask page a case, nothing
        // per volume; MVR_NUM_VOLUMES sizes the per-ray arrays.
        bool any_nan = false;
        for (const GridPlan& g : plan.grids) any_nan |= g.nan;
        if (any_nan) defines += "#define MVR_NAN_GRIDS\n";
        if (plan.mask_pages > 0) defines += "#define MVR_MASKS\n";  // some volume has a mask
        if (plan.stiff()) defines += "#define MVR_STIFF\n";  // some volume's TF reaches kStiffOpacity
        defines += pre ? "#define MVR_PREINTEGRATION\n#define MVR_VOLUME_TEXELS 17\n"
                       : "#define MVR_VOLUME_TEXELS 17\n";
        for (size_t v = 0; v < n; ++v) check_volume(plan, v);
        std::string vols = generic_volumes(plan);
        std::string march =
            fill("generic.glsl:march", section("generic.glsl", "march"), {}, {{"OVERLAP", overlap}});
        return main_source(vols, march, section("generic.glsl", "setup_call"));
    }

    std::string volumes, setup, ranges, runs, selects, ones;
    for (size_t v = 0; v < n; ++v) {
        const VolumePlan& vp = plan.volumes[v];
        check_volume(plan, v);
        const std::string V = std::to_string(v), G = std::to_string(vp.grid);
        const std::string fetch = grid_fetch(plan, vp.grid, vp.linear);
        Values values = {
            {"V", V}, {"G", G}, {"FETCH", fetch}, {"P", std::to_string(std::max(0, vp.mask_page))}};
        volumes += volume_code(plan, vp, values) + "\n";
        setup += fill("volume.glsl:setup_call", section("volume.glsl", "setup_call"), values);
        if (multi) {
            ranges +=
                fill("march_subspace.glsl:range", section("march_subspace.glsl", "range"), values);
            runs += fill("march_subspace.glsl:run", section("march_subspace.glsl", "run"), values);
            selects += fill("march_subspace.glsl:select", section("march_subspace.glsl", "select"),
                            values);
            ones += fill("march_subspace.glsl:one", section("march_subspace.glsl", "one"), values);
        }
    }

    std::string march;
    if (multi) {
        march = fill("march_subspace.glsl:march", section("march_subspace.glsl", "march"), {},
                     {{"OVERLAP", overlap},
                      {"RANGE", ranges},
                      {"SELECT", selects},
                      {"ONE", ones},
                      {"RUNS", runs}});
    } else {
        march = section("march_single.glsl", "march");
    }

    return main_source(volumes, march, setup);
}

}  // namespace mvr::gl
