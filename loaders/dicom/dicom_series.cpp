// One series of frames -> one volume. The order of work:
//   1. keep the frames that agree (image size, orientation, pixel spacing, having a position),
//      sort them along the slice normal, leave out duplicate positions;
//   2. decode every kept frame into a stack in that order (a frame that fails to decode is
//      left out with a note, the others stay);
//   3. look at the positions of what was decoded: evenly spaced (the common case, used as is),
//      a few missing slices (filled by linear interpolation), many missing slices (the longest
//      evenly spaced run is kept), uneven spacing (resampled to the smallest gap), and
//      positions that drift sideways (gantry tilt: each slice shifted in-plane);
//   4. rescale: one slope/intercept for all frames keeps the stored integers; otherwise the
//      values are computed and stored as int16 when they are integers that fit, else float.
// Every decision that changes or leaves out data is said in the notes (docs/dicom.md).
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <set>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace mvr::dicom::detail {

namespace {

struct Slice {
    const DcmHeader* h = nullptr;
    const FrameGeom* g = nullptr;
    double d = 0;  // position along the slice normal (mm)
    std::string where() const {
        std::string s = base_name(h->path);
        if (h->px.frames > 1) s += " frame " + std::to_string(g->index + 1);
        return s;
    }
};

std::string series_name(const DcmHeader& h) {
    std::string s = "series " + (h.series_uid.empty() ? std::string("(no UID)") : h.series_uid);
    s += " (" + (h.modality.empty() ? std::string("?") : h.modality);
    if (!h.series_description.empty()) s += ", \"" + h.series_description + "\"";
    return s + ")";
}

// Keeps the slices whose key is the most common one; says what was left out and why.
template <typename KeyFn>
void keep_majority(std::vector<Slice>& v, KeyFn key, const std::string& what,
                   std::vector<std::string>& notes) {
    std::map<std::string, size_t> count;
    for (const auto& s : v) ++count[key(s)];
    if (count.size() <= 1) return;
    std::string best;
    size_t most = 0;
    for (const auto& s : v) {  // first seen wins ties: deterministic
        size_t c = count[key(s)];
        if (c > most) {
            most = c;
            best = key(s);
        }
    }
    std::vector<std::string> dropped;
    std::vector<Slice> kept;
    for (const auto& s : v) {
        if (key(s) == best)
            kept.push_back(s);
        else
            dropped.push_back(s.where() + " (" + key(s) + ")");
    }
    notes.push_back(std::to_string(dropped.size()) + " frame(s) with a different " + what +
                    " than the other " + std::to_string(kept.size()) + " (" + best +
                    ") were left out: " + join_some(dropped));
    v.swap(kept);
}

std::string size_key(const Slice& s) {
    return std::to_string(s.h->px.columns) + "x" + std::to_string(s.h->px.rows);
}

std::string orientation_key(const Slice& s) {
    std::string k;
    for (int i = 0; i < 6; ++i) {
        char buf[24];
        // 3 decimals: scanners write the cosines with varying precision.
        double v = std::round(s.g->orientation[i] * 1000.0) / 1000.0;
        std::snprintf(buf, sizeof buf, "%s%.3f", i ? "\\" : "", v == 0 ? 0.0 : v);
        k += buf;
    }
    return k;
}

std::string spacing_key(const Slice& s) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.4f\\%.4f", s.g->row_spacing, s.g->column_spacing);
    return buf;
}

// The stack: frames in sorted order, each frame rows*columns values of type `type`.
struct Stack {
    ScalarType type = ScalarType::Int16;
    int columns = 0, rows = 0;
    std::shared_ptr<std::vector<uint8_t>> data;
    size_t slice_bytes() const {
        return static_cast<size_t>(columns) * static_cast<size_t>(rows) * scalar_size(type);
    }
};

template <typename T>
void store_frame(uint8_t* dst, const int64_t* src, size_t n, bool as_values, double slope,
                 double intercept) {
    T* out = reinterpret_cast<T*>(dst);
    if (as_values) {
        for (size_t i = 0; i < n; ++i)
            out[i] = static_cast<T>(static_cast<double>(src[i]) * slope + intercept);
    } else {
        // Clamped: a lossy decoder may overshoot the stored range by a little.
        const int64_t lo = static_cast<int64_t>(std::numeric_limits<T>::lowest());
        const int64_t hi = static_cast<int64_t>(std::numeric_limits<T>::max());
        for (size_t i = 0; i < n; ++i) out[i] = static_cast<T>(std::min(hi, std::max(lo, src[i])));
    }
}

void store_any(ScalarType t, uint8_t* dst, const int64_t* src, size_t n, bool as_values,
               double slope, double intercept) {
    switch (t) {
        case ScalarType::UInt8:
            return store_frame<uint8_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::Int8:
            return store_frame<int8_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::UInt16:
            return store_frame<uint16_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::Int16:
            return store_frame<int16_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::UInt32:
            return store_frame<uint32_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::Int32:
            return store_frame<int32_t>(dst, src, n, as_values, slope, intercept);
        case ScalarType::Float32:
            return store_frame<float>(dst, src, n, as_values, slope, intercept);
        case ScalarType::Float64:
            return store_frame<double>(dst, src, n, as_values, slope, intercept);
    }
}

// Reading and writing one stored value of any type, rounding and clamping integers.
double read_value(ScalarType t, const uint8_t* p, size_t i) {
    switch (t) {
        case ScalarType::UInt8:
            return p[i];
        case ScalarType::Int8:
            return reinterpret_cast<const int8_t*>(p)[i];
        case ScalarType::UInt16:
            return reinterpret_cast<const uint16_t*>(p)[i];
        case ScalarType::Int16:
            return reinterpret_cast<const int16_t*>(p)[i];
        case ScalarType::UInt32:
            return reinterpret_cast<const uint32_t*>(p)[i];
        case ScalarType::Int32:
            return reinterpret_cast<const int32_t*>(p)[i];
        case ScalarType::Float32:
            return reinterpret_cast<const float*>(p)[i];
        case ScalarType::Float64:
            return reinterpret_cast<const double*>(p)[i];
    }
    return 0;
}

template <typename T>
void write_int(uint8_t* p, size_t i, double v) {
    double r = std::round(v);
    r = std::max<double>(std::numeric_limits<T>::lowest(),
                         std::min<double>(std::numeric_limits<T>::max(), r));
    reinterpret_cast<T*>(p)[i] = static_cast<T>(r);
}

void write_value(ScalarType t, uint8_t* p, size_t i, double v) {
    switch (t) {
        case ScalarType::UInt8:
            return write_int<uint8_t>(p, i, v);
        case ScalarType::Int8:
            return write_int<int8_t>(p, i, v);
        case ScalarType::UInt16:
            return write_int<uint16_t>(p, i, v);
        case ScalarType::Int16:
            return write_int<int16_t>(p, i, v);
        case ScalarType::UInt32:
            return write_int<uint32_t>(p, i, v);
        case ScalarType::Int32:
            return write_int<int32_t>(p, i, v);
        case ScalarType::Float32:
            reinterpret_cast<float*>(p)[i] = static_cast<float>(v);
            return;
        case ScalarType::Float64:
            reinterpret_cast<double*>(p)[i] = v;
            return;
    }
}

// Bilinear sample of one slice at (u, v) in pixels; `fill` outside.
double sample_bilinear(ScalarType t, const uint8_t* slice, int w, int h, double u, double v,
                       double fill) {
    if (u < -1e-9 || v < -1e-9 || u > w - 1 + 1e-9 || v > h - 1 + 1e-9) return fill;
    u = std::min(std::max(u, 0.0), static_cast<double>(w - 1));
    v = std::min(std::max(v, 0.0), static_cast<double>(h - 1));
    int u0 = std::min(static_cast<int>(u), w - 1), v0 = std::min(static_cast<int>(v), h - 1);
    int u1 = std::min(u0 + 1, w - 1), v1 = std::min(v0 + 1, h - 1);
    double fu = u - u0, fv = v - v0;
    auto at = [&](int x, int y) { return read_value(t, slice, static_cast<size_t>(y) * w + x); };
    return (1 - fv) * ((1 - fu) * at(u0, v0) + fu * at(u1, v0)) +
           fv * ((1 - fu) * at(u0, v1) + fu * at(u1, v1));
}

double min_value(ScalarType t, const std::vector<uint8_t>& data) {
    size_t n = data.size() / scalar_size(t);
    double lo = std::numeric_limits<double>::infinity();
    for (size_t i = 0; i < n; ++i) lo = std::min(lo, read_value(t, data.data(), i));
    return std::isfinite(lo) ? lo : 0.0;
}

}  // namespace

