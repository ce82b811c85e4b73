// DICOM SEG -> label map. Each frame is one segment on one plane; its PlanePositionSequence
// says where. The frames are placed on the SEG's own grid (the frames' plane, slices from the
// lowest to the highest frame position), then, when a reference grid is given, sampled
// nearest-neighbour onto it through world space.
#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace mvr::dicom {

// CIELab (D65) <-> sRGB; the DICOM encoding of Lab is PS3.3 C.10.7.1.1.
namespace {
const double kXn = 0.95047, kYn = 1.0, kZn = 1.08883;  // D65 white
double lab_f_inv(double t) {
    const double d = 6.0 / 29.0;
    return t > d ? t * t * t : 3 * d * d * (t - 4.0 / 29.0);
}
double lab_f(double t) {
    const double d = 6.0 / 29.0;
    return t > d * d * d ? std::cbrt(t) : t / (3 * d * d) + 4.0 / 29.0;
}
double srgb_encode(double c) {
    c = std::min(1.0, std::max(0.0, c));
    return c <= 0.0031308 ? 12.92 * c : 1.055 * std::pow(c, 1 / 2.4) - 0.055;
}
double srgb_decode(double c) {
    c = std::min(1.0, std::max(0.0, c));
    return c <= 0.04045 ? c / 12.92 : std::pow((c + 0.055) / 1.055, 2.4);
}
}  // namespace

std::array<double, 3> cielab_to_rgb(const std::array<uint16_t, 3>& lab) {
    double L = lab[0] * 100.0 / 65535.0;
    double a = lab[1] * 255.0 / 65535.0 - 128.0;
    double b = lab[2] * 255.0 / 65535.0 - 128.0;
    double fy = (L + 16) / 116, fx = fy + a / 500, fz = fy - b / 200;
    double X = kXn * lab_f_inv(fx), Y = kYn * lab_f_inv(fy), Z = kZn * lab_f_inv(fz);
    double r = 3.2404542 * X - 1.5371385 * Y - 0.4985314 * Z;
    double g = -0.9692660 * X + 1.8760108 * Y + 0.0415560 * Z;
    double bl = 0.0556434 * X - 0.2040259 * Y + 1.0572252 * Z;
    return {srgb_encode(r), srgb_encode(g), srgb_encode(bl)};
}

std::array<uint16_t, 3> rgb_to_cielab(const std::array<double, 3>& rgb) {
    double r = srgb_decode(rgb[0]), g = srgb_decode(rgb[1]), b = srgb_decode(rgb[2]);
    double X = 0.4124564 * r + 0.3575761 * g + 0.1804375 * b;
    double Y = 0.2126729 * r + 0.7151522 * g + 0.0721750 * b;
    double Z = 0.0193339 * r + 0.1191920 * g + 0.9503041 * b;
    double fx = lab_f(X / kXn), fy = lab_f(Y / kYn), fz = lab_f(Z / kZn);
    double L = 116 * fy - 16, a = 500 * (fx - fy), bb = 200 * (fy - fz);
    auto enc = [](double v, double lo, double span) {
        double x = std::round((v - lo) / span * 65535.0);
        return static_cast<uint16_t>(std::min(65535.0, std::max(0.0, x)));
    };
    return {enc(L, 0, 100), enc(a, -128, 255), enc(bb, -128, 255)};
}

}  // namespace mvr::dicom

