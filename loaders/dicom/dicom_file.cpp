// One DICOM file: DCMTK set-up, the header reader (geometry of every frame, classic and
// enhanced multi-frame, SEG descriptions) and the pixel decoder (native, DCMTK's codecs, and
// JPEG 2000 through openjp2).
#include <dcmtk/config/osconfig.h>
#include <dcmtk/dcmdata/dcpxitem.h>
#include <dcmtk/dcmdata/dcrledrg.h>
#include <dcmtk/dcmdata/dctk.h>
#include <dcmtk/dcmjpeg/djdecode.h>
#include <dcmtk/dcmjpls/djdecode.h>
#include <dcmtk/oflog/oflog.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "loaders/dicom/dicom_internal.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::dicom::detail {

// ---- Set-up ----------------------------------------------------------------------------------

void init_dcmtk() {
    static std::once_flag once;
    static std::string problem;
    std::call_once(once, [] {
        // DCMTK logs parser warnings to stderr by default. We turn every problem into a note
        // or an error of our own that names the file, so its log is off unless asked for.
        const char* dbg = std::getenv("MVR_DICOM_DEBUG");
        OFLog::configure(dbg && *dbg ? OFLogger::DEBUG_LOG_LEVEL : OFLogger::OFF_LOG_LEVEL);
        // Elements stored with VR UN (written by tools that did not know the tag, e.g.
        // gdcmconv from implicit VR) are read with the dictionary's VR, so their values are
        // usable (pydicom's rtdose_rle.dcm).
        dcmEnableUnknownVRConversion.set(OFTrue);
        DcmRLEDecoderRegistration::registerCodecs();
        DJDecoderRegistration::registerCodecs();
        DJLSDecoderRegistration::registerCodecs();
        if (!dcmDataDict.isDictionaryLoaded())
            problem =
                "DCMTK's data dictionary is not loaded (expected /usr/share/libdcmtk17/dicom.dic "
                "from the Debian package libdcmtk17, or DCMDICTPATH)";
    });
    if (!problem.empty()) fail("DICOM: " + problem);
}

// ---- Small helpers ---------------------------------------------------------------------------

std::string join_some(const std::vector<std::string>& items, size_t limit) {
    std::string s;
    for (size_t i = 0; i < items.size() && i < limit; ++i) s += (i ? ", " : "") + items[i];
    if (items.size() > limit) s += " and " + std::to_string(items.size() - limit) + " more";
    return s;
}

std::string fmt(double v) {
    char buf[32];
    std::snprintf(buf, sizeof buf, "%.6g", v);
    return buf;
}

std::string base_name(const std::string& path) { return fs::path(path).filename().string(); }

