// DICOM for mvr: CT series from a folder, a DICOMDIR or single files (classic single-frame and
// enhanced multi-frame), DICOM SEG label maps, and a writer used by the tests. Everything is
// read into the one world convention of plugin/core/grid.h (LPS millimetres), which is DICOM's
// own patient frame, so no axis is flipped. See docs/dicom.md for the rules (sorting, spacing
// checks, gantry tilt, rescale, transfer syntaxes, SEG) and why DCMTK is used.
//
// This header does not include DCMTK: mvr_dicom links it privately.
#pragma once

#include <array>
#include <cstdint>
#include <map>
#include <string>
#include <vector>

#include "loaders/image_io.h"
#include "plugin/core/grid.h"

namespace mvr::dicom {

// ---- Paths -----------------------------------------------------------------------------------

// "dir#series=1.2.3" -> {"dir", "1.2.3"}; a path without the suffix is returned unchanged.
struct SeriesPath {
    std::string path;
    std::string series_uid;
};
SeriesPath split_series_selector(const std::string& path);

// True when load_image should hand `path` (optionally with "#series=UID") to this loader: a
// file named DICOMDIR or *.dcm / *.dicom, a file with the "DICM" marker at byte 128, or a
// directory that holds a DICOMDIR or DICOM files (looked for in the first few hundred files
// of the tree, so a PNG/TIFF slice folder stays an image stack). Cheap; never throws.
bool is_dicom_path(const std::string& path);

// ---- Loading ---------------------------------------------------------------------------------

// Entry point of load_image for ImageFormat::Dicom. A folder or DICOMDIR: the series chosen by
// options.dicom_series or "#series=UID", else the CT series with the most slices (said in the
// notes). A single image file: that file alone. A SEG file: its label map on its own geometry.
LoadedImage load(const std::string& path, const LoadOptions& options);

// A DICOM SEG as a label map. With `reference` (a CT grid, e.g. the series the SEG was drawn
// on) the label map is returned on that grid: every frame is placed through world space by
// its PlanePositionSequence and then sampled nearest-neighbour onto the reference voxels.
// Without it, on the SEG's own geometry (the frames' plane, slices from the lowest to the
// highest frame position; slices without a frame are 0).
// Segment numbers are the label values; LoadedImage::segments holds number, label and
// recommended colour. Fractional segments count where fraction >= 0.5; where several
// segments claim a voxel the one with the largest fraction wins (binary: the later frame).
LoadedImage load_seg(const std::string& path, const Grid* reference = nullptr,
                     const ProgressFn& progress = {});

// ---- Describing (mvr info) ----------------------------------------------------------------

struct SeriesSummary {
    std::string uid, modality, description, sop_class;
    int series_number = 0;
    size_t files = 0;                        // files of the series that hold usable image frames
    size_t frames = 0;                       // image frames (slices) in those files
    std::array<int, 3> dims{0, 0, 0};        // columns, rows, slices (distinct positions)
    std::array<double, 3> spacing{0, 0, 0};  // column, row spacing; slice spacing as loaded
    std::string spacing_source;  // one slice: where its spacing came from (SliceThickness, ...)
    std::array<double, 6> orientation{1, 0, 0, 0, 1, 0};  // ImageOrientationPatient
    bool is_seg = false;
};

struct ScanReport {
    std::string root;  // the folder scanned, or the DICOMDIR
    bool from_dicomdir = false;
    size_t files_seen = 0;
    std::vector<SeriesSummary> series;  // image series and SEG objects
    std::vector<std::string> problems;  // "file: problem" for what could not be read
};

// Scans a folder, a DICOMDIR or a single file without decoding pixel data.
ScanReport scan(const std::string& path, const ProgressFn& progress = {});

// What `mvr info` prints for a DICOM path: the series found (UID, modality, description,
// slice count, dims, spacing, orientation), what could not be read, and for a SEG file its
// segments (number, label, name, colour, frames).
std::string describe(const std::string& path);

// CIELab as DICOM stores it (RecommendedDisplayCIELabValue: L 0..65535 -> 0..100,
// a and b 0..65535 -> -128..127) to sRGB in [0, 1] (D65 white), and back.
std::array<double, 3> cielab_to_rgb(const std::array<uint16_t, 3>& lab);
std::array<uint16_t, 3> rgb_to_cielab(const std::array<double, 3>& rgb);

// ---- Writing (used by the tests; also handy to produce test data) ----------------------------

// Transfer syntax UIDs this module knows by name.
namespace ts {
inline constexpr const char* kImplicitLittle = "1.2.840.10008.1.2";
inline constexpr const char* kExplicitLittle = "1.2.840.10008.1.2.1";
inline constexpr const char* kDeflated = "1.2.840.10008.1.2.1.99";
inline constexpr const char* kExplicitBig = "1.2.840.10008.1.2.2";
inline constexpr const char* kJpegBaseline = "1.2.840.10008.1.2.4.50";
inline constexpr const char* kJpegExtended = "1.2.840.10008.1.2.4.51";
inline constexpr const char* kJpegLossless = "1.2.840.10008.1.2.4.57";
inline constexpr const char* kJpegLosslessSV1 = "1.2.840.10008.1.2.4.70";
inline constexpr const char* kJpegLsLossless = "1.2.840.10008.1.2.4.80";
inline constexpr const char* kJpegLsNear = "1.2.840.10008.1.2.4.81";
inline constexpr const char* kJ2kLossless = "1.2.840.10008.1.2.4.90";
inline constexpr const char* kJ2k = "1.2.840.10008.1.2.4.91";
inline constexpr const char* kRle = "1.2.840.10008.1.2.5";
}  // namespace ts

// One row of the transfer syntax table (docs/dicom.md).
struct TransferSyntaxInfo {
    std::string uid, name;
    bool decoded = false;  // this build can read pixel data in it
    std::string how;       // "dcmdata", "dcmjpeg", "dcmjpls", "openjp2", or why not
};
std::vector<TransferSyntaxInfo> transfer_syntaxes();

struct SeriesWriteOptions {
    std::string transfer_syntax = ts::kExplicitLittle;
    std::string modality = "CT";
    std::string series_uid, study_uid, frame_of_reference_uid;  // generated when empty
    std::string series_description = "mvr test series";
    int series_number = 1;
    // Stored = (value - intercept) / slope, rounded; value = the grid's rescaled value.
    double rescale_slope = 1.0;
    double rescale_intercept = -1024.0;
    bool unsigned_pixels = false;           // PixelRepresentation 0 (uint16) instead of int16
    bool reverse_instance_numbers = false;  // InstanceNumber runs against the slice axis
    unsigned shuffle_seed = 0;              // != 0: file names in a random order
    std::string file_prefix = "IM";         // file names: prefix + 6 digits (ISO 9660 friendly)
    int first_instance = 1;
    bool enhanced = false;        // one Enhanced CT multi-frame file with functional groups
    bool write_dicomdir = false;  // a DICOMDIR next to the files (DCMTK's dcmgpdir logic)
};

// Writes `ct` (any scalar type; its rescaled values are written) as a CT series into `dir`:
// IOP from the first two index_to_world columns, PixelSpacing from their lengths, IPP of
// slice k = index_to_world * (0, 0, k). A third column not along the slice normal therefore
// writes a gantry-tilted series. Returns the files written, slice k at index k.
std::vector<std::string> write_series(const Grid& ct, const std::string& dir,
                                      const SeriesWriteOptions& options = {});

struct SegWriteOptions {
    bool fractional = false;  // FRACTIONAL (PROBABILITY, max 255) instead of BINARY
    std::string transfer_syntax = ts::kExplicitLittle;
    std::string series_uid, study_uid, frame_of_reference_uid;  // generated when empty
    std::string referenced_series_uid;  // the CT series it was drawn on (optional)
    bool skip_empty_frames = true;      // only frames where a segment has voxels
    // Label values a segment covers (segment value -> values); default: its own value. Two
    // segments covering the same value overlap.
    std::map<int, std::vector<int>> covers;
};

// Writes a label grid as a DICOM SEG through DCMTK's dcmseg: one segment per entry of
// `segments` (value -> segment number; label = name; colour -> CIELab), one frame per slice
// and segment, each with its PlanePositionSequence.
void write_seg(const Grid& labels, const std::vector<LabelInfo>& segments, const std::string& path,
               const SegWriteOptions& options = {});

// Re-encodes one DICOM file into another transfer syntax (DCMTK codecs). Throws naming the
// file when the syntax cannot be written.
void convert_file(const std::string& in, const std::string& out, const std::string& ts_uid);

}  // namespace mvr::dicom
