// Finding DICOM files: the folder tree or a DICOMDIR, header scans, grouping into series.
#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dctk.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <map>
#include <set>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::dicom {

SeriesPath split_series_selector(const std::string& path) {
    SeriesPath sp;
    size_t at = path.rfind("#series=");
    if (at == std::string::npos) {
        sp.path = path;
        return sp;
    }
    sp.path = path.substr(0, at);
    sp.series_uid = path.substr(at + 8);
    return sp;
}

namespace {

bool has_stack_extension(const std::string& name) {
    std::string low;
    for (char c : fs::path(name).extension().string())
        low += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return low == ".png" || low == ".tif" || low == ".tiff" || low == ".bmp" || low == ".jpg" ||
           low == ".jpeg" || low == ".pgm";
}

}  // namespace

bool is_dicom_path(const std::string& path_in) {
    try {
        SeriesPath sp = split_series_selector(path_in);
        const std::string& path = sp.path;
        std::error_code ec;
        if (path.empty()) return false;
        if (fs::is_regular_file(path, ec))
            return detail::is_named_dicom(path) ||
                   detail::dicom_signature(path) == detail::Signature::Preamble;
        if (!fs::is_directory(path, ec)) return false;
        // Look at up to 400 files of the tree: DICOM evidence against slice images.
        size_t seen = 0, dicom = 0, images = 0;
        fs::recursive_directory_iterator it(path, fs::directory_options::skip_permission_denied,
                                            ec);
        for (; !ec && it != fs::recursive_directory_iterator() && seen < 400; it.increment(ec)) {
            if (it.depth() > 8) {
                it.disable_recursion_pending();
                continue;
            }
            std::error_code fe;
            if (!it->is_regular_file(fe)) continue;
            ++seen;
            std::string p = it->path().string();
            if (detail::is_named_dicom(p) ||
                detail::dicom_signature(p) == detail::Signature::Preamble)
                ++dicom;
            else if (has_stack_extension(p))
                ++images;
        }
        return dicom > 0 && dicom >= images;
    } catch (...) {
        return false;
    }
}

}  // namespace mvr::dicom