namespace {

std::string trimmed(const OFString& s) {
    size_t a = 0, b = s.size();
    while (a < b && (s[a] == ' ' || s[a] == '\0')) ++a;
    while (b > a && (s[b - 1] == ' ' || s[b - 1] == '\0')) --b;
    return std::string(s.c_str() + a, b - a);
}

std::string get_string(DcmItem* item, const DcmTagKey& tag) {
    if (!item) return "";
    OFString s;
    if (item->findAndGetOFStringArray(tag, s).bad()) return "";
    return trimmed(s);
}

bool get_doubles(DcmItem* item, const DcmTagKey& tag, double* out, int n) {
    if (!item) return false;
    for (int i = 0; i < n; ++i) {
        Float64 v = 0;
        if (item->findAndGetFloat64(tag, v, static_cast<unsigned long>(i)).bad()) return false;
        if (!std::isfinite(v)) return false;
        out[i] = v;
    }
    return true;
}

int get_us(DcmItem* item, const DcmTagKey& tag, int fallback) {
    Uint16 v = 0;
    if (!item || item->findAndGetUint16(tag, v).bad()) return fallback;
    return v;
}

// IS values (InstanceNumber, NumberOfFrames, SeriesNumber) as text, so "1A" is caught.
bool get_is(DcmItem* item, const DcmTagKey& tag, long* out) {
    std::string s = get_string(item, tag);
    if (s.empty()) return false;
    char* end = nullptr;
    long v = std::strtol(s.c_str(), &end, 10);
    if (end == s.c_str() || *end != '\0') return false;
    *out = v;
    return true;
}

DcmItem* seq_item(DcmItem* item, const DcmTagKey& tag, int index = 0) {
    if (!item) return nullptr;
    DcmItem* out = nullptr;
    if (item->findAndGetSequenceItem(tag, out, index, OFFalse).bad()) return nullptr;
    return out;
}

long seq_count(DcmItem* item, const DcmTagKey& tag) {
    if (!item) return 0;
    DcmSequenceOfItems* seq = nullptr;
    if (item->findAndGetSequence(tag, seq, OFFalse).bad() || !seq) return 0;
    return static_cast<long>(seq->card());
}

// A functional group macro for one frame: the per-frame item wins over the shared one.
DcmItem* fg_macro(DcmItem* per_frame, DcmItem* shared, const DcmTagKey& tag) {
    if (DcmItem* it = seq_item(per_frame, tag)) return it;
    return seq_item(shared, tag);
}

void read_plane(DcmItem* pos_item, DcmItem* ori_item, DcmItem* meas_item, FrameGeom& g) {
    double v[6];
    if (get_doubles(pos_item, DCM_ImagePositionPatient, v, 3)) {
        g.has_position = true;
        g.position = {v[0], v[1], v[2]};
    }
    if (get_doubles(ori_item, DCM_ImageOrientationPatient, v, 6)) {
        g.has_orientation = true;
        std::copy(v, v + 6, g.orientation.begin());
    }
    if (get_doubles(meas_item, DCM_PixelSpacing, v, 2) && v[0] > 0 && v[1] > 0) {
        g.has_spacing = true;
        g.row_spacing = v[0];
        g.column_spacing = v[1];
    }
    if (get_doubles(meas_item, DCM_SliceThickness, v, 1)) g.slice_thickness = v[0];
    if (get_doubles(meas_item, DCM_SpacingBetweenSlices, v, 1)) g.spacing_between = v[0];
}

void read_rescale(DcmItem* item, FrameGeom& g) {
    double v;
    if (get_doubles(item, DCM_RescaleSlope, &v, 1) && v != 0) g.slope = v;
    if (get_doubles(item, DCM_RescaleIntercept, &v, 1)) g.intercept = v;
}

Vec3 normal_of(const std::array<double, 6>& o) {
    return normalize(cross({o[0], o[1], o[2]}, {o[3], o[4], o[5]}));
}

void read_segments(DcmDataset* ds, DcmHeader& h) {
    h.seg_type = get_string(ds, DCM_SegmentationType);
    h.seg_fractional_type = get_string(ds, DCM_SegmentationFractionalType);
    h.max_fractional = get_us(ds, DCM_MaximumFractionalValue, 255);
    long n = seq_count(ds, DCM_SegmentSequence);
    for (long i = 0; i < n; ++i) {
        DcmItem* it = seq_item(ds, DCM_SegmentSequence, static_cast<int>(i));
        SegmentDesc s;
        s.number = get_us(it, DCM_SegmentNumber, 0);
        s.label = get_string(it, DCM_SegmentLabel);
        s.description = get_string(it, DCM_SegmentDescription);
        s.algorithm = get_string(it, DCM_SegmentAlgorithmType);
        s.property_type =
            get_string(seq_item(it, DCM_SegmentedPropertyTypeCodeSequence), DCM_CodeMeaning);
        {
            DcmItem* type = seq_item(it, DCM_SegmentedPropertyTypeCodeSequence);
            std::string scheme = get_string(type, DCM_CodingSchemeDesignator);
            std::string value = get_string(type, DCM_CodeValue);
            if (!value.empty()) s.property_code = (scheme.empty() ? "?" : scheme) + ":" + value;
        }
        s.category =
            get_string(seq_item(it, DCM_SegmentedPropertyCategoryCodeSequence), DCM_CodeMeaning);
        Uint16 lab[3];
        bool ok = true;
        for (int c = 0; c < 3 && ok; ++c)
            ok = it->findAndGetUint16(DCM_RecommendedDisplayCIELabValue, lab[c], c).good();
        if (ok) {
            s.has_color = true;
            s.lab = {lab[0], lab[1], lab[2]};
        }
        h.segments.push_back(s);
    }
    if (DcmItem* rs = seq_item(ds, DCM_ReferencedSeriesSequence))
        h.referenced_series_uid = get_string(rs, DCM_SeriesInstanceUID);
}

// Frames of a file without functional groups: one frame, or a legacy multi-frame (RT dose,
// NM) whose frames are spaced along the normal by GridFrameOffsetVector or the slice spacing.
void classic_frames(DcmDataset* ds, DcmHeader& h) {
    FrameGeom g0;
    read_plane(ds, ds, ds, g0);
    read_rescale(ds, g0);
    if (!g0.has_spacing) {
        double v[2];
        if (get_doubles(ds, DCM_ImagerPixelSpacing, v, 2) && v[0] > 0 && v[1] > 0) {
            g0.has_spacing = true;
            g0.row_spacing = v[0];
            g0.column_spacing = v[1];
            h.notes.push_back("no PixelSpacing: ImagerPixelSpacing used");
        }
    }
    double scaling;
    if (h.modality == "RTDOSE" && get_doubles(ds, DCM_DoseGridScaling, &scaling, 1) &&
        scaling > 0) {
        // Dose = stored * DoseGridScaling (Gy): the same role as a rescale slope.
        g0.slope = scaling;
        g0.intercept = 0;
        h.notes.push_back("DoseGridScaling " + fmt(scaling) + " used as the rescale slope");
    }
    int64_t n = std::max<int64_t>(1, h.px.frames);
    if (n == 1) {
        h.frames.push_back(g0);
        return;
    }
    Vec3 normal = normal_of(g0.orientation);
    std::vector<double> offsets(static_cast<size_t>(n), 0.0);
    bool have = false;
    unsigned long count = 0;
    DcmElement* el = nullptr;
    if (ds->findAndGetElement(DCM_GridFrameOffsetVector, el, OFFalse).good() && el)
        count = el->getVM();
    if (count == static_cast<unsigned long>(n)) {
        have = get_doubles(ds, DCM_GridFrameOffsetVector, offsets.data(), static_cast<int>(n));
        // Relative offsets start at 0; absolute ones are z values (axial plans): either way
        // the distance from the first frame is offset - offset[0].
        for (int64_t k = n - 1; have && k >= 0; --k) offsets[k] -= offsets[0];
    }
    if (!have) {
        double step = g0.spacing_between > 0 ? g0.spacing_between : g0.slice_thickness;
        if (!(step > 0)) {
            step = 1.0;
            h.notes.push_back(
                "multi-frame image without frame positions: frames stacked 1 mm "
                "apart in frame order");
        } else {
            h.notes.push_back("multi-frame image without frame positions: frames " + fmt(step) +
                              " mm apart (SpacingBetweenSlices / SliceThickness)");
        }
        for (int64_t k = 0; k < n; ++k) offsets[k] = static_cast<double>(k) * step;
        if (!g0.has_position) g0.has_position = true;  // origin 0 0 0
    }
    for (int64_t k = 0; k < n; ++k) {
        FrameGeom g = g0;
        g.index = static_cast<int>(k);
        g.position = g0.position + normal * offsets[k];
        h.frames.push_back(g);
    }
}

void functional_group_frames(DcmDataset* ds, DcmHeader& h) {
    DcmItem* shared = seq_item(ds, DCM_SharedFunctionalGroupsSequence);
    long per = seq_count(ds, DCM_PerFrameFunctionalGroupsSequence);
    int64_t n = std::max<int64_t>(1, h.px.frames);
    if (per != n)
        h.notes.push_back("PerFrameFunctionalGroupsSequence has " + std::to_string(per) +
                          " items for " + std::to_string(n) + " frames: the first " +
                          std::to_string(std::min<int64_t>(per, n)) + " frames are used");
    int64_t use = std::min<int64_t>(per, n);
    // Attributes at the top level are the fallback (some writers put them there too).
    FrameGeom top;
    read_plane(ds, ds, ds, top);
    read_rescale(ds, top);
    for (int64_t k = 0; k < use; ++k) {
        DcmItem* pf = seq_item(ds, DCM_PerFrameFunctionalGroupsSequence, static_cast<int>(k));
        FrameGeom g = top;
        g.index = static_cast<int>(k);
        FrameGeom f;
        read_plane(fg_macro(pf, shared, DCM_PlanePositionSequence),
                   fg_macro(pf, shared, DCM_PlaneOrientationSequence),
                   fg_macro(pf, shared, DCM_PixelMeasuresSequence), f);
        if (f.has_position) g.has_position = true, g.position = f.position;
        if (f.has_orientation) g.has_orientation = true, g.orientation = f.orientation;
        if (f.has_spacing) {
            g.has_spacing = true;
            g.row_spacing = f.row_spacing;
            g.column_spacing = f.column_spacing;
        }
        if (f.slice_thickness > 0) g.slice_thickness = f.slice_thickness;
        if (f.spacing_between > 0) g.spacing_between = f.spacing_between;
        if (DcmItem* pv = fg_macro(pf, shared, DCM_PixelValueTransformationSequence))
            read_rescale(pv, g);
        if (DcmItem* si = fg_macro(pf, shared, DCM_SegmentIdentificationSequence))
            g.segment = get_us(si, DCM_ReferencedSegmentNumber, 0);
        h.frames.push_back(g);
    }
}

bool ends_with_ci(const std::string& s, const std::string& tail) {
    if (s.size() < tail.size()) return false;
    for (size_t i = 0; i < tail.size(); ++i)
        if (std::tolower(static_cast<unsigned char>(s[s.size() - tail.size() + i])) != tail[i])
            return false;
    return true;
}

}  // namespace