namespace mvr::dicom::detail {

namespace {

// Nearest-neighbour resampling of a label grid onto `target`'s voxels through world space.
Grid nearest_onto(const Grid& src, const Grid& target) {
    Grid out;
    out.dims = target.dims;
    out.index_to_world = target.index_to_world;
    out.type = src.type;
    out.allocate();
    bool ok = false;
    Mat4 m = inverse(src.index_to_world, &ok) * target.index_to_world;
    if (!ok) return out;
    const size_t es = scalar_size(src.type);
    for (int k = 0; k < target.dims[2]; ++k)
        for (int j = 0; j < target.dims[1]; ++j) {
            Vec3 base = m.point({0, static_cast<double>(j), static_cast<double>(k)});
            Vec3 step = m.vector({1, 0, 0});
            for (int i = 0; i < target.dims[0]; ++i) {
                Vec3 p = base + step * static_cast<double>(i);
                long x = std::lround(p.x), y = std::lround(p.y), z = std::lround(p.z);
                if (x < 0 || y < 0 || z < 0 || x >= src.dims[0] || y >= src.dims[1] ||
                    z >= src.dims[2])
                    continue;
                std::memcpy(out.data->data() + out.index(i, j, k) * es,
                            src.data->data() + src.index(static_cast<int>(x), static_cast<int>(y),
                                                         static_cast<int>(z)) *
                                                   es,
                            es);
            }
        }
    return out;
}

// A distinct colour for segments without a recommended one.
std::array<double, 3> fallback_color(int number) {
    static const double c[8][3] = {{0.9, 0.3, 0.3}, {0.3, 0.8, 0.3}, {0.3, 0.4, 0.9},
                                   {0.9, 0.8, 0.2}, {0.8, 0.3, 0.8}, {0.2, 0.8, 0.8},
                                   {0.9, 0.6, 0.3}, {0.6, 0.6, 0.6}};
    const double* p = c[static_cast<unsigned>(number) % 8];
    return {p[0], p[1], p[2]};
}

}  // namespace

LoadedImage build_seg(const DcmHeader& h, const Grid* reference, const ProgressFn& progress) {
    const std::string& file = h.path;
    LoadedImage out;
    auto& notes = out.notes;
    std::string type = h.seg_type;
    bool fractional = false;
    if (type == "BINARY") {
        if (h.px.bits_allocated != 1)
            fail(file + ": BINARY segmentation with BitsAllocated " +
                 std::to_string(h.px.bits_allocated) + " (must be 1)");
    } else if (type == "FRACTIONAL") {
        fractional = true;
        if (h.px.bits_allocated != 8)
            fail(file + ": FRACTIONAL segmentation with BitsAllocated " +
                 std::to_string(h.px.bits_allocated) + " (must be 8)");
    } else if (type == "LABELMAP") {
        fail(file + ": LABELMAP segmentations (DICOM 2024) are not supported yet");
    } else {
        fail(file + ": unknown SegmentationType \"" + type + "\" (BINARY or FRACTIONAL)");
    }
    std::string problem = image_problem(h);
    if (!problem.empty()) fail(file + ": " + problem);
    for (const auto& n : h.notes) notes.push_back(n);
    const int max_frac = std::max(1, h.max_fractional);

    // Usable frames: a position and a segment.
    std::vector<const FrameGeom*> frames;
    size_t no_pos = 0, no_seg = 0;
    for (const auto& f : h.frames) {
        if (!f.has_position) {
            ++no_pos;
            continue;
        }
        if (f.segment <= 0) {
            ++no_seg;
            continue;
        }
        frames.push_back(&f);
    }
    if (frames.empty())
        fail(file +
             ": no SEG frame has both a PlanePositionSequence and a segment number "
             "(SegmentIdentificationSequence); cannot place the frames");
    if (no_pos)
        notes.push_back(std::to_string(no_pos) +
                        " frame(s) without PlanePositionSequence left out");
    if (no_seg)
        notes.push_back(std::to_string(no_seg) +
                        " frame(s) without ReferencedSegmentNumber left out");

    // Plane of the first frame; frames on other planes are left out.
    const FrameGeom& f0 = *frames.front();
    Vec3 r = normalize(Vec3{f0.orientation[0], f0.orientation[1], f0.orientation[2]});
    Vec3 c = normalize(Vec3{f0.orientation[3], f0.orientation[4], f0.orientation[5]});
    if (length(r) == 0 || length(c) == 0)
        fail(file + ": ImageOrientationPatient has a zero vector");
    c = normalize(c - r * dot(c, r));
    Vec3 n = normalize(cross(r, c));
    {
        std::vector<const FrameGeom*> kept;
        size_t other = 0;
        for (const FrameGeom* f : frames) {
            double diff = 0;
            for (int i = 0; i < 6; ++i)
                diff = std::max(diff, std::fabs(f->orientation[i] - f0.orientation[i]));
            if (diff > 1e-3)
                ++other;
            else
                kept.push_back(f);
        }
        if (other)
            notes.push_back(std::to_string(other) +
                            " frame(s) on another plane orientation left "
                            "out");
        frames.swap(kept);
    }
    const double cs = f0.column_spacing, rs = f0.row_spacing;

    // Slices: the distinct frame positions along the normal.
    std::vector<double> d;
    for (const FrameGeom* f : frames) d.push_back(dot(f->position, n));
    std::vector<double> u = d;
    std::sort(u.begin(), u.end());
    std::vector<double> distinct;
    for (double x : u)
        if (distinct.empty() || x - distinct.back() > 0.01) distinct.push_back(x);
    const double dmin = distinct.front(), dmax = distinct.back();
    double s = 0;
    auto on_grid = [&](double step) {
        for (double x : distinct) {
            double q = (x - dmin) / step;
            if (std::fabs(q - std::round(q)) > 0.05) return false;
        }
        return true;
    };
    if (f0.spacing_between > 0 && on_grid(f0.spacing_between)) {
        s = f0.spacing_between;
    } else if (distinct.size() > 1) {
        double gmin = distinct[1] - distinct[0];
        for (size_t i = 2; i < distinct.size(); ++i)
            gmin = std::min(gmin, distinct[i] - distinct[i - 1]);
        s = gmin;
        if (!on_grid(gmin))
            notes.push_back(
                "frame positions are not on a regular grid: each frame was placed on "
                "the nearest slice of a " +
                fmt(gmin) + " mm grid");
    } else {
        s = f0.spacing_between > 0   ? f0.spacing_between
            : f0.slice_thickness > 0 ? f0.slice_thickness
                                     : 1.0;
    }
    const long nslices = std::lround((dmax - dmin) / s) + 1;
    if (nslices < 1 || nslices > 100000)
        fail(file + ": frame positions span " + fmt(dmax - dmin) + " mm at " + fmt(s) +
             " mm spacing: refusing " + std::to_string(nslices) + " slices (corrupt?)");

    // Reference in-plane frame: a frame at the lowest position.
    const FrameGeom* ref = frames.front();
    for (size_t i = 0; i < frames.size(); ++i)
        if (d[i] < dot(ref->position, n) - 1e-9) ref = frames[i];
    const Vec3 origin = ref->position - n * (dot(ref->position, n) - dmin);

    int max_segment = 0;
    for (const FrameGeom* f : frames) max_segment = std::max(max_segment, f->segment);
    for (const auto& sd : h.segments) max_segment = std::max(max_segment, sd.number);
    Grid& g = out.grid;
    g.type = max_segment <= 255 ? ScalarType::UInt8 : ScalarType::UInt16;
    g.dims = {h.px.columns, h.px.rows, static_cast<int>(nslices)};
    {
        // Frame positions far apart (a corrupt position or spacing) must not allocate a huge
        // grid: the label map may be at most 2000 times the file (sparse frames) plus 256 MB.
        double bytes = static_cast<double>(g.dims[0]) * g.dims[1] * g.dims[2] * scalar_size(g.type);
        std::error_code ec;
        double file_bytes = static_cast<double>(std::filesystem::file_size(file, ec));
        if (bytes > std::ldexp(1.0, 34) || bytes > 256e6 + 2000.0 * file_bytes)
            fail(file + ": SEG grid " + std::to_string(g.dims[0]) + "x" +
                 std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) +
                 " is too large for the file (corrupt frame "
                 "positions?)");
    }
    Vec3 ax[3] = {r * cs, c * rs, n * s};
    for (int row = 0; row < 3; ++row) {
        for (int col = 0; col < 3; ++col) g.index_to_world(row, col) = ax[col][row];
        g.index_to_world(row, 3) = origin[row];
    }
    g.allocate();
    std::vector<uint8_t> best;
    if (fractional) best.assign(g.voxel_count(), 0);

