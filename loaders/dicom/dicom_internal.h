// Shared internals of mvr_dicom (not installed, not included outside loaders/dicom/). The
// header reader turns one file into a DcmHeader -- everything needed to group, sort and place
// its frames -- without loading pixel data; the decoder turns frames into stored integers.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include "loaders/dicom/dicom.h"
#include "plugin/base/math.h"

namespace mvr::dicom::detail {

// DCMTK set-up, once per process: decoders registered, DCMTK's own logging silenced (its
// warnings would otherwise go to stderr; we report problems in our notes and errors), and a
// check that the data dictionary is loaded (without it implicit-VR files cannot be parsed).
void init_dcmtk();

struct PixelFormat {
    int rows = 0, columns = 0;
    int bits_allocated = 0, bits_stored = 0, high_bit = 0;
    int pixel_representation = 0;  // 1: signed
    int samples = 1;
    std::string photometric;
    int64_t frames = 1;  // NumberOfFrames (1 when absent)
    size_t frame_pixels() const { return static_cast<size_t>(rows) * static_cast<size_t>(columns); }
};

// Where one frame lies and how its values are rescaled.
struct FrameGeom {
    int index = 0;  // frame number within the file, from 0
    bool has_position = false, has_orientation = false, has_spacing = false;
    Vec3 position;                                        // ImagePositionPatient
    std::array<double, 6> orientation{1, 0, 0, 0, 1, 0};  // ImageOrientationPatient
    double row_spacing = 1, column_spacing = 1;           // PixelSpacing[0], PixelSpacing[1]
    double slice_thickness = 0, spacing_between = 0;
    double slope = 1, intercept = 0;
    int segment = 0;  // SEG: ReferencedSegmentNumber
};

struct SegmentDesc {
    int number = 0;
    std::string label, description, property_type, category, algorithm;
    std::string property_code;  // "SCT:10200004": scheme and value of the property type
    bool has_color = false;
    std::array<uint16_t, 3> lab{0, 0, 0};
};

struct DcmHeader {
    std::string path;
    std::string ts_uid, ts_name;
    std::string sop_class, sop_class_name, sop_instance, modality;
    std::string series_uid, series_description, study_uid, frame_of_reference;
    int series_number = 0, instance_number = 0;
    PixelFormat px;
    bool has_pixel_data = false;
    bool multiframe_groups = false;  // per-frame functional groups (enhanced / SEG)
    bool is_seg = false, is_dicomdir = false;
    std::vector<FrameGeom> frames;
    std::vector<std::string> notes;  // geometry fallbacks etc., without the file name
    // SEG only
    std::string seg_type, seg_fractional_type;
    int max_fractional = 255;
    std::vector<SegmentDesc> segments;
    std::string referenced_series_uid;
};

enum class Signature { None, Preamble, NoPreamble };
// Looks at the first 132 bytes: "DICM" at 128, or a plausible first element of group 0002 or
// 0008 (files written without the part-10 header). Never throws.
Signature dicom_signature(const std::string& path);

// Reads the header of one file (pixel data is not loaded). Throws mvr::Error naming the file
// for a file that is not DICOM, is truncated or corrupt, or uses a syntax we cannot parse.
DcmHeader read_header(const std::string& path);
// Where a part-10 file ends inside an element ("the file ends at byte N, inside element
// (gggg,eeee) ..."), from the elements' lengths alone; empty when it ends between elements or
// the walk cannot tell. read_header uses it to call such a file truncated.
std::string truncation_point(const std::string& path);

// Inside a catch block: rethrows mvr::Error, turns std::bad_alloc and other standard
// exceptions (DCMTK throws some on corrupt data) into mvr::Error naming `path`.
[[noreturn]] void rethrow_as_error(const std::string& path);

// Non-empty for objects that are not images at all (SR, RT plans, waveforms, ...): what they
// are, e.g. "not an image (BasicTextSRStorage, modality SR)".
std::string non_image_reason(const DcmHeader& h);

// Why an image header cannot be decoded into a scalar volume ("" when it can): colour,
// unsupported bit depths, missing pixel data, unsupported transfer syntax, ...
std::string image_problem(const DcmHeader& h);

// Decodes the listed frames of one file to stored integers (masked to BitsStored and
// sign-extended for signed data), one int64 per pixel (so unsigned 32-bit data fits),
// handing each to `sink` in increasing frame order. For BitsAllocated 1 (SEG) the values are
// 0/1. Throws mvr::Error naming the file.
void decode_frames(const DcmHeader& h, const std::vector<int>& frames,
                   const std::function<void(int frame, const int64_t* pixels)>& sink);

// A file name that says DICOM: DICOMDIR, *.dcm, *.dicom (any case).
bool is_named_dicom(const std::string& path);

// "" when pixel data in this transfer syntax can be decoded, else why not. `name` gets the
// syntax's name when known.
std::string ts_support(const std::string& uid, std::string* name = nullptr);

// JPEG 2000 (openjp2): one frame's code stream into rows*columns stored values.
bool j2k_available();
void j2k_decode(const uint8_t* data, size_t size, const std::string& file, int frame,
                const PixelFormat& px, int64_t* out);
// A lossless J2K code stream of one grey-scale frame (the writer's JPEG 2000 files).
std::vector<uint8_t> j2k_encode_lossless(const int64_t* pixels, int columns, int rows, int bits,
                                         bool is_signed, const std::string& file);

// Lists the files to look at: the folder tree (or the files a DICOMDIR names). Problems with
// the DICOMDIR go to `problems`; files it names that are missing too.
struct FileList {
    std::string root;
    bool from_dicomdir = false;
    std::vector<std::string> files;
    std::vector<std::string> problems;
};
FileList list_files(const std::string& path);

// A series: files and frames with one SeriesInstanceUID (SEG objects are separate).
struct SeriesGroup {
    std::string uid;
    std::vector<const DcmHeader*> headers;
    size_t frames = 0;
};

struct Scan {
    FileList list;
    std::vector<DcmHeader> headers;     // usable image (and SEG) headers
    std::vector<std::string> problems;  // "file: problem"
    std::vector<std::string> skipped;   // non-image objects, "file: SOP class"
};
Scan scan_files(const std::string& path, const ProgressFn& progress);
std::vector<SeriesGroup> group_series(const Scan& scan);
SeriesSummary summarize(const SeriesGroup& g);

// Builds the volume of one series (the frames of `headers`), with the checks of docs/dicom.md.
LoadedImage build_series(const std::vector<const DcmHeader*>& headers, const ProgressFn& progress);

// Reads a SEG header's frames into a label map (see load_seg).
LoadedImage build_seg(const DcmHeader& h, const Grid* reference, const ProgressFn& progress);

// Joins up to `limit` items with ", " and says how many more there were.
std::string join_some(const std::vector<std::string>& items, size_t limit = 5);
std::string fmt(double v);  // short number for messages
std::string base_name(const std::string& path);

}  // namespace mvr::dicom::detail