namespace mvr::dicom::detail {

namespace {

const size_t kMaxFiles = 200000;

// Case-insensitive lookup of a DICOMDIR file ID below `root` (media written on other systems
// often use upper-case IDs for lower-case names).
std::string resolve_file_id(const fs::path& root, const std::vector<std::string>& parts) {
    fs::path p = root;
    for (const auto& part : parts) {
        std::error_code ec;
        fs::path exact = p / part;
        if (fs::exists(exact, ec)) {
            p = exact;
            continue;
        }
        bool found = false;
        for (fs::directory_iterator it(p, ec), end; !ec && it != end; it.increment(ec)) {
            std::string name = it->path().filename().string();
            if (name.size() == part.size() &&
                std::equal(name.begin(), name.end(), part.begin(), [](char a, char b) {
                    return std::tolower(static_cast<unsigned char>(a)) ==
                           std::tolower(static_cast<unsigned char>(b));
                })) {
                p = it->path();
                found = true;
                break;
            }
        }
        if (!found) return "";
    }
    return p.string();
}

void walk(const std::string& dir, FileList& out, const std::string& skip) {
    std::error_code ec;
    fs::recursive_directory_iterator it(dir, fs::directory_options::skip_permission_denied, ec);
    if (ec) {
        out.problems.push_back(dir + ": cannot list the folder: " + ec.message());
        return;
    }
    for (; it != fs::recursive_directory_iterator(); it.increment(ec)) {
        if (ec) {
            out.problems.push_back(dir + ": error while listing: " + ec.message());
            break;
        }
        if (it.depth() > 32) {  // deeper than any real archive: a link loop or junk
            it.disable_recursion_pending();
            continue;
        }
        std::string name = it->path().filename().string();
        if (!name.empty() && name[0] == '.') {  // .DS_Store, .git, editor files
            if (it->is_directory(ec)) it.disable_recursion_pending();
            continue;
        }
        std::error_code fe;
        if (!it->is_regular_file(fe)) continue;
        std::string p = it->path().string();
        if (!skip.empty() && fs::equivalent(p, skip, fe)) continue;
        if (out.files.size() >= kMaxFiles) {
            out.problems.push_back(dir + ": more than " + std::to_string(kMaxFiles) +
                                   " files; the rest were not looked at");
            break;
        }
        out.files.push_back(p);
    }
    std::sort(out.files.begin(), out.files.end());
}

// The files a DICOMDIR names. Any problem is put in `problem` (and nothing returned) so the
// caller can fall back to scanning the folder.
std::vector<std::string> dicomdir_files(const std::string& path, std::vector<std::string>& notes,
                                        std::string& problem) {
    std::vector<std::string> files;
    if (dicom_signature(path) == Signature::None) {
        problem = "not a DICOM file";
        return files;
    }
    DcmFileFormat ff;
    OFCondition c = ff.loadFile(OFFilename(path.c_str()), EXS_Unknown, EGL_noChange,
                                DCM_MaxReadLength, ERM_autoDetect);
    if (c.bad()) {
        problem = std::string("cannot read it (") + c.text() + ")";
        return files;
    }
    DcmDataset* ds = ff.getDataset();
    DcmSequenceOfItems* seq = nullptr;
    if (ds->findAndGetSequence(DCM_DirectoryRecordSequence, seq, OFFalse).bad() || !seq) {
        problem = "no DirectoryRecordSequence (not a DICOMDIR?)";
        return files;
    }
    fs::path root = fs::path(path).parent_path();
    if (root.empty()) root = ".";
    std::set<std::string> seen;
    std::vector<std::string> missing;
    // Every record with a ReferencedFileID names a file; the record hierarchy (offsets) is not
    // needed for that, so a DICOMDIR with broken links between records still works.
    for (unsigned long i = 0; i < seq->card(); ++i) {
        DcmItem* rec = seq->getItem(i);
        if (!rec) continue;
        OFString id;
        if (rec->findAndGetOFStringArray(DCM_ReferencedFileID, id).bad() || id.empty()) continue;
        std::vector<std::string> parts;
        std::string part;
        for (char ch : std::string(id.c_str())) {
            if (ch == '\\') {
                parts.push_back(part);
                part.clear();
            } else if (ch != ' ') {
                part += ch;
            }
        }
        parts.push_back(part);
        bool bad = false;
        for (const auto& q : parts) bad = bad || q.empty() || q == ".." || q == ".";
        if (bad) {
            missing.push_back(std::string(id.c_str()) + " (invalid file ID)");
            continue;
        }
        std::string f = resolve_file_id(root, parts);
        if (f.empty()) {
            std::string rel;
            for (size_t k = 0; k < parts.size(); ++k) rel += (k ? "/" : "") + parts[k];
            missing.push_back(rel);
            continue;
        }
        if (seen.insert(f).second) files.push_back(f);
    }
    if (!missing.empty())
        notes.push_back(path + ": " + std::to_string(missing.size()) +
                        " file(s) named in the DICOMDIR do not exist: " + join_some(missing));
    if (files.empty() && missing.empty()) problem = "the DICOMDIR lists no files";
    return files;
}

}  // namespace

FileList list_files(const std::string& path) {
    FileList out;
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
        out.root = path;
        walk(path, out, "");
        return out;
    }
    if (!fs::exists(path, ec)) fail(path + ": file not found");
    bool looks_dir = false;
    {
        std::string name = fs::path(path).filename().string();
        std::string low;
        for (char c : name) low += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        looks_dir = low == "dicomdir";
        if (!looks_dir) {
            try {
                looks_dir = read_header(path).is_dicomdir;
            } catch (const Error&) {
            }
        }
    }
    out.root = path;
    if (!looks_dir) {
        out.files.push_back(path);
        return out;
    }
    out.from_dicomdir = true;
    std::string problem;
    std::vector<std::string> notes;
    try {
        out.files = dicomdir_files(path, notes, problem);
    } catch (...) {
        try {
            rethrow_as_error(path);
        } catch (const Error& e) {
            problem = e.what();
            if (problem.rfind(path + ": ", 0) == 0) problem = problem.substr(path.size() + 2);
            out.files.clear();
        }
    }
    for (auto& n : notes) out.problems.push_back(n);
    if (!problem.empty()) {
        if (problem == "the DICOMDIR lists no files") fail(path + ": " + problem);
        // A broken DICOMDIR: the files are usually still next to it.
        std::string dir = fs::path(path).parent_path().string();
        if (dir.empty()) dir = ".";
        out.problems.push_back(path + ": broken DICOMDIR (" + problem + "): scanned the folder " +
                               dir + " instead");
        out.from_dicomdir = false;
        walk(dir, out, path);
    }
    return out;
}

