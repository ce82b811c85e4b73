// The text `mvr info` prints for DICOM: series found, what could not be read, SEG segments.
#include <cmath>
#include <cstdarg>
#include <cstdio>
#include <filesystem>
#include <map>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::dicom {

namespace {

using namespace detail;

std::string printf_string(const char* format, ...) __attribute__((format(printf, 1, 2)));
std::string printf_string(const char* format, ...) {
    char buf[1024];
    va_list ap;
    va_start(ap, format);
    std::vsnprintf(buf, sizeof buf, format, ap);
    va_end(ap);
    return buf;
}

std::string describe_seg(const DcmHeader& h) {
    std::string s = "DICOM SEG: " + h.path + "\n";
    s += "  type " + h.seg_type +
         (h.seg_type == "FRACTIONAL"
              ? " (" + h.seg_fractional_type + ", maximum " + std::to_string(h.max_fractional) + ")"
              : std::string()) +
         ", " + std::to_string(h.px.columns) + "x" + std::to_string(h.px.rows) + ", " +
         std::to_string(h.frames.size()) + " frame(s), transfer syntax " + h.ts_name + "\n";
    if (!h.referenced_series_uid.empty())
        s += "  drawn on series " + h.referenced_series_uid + "\n";
    if (!h.frame_of_reference.empty()) s += "  frame of reference " + h.frame_of_reference + "\n";
    std::map<int, size_t> frames;
    for (const auto& f : h.frames) ++frames[f.segment];
    s += "  segments (" + std::to_string(h.segments.size()) + "):\n";
    s += "    number  label                     name (property type)      colour (RGB 0-255)  "
         "frames\n";
    for (const auto& sd : h.segments) {
        std::string col = "-";
        if (sd.has_color) {
            auto rgb = cielab_to_rgb(sd.lab);
            col = printf_string("%3d %3d %3d", static_cast<int>(std::lround(rgb[0] * 255)),
                                static_cast<int>(std::lround(rgb[1] * 255)),
                                static_cast<int>(std::lround(rgb[2] * 255)));
        }
        s += printf_string("    %6d  %-25s %-25s %-19s %zu\n", sd.number, sd.label.c_str(),
                           sd.property_type.c_str(), col.c_str(), frames[sd.number]);
    }
    for (const auto& n : h.notes) s += "  note: " + n + "\n";
    return s;
}

}  // namespace

std::string describe(const std::string& path) {
    SeriesPath sp = split_series_selector(path);
    std::error_code ec;
    if (fs::is_regular_file(sp.path, ec)) {
        try {
            DcmHeader h = read_header(sp.path);
            if (h.is_seg) return describe_seg(h);
        } catch (const Error& e) {
            return std::string("DICOM: ") + e.what() + "\n";
        }
    }
    ScanReport r;
    try {
        r = scan(sp.path);
    } catch (const Error& e) {
        return std::string("DICOM: ") + e.what() + "\n";
    }
    std::string s = "DICOM " + std::string(r.from_dicomdir ? "DICOMDIR" : "files") + ": " + r.root +
                    " (" + std::to_string(r.files_seen) + " file(s) looked at)\n";
    s += "series (" + std::to_string(r.series.size()) + "):\n";
    for (const auto& x : r.series) {
        s += "  " + (x.uid.empty() ? std::string("(no SeriesInstanceUID)") : x.uid) + "\n";
        s += printf_string("    %s #%d, %s%s%s\n", x.modality.empty() ? "?" : x.modality.c_str(),
                           x.series_number, x.sop_class.c_str(), x.description.empty() ? "" : ", ",
                           x.description.empty() ? "" : ("\"" + x.description + "\"").c_str());
        s += printf_string(
            "    %zu %s in %zu file(s); dims %d x %d x %d; spacing %.6g x %.6g x "
            "%.6g mm%s\n",
            x.frames, x.is_seg ? "frame(s)" : "slice(s)", x.files, x.dims[0], x.dims[1], x.dims[2],
            x.spacing[0], x.spacing[1], x.spacing[2],
            x.spacing_source.empty() ? "" : (" (one slice: " + x.spacing_source + ")").c_str());
        s += printf_string("    orientation %.4g %.4g %.4g  %.4g %.4g %.4g\n", x.orientation[0],
                           x.orientation[1], x.orientation[2], x.orientation[3], x.orientation[4],
                           x.orientation[5]);
    }
    if (!r.problems.empty()) {
        // Grouped by reason: a folder of 500 files without pixel data is one line.
        std::vector<std::string> reasons;
        std::map<std::string, std::vector<std::string>> files;
        for (const auto& p : r.problems) {
            size_t slash =
                p.rfind('/', p.find(": ") == std::string::npos ? p.size() : p.find(": "));
            size_t colon = p.find(": ", slash == std::string::npos ? 0 : slash);
            std::string file = colon == std::string::npos ? p : p.substr(0, colon);
            std::string why = colon == std::string::npos ? "" : p.substr(colon + 2);
            if (!files.count(why)) reasons.push_back(why);
            files[why].push_back(file);
        }
        s += "could not read / skipped (" + std::to_string(r.problems.size()) + "):\n";
        for (const auto& why : reasons) {
            const auto& f = files[why];
            if (f.size() == 1)
                s += "  " + f.front() + ": " + why + "\n";
            else
                s += "  " + why + " (" + std::to_string(f.size()) + " files): " + join_some(f, 3) +
                     "\n";
        }
    }
    if (r.series.size() > 1) s += "choose a series with PATH#series=UID\n";
    return s;
}

}  // namespace mvr::dicom