Signature dicom_signature(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) return Signature::None;
    unsigned char b[132] = {0};
    in.read(reinterpret_cast<char*>(b), sizeof b);
    std::streamsize got = in.gcount();
    if (got >= 132 && std::memcmp(b + 128, "DICM", 4) == 0) return Signature::Preamble;
    if (got < 8) return Signature::None;
    // No part-10 header: the data set starts directly. Its first element is of group 0002
    // (meta) or 0008 (identification) in little or big endian, with a small element number.
    unsigned g_le = b[0] | (b[1] << 8), e_le = b[2] | (b[3] << 8);
    unsigned g_be = (b[0] << 8) | b[1], e_be = (b[2] << 8) | b[3];
    if ((g_le == 0x0002 || g_le == 0x0008) && e_le < 0x0100) return Signature::NoPreamble;
    if ((g_be == 0x0002 || g_be == 0x0008) && e_be < 0x0100) return Signature::NoPreamble;
    return Signature::None;
}

// ---- Transfer syntaxes -----------------------------------------------------------------------

namespace {

struct TsRow {
    const char* uid;
    const char* name;
    const char* how;  // decoder, or nullptr when not decodable
    const char* why;  // when not decodable
};

const TsRow kTransferSyntaxes[] = {
    {ts::kImplicitLittle, "Implicit VR Little Endian", "dcmdata", nullptr},
    {ts::kExplicitLittle, "Explicit VR Little Endian", "dcmdata", nullptr},
    {ts::kDeflated, "Deflated Explicit VR Little Endian", "dcmdata (zlib)", nullptr},
    {ts::kExplicitBig, "Explicit VR Big Endian (retired)", "dcmdata", nullptr},
    {ts::kJpegBaseline, "JPEG Baseline (Process 1), lossy 8-bit", "dcmjpeg", nullptr},
    {ts::kJpegExtended, "JPEG Extended (Process 2 & 4), lossy 12-bit", "dcmjpeg", nullptr},
    {"1.2.840.10008.1.2.4.53", "JPEG Spectral Selection (retired)", "dcmjpeg", nullptr},
    {"1.2.840.10008.1.2.4.55", "JPEG Full Progression (retired)", "dcmjpeg", nullptr},
    {ts::kJpegLossless, "JPEG Lossless (Process 14)", "dcmjpeg", nullptr},
    {ts::kJpegLosslessSV1, "JPEG Lossless (Process 14, Selection Value 1)", "dcmjpeg", nullptr},
    {ts::kJpegLsLossless, "JPEG-LS Lossless", "dcmjpls", nullptr},
    {ts::kJpegLsNear, "JPEG-LS Near-Lossless", "dcmjpls", nullptr},
    {ts::kJ2kLossless, "JPEG 2000 Lossless", "openjp2", nullptr},
    {ts::kJ2k, "JPEG 2000", "openjp2", nullptr},
    {"1.2.840.10008.1.2.4.92", "JPEG 2000 Part 2 Multi-component Lossless", nullptr,
     "JPEG 2000 Part 2 (multi-component) is not supported"},
    {"1.2.840.10008.1.2.4.93", "JPEG 2000 Part 2 Multi-component", nullptr,
     "JPEG 2000 Part 2 (multi-component) is not supported"},
    {"1.2.840.10008.1.2.4.94", "JPIP Referenced", nullptr,
     "JPIP references pixel data on a server; it is not in the file"},
    {"1.2.840.10008.1.2.4.95", "JPIP Referenced Deflate", nullptr,
     "JPIP references pixel data on a server; it is not in the file"},
    {"1.2.840.10008.1.2.4.100", "MPEG2 Main Profile", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.101", "MPEG2 High Profile", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.102", "MPEG-4 AVC/H.264", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.103", "MPEG-4 AVC/H.264 BD", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.104", "MPEG-4 AVC/H.264 2D", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.105", "MPEG-4 AVC/H.264 3D", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.106", "MPEG-4 AVC/H.264 Stereo", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.107", "HEVC/H.265 Main", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.108", "HEVC/H.265 Main 10", nullptr, "video is not supported"},
    {"1.2.840.10008.1.2.4.201", "High-Throughput JPEG 2000 Lossless", nullptr,
     "HTJ2K is not supported (DCMTK 3.6.7 does not know the syntax)"},
    {"1.2.840.10008.1.2.4.202", "High-Throughput JPEG 2000 RPCL Lossless", nullptr,
     "HTJ2K is not supported (DCMTK 3.6.7 does not know the syntax)"},
    {"1.2.840.10008.1.2.4.203", "High-Throughput JPEG 2000", nullptr,
     "HTJ2K is not supported (DCMTK 3.6.7 does not know the syntax)"},
    {"1.2.840.10008.1.2.4.110", "JPEG XL Lossless", nullptr, "JPEG XL is not supported"},
    {"1.2.840.10008.1.2.4.111", "JPEG XL JPEG Recompression", nullptr, "JPEG XL is not supported"},
    {"1.2.840.10008.1.2.4.112", "JPEG XL", nullptr, "JPEG XL is not supported"},
    {ts::kRle, "RLE Lossless", "mvr (PS3.5 Annex G; DCMTK's decoder crashes on corrupt data)",
     nullptr},
};

const TsRow* find_ts(const std::string& uid) {
    for (const auto& r : kTransferSyntaxes)
        if (uid == r.uid) return &r;
    return nullptr;
}

}  // namespace