    std::map<int, size_t> frame_index;  // file frame number -> position in `frames`
    std::vector<int> wanted;
    for (size_t i = 0; i < frames.size(); ++i) {
        frame_index[frames[i]->index] = i;
        wanted.push_back(frames[i]->index);
    }
    size_t overlaps = 0, outside = 0, fractional_px = 0, done = 0;
    bool subpixel = false;
    std::map<int, size_t> voxels_per_segment;
    const int W = g.dims[0], H = g.dims[1];
    decode_frames(h, wanted, [&](int fi, const int64_t* px) {
        const FrameGeom& f = *frames[frame_index[fi]];
        const int seg = f.segment;
        double df = dot(f.position, n);
        long k = std::lround((df - dmin) / s);
        Vec3 l = f.position - origin - n * (df - dmin);
        double du = dot(l, r) / cs, dv = dot(l, c) / rs;
        long ou = std::lround(du), ov = std::lround(dv);
        if (std::fabs(du - ou) > 0.01 || std::fabs(dv - ov) > 0.01) subpixel = true;
        for (int y = 0; y < H; ++y)
            for (int x = 0; x < W; ++x) {
                int64_t v = px[static_cast<size_t>(y) * W + x];
                if (v == 0) continue;
                bool on = fractional ? 2 * v >= max_frac : true;
                if (fractional && v != max_frac) ++fractional_px;
                if (!on) continue;
                long X = x + ou, Y = y + ov;
                if (X < 0 || Y < 0 || X >= W || Y >= H || k < 0 || k >= nslices) {
                    ++outside;
                    continue;
                }
                size_t idx = g.index(static_cast<int>(X), static_cast<int>(Y), static_cast<int>(k));
                int existing = static_cast<int>(g.stored(idx));
                if (existing != 0 && existing != seg) ++overlaps;
                if (fractional) {
                    if (v < best[idx]) continue;  // a larger fraction of another segment holds it
                    best[idx] = static_cast<uint8_t>(std::min<int64_t>(255, v));
                }
                g.set_stored(idx, seg);
            }
        ++done;
        if (progress) progress(0.9 * static_cast<double>(done) / frames.size());
    });
    for (size_t v = 0; v < g.voxel_count(); ++v)
        if (double x = g.stored(v)) ++voxels_per_segment[static_cast<int>(x)];

