// Reading and writing images: NIfTI-1/2, NRRD (incl. 3D Slicer .seg.nrrd), MetaImage, VTK
// image data and 2D slice stacks. All of them produce a Grid in the one world convention of
// plugin/core/grid.h (LPS millimetres, index_to_world). Errors throw mvr::Error naming the
// file and what is wrong.
#pragma once

#include <array>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "plugin/core/grid.h"

namespace mvr {

// Called with a fraction in [0, 1] during long loads; may be empty.
using ProgressFn = std::function<void(double)>;

enum class ImageFormat { Unknown, Nifti, Nrrd, MetaImage, Vti, Stack, Dicom };
const char* format_name(ImageFormat f);
// From the path: .nii/.nii.gz -> Nifti, .nrrd/.nhdr -> Nrrd, .mha/.mhd -> MetaImage, .vti,
// a directory or a pattern containing '%' or '*' -> Stack; a DICOM file (.dcm, DICOMDIR, the
// DICM marker), a folder holding DICOM files, or either with "#series=UID" -> Dicom.
ImageFormat format_from_path(const std::string& path);

struct StackOptions {
    // Image stacks carry no geometry: spacing (mm) and origin come from the config.
    Vec3 spacing{1, 1, 1};
    Vec3 origin{0, 0, 0};
    double rescale_slope = 1.0;
    double rescale_intercept = 0.0;
};

struct LoadOptions {
    StackOptions stack;
    ProgressFn progress;
    // DICOM folders: the SeriesInstanceUID to load (same as "PATH#series=UID"); empty: the CT
    // series with the most slices (see docs/dicom.md).
    std::string dicom_series;
};

// A segment of a 3D Slicer .seg.nrrd or a label description entry.
struct LabelInfo {
    int value = 0;
    std::string name;
    std::array<double, 3> color{1, 1, 1};  // in [0, 1]
    double opacity = 1.0;
    bool visible = true;
    // Terminology: "SCT:10200004" (scheme:value of the segmented property type; DICOM SEG,
    // Slicer's TerminologyEntry) or a file's own code ("AAL:2001"); empty when none.
    std::string code;
    std::string code_meaning;  // "Liver"
};

struct LoadedImage {
    Grid grid;
    ImageFormat format = ImageFormat::Unknown;
    std::vector<LabelInfo> segments;  // filled for .seg.nrrd and DICOM SEG
    std::vector<std::string> notes;   // e.g. "sform used (qform code 0)"
};

LoadedImage load_image(const std::string& path, const LoadOptions& options = {});

struct SaveOptions {
    bool compress = true;  // .nii.gz / gzip NRRD / compressed .mha; ignored where n/a
    // Stacks: slices are written as 16-bit PNG (or 8-bit for uint8 grids) named
    // slice_%04d.png; signed data is shifted by `stack_offset` so it fits uint16.
    double stack_offset = 0.0;
    std::vector<LabelInfo> segments;  // written as .seg.nrrd segment fields when given
};

// Writes by extension (.nii, .nii.gz, .nrrd, .nhdr, .mha, .mhd, .vti, or a directory for a
// PNG stack). Refuses to overwrite an existing file unless overwrite is true.
void save_image(const Grid& grid, const std::string& path, const SaveOptions& options = {},
                bool overwrite = false);

// Label description files: ITK-SNAP (.txt, "IDX R G B A VIS MSH "LABEL""), 3D Slicer colour
// tables (.ctbl / .txt, "value name r g b a", 0-255), FreeSurfer LUTs, AAL's "index name code"
// and plain "index name" lists, or a built-in name ("totalsegmentator"). The format is
// detected from the content (loaders/labels/label_files.cpp).
std::vector<LabelInfo> load_label_descriptions(const std::string& path);

// Nearest-neighbour resampling of a label grid onto `target`'s grid through world space.
// Voxels of target outside the label grid get 0. The result has the label grid's type.
Grid resample_labels_nearest(const Grid& labels, const Grid& target);

// ---------------------------------------------------------------------------------------------
// Internal to the loaders (loaders/*_io.cpp share these); other code should not need them.
namespace io_detail {

// Per-format entry points, dispatched to by load_image / save_image.
LoadedImage load_nifti(const std::string& path, const LoadOptions& options);
LoadedImage load_nrrd(const std::string& path, const LoadOptions& options);
LoadedImage load_metaimage(const std::string& path, const LoadOptions& options);
LoadedImage load_vti(const std::string& path, const LoadOptions& options);
LoadedImage load_stack(const std::string& path, const LoadOptions& options);
void save_nifti(const Grid& grid, const std::string& path, const SaveOptions& options);
// `overwrite` matters for formats that write a second (detached data) file.
void save_nrrd(const Grid& grid, const std::string& path, const SaveOptions& options,
               bool overwrite);
void save_metaimage(const Grid& grid, const std::string& path, const SaveOptions& options,
                    bool overwrite);
void save_vti(const Grid& grid, const std::string& path, const SaveOptions& options);
void save_stack(const Grid& grid, const std::string& dir, const SaveOptions& options);

// Size in bytes of a block of `sizes` elements of `elem` bytes. Throws naming `file` when a
// size is not positive or the block exceeds 2^40 bytes (no real volume is that large, so the
// header is corrupt and we must not try to allocate it).
size_t checked_block_bytes(const std::string& file, const std::vector<int64_t>& sizes,
                           size_t elem);
bool host_is_little_endian();
void swap_bytes(uint8_t* data, size_t count, size_t elem);
// Directory part of a path ("" for a bare name) and a path joined onto it.
std::string parent_dir(const std::string& path);
std::string join_path(const std::string& dir, const std::string& name);
std::string lowercase(std::string s);
std::string trim(const std::string& s);
// Shortest text that reads back as the same double.
std::string format_double(double v);

// Sequential reader of a data file: plain bytes, optionally switching to zlib inflate (zlib
// or gzip streams, detected from their header; concatenated gzip members are followed).
class DataReader {
public:
    DataReader(const std::string& path, uint64_t offset);
    ~DataReader();
    DataReader(const DataReader&) = delete;
    DataReader& operator=(const DataReader&) = delete;