std::string ts_support(const std::string& uid, std::string* name) {
    const TsRow* r = find_ts(uid);
    if (!r) {
        if (name) *name = uid;
        return "unknown transfer syntax " + uid;
    }
    if (name) *name = r->name;
    if (!r->how) return std::string(r->name) + " (" + uid + "): " + r->why;
    if (std::strcmp(r->how, "openjp2") == 0 && !j2k_available())
        return std::string(r->name) + " (" + uid +
               "): this build has no JPEG 2000 decoder (openjp2 was not found)";
    return "";
}

}  // namespace mvr::dicom::detail

namespace mvr::dicom {

std::vector<TransferSyntaxInfo> transfer_syntaxes() {
    std::vector<TransferSyntaxInfo> out;
    for (const auto& r : detail::kTransferSyntaxes) {
        TransferSyntaxInfo t;
        t.uid = r.uid;
        t.name = r.name;
        std::string why = detail::ts_support(r.uid);
        t.decoded = why.empty();
        t.how = t.decoded ? r.how : (r.why ? r.why : why);
        out.push_back(t);
    }
    return out;
}

}  // namespace mvr::dicom

namespace mvr::dicom::detail {

// ---- Header ----------------------------------------------------------------------------------

namespace {

// Where a file that DCMTK could not parse ends, if it ends inside an element: DCMTK reports a
// cut inside an element's header as a premature end of stream, but a cut inside an element's
// value (the value length runs past the end of the file) as an invalid stream. This walks the
// part-10 file's elements by their lengths alone (tag, VR, length; sequences and items of
// undefined length by their delimiters, at most 32 deep), reading only the headers, and says
// where the file ends inside an element. Empty when the walk cannot tell (no DICM preamble,
// big endian or deflated data, something that is not an element) or the file ends between
// elements: a file cut exactly at an element boundary reads as a complete, shorter data set,
// and nothing in it says that more was meant to follow.
class TruncationWalk {
public:
    explicit TruncationWalk(const std::string& path) : in_(path, std::ios::binary) {
        std::error_code ec;
        size_ = fs::file_size(path, ec);
        if (ec || !in_) size_ = 0;
    }

    std::string run() {
        uint8_t pre[132];
        if (size_ < 132 || !read(0, pre, 132) || std::memcmp(pre + 128, "DICM", 4) != 0) return "";
        uint64_t pos = 132;
        // The meta group is explicit VR little endian; its transfer syntax says how the rest is.
        std::string ts;
        bool explicit_vr = true;
        while (pos + 8 <= size_) {
            uint8_t h[8];
            if (!read(pos, h, 8) || u16(h) != 0x0002) break;
            uint64_t start = pos;
            if (!element(pos, /*end=*/0, /*explicit_vr=*/true, 0)) return found_;
            if (u16(h + 2) == 0x0010 && pos - start < 80) {
                char v[80] = {0};
                uint64_t n = pos - start - 8;
                if (read(start + 8, reinterpret_cast<uint8_t*>(v), n)) ts.assign(v, n);
                while (!ts.empty() && (ts.back() == '\0' || ts.back() == ' ')) ts.pop_back();
            }
        }
        if (ts == ts::kImplicitLittle)
            explicit_vr = false;
        else if (ts == "1.2.840.10008.1.2.2" || ts == "1.2.840.10008.1.2.1.99")
            return "";  // big endian, deflated: not walked
        while (pos < size_)
            if (!element(pos, 0, explicit_vr, 0)) return found_;
        return "";
    }

private:
    static uint16_t u16(const uint8_t* b) { return static_cast<uint16_t>(b[0] | b[1] << 8); }
    static uint32_t u32(const uint8_t* b) {
        return static_cast<uint32_t>(b[0]) | static_cast<uint32_t>(b[1]) << 8 |
               static_cast<uint32_t>(b[2]) << 16 | static_cast<uint32_t>(b[3]) << 24;
    }
    static std::string tag_name(uint32_t g, uint32_t e) {
        char b[16];
        std::snprintf(b, sizeof b, "(%04X,%04X)", g, e);
        return b;
    }
    bool read(uint64_t pos, uint8_t* out, uint64_t n) {
        if (pos + n > size_) return false;
        in_.clear();
        in_.seekg(static_cast<std::streamoff>(pos));
        in_.read(reinterpret_cast<char*>(out), static_cast<std::streamsize>(n));
        return in_.gcount() == static_cast<std::streamsize>(n);
    }
    // Stops the walk: the file ends inside something (what), or the walk cannot tell (what empty).
    bool stop(const std::string& what) {
        found_ = what.empty() ? "" : "the file ends at byte " + std::to_string(size_) + ", " + what;
        return false;
    }
    bool cut_value(uint32_t g, uint32_t e, uint64_t at, uint64_t len) {
        return stop("inside element " + tag_name(g, e) + " at byte " + std::to_string(at) +
                    ", whose value needs " + std::to_string(len) + " bytes");
    }

    // One element at pos (moved past it). `end`: the end of the enclosing item of defined
    // length (0: none). False when the walk stopped.
    bool element(uint64_t& pos, uint64_t end, bool explicit_vr, int depth) {
        uint8_t h[12];
        if (pos + 8 > size_) return stop("inside the header of an element at byte " + std::to_string(pos));
        read(pos, h, 8);
        const uint32_t g = u16(h), e = u16(h + 2);
        if (g == 0xFFFE) return stop("");  // a delimiter where an element belongs
        uint64_t len = 0, head = 8;
        if (explicit_vr || g == 0x0002) {
            const char vr[3] = {static_cast<char>(h[4]), static_cast<char>(h[5]), 0};
            if (vr[0] < 'A' || vr[0] > 'Z' || vr[1] < 'A' || vr[1] > 'Z') return stop("");
            static const char* kLong[] = {"OB", "OD", "OF", "OL", "OV", "OW", "SQ",
                                          "SV", "UC", "UN", "UR", "UT", "UV"};
            bool long_len = false;
            for (const char* l : kLong) long_len = long_len || std::strcmp(vr, l) == 0;
            if (long_len) {
                if (pos + 12 > size_)
                    return stop("inside the header of element " + tag_name(g, e) + " at byte " +
                                std::to_string(pos));
                read(pos, h, 12);
                len = u32(h + 8);
                head = 12;
            } else {
                len = u16(h + 6);
            }
        } else {
            len = u32(h + 4);
        }
        const uint64_t value = pos + head;
        if (len == 0xFFFFFFFFu) {  // a sequence or encapsulated pixel data, to its delimiter
            if (depth >= 32) return stop("");
            pos = value;
            return items(pos, g, e, explicit_vr, depth + 1);
        }
        if (end && value + len > end) return stop("");  // longer than its item: not a cut
        if (value + len > size_) return cut_value(g, e, pos, len);
        pos = value + len;
        return true;
    }