    if (subpixel)
        notes.push_back(
            "frames are shifted in-plane by fractions of a pixel: placed at the "
            "nearest pixel");
    if (outside)
        notes.push_back(std::to_string(outside) + " segment pixel(s) fall outside the SEG grid");
    if (overlaps)
        notes.push_back(std::to_string(overlaps) + " voxel(s) claimed by more than one segment: " +
                        (fractional ? "the segment with the largest fraction wins"
                                    : "the segment of the later frame wins"));
    if (fractional)
        notes.push_back("FRACTIONAL (" + h.seg_fractional_type + ", maximum " +
                        std::to_string(max_frac) +
                        "): a voxel belongs to a segment where its "
                        "fraction is >= 0.5" +
                        (fractional_px ? "" : " (all fractions are 0 or 1 here)"));

    // Segment descriptions -> tissue-table entries.
    std::map<int, bool> listed;
    for (const auto& sd : h.segments) {
        LabelInfo li;
        li.value = sd.number;
        li.name = !sd.label.empty()           ? sd.label
                  : !sd.property_type.empty() ? sd.property_type
                                              : "segment " + std::to_string(sd.number);
        li.color = sd.has_color ? cielab_to_rgb(sd.lab) : fallback_color(sd.number);
        li.code = sd.property_code;
        li.code_meaning = sd.property_type;
        out.segments.push_back(li);
        listed[sd.number] = true;
    }
    std::vector<std::string> unlisted;
    for (const FrameGeom* f : frames)
        if (!listed.count(f->segment)) {
            listed[f->segment] = true;
            unlisted.push_back(std::to_string(f->segment));
            LabelInfo li;
            li.value = f->segment;
            li.name = "segment " + std::to_string(f->segment);
            li.color = fallback_color(f->segment);
            out.segments.push_back(li);
        }
    if (!unlisted.empty())
        notes.push_back("frames refer to segment numbers not in the SegmentSequence: " +
                        join_some(unlisted));

    std::vector<std::string> per;
    for (const auto& sd : out.segments)
        per.push_back(std::to_string(sd.value) + " \"" + sd.name + "\" " +
                      std::to_string(voxels_per_segment[sd.value]) + " voxels");
    std::string counts = join_some(per, 8);
    notes.insert(
        notes.begin(),
        "DICOM SEG (" + type + "): " + std::to_string(out.segments.size()) + " segment(s) in " +
            std::to_string(frames.size()) + " frame(s) on a " + std::to_string(g.dims[0]) + "x" +
            std::to_string(g.dims[1]) + "x" + std::to_string(g.dims[2]) + " grid" +
            (h.referenced_series_uid.empty() ? ""
                                             : "; drawn on series " + h.referenced_series_uid) +
            (counts.empty() ? "" : "; " + counts));

    if (reference) {
        Grid on_ref = nearest_onto(g, *reference);
        size_t kept = 0;
        for (size_t v = 0; v < on_ref.voxel_count(); ++v) kept += on_ref.stored(v) != 0;
        notes.push_back("placed on the reference grid (" + std::to_string(reference->dims[0]) +
                        "x" + std::to_string(reference->dims[1]) + "x" +
                        std::to_string(reference->dims[2]) +
                        ") through world space, nearest neighbour: " + std::to_string(kept) +
                        " labelled voxels");
        out.grid = std::move(on_ref);
    }
    if (progress) progress(1.0);
    return out;
}

}  // namespace mvr::dicom::detail