Scan scan_files(const std::string& path, const ProgressFn& progress) {
    Scan s;
    s.list = list_files(path);
    s.problems = s.list.problems;
    std::set<std::string> instances;
    size_t dup = 0;
    const size_t n = s.list.files.size();
    for (size_t i = 0; i < n; ++i) {
        const std::string& f = s.list.files[i];
        if (progress && (i % 16 == 0)) progress(static_cast<double>(i) / std::max<size_t>(1, n));
        Signature sig = dicom_signature(f);
        if (sig == Signature::None) {
            // In a folder, other files (READMEs, thumbnails) are normal; a *.dcm that is not
            // DICOM is worth a warning.
            if (is_named_dicom(f) && n > 1)
                s.problems.push_back(f + ": not a DICOM file (no DICM marker)");
            else if (n > 1)
                s.skipped.push_back(f + ": not DICOM");
            else
                read_header(f);  // throws the precise message for a single file
            continue;
        }
        DcmHeader h;
        try {
            h = read_header(f);
        } catch (const Error& e) {
            if (n == 1) throw;
            s.problems.push_back(e.what());
            continue;
        }
        if (h.is_dicomdir) {
            s.skipped.push_back(f + ": DICOMDIR");
            continue;
        }
        if (!h.sop_instance.empty() && !instances.insert(h.sop_instance).second) {
            ++dup;
            s.skipped.push_back(f + ": another copy of an instance already read");
            continue;
        }
        std::string other = non_image_reason(h);
        if (!other.empty()) {
            s.skipped.push_back(f + ": " + other);
            continue;
        }
        std::string why = image_problem(h);
        if (!why.empty()) {
            s.problems.push_back(f + ": " + why);
            continue;
        }
        s.headers.push_back(std::move(h));
    }
    if (progress) progress(1.0);
    (void)dup;
    return s;
}

std::vector<SeriesGroup> group_series(const Scan& scan) {
    std::map<std::string, SeriesGroup> by_uid;
    std::vector<SeriesGroup> segs;
    for (const auto& h : scan.headers) {
        if (h.is_seg) {
            SeriesGroup g;
            g.uid = h.series_uid;
            g.headers.push_back(&h);
            g.frames = h.frames.size();
            segs.push_back(g);
            continue;
        }
        SeriesGroup& g = by_uid[h.series_uid];
        g.uid = h.series_uid;
        g.headers.push_back(&h);
        g.frames += h.frames.size();
    }
    std::vector<SeriesGroup> out;
    for (auto& kv : by_uid) out.push_back(kv.second);
    for (auto& g : segs) out.push_back(g);
    return out;
}

SeriesSummary summarize(const SeriesGroup& g) {
    SeriesSummary s;
    s.uid = g.uid;
    const DcmHeader& h0 = *g.headers.front();
    s.modality = h0.modality;
    s.description = h0.series_description;
    s.sop_class = h0.sop_class_name;
    s.series_number = h0.series_number;
    s.files = g.headers.size();
    s.frames = g.frames;
    s.is_seg = h0.is_seg;
    s.dims = {h0.px.columns, h0.px.rows, 0};
    const FrameGeom& f0 = h0.frames.front();
    s.orientation = f0.orientation;
    s.spacing = {f0.column_spacing, f0.row_spacing, 0};
    // Distinct positions along the normal and their median gap.
    Vec3 n = normalize(cross({f0.orientation[0], f0.orientation[1], f0.orientation[2]},
                             {f0.orientation[3], f0.orientation[4], f0.orientation[5]}));
    std::vector<double> d;
    for (const DcmHeader* h : g.headers)
        for (const auto& f : h->frames)
            if (f.has_position) d.push_back(dot(f.position, n));
    std::sort(d.begin(), d.end());
    std::vector<double> u;
    for (double x : d)
        if (u.empty() || x - u.back() > 1e-3) u.push_back(x);
    s.dims[2] = static_cast<int>(std::max<size_t>(u.size(), d.empty() ? g.frames : 1));
    if (u.size() > 1) {
        // The spacing the loader takes (dicom_series.cpp, "geometry of what was decoded"), so
        // the summary and the loaded geometry print one number: evenly spaced, the span over
        // the gaps; uneven but fillable (missing slices), the smallest gap fitted to the span;
        // else (the loader refuses or keeps a run) the median gap.
        const size_t n = u.size();
        const double range = u.back() - u.front(), even = range / static_cast<double>(n - 1);
        auto tol_for = [](double x) { return std::max(0.01, 0.05 * x); };
        double worst = 0;
        for (size_t i = 0; i < n; ++i) worst = std::max(worst, std::fabs(u[i] - (u.front() + i * even)));
        std::vector<double> gaps;
        for (size_t i = 1; i < n; ++i) gaps.push_back(u[i] - u[i - 1]);
        std::sort(gaps.begin(), gaps.end());
        const double smallest = gaps.front();
        const size_t resampled = static_cast<size_t>(std::llround(range / smallest)) + 1;
        if (worst <= tol_for(even))
            s.spacing[2] = even;
        else if (gaps.back() <= 3 * smallest + tol_for(smallest) && resampled <= 2 * n + 16)
            s.spacing[2] = range / static_cast<double>(resampled - 1);
        else
            s.spacing[2] = gaps[gaps.size() / 2];
    } else {
        // One slice: what the loader takes too.
        s.spacing[2] = f0.spacing_between > 0 ? f0.spacing_between
                       : f0.slice_thickness > 0 ? f0.slice_thickness
                                                : 1.0;
        s.spacing_source = f0.spacing_between > 0   ? "SpacingBetweenSlices"
                           : f0.slice_thickness > 0 ? "SliceThickness"
                                                    : "nothing better known";
    }
    return s;
}

}  // namespace mvr::dicom::detail
