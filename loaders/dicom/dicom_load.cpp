// load_image's DICOM entry: a single file, a folder or a DICOMDIR -> the chosen series.
#include <algorithm>
#include <filesystem>
#include <map>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::dicom {

namespace {

using namespace detail;

// Progress of a part of the work mapped into [lo, hi] of the whole.
ProgressFn sub_progress(const ProgressFn& p, double lo, double hi) {
    if (!p) return {};
    return [p, lo, hi](double f) { p(lo + (hi - lo) * std::min(1.0, std::max(0.0, f))); };
}

std::string series_line(const SeriesSummary& s) {
    std::string t = s.uid.empty() ? "(no UID)" : s.uid;
    t += " (" + (s.modality.empty() ? std::string("?") : s.modality) + ", " +
         std::to_string(s.frames) + (s.is_seg ? " frame(s)" : " slice(s)");
    if (!s.description.empty()) t += ", \"" + s.description + "\"";
    return t + ")";
}

// Notes about the scan as a whole: what could not be read, what was skipped.
void scan_notes(const Scan& scan, std::vector<std::string>& notes) {
    const size_t limit = 8;
    for (size_t i = 0; i < scan.problems.size() && i < limit; ++i)
        notes.push_back("could not read " + scan.problems[i]);
    if (scan.problems.size() > limit)
        notes.push_back("... and " + std::to_string(scan.problems.size() - limit) +
                        " more files that could not be read (see `mvr info`)");
    std::vector<std::string> objects;
    for (const auto& s : scan.skipped)
        if (s.find(": not DICOM") == std::string::npos) objects.push_back(s);
    if (!objects.empty())
        notes.push_back("skipped " + std::to_string(objects.size()) +
                        " object(s) that are not images: " + join_some(objects, 4));
}

}  // namespace

LoadedImage load_seg(const std::string& path, const Grid* reference, const ProgressFn& progress) {
    DcmHeader h = read_header(path);
    if (!h.is_seg)
        fail(path + ": not a DICOM SEG (SOP class " + h.sop_class_name + ", modality " +
             (h.modality.empty() ? std::string("none") : h.modality) + ")");
    return build_seg(h, reference, progress);
}

ScanReport scan(const std::string& path_in, const ProgressFn& progress) {
    SeriesPath sp = split_series_selector(path_in);
    Scan s = scan_files(sp.path, progress);
    ScanReport r;
    r.root = s.list.root;
    r.from_dicomdir = s.list.from_dicomdir;
    r.files_seen = s.list.files.size();
    for (const auto& g : group_series(s)) r.series.push_back(summarize(g));
    r.problems = s.problems;
    for (const auto& k : s.skipped) r.problems.push_back(k + " (skipped)");
    return r;
}

LoadedImage load(const std::string& path, const LoadOptions& options) {
    init_dcmtk();
    SeriesPath sp = split_series_selector(path);
    const std::string uid = !options.dicom_series.empty() ? options.dicom_series : sp.series_uid;
    const std::string& p = sp.path;
    std::error_code ec;
    if (p.empty()) fail("DICOM: empty path");
    if (!fs::exists(p, ec)) fail(p + ": file or folder not found");

    // A single file that is not a DICOMDIR: that file alone.
    std::string name = fs::path(p).filename().string();
    for (char& ch : name) ch = static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    if (fs::is_regular_file(p, ec) && name != "dicomdir") {
        DcmHeader h = read_header(p);
        if (!h.is_dicomdir) {
            if (!uid.empty() && uid != h.series_uid)
                fail(p + ": belongs to series " + h.series_uid + ", not to the requested " + uid);
            if (h.is_seg) return build_seg(h, nullptr, options.progress);
            std::string other = non_image_reason(h);
            if (!other.empty()) fail(p + ": " + other + ": nothing to load");
            std::string why = image_problem(h);
            if (!why.empty()) fail(p + ": " + why);
            return build_series({&h}, options.progress);
        }
    }

    Scan scan = scan_files(p, sub_progress(options.progress, 0.0, 0.15));
    std::vector<SeriesGroup> groups = group_series(scan);
    std::vector<const SeriesGroup*> images, segs;
    for (const auto& g : groups) (g.headers.front()->is_seg ? segs : images).push_back(&g);

    const SeriesGroup* chosen = nullptr;
    std::string why_chosen;
    if (!uid.empty()) {
        for (const auto& g : groups)
            if (g.uid == uid) chosen = &g;
        if (!chosen) {
            std::vector<std::string> have;
            for (const auto& g : groups) have.push_back(series_line(summarize(g)));
            fail(p + ": no series with SeriesInstanceUID " + uid +
                 (have.empty() ? std::string(" (no readable series at all)")
                               : "; found: " + join_some(have, 10)));
        }
        why_chosen = "the requested series";
    } else {
        // The CT series with the most slices; without CT, the image series with the most.
        for (int pass = 0; pass < 2 && !chosen; ++pass)
            for (const SeriesGroup* g : images) {
                if (pass == 0 && g->headers.front()->modality != "CT") continue;
                if (!chosen || g->frames > chosen->frames) chosen = g;
            }
        if (chosen)
            why_chosen = chosen->headers.front()->modality == "CT"
                             ? "the CT series with the most slices"
                             : "no CT series; the image series with the most slices";
        else if (!segs.empty()) {
            chosen = segs.front();
            why_chosen = "the folder holds only segmentations";
        }
    }
    if (!chosen) {
        std::vector<std::string> problems = scan.problems;
        std::string msg = p + ": no readable DICOM image series (" +
                          std::to_string(scan.list.files.size()) + " file(s) looked at";
        if (!problems.empty())
            msg += "; problems: " + join_some(problems, 4);
        else if (!scan.skipped.empty())
            msg += "; " + join_some(scan.skipped, 4);
        fail(msg + ")");
    }

    LoadedImage img =
        chosen->headers.front()->is_seg
            ? build_seg(*chosen->headers.front(), nullptr, sub_progress(options.progress, 0.15, 1))
            : build_series(chosen->headers, sub_progress(options.progress, 0.15, 1.0));
    std::vector<std::string> notes;
    if (groups.size() > 1) {
        std::vector<std::string> others;
        for (const auto& g : groups)
            if (&g != chosen) others.push_back(series_line(summarize(g)));
        notes.push_back(std::string(scan.list.from_dicomdir ? "DICOMDIR" : "folder") + " holds " +
                        std::to_string(groups.size()) + " series; loaded " +
                        series_line(summarize(*chosen)) + ": " + why_chosen + "; the others: " +
                        join_some(others, 6) + " -- choose one with PATH#series=UID");
    } else if (scan.list.from_dicomdir) {
        notes.push_back("files found through the DICOMDIR");
    }
    scan_notes(scan, notes);
    img.notes.insert(img.notes.begin() + (img.notes.empty() ? 0 : 1), notes.begin(), notes.end());
    return img;
}

}  // namespace mvr::dicom