    // The items of a sequence (or fragments of pixel data) of undefined length, up to and
    // past its delimiter.
    bool items(uint64_t& pos, uint32_t sg, uint32_t se, bool explicit_vr, int depth) {
        const bool fragments = sg == 0x7FE0 && se == 0x0010;
        for (;;) {
            uint8_t h[8];
            if (pos + 8 > size_)
                return stop("inside sequence " + tag_name(sg, se) + ", before its end");
            read(pos, h, 8);
            const uint32_t g = u16(h), e = u16(h + 2), len = u32(h + 4);
            pos += 8;
            if (g == 0xFFFE && e == 0xE0DD) return true;  // sequence delimiter
            if (g != 0xFFFE || e != 0xE000) return stop("");
            if (len == 0xFFFFFFFFu) {
                if (fragments) return stop("");
                // An item to its delimiter.
                for (;;) {
                    uint8_t d[4];
                    if (pos + 4 > size_)
                        return stop("inside an item of sequence " + tag_name(sg, se) +
                                    ", before its end");
                    read(pos, d, 4);
                    if (u16(d) == 0xFFFE && u16(d + 2) == 0xE00D) {
                        pos += 8;
                        break;
                    }
                    if (!element(pos, 0, explicit_vr, depth)) return false;
                }
                continue;
            }
            if (pos + len > size_) return cut_value(sg, se, pos - 8, len);
            if (!fragments) {
                const uint64_t item_end = pos + len;
                while (pos < item_end)
                    if (!element(pos, item_end, explicit_vr, depth)) return false;
            }
            pos += fragments ? len : 0;
        }
    }