LoadedImage build_series(const std::vector<const DcmHeader*>& headers, const ProgressFn& progress) {
    if (headers.empty()) fail("DICOM: empty series");
    LoadedImage out;
    std::vector<std::string>& notes = out.notes;
    const DcmHeader& h0 = *headers.front();
    const std::string label = series_name(h0);
    const std::string first_file = h0.path;

    // Header notes (geometry fallbacks), once per distinct text.
    {
        std::map<std::string, std::vector<std::string>> by_note;
        for (const DcmHeader* h : headers)
            for (const auto& n : h->notes) by_note[n].push_back(base_name(h->path));
        for (const auto& kv : by_note)
            notes.push_back(kv.first + " (" + join_some(kv.second, 3) + ")");
    }

    // ---- 1. which frames --------------------------------------------------------------------
    std::vector<Slice> slices;
    for (const DcmHeader* h : headers)
        for (const auto& g : h->frames) slices.push_back({h, &g, 0});
    const size_t total_frames = slices.size();
    keep_majority(slices, size_key, "image size", notes);
    size_t with_orientation = 0;
    for (const auto& s : slices) with_orientation += s.g->has_orientation;
    if (with_orientation == 0)
        notes.push_back("no ImageOrientationPatient: axial orientation (1 0 0 0 1 0) assumed");
    keep_majority(slices, orientation_key, "orientation", notes);
    size_t with_spacing = 0;
    for (const auto& s : slices) with_spacing += s.g->has_spacing;
    if (with_spacing == 0) notes.push_back("no PixelSpacing: 1 mm pixels assumed");
    keep_majority(slices, spacing_key, "pixel spacing", notes);

    const FrameGeom& g0 = *slices.front().g;
    Vec3 row_dir = normalize(Vec3{g0.orientation[0], g0.orientation[1], g0.orientation[2]});
    Vec3 col_dir = normalize(Vec3{g0.orientation[3], g0.orientation[4], g0.orientation[5]});
    if (length(row_dir) == 0 || length(col_dir) == 0)
        fail(first_file + ": ImageOrientationPatient has a zero vector");
    double ortho = dot(row_dir, col_dir);
    if (std::fabs(ortho) > 1e-3) {
        notes.push_back("ImageOrientationPatient is not orthogonal (row . column = " + fmt(ortho) +
                        "): the column direction was made orthogonal to the row direction");
        col_dir = normalize(col_dir - row_dir * ortho);
    }
    const Vec3 normal = normalize(cross(row_dir, col_dir));
    const double col_spacing = g0.column_spacing, row_spacing = g0.row_spacing;

    // Positions.
    size_t with_position = 0;
    for (const auto& s : slices) with_position += s.g->has_position;
    bool synthetic_positions = false;
    if (with_position == 0) {
        // Without positions the only order is the instance order: tell the user.
        std::stable_sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) {
            if (a.h->instance_number != b.h->instance_number)
                return a.h->instance_number < b.h->instance_number;
            if (a.h->path != b.h->path) return a.h->path < b.h->path;
            return a.g->index < b.g->index;
        });
        double step = g0.spacing_between > 0   ? g0.spacing_between
                      : g0.slice_thickness > 0 ? g0.slice_thickness
                                               : 1.0;
        for (size_t i = 0; i < slices.size(); ++i) slices[i].d = static_cast<double>(i) * step;
        synthetic_positions = true;
        if (slices.size() > 1)
            notes.push_back("no ImagePositionPatient: slices ordered by InstanceNumber, " +
                            fmt(step) + " mm apart");
        else
            notes.push_back("no ImagePositionPatient: origin at 0 0 0");
    } else {
        if (with_position < slices.size()) {
            std::vector<std::string> dropped;
            std::vector<Slice> kept;
            for (const auto& s : slices) {
                if (s.g->has_position)
                    kept.push_back(s);
                else
                    dropped.push_back(s.where());
            }
            notes.push_back(
                std::to_string(dropped.size()) +
                " frame(s) without ImagePositionPatient were left out: " + join_some(dropped));
            slices.swap(kept);
        }
        for (auto& s : slices) s.d = dot(s.g->position, normal);
        std::stable_sort(slices.begin(), slices.end(), [](const Slice& a, const Slice& b) {
            if (a.d != b.d) return a.d < b.d;
            if (a.h->instance_number != b.h->instance_number)
                return a.h->instance_number < b.h->instance_number;
            if (a.h->path != b.h->path) return a.h->path < b.h->path;
            return a.g->index < b.g->index;
        });
    }

    // Duplicate positions: keep the first (lowest InstanceNumber) at each position.
    const double dup_tol = std::min(0.01, 0.05 * std::min(col_spacing, row_spacing));
    {
        std::vector<Slice> kept;
        std::vector<std::string> dropped;
        for (const auto& s : slices) {
            if (!kept.empty() && s.d - kept.back().d < dup_tol)
                dropped.push_back(s.where());
            else
                kept.push_back(s);
        }
        if (!dropped.empty())
            notes.push_back(std::to_string(dropped.size()) +
                            " frame(s) at a position another frame already has (duplicate "
                            "positions: a second acquisition, echo or time point?) were left "
                            "out, keeping the lowest InstanceNumber at each position: " +
                            join_some(dropped));
        slices.swap(kept);
    }

    // ---- Output type --------------------------------------------------------------------------
    bool uniform_rescale = true, uniform_bits = true;
    for (const auto& s : slices) {
        uniform_rescale = uniform_rescale &&
                          std::fabs(s.g->slope - g0.slope) <= 1e-9 * std::fabs(g0.slope) &&
                          std::fabs(s.g->intercept - g0.intercept) <=
                              1e-9 * std::max(1.0, std::fabs(g0.intercept));
        uniform_bits = uniform_bits && s.h->px.bits_allocated == h0.px.bits_allocated &&
                       s.h->px.pixel_representation == h0.px.pixel_representation;
    }
    const bool as_values = !(uniform_rescale && uniform_bits);
    Stack stack;
    stack.columns = h0.px.columns;
    stack.rows = h0.px.rows;
    if (as_values) {
        stack.type = ScalarType::Float32;
    } else {
        bool sgn = h0.px.pixel_representation == 1;
        switch (h0.px.bits_allocated) {
            case 8:
                stack.type = sgn ? ScalarType::Int8 : ScalarType::UInt8;
                break;
            case 16:
                stack.type = sgn ? ScalarType::Int16 : ScalarType::UInt16;
                break;
            default:
                stack.type = sgn ? ScalarType::Int32 : ScalarType::UInt32;
                break;
        }
    }

    // ---- 2. decode ----------------------------------------------------------------------------
    const size_t npx = static_cast<size_t>(stack.columns) * static_cast<size_t>(stack.rows);
    {
        // A corrupt header (Rows, Columns, NumberOfFrames) must not make us allocate what the
        // files cannot hold: native data was checked against its length already; compressed
        // data is allowed 2000:1 (far beyond any codec on real images) plus 256 MB.
        double bytes = static_cast<double>(npx) * slices.size() * scalar_size(stack.type);
        double file_bytes = 0;
        std::set<std::string> seen;
        for (const auto& sl : slices)
            if (seen.insert(sl.h->path).second) {
                std::error_code ec;
                file_bytes += static_cast<double>(std::filesystem::file_size(sl.h->path, ec));
            }
        if (bytes > std::ldexp(1.0, 35) || bytes > 256e6 + 2000.0 * file_bytes)
            fail(first_file + ": " + label + " claims " + fmt(bytes / 1e9) + " GB of voxels in " +
                 fmt(file_bytes / 1e6) +
                 " MB of files; refusing (corrupt Rows, Columns or "
                 "NumberOfFrames?)");
    }
    stack.data = std::make_shared<std::vector<uint8_t>>(slices.size() * stack.slice_bytes());
    std::vector<bool> ok(slices.size(), false);
    std::vector<std::string> decode_errors;
    {
        // Frames grouped by file, so each file is opened and parsed once.
        std::map<const DcmHeader*, std::vector<std::pair<int, size_t>>> by_file;
        for (size_t i = 0; i < slices.size(); ++i)
            by_file[slices[i].h].push_back({slices[i].g->index, i});
        size_t done = 0;
        std::vector<const DcmHeader*> order;
        for (const auto& s : slices)
            if (std::find(order.begin(), order.end(), s.h) == order.end()) order.push_back(s.h);
        for (const DcmHeader* h : order) {
            const auto& list = by_file[h];
            std::map<int, size_t> slot;
            std::vector<int> frames;
            for (const auto& fi : list) {
                slot[fi.first] = fi.second;
                frames.push_back(fi.first);
            }
            try {
                decode_frames(*h, frames, [&](int f, const int64_t* px) {
                    size_t i = slot[f];
                    store_any(stack.type, stack.data->data() + i * stack.slice_bytes(), px, npx,
                              as_values, slices[i].g->slope, slices[i].g->intercept);
                    ok[i] = true;
                    ++done;
                    if (progress) progress(0.95 * static_cast<double>(done) / slices.size());
                });
            } catch (const Error& e) {
                decode_errors.push_back(e.what());
            }
        }
    }
    {
        size_t bad = std::count(ok.begin(), ok.end(), false);
        if (bad == slices.size())
            fail(decode_errors.empty() ? first_file + ": no frame could be decoded"
                                       : decode_errors.front());
        if (bad) {
            std::vector<std::string> dropped;
            std::vector<Slice> kept;
            auto packed =
                std::make_shared<std::vector<uint8_t>>((slices.size() - bad) * stack.slice_bytes());
            size_t j = 0;
            for (size_t i = 0; i < slices.size(); ++i) {
                if (!ok[i]) {
                    dropped.push_back(slices[i].where());
                    continue;
                }
                std::memcpy(packed->data() + j * stack.slice_bytes(),
                            stack.data->data() + i * stack.slice_bytes(), stack.slice_bytes());
                kept.push_back(slices[i]);
                ++j;
            }
            notes.push_back(std::to_string(bad) +
                            " frame(s) could not be decoded and were left "
                            "out: " +
                            join_some(dropped) + " (" + join_some(decode_errors, 2) + ")");
            slices.swap(kept);
            stack.data = packed;
        }
    }

    // ---- 3. geometry of what was decoded ------------------------------------------------------
    const size_t n = slices.size();
    std::vector<double> target;  // output slice positions along the normal; empty: as stacked
    double spacing = 1.0;
    size_t run_first = 0, run_count = n;  // the part of the stack used
    if (n == 1) {
        spacing = g0.spacing_between > 0   ? g0.spacing_between
                  : g0.slice_thickness > 0 ? g0.slice_thickness
                                           : 1.0;
        if (total_frames == 1)
            notes.push_back("single slice: slice spacing " + fmt(spacing) + " mm (" +
                            (g0.spacing_between > 0   ? "SpacingBetweenSlices"
                             : g0.slice_thickness > 0 ? "SliceThickness"
                                                      : "nothing better known") +
                            ")");
    } else {
        std::vector<double> gaps(n - 1);
        for (size_t i = 0; i + 1 < n; ++i) gaps[i] = slices[i + 1].d - slices[i].d;
        std::vector<double> sorted = gaps;
        std::sort(sorted.begin(), sorted.end());
        const double median = sorted[sorted.size() / 2];
        const double range = slices.back().d - slices.front().d;
        const double even = range / static_cast<double>(n - 1);
        auto tol_for = [](double s) { return std::max(0.01, 0.05 * s); };
        double worst = 0;
        for (size_t i = 0; i < n; ++i)
            worst = std::max(worst, std::fabs(slices[i].d - (slices.front().d + i * even)));
        if (worst <= tol_for(even)) {
            spacing = even;  // evenly spaced: the common case, no resampling
        } else {
            // Uneven: resample onto the smallest gap when no gap is more than three times
            // it (at most two slices invented in a row, from their direct neighbours);
            // otherwise interpolation would invent whole stretches of anatomy: refuse.
            const double smallest = sorted.front();
            const double tol = tol_for(smallest);
            bool multiples = true;
            size_t missing = 0;
            std::vector<std::string> where;
            for (size_t i = 0; i + 1 < n; ++i) {
                double k = std::round(gaps[i] / smallest);
                if (k < 1 || std::fabs(gaps[i] - k * smallest) > tol * k) multiples = false;
                if (k >= 2) {
                    missing += static_cast<size_t>(k) - 1;
                    where.push_back(std::to_string(static_cast<long>(k) - 1) + " between " +
                                    fmt(slices[i].d) + " and " + fmt(slices[i + 1].d) + " mm");
                }
            }
            const size_t resampled = static_cast<size_t>(std::llround(range / smallest)) + 1;
            const bool fillable = sorted.back() <= 3 * smallest + tol && resampled <= 2 * n + 16;
            if (fillable) {
                spacing = range / static_cast<double>(resampled - 1);
                for (size_t j = 0; j < resampled; ++j)
                    target.push_back(slices.front().d + j * spacing);
                if (multiples)
                    notes.push_back("missing slices: " + std::to_string(missing) + " slice(s) of " +
                                    fmt(smallest) + " mm spacing are missing (" +
                                    join_some(where, 3) +
                                    " along the slice normal): resampled -- "
                                    "the missing slices were filled by linear interpolation "
                                    "between their neighbours");
                else
                    notes.push_back(
                        "non-uniform slice spacing (gaps from " + fmt(smallest) + " to " +
                        fmt(sorted.back()) + " mm): resampled to a uniform " + fmt(spacing) +
                        " mm by linear interpolation along the slice "
                        "normal (" +
                        std::to_string(resampled) + " slices from " + std::to_string(n) + ")");
            } else {
                // Too much would be invented: keep the longest evenly spaced run instead.
                size_t best_first = 0, best_len = 1;
                size_t i = 0;
                while (i + 1 < n) {
                    size_t j = i + 1;
                    double g = gaps[i];
                    while (j + 1 < n && std::fabs(gaps[j] - g) <= tol_for(g)) ++j;
                    size_t len = j - i + 1;
                    if (len > best_len) {
                        best_len = len;
                        best_first = i;
                    }
                    i = j;
                }
                run_first = best_first;
                run_count = best_len;
                std::vector<std::string> dropped;
                for (size_t k = 0; k < n; ++k)
                    if (k < run_first || k >= run_first + run_count)
                        dropped.push_back(slices[k].where() + " at " + fmt(slices[k].d) + " mm");
                std::string what = multiples ? std::to_string(missing) + " slices missing (" +
                                                   join_some(where, 3) + ")"
                                             : "uneven slice gaps from " + fmt(smallest) + " to " +
                                                   fmt(sorted.back()) + " mm";
                notes.push_back("refused to resample: " + what +
                                "; interpolating across gaps of "
                                "up to " +
                                fmt(sorted.back()) +
                                " mm would invent data. Loaded "
                                "the longest evenly spaced run (" +
                                std::to_string(run_count) + " of " + std::to_string(n) +
                                " slices), left out: " + join_some(dropped));
                if (run_count > 1)
                    spacing = (slices[run_first + run_count - 1].d - slices[run_first].d) /
                              static_cast<double>(run_count - 1);
                else
                    spacing = g0.spacing_between > 0   ? g0.spacing_between
                              : g0.slice_thickness > 0 ? g0.slice_thickness
                                                       : median;
            }
        }
    }

    // Lateral drift (gantry tilt): positions not on the line along the normal.
    const Slice& s0 = slices[run_first];
    std::vector<double> du(n, 0.0), dv(n, 0.0);
    bool tilt = false;
    if (!synthetic_positions) {
        double lateral_max = 0;
        for (size_t k = run_first; k < run_first + run_count; ++k) {
            Vec3 l = slices[k].g->position - s0.g->position - normal * (slices[k].d - s0.d);
            du[k] = dot(l, row_dir) / col_spacing;
            dv[k] = dot(l, col_dir) / row_spacing;
            lateral_max = std::max(lateral_max, length(l));
        }
        if (lateral_max > std::max(0.01, 0.1 * std::min(col_spacing, row_spacing))) {
            tilt = true;
            const Slice& sl = slices[run_first + run_count - 1];
            Vec3 l = sl.g->position - s0.g->position - normal * (sl.d - s0.d);
            double angle = run_count > 1 && sl.d > s0.d
                               ? std::atan2(length(l), sl.d - s0.d) * 180.0 / M_PI
                               : 0.0;
            notes.push_back("gantry tilt: slice positions move sideways by up to " +
                            fmt(lateral_max) + " mm (" + fmt(angle) +
                            " degrees) instead of along the slice normal: resampled -- each "
                            "slice was shifted in-plane (bilinear) onto an orthogonal grid; "
                            "voxels outside the scanned field get the lowest value");
        }
    }

    // ---- 4. output grid ----------------------------------------------------------------------
    Grid& g = out.grid;
    g.type = stack.type;
    g.rescale_slope = as_values ? 1.0 : g0.slope;
    g.rescale_intercept = as_values ? 0.0 : g0.intercept;
    const size_t sb = stack.slice_bytes();
    const int nout = target.empty() ? static_cast<int>(run_count) : static_cast<int>(target.size());
    g.dims = {stack.columns, stack.rows, nout};
    if (target.empty() && !tilt && run_first == 0 && run_count == n) {
        g.data = stack.data;  // no copy in the common case
    } else {
        const double fill = tilt ? min_value(stack.type, *stack.data) : 0.0;
        // In-plane shift of slice k, then along-normal interpolation between two slices.
        auto slice_ptr = [&](size_t k) -> const uint8_t* { return stack.data->data() + k * sb; };
        std::vector<std::vector<uint8_t>> cache(n);
        auto corrected = [&](size_t k) -> const uint8_t* {
            if (!tilt) return slice_ptr(k);
            if (cache[k].empty()) {
                cache[k].resize(sb);
                for (int y = 0; y < stack.rows; ++y)
                    for (int x = 0; x < stack.columns; ++x)
                        write_value(stack.type, cache[k].data(),
                                    static_cast<size_t>(y) * stack.columns + x,
                                    sample_bilinear(stack.type, slice_ptr(k), stack.columns,
                                                    stack.rows, x - du[k], y - dv[k], fill));
            }
            return cache[k].data();
        };
        g.allocate();
        uint8_t* dst = g.data->data();
        if (target.empty()) {
            for (size_t k = 0; k < run_count; ++k)
                std::memcpy(dst + k * sb, corrected(run_first + k), sb);
        } else {
            size_t lo = 0;
            for (size_t j = 0; j < target.size(); ++j) {
                double t = target[j];
                while (lo + 2 < n && slices[lo + 1].d <= t) ++lo;
                size_t hi = std::min(lo + 1, n - 1);
                double span = slices[hi].d - slices[lo].d;
                double w = span > 0 ? (t - slices[lo].d) / span : 0.0;
                w = std::min(std::max(w, 0.0), 1.0);
                const uint8_t* a = corrected(lo);
                uint8_t* o = dst + j * sb;
                if (w < 1e-6) {
                    std::memcpy(o, a, sb);
                } else if (w > 1 - 1e-6) {
                    std::memcpy(o, corrected(hi), sb);
                } else {
                    const uint8_t* b = corrected(hi);
                    for (size_t i = 0; i < npx; ++i)
                        write_value(stack.type, o, i,
                                    (1 - w) * read_value(stack.type, a, i) +
                                        w * read_value(stack.type, b, i));
                }
                // A slice no longer needed by later targets can be freed.
                if (tilt && lo > 0) std::vector<uint8_t>().swap(cache[lo - 1]);
            }
        }
    }

    // Storage: int16 wherever the values allow it (the renderer's native CT type).
    if (g.type == ScalarType::UInt16) {
        const uint16_t* p = g.as<uint16_t>();
        uint16_t hi = 0;
        for (size_t i = 0; i < g.voxel_count(); ++i) hi = std::max(hi, p[i]);
        int16_t* q = g.as<int16_t>();
        if (hi <= 32767) {
            g.type = ScalarType::Int16;  // same bytes, same values
        } else {
            for (size_t i = 0; i < g.voxel_count(); ++i)
                q[i] = static_cast<int16_t>(static_cast<int32_t>(p[i]) - 32768);
            g.type = ScalarType::Int16;
            g.rescale_intercept += 32768.0 * g.rescale_slope;
            notes.push_back("unsigned 16-bit values up to " + std::to_string(hi) +
                            " do not fit int16: stored as value - 32768 with the rescale "
                            "intercept raised by 32768 x slope (values unchanged)");
        }
    } else if (as_values) {
        const float* p = g.as<float>();
        bool ints = true;
        for (size_t i = 0; i < g.voxel_count() && ints; ++i)
            ints = p[i] == std::nearbyint(p[i]) && p[i] >= -32768.0f && p[i] <= 32767.0f;
        std::string why = !uniform_bits ? "frames differ in BitsAllocated / PixelRepresentation"
                                        : "frames have different RescaleSlope/Intercept";
        if (ints) {
            auto conv = std::make_shared<std::vector<uint8_t>>(g.voxel_count() * 2);
            int16_t* q = reinterpret_cast<int16_t*>(conv->data());
            for (size_t i = 0; i < g.voxel_count(); ++i) q[i] = static_cast<int16_t>(p[i]);
            g.data = conv;
            g.type = ScalarType::Int16;
            notes.push_back(why +
                            ": rescaled values stored as int16 (they are integers that "
                            "fit)");
        } else {
            notes.push_back(why + ": rescaled values stored as float32");
        }
    }

    // Geometry: columns of index_to_world are the row direction times the column spacing,
    // the column direction times the row spacing, and the normal times the slice spacing.
    // The first slice used (resampled targets start there too); without any positions the
    // slices were laid out along the normal from 0.
    Vec3 origin = synthetic_positions ? normal * s0.d : s0.g->position;
    Vec3 ax[3] = {row_dir * col_spacing, col_dir * row_spacing, normal * spacing};
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) g.index_to_world(r, c) = ax[c][r];
        g.index_to_world(r, 3) = origin[r];
    }

    // The summary first: what was loaded.
    std::set<std::string> syntaxes;
    std::set<const DcmHeader*> files;
    for (size_t k = run_first; k < run_first + run_count; ++k) {
        syntaxes.insert(slices[k].h->ts_name);
        files.insert(slices[k].h);
    }
    std::vector<std::string> ts(syntaxes.begin(), syntaxes.end());
    notes.insert(notes.begin(),
                 "DICOM " + label + ": " + std::to_string(run_count) + " slice(s) of " +
                     std::to_string(stack.columns) + "x" + std::to_string(stack.rows) + " from " +
                     std::to_string(files.size()) + " file(s)" +
                     (h0.multiframe_groups ? " (multi-frame, per-frame functional groups)" : "") +
                     "; transfer syntax " + join_some(ts, 3));
    if (progress) progress(1.0);
    return out;
}

}  // namespace mvr::dicom::detail