    uint64_t file_size() const;
    // Skips `n` text lines of the (plain) file; false at end of file.
    bool skip_lines(int64_t n);
    // From here on, bytes are inflated.
    void start_inflate();
    bool inflating() const;
    // Reads up to n bytes; fewer only at the end of the data. Throws on corrupt compression.
    size_t read(uint8_t* dst, size_t n);
    // Skips n (decompressed) bytes; returns how many were skipped.
    uint64_t skip(uint64_t n);
    const std::string& path() const;

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Reads exactly `bytes` bytes. The buffer grows as data arrives, so a header that claims
// more than the file holds costs no more memory than the file. Short data throws
// "<file>: truncated voxel data: expected N bytes, found M". For compressed data that ends
// right after the block, the stream's checksum is verified too.
std::shared_ptr<std::vector<uint8_t>> read_block(DataReader& reader, size_t bytes,
                                                 const std::string& file,
                                                 const ProgressFn& progress = {});
// Everything left, at most `limit` bytes (more throws).
std::vector<uint8_t> read_rest(DataReader& reader, size_t limit, const std::string& file);
// Parses `count` numbers (separated by white space or commas) into values of `type`; a value
// that does not fit the type, or too few values, throws naming `file`.
std::shared_ptr<std::vector<uint8_t>> parse_text_values(const std::vector<uint8_t>& text,
                                                        ScalarType type, size_t count,
                                                        const std::string& file);

// Creates `path` through `path.tmp` and a rename, so a failed write leaves any previous file
// intact. Writes can be switched to zlib deflate (gzip or zlib wrapper) midway.
class AtomicFile {
public:
    explicit AtomicFile(const std::string& path);
    ~AtomicFile();  // removes the temporary file unless committed
    AtomicFile(const AtomicFile&) = delete;
    AtomicFile& operator=(const AtomicFile&) = delete;

    void write(const void* data, size_t n);
    void write(const std::string& s) { write(s.data(), s.size()); }
    void begin_deflate(bool gzip_wrapper);
    void end_deflate();
    void commit();

private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
};

// Deflates into memory (for headers that must state the compressed size first).
std::vector<uint8_t> deflate_bytes(const uint8_t* data, size_t n, bool gzip_wrapper);

// File names of a printf-style pattern with one integer conversion ("%d", "%03d", "%i")
// for min, min+step, ... up to max inclusive (NRRD and MetaImage "data file" lists).
std::vector<std::string> expand_index_pattern(const std::string& pattern, int64_t min,
                                              int64_t max, int64_t step,
                                              const std::string& file);
// Formats one index into such a pattern; throws naming `file` when the pattern does not
// hold exactly one integer conversion.
std::string format_index_pattern(const std::string& pattern, int64_t index,
                                 const std::string& file);

// index_to_world for a 2D image: the third axis is a unit vector orthogonal to the two.
Mat4 matrix_from_axes(const Vec3 axes[3], Vec3 origin, bool two_d);

}  // namespace io_detail

}  // namespace mvr