    std::ifstream in_;
    uint64_t size_ = 0;
    std::string found_;
};

}  // namespace

std::string truncation_point(const std::string& path) { return TruncationWalk(path).run(); }

namespace {

DcmHeader read_header_unguarded(const std::string& path) {
    DcmHeader h;
    h.path = path;
    std::error_code ec;
    if (fs::is_directory(path, ec)) fail(path + ": is a directory, not a DICOM file");
    if (!fs::exists(path, ec)) fail(path + ": file not found");
    Signature sig = dicom_signature(path);
    if (sig == Signature::None) {
        uintmax_t size = fs::file_size(path, ec);
        if (!ec && size < 132)
            fail(path + ": not a DICOM file (only " + std::to_string(size) +
                 " bytes; no DICM marker)");
        fail(path +
             ": not a DICOM file (no \"DICM\" marker at byte 128 and no DICOM element "
             "at the start)");
    }
    DcmFileFormat ff;
    // Values longer than 4 KiB (pixel data) stay in the file until asked for: a scan of a
    // few hundred slices reads only their headers.
    OFCondition c =
        ff.loadFile(OFFilename(path.c_str()), EXS_Unknown, EGL_noChange, 4096, ERM_autoDetect);
    if (c.bad()) {
        std::string why = c.text();
        std::string cut = truncation_point(path);
        if (!cut.empty()) fail(path + ": truncated DICOM file (" + cut + ")");
        if (c == EC_StreamNotifyClient || why.find("premature end") != std::string::npos)
            fail(path + ": truncated DICOM file (" + why + ")");
        fail(path + ": cannot read DICOM data (" + why + "; corrupt file?)");
    }
    DcmMetaInfo* meta = ff.getMetaInfo();
    DcmDataset* ds = ff.getDataset();
    h.ts_uid = get_string(meta, DCM_TransferSyntaxUID);
    E_TransferSyntax xfer = ds->getOriginalXfer();
    if (h.ts_uid.empty() || xfer == EXS_Unknown) {
        DcmXfer x(xfer);
        if (xfer != EXS_Unknown) h.ts_uid = x.getXferID();
    }
    ts_support(h.ts_uid, &h.ts_name);
    h.sop_class = get_string(ds, DCM_SOPClassUID);
    if (h.sop_class.empty()) h.sop_class = get_string(meta, DCM_MediaStorageSOPClassUID);
    const char* cname = dcmFindNameOfUID(h.sop_class.c_str(), nullptr);
    h.sop_class_name = cname ? cname : (h.sop_class.empty() ? "no SOP class" : h.sop_class);
    h.sop_instance = get_string(ds, DCM_SOPInstanceUID);
    h.modality = get_string(ds, DCM_Modality);
    h.series_uid = get_string(ds, DCM_SeriesInstanceUID);
    h.series_description = get_string(ds, DCM_SeriesDescription);
    h.study_uid = get_string(ds, DCM_StudyInstanceUID);
    h.frame_of_reference = get_string(ds, DCM_FrameOfReferenceUID);
    long v = 0;
    if (get_is(ds, DCM_SeriesNumber, &v)) h.series_number = static_cast<int>(v);
    if (get_is(ds, DCM_InstanceNumber, &v)) h.instance_number = static_cast<int>(v);
    h.is_dicomdir = h.sop_class == UID_MediaStorageDirectoryStorage ||
                    ds->tagExists(DCM_DirectoryRecordSequence, OFFalse);
    h.is_seg = h.sop_class == UID_SegmentationStorage || h.modality == "SEG";

    PixelFormat& px = h.px;
    px.rows = get_us(ds, DCM_Rows, 0);
    px.columns = get_us(ds, DCM_Columns, 0);
    px.bits_allocated = get_us(ds, DCM_BitsAllocated, 0);
    px.bits_stored = get_us(ds, DCM_BitsStored, px.bits_allocated);
    px.high_bit = get_us(ds, DCM_HighBit, px.bits_stored - 1);
    px.pixel_representation = get_us(ds, DCM_PixelRepresentation, 0);
    px.samples = get_us(ds, DCM_SamplesPerPixel, 1);
    px.photometric = get_string(ds, DCM_PhotometricInterpretation);
    if (ds->tagExists(DCM_NumberOfFrames, OFFalse)) {
        if (!get_is(ds, DCM_NumberOfFrames, &v) || v < 1) {
            h.notes.push_back("invalid NumberOfFrames \"" + get_string(ds, DCM_NumberOfFrames) +
                              "\": 1 frame assumed");
            v = 1;
        }
        px.frames = v;
    }
    DcmElement* pixel = nullptr;
    h.has_pixel_data = ds->findAndGetElement(DCM_PixelData, pixel, OFFalse).good() && pixel;
    if (h.has_pixel_data && !DcmXfer(xfer).isEncapsulated()) {
        // Native pixel data must hold every frame; a short value means a damaged file.
        uint64_t bits = static_cast<uint64_t>(px.rows) * px.columns * px.samples *
                        static_cast<uint64_t>(std::max<int64_t>(1, px.frames)) *
                        static_cast<uint64_t>(px.bits_allocated);
        uint64_t need = (bits + 7) / 8;
        uint64_t have = pixel->getLength();
        if (have == 0) {
            h.has_pixel_data = false;
        } else if (have < need) {
            h.notes.push_back("pixel data truncated: " + std::to_string(have) + " bytes for " +
                              std::to_string(need) + " expected");
            h.has_pixel_data = false;
            h.ts_name += " [truncated pixel data]";
        }
    }
    if (h.is_dicomdir) return h;
    if (h.is_seg) read_segments(ds, h);
    h.multiframe_groups = ds->tagExists(DCM_PerFrameFunctionalGroupsSequence, OFFalse);
    if (h.multiframe_groups)
        functional_group_frames(ds, h);
    else
        classic_frames(ds, h);
    return h;
}

}  // namespace

// DCMTK can throw standard exceptions on corrupt input (std::out_of_range from
// DcmByteString::verify in a damaged DICOMDIR record, std::bad_alloc for absurd lengths):
// they become errors naming the file, so one bad file in a folder is skipped like any other.
[[noreturn]] void rethrow_as_error(const std::string& path) {
    try {
        throw;
    } catch (const Error&) {
        throw;
    } catch (const std::bad_alloc&) {
        fail(path + ": out of memory while parsing (corrupt lengths?)");
    } catch (const std::exception& e) {
        fail(path + ": DICOM parser error (" + e.what() + "; corrupt file?)");
    }
}

DcmHeader read_header(const std::string& path) {
    init_dcmtk();
    try {
        return read_header_unguarded(path);
    } catch (...) {
        rethrow_as_error(path);
    }
}

std::string non_image_reason(const DcmHeader& h) {
    if (h.has_pixel_data || h.px.rows > 0 || h.is_seg ||
        dcmIsImageStorageSOPClassUID(h.sop_class.c_str()))
        return "";
    return "not an image (" + h.sop_class_name +
           (h.modality.empty() ? "" : ", modality " + h.modality) + ")";
}

std::string image_problem(const DcmHeader& h) {
    const PixelFormat& px = h.px;
    if (!h.has_pixel_data) {
        for (const auto& n : h.notes)
            if (n.rfind("pixel data truncated", 0) == 0) return n;
        return "no pixel data";
    }
    std::string why = ts_support(h.ts_uid);
    if (!why.empty()) return "cannot decode pixel data: " + why;
    if (px.rows <= 0 || px.columns <= 0)
        return "no image size (Rows " + std::to_string(px.rows) + ", Columns " +
               std::to_string(px.columns) + ")";
    if (px.samples != 1)
        return "colour image (SamplesPerPixel " + std::to_string(px.samples) + ", " +
               px.photometric + "): only grey-scale images are read";
    if (px.photometric == "PALETTE COLOR")
        return "palette colour image: only grey-scale images are read";
    if (px.bits_allocated != 8 && px.bits_allocated != 16 && px.bits_allocated != 32 &&
        !(px.bits_allocated == 1 && h.is_seg))
        return "unsupported BitsAllocated " + std::to_string(px.bits_allocated);
    if (px.bits_stored < 1 || px.bits_stored > px.bits_allocated || px.high_bit < 0 ||
        px.high_bit >= px.bits_allocated || px.high_bit + 1 < px.bits_stored)
        return "inconsistent BitsStored " + std::to_string(px.bits_stored) + " / HighBit " +
               std::to_string(px.high_bit) + " for BitsAllocated " +
               std::to_string(px.bits_allocated);
    if (px.frames > 1000000) return "absurd NumberOfFrames " + std::to_string(px.frames);
    if (h.frames.empty()) return "no frames with geometry";
    return "";
}

// ---- Pixel data ------------------------------------------------------------------------------

namespace {

// Stored value from the BitsAllocated container: shift down to the low bit, keep BitsStored
// bits, sign-extend signed data (the bits above HighBit may hold overlays or garbage).
struct BitUnpacker {
    int shift, bits;
    bool is_signed;
    uint64_t mask;
    explicit BitUnpacker(const PixelFormat& px)
        : shift(px.high_bit + 1 - px.bits_stored),
          bits(px.bits_stored),
          is_signed(px.pixel_representation == 1),
          mask((1ull << px.bits_stored) - 1) {}  // bits_stored <= 32, checked before
    int64_t operator()(uint64_t raw) const {
        uint64_t v = (raw >> shift) & mask;
        if (is_signed && (v >> (bits - 1)) & 1u)
            return static_cast<int64_t>(v) - static_cast<int64_t>(1ull << bits);
        return static_cast<int64_t>(v);
    }
};

void unpack_frame(const uint8_t* raw, const PixelFormat& px, int64_t* out) {
    BitUnpacker u(px);
    size_t n = px.frame_pixels();
    switch (px.bits_allocated) {
        case 8:
            for (size_t i = 0; i < n; ++i) out[i] = u(raw[i]);
            break;
        case 16: {
            for (size_t i = 0; i < n; ++i) {
                uint16_t w;
                std::memcpy(&w, raw + 2 * i, 2);
                out[i] = u(w);
            }
            break;
        }
        case 32: {
            for (size_t i = 0; i < n; ++i) {
                uint32_t w;
                std::memcpy(&w, raw + 4 * i, 4);
                out[i] = u(w);
            }
            break;
        }
        default:
            break;
    }
}

// The fragments of one frame of encapsulated pixel data (item 0 is the offset table).
// `j2k`: without an offset table, frames may be found by their code stream's first bytes.
std::vector<uint8_t> frame_fragments(DcmPixelSequence* seq, const std::string& file, int frame,
                                     int64_t frames, bool j2k) {
    unsigned long items = seq->card();
    if (items < 2) fail(file + ": encapsulated pixel data holds no fragments");
    auto item_data = [&](unsigned long i, Uint8** p, Uint32* len) {
        DcmPixelItem* it = nullptr;
        if (seq->getItem(it, i).bad() || !it) fail(file + ": cannot read pixel data fragment");
        *len = it->getLength();
        *p = nullptr;
        if (*len && it->getUint8Array(*p).bad())
            fail(file + ": cannot read pixel data fragment " + std::to_string(i));
    };
    unsigned long first = 1, last = items;  // [first, last)
    if (frames > 1) {
        Uint8* bot = nullptr;
        Uint32 bot_len = 0;
        item_data(0, &bot, &bot_len);
        if (bot_len >= 4 * static_cast<uint64_t>(frames) && bot) {
            // Offsets (little endian) count bytes from the first fragment's item tag; each
            // item takes 8 bytes of tag and length plus its value.
            auto offset = [&](int64_t f) {
                return static_cast<uint64_t>(bot[4 * f]) |
                       (static_cast<uint64_t>(bot[4 * f + 1]) << 8) |
                       (static_cast<uint64_t>(bot[4 * f + 2]) << 16) |
                       (static_cast<uint64_t>(bot[4 * f + 3]) << 24);
            };
            uint64_t start = offset(frame);
            uint64_t stop = frame + 1 < frames ? offset(frame + 1) : UINT64_MAX;
            uint64_t pos = 0;
            first = last = 0;
            for (unsigned long i = 1; i < items; ++i) {
                Uint8* p;
                Uint32 len;
                item_data(i, &p, &len);
                if (pos == start) first = i;
                if (pos >= stop && !last) last = i;
                pos += 8 + static_cast<uint64_t>(len);
            }
            if (!first)
                fail(file + ": frame " + std::to_string(frame + 1) +
                     ": the basic offset table does not match the fragments");
            if (!last) last = items;
        } else if (items - 1 == static_cast<unsigned long>(frames)) {
            first = 1 + static_cast<unsigned long>(frame);
            last = first + 1;
        } else if (!j2k) {
            fail(file + ": " + std::to_string(items - 1) + " fragments for " +
                 std::to_string(frames) +
                 " frames and no offset table: cannot tell which "
                 "fragments hold frame " +
                 std::to_string(frame + 1));
        } else {
            // No offset table and more fragments than frames: a JPEG 2000 code stream starts
            // with the SOC and SIZ markers (FF 4F FF 51), so frames start where those are.
            int64_t found = -1;
            first = last = 0;
            for (unsigned long i = 1; i < items; ++i) {
                Uint8* p;
                Uint32 len;
                item_data(i, &p, &len);
                bool starts =
                    len >= 4 && p[0] == 0xFF && p[1] == 0x4F && p[2] == 0xFF && p[3] == 0x51;
                if (starts) {
                    ++found;
                    if (found == frame) first = i;
                    if (found == frame + 1) {
                        last = i;
                        break;
                    }
                }
            }
            if (!first)
                fail(file + ": cannot find the fragments of frame " + std::to_string(frame + 1) +
                     " (no offset table)");
            if (!last) last = items;
        }
    }
    std::vector<uint8_t> out;
    for (unsigned long i = first; i < last; ++i) {
        Uint8* p;
        Uint32 len;
        item_data(i, &p, &len);
        if (p && len) out.insert(out.end(), p, p + len);
    }
    return out;
}

// DICOM RLE (PS3.5 Annex G) of one frame: a 64-byte header (number of segments, then up to
// 15 segment offsets, little endian), each segment a PackBits byte plane, most significant
// byte first. Decoded here rather than by DCMTK because DCMTK 3.6.7's RLE decoder crashes on
// some corrupt headers (found by the tests' byte-flip runs); every offset and run is checked.
void rle_decode(const std::vector<uint8_t>& in, const std::string& file, int frame,
                const PixelFormat& px, int64_t* out) {
    std::string where = file + ": RLE frame " + std::to_string(frame + 1);
    auto u32 = [&](size_t at) {
        return static_cast<uint32_t>(in[at]) | (static_cast<uint32_t>(in[at + 1]) << 8) |
               (static_cast<uint32_t>(in[at + 2]) << 16) |
               (static_cast<uint32_t>(in[at + 3]) << 24);
    };
    if (in.size() < 64) fail(where + ": shorter than the 64-byte RLE header");
    const uint32_t segments = u32(0);
    const int bytes = px.bits_allocated / 8;
    if (static_cast<int>(segments) != bytes * px.samples)
        fail(where + ": " + std::to_string(segments) + " segments, expected " +
             std::to_string(bytes * px.samples) + " for " + std::to_string(px.bits_allocated) +
             "-bit pixels");
    const size_t n = px.frame_pixels();
    std::vector<uint8_t> plane(n);
    for (size_t i = 0; i < n; ++i) out[i] = 0;
    for (uint32_t sgm = 0; sgm < segments; ++sgm) {
        size_t start = u32(4 + 4 * sgm);
        size_t stop = sgm + 1 < segments ? u32(4 + 4 * (sgm + 1)) : in.size();
        if (start < 64 || start > stop || stop > in.size())
            fail(where + ": segment " + std::to_string(sgm + 1) + " offsets " +
                 std::to_string(start) + ".." + std::to_string(stop) + " are outside the " +
                 std::to_string(in.size()) + " bytes of data");
        size_t o = 0, i = start;
        while (o < n && i < stop) {
            int8_t c = static_cast<int8_t>(in[i++]);
            if (c >= 0) {  // c + 1 literal bytes
                size_t k = static_cast<size_t>(c) + 1;
                if (i + k > stop) fail(where + ": literal run past the end of its segment");
                k = std::min(k, n - o);
                std::memcpy(plane.data() + o, in.data() + i, k);
                i += static_cast<size_t>(c) + 1;
                o += k;
            } else if (c != -128) {  // the next byte 1 - c times
                if (i >= stop) fail(where + ": repeat run past the end of its segment");
                size_t k = std::min<size_t>(static_cast<size_t>(1 - c), n - o);
                std::memset(plane.data() + o, in[i++], k);
                o += k;
            }
        }
        if (o < n)
            fail(where + ": segment " + std::to_string(sgm + 1) + " decodes to " +
                 std::to_string(o) + " of " + std::to_string(n) + " bytes (corrupt RLE data)");
        const int shift = 8 * (bytes - 1 - static_cast<int>(sgm));
        for (size_t p = 0; p < n; ++p) out[p] |= static_cast<int64_t>(plane[p]) << shift;
    }
    // Raw container values: mask and sign-extend like native data.
    BitUnpacker u(px);
    for (size_t p = 0; p < n; ++p) out[p] = u(static_cast<uint64_t>(out[p]));
}

}  // namespace

namespace {

void decode_frames_unguarded(const DcmHeader& h, const std::vector<int>& frames_in,
                             const std::function<void(int, const int64_t*)>& sink) {
    const std::string& file = h.path;
    std::string problem = image_problem(h);
    if (!problem.empty()) fail(file + ": " + problem);
    DcmFileFormat ff;
    OFCondition c = ff.loadFile(OFFilename(file.c_str()), EXS_Unknown, EGL_noChange,
                                DCM_MaxReadLength, ERM_autoDetect);
    if (c.bad()) fail(file + ": cannot read DICOM data (" + std::string(c.text()) + ")");
    DcmDataset* ds = ff.getDataset();
    E_TransferSyntax xfer = ds->getOriginalXfer();
    DcmXfer dx(xfer);
    DcmElement* el = nullptr;
    if (ds->findAndGetElement(DCM_PixelData, el, OFFalse).bad() || !el)
        fail(file + ": no pixel data");
    DcmPixelData* pd = dynamic_cast<DcmPixelData*>(el);
    if (!pd) fail(file + ": pixel data element is not of the expected type");
    const PixelFormat& px = h.px;
    const size_t n = px.frame_pixels();
    const int64_t nframes = std::max<int64_t>(1, px.frames);
    std::vector<int> frames = frames_in;
    std::sort(frames.begin(), frames.end());  // DCMTK finds fragments fastest in order
    for (int f : frames)
        if (f < 0 || f >= nframes)
            fail(file + ": frame " + std::to_string(f + 1) + " does not exist (" +
                 std::to_string(nframes) + " frames)");
    std::vector<int64_t> out(n);

    if (px.bits_allocated == 1) {
        // Bit-packed frames (binary SEG) follow each other without byte alignment.
        if (dx.isEncapsulated()) {
            c = ds->chooseRepresentation(EXS_LittleEndianExplicit, nullptr);
            if (c.bad())
                fail(file + ": cannot decompress 1-bit pixel data (" + std::string(c.text()) + ")");
        }
        Uint8* bits = nullptr;
        if (pd->getUint8Array(bits).bad() || !bits) fail(file + ": cannot read pixel data");
        uint64_t avail = static_cast<uint64_t>(pd->getLength()) * 8;
        for (int f : frames) {
            uint64_t start = static_cast<uint64_t>(f) * n;
            if (start + n > avail)
                fail(file + ": pixel data truncated in frame " + std::to_string(f + 1));
            for (size_t i = 0; i < n; ++i) {
                uint64_t b = start + i;
                out[i] = (bits[b >> 3] >> (b & 7)) & 1;  // first pixel in the lowest bit
            }
            sink(f, out.data());
        }
        return;
    }

    const bool j2k = h.ts_uid == ts::kJ2kLossless || h.ts_uid == ts::kJ2k;
    const bool rle = h.ts_uid == ts::kRle;
    if (j2k || rle) {
        DcmPixelSequence* seq = nullptr;
        c = pd->getEncapsulatedRepresentation(xfer, nullptr, seq);
        if (c.bad() || !seq) fail(file + ": cannot access the compressed fragments");
        for (int f : frames) {
            std::vector<uint8_t> stream = frame_fragments(seq, file, f, nframes, j2k);
            if (j2k)
                j2k_decode(stream.data(), stream.size(), file, f, px, out.data());
            else
                rle_decode(stream, file, f, px, out.data());
            sink(f, out.data());
        }
        return;
    }

    Uint32 frame_bytes = 0;
    c = pd->getUncompressedFrameSize(ds, frame_bytes);
    if (c.bad() || frame_bytes < n * (px.bits_allocated / 8))
        fail(file + ": cannot determine the frame size (" + std::string(c.text()) + ")");
    std::vector<uint8_t> buf(frame_bytes + (frame_bytes & 1u));
    Uint32 start_fragment = 0;
    // Big-endian files: DCMTK swaps OW values as 16-bit words; 32-bit pixels then have
    // their halves in the wrong order, and 8-bit pixels in an OW value their bytes.
    const bool big = dx.isBigEndian() && !dx.isEncapsulated();
    const bool ow = el->getVR() == EVR_OW;
    for (int f : frames) {
        OFString color;
        c = pd->getUncompressedFrame(ds, static_cast<Uint32>(f), start_fragment, buf.data(),
                                     static_cast<Uint32>(buf.size()), color);
        if (c.bad())
            fail(file + ": cannot decode frame " + std::to_string(f + 1) + " (" + h.ts_name +
                 "): " + c.text());
        if (big && px.bits_allocated == 32) {
            for (size_t i = 0; i + 3 < buf.size(); i += 4) {
                std::swap(buf[i], buf[i + 2]);
                std::swap(buf[i + 1], buf[i + 3]);
            }
        } else if (big && ow && px.bits_allocated == 8) {
            for (size_t i = 0; i + 1 < buf.size(); i += 2) std::swap(buf[i], buf[i + 1]);
        }
        unpack_frame(buf.data(), px, out.data());
        sink(f, out.data());
    }
}

}  // namespace

void decode_frames(const DcmHeader& h, const std::vector<int>& frames,
                   const std::function<void(int, const int64_t*)>& sink) {
    init_dcmtk();
    try {
        decode_frames_unguarded(h, frames, sink);
    } catch (...) {
        rethrow_as_error(h.path);
    }
}

bool is_named_dicom(const std::string& path) {
    std::string name = fs::path(path).filename().string();
    std::string low;
    for (char ch : name) low += static_cast<char>(std::tolower(static_cast<unsigned char>(ch)));
    return low == "dicomdir" || ends_with_ci(name, ".dcm") || ends_with_ci(name, ".dicom");
}

}  // namespace mvr::dicom::detail
