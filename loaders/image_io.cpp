// Format dispatch for load_image / save_image, and the byte-level helpers the format readers
// share (size checks, byte order, streamed inflate/deflate, atomic file creation).
#include "plugin/base/numbers.h"
#include "loaders/image_io.h"
#include "loaders/labels/labels.h"

#include <zlib.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <new>
#include <type_traits>

#include "loaders/dicom/dicom.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr {

const char* format_name(ImageFormat f) {
    switch (f) {
        case ImageFormat::Nifti:
            return "NIfTI";
        case ImageFormat::Nrrd:
            return "NRRD";
        case ImageFormat::MetaImage:
            return "MetaImage";
        case ImageFormat::Vti:
            return "VTK image data";
        case ImageFormat::Stack:
            return "image stack";
        case ImageFormat::Dicom:
            return "DICOM";
        case ImageFormat::Unknown:
            break;
    }
    return "unknown";
}

static bool ends_with(const std::string& s, const std::string& tail) {
    return s.size() >= tail.size() && s.compare(s.size() - tail.size(), tail.size(), tail) == 0;
}

ImageFormat format_from_path(const std::string& path) {
    std::error_code ec;
    std::string p = io_detail::lowercase(path);
    bool known_ext = ends_with(p, ".nii") || ends_with(p, ".nii.gz") || ends_with(p, ".nrrd") ||
                     ends_with(p, ".nhdr") || ends_with(p, ".mha") || ends_with(p, ".mhd") ||
                     ends_with(p, ".vti");
    if (!known_ext && dicom::is_dicom_path(path)) return ImageFormat::Dicom;
    if (!path.empty() && fs::is_directory(path, ec)) return ImageFormat::Stack;
    if (ends_with(p, ".nii") || ends_with(p, ".nii.gz")) return ImageFormat::Nifti;
    if (ends_with(p, ".nrrd") || ends_with(p, ".nhdr")) return ImageFormat::Nrrd;
    if (ends_with(p, ".mha") || ends_with(p, ".mhd")) return ImageFormat::MetaImage;
    if (ends_with(p, ".vti")) return ImageFormat::Vti;
    if (path.find('%') != std::string::npos || path.find('*') != std::string::npos)
        return ImageFormat::Stack;
    return ImageFormat::Unknown;
}

// Checks what every reader must deliver, so a reader bug cannot hand out a grid whose
// buffer is shorter than its dims claim.
static void check_loaded(const std::string& path, const Grid& g) {
    for (int a = 0; a < 3; ++a)
        if (g.dims[a] <= 0) fail(path + ": image has no voxels");
    if (!g.data || g.data->size() != g.bytes())
        fail(path + ": internal error: voxel buffer does not match the image size");
    bool ok = false;
    inverse(g.index_to_world, &ok);
    if (!ok || !g.index_to_world.is_affine())
        fail(path + ": degenerate geometry (index-to-world matrix " + g.index_to_world.str() +
             " is singular)");
    for (double v : g.index_to_world.m)
        if (!std::isfinite(v)) fail(path + ": geometry contains NaN or infinite values");
}

LoadedImage load_image(const std::string& path, const LoadOptions& options) {
    ImageFormat f = format_from_path(path);
    std::error_code ec;
    if (f != ImageFormat::Stack && f != ImageFormat::Dicom && !fs::exists(path, ec))
        fail(path + ": file not found");
    LoadedImage out;
    try {
        switch (f) {
            case ImageFormat::Nifti:
                out = io_detail::load_nifti(path, options);
                break;
            case ImageFormat::Nrrd:
                out = io_detail::load_nrrd(path, options);
                break;
            case ImageFormat::MetaImage:
                out = io_detail::load_metaimage(path, options);
                break;
            case ImageFormat::Vti:
                out = io_detail::load_vti(path, options);
                break;
            case ImageFormat::Stack:
                // A folder of NIfTI masks (TotalSegmentator's output) is one label map.
                if (is_mask_folder(path))
                    out = load_mask_folder(path, options);
                else
                    out = io_detail::load_stack(path, options);
                break;
            case ImageFormat::Dicom:
                out = dicom::load(path, options);
                break;
            case ImageFormat::Unknown:
                fail(path +
                     ": unknown image format (expected .nii, .nii.gz, .nrrd, .nhdr, "
                     ".mha, .mhd, .vti, DICOM, a directory or a slice pattern)");
        }
    } catch (const std::bad_alloc&) {
        fail(path + ": out of memory while loading");
    }
    out.format = f;
    check_loaded(path, out.grid);
    if (options.progress) options.progress(1.0);
    return out;
}

void save_image(const Grid& grid, const std::string& path, const SaveOptions& options,
                bool overwrite) {
    ImageFormat f = format_from_path(path);
    // A stack is written to a directory that may not exist yet: a name without extension.
    if (f == ImageFormat::Unknown && !path.empty() &&
        (path.back() == '/' || fs::path(path).extension().empty()))
        f = ImageFormat::Stack;
    for (int a = 0; a < 3; ++a)
        if (grid.dims[a] <= 0) fail(path + ": cannot save an image without voxels");
    if (!grid.data || grid.data->size() != grid.bytes())
        fail(path + ": cannot save: voxel buffer does not match the image size");
    std::error_code ec;
    if (f == ImageFormat::Stack) {
        if (path.find('%') != std::string::npos || path.find('*') != std::string::npos)
            fail(path + ": a slice stack is saved to a directory, not to a pattern");
        if (fs::exists(path, ec)) {
            if (!fs::is_directory(path, ec)) fail(path + ": exists and is not a directory");
            if (!overwrite && !fs::is_empty(path, ec))
                fail(path + ": directory exists and is not empty (not overwriting)");
        }
    } else if (!overwrite && fs::exists(path, ec)) {
        fail(path + ": file exists (not overwriting)");
    }
    switch (f) {
        case ImageFormat::Nifti:
            io_detail::save_nifti(grid, path, options);
            break;
        case ImageFormat::Nrrd:
            io_detail::save_nrrd(grid, path, options, overwrite);
            break;
        case ImageFormat::MetaImage:
            io_detail::save_metaimage(grid, path, options, overwrite);
            break;
        case ImageFormat::Vti:
            io_detail::save_vti(grid, path, options);
            break;
        case ImageFormat::Stack:
            io_detail::save_stack(grid, path, options);
            break;
        case ImageFormat::Dicom:
            fail(path + ": writing DICOM is not supported here (save as .nii.gz or .nrrd)");
        case ImageFormat::Unknown:
            fail(path +
                 ": cannot tell the format to write from the name (use .nii, .nii.gz, "
                 ".nrrd, .nhdr, .mha, .mhd, .vti or a directory)");
    }
}

namespace io_detail {

size_t checked_block_bytes(const std::string& file, const std::vector<int64_t>& sizes,
                           size_t elem) {
    const double limit = std::ldexp(1.0, 40);
    double total = static_cast<double>(elem);
    for (int64_t s : sizes) {
        if (s <= 0) fail(file + ": invalid image size " + std::to_string(s));
        total *= static_cast<double>(s);
        if (total > limit)
            fail(file + ": image size is absurdly large (over 2^40 bytes); corrupt header?");
    }
    // Exact now that the product is known to be small.
    size_t n = elem;
    for (int64_t s : sizes) n *= static_cast<size_t>(s);
    return n;
}

bool host_is_little_endian() {
    const uint16_t one = 1;
    uint8_t first;
    std::memcpy(&first, &one, 1);
    return first == 1;
}

void swap_bytes(uint8_t* data, size_t count, size_t elem) {
    if (elem <= 1) return;
    for (size_t i = 0; i < count; ++i, data += elem) std::reverse(data, data + elem);
}

std::string parent_dir(const std::string& path) { return fs::path(path).parent_path().string(); }

std::string join_path(const std::string& dir, const std::string& name) {
    if (dir.empty() || fs::path(name).is_absolute()) return name;
    return (fs::path(dir) / name).string();
}

std::string lowercase(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

std::string trim(const std::string& s) {
    size_t a = 0, b = s.size();
    while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
    while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
    return s.substr(a, b - a);
}

std::string format_double(double v) {
    // Try short forms first so headers stay readable ("0.5", not "0.50000000000000000"); '.'
    // whatever the host's locale (plugin/base/numbers.h).
    std::string s;
    for (int prec = 6; prec <= 17; ++prec) {
        s = format_g(v, prec);
        if (strtod_c(s.c_str(), nullptr) == v) break;
    }
    return s;
}

// ---- DataReader ------------------------------------------------------------------------------

struct DataReader::Impl {
    std::string path;
    std::FILE* f = nullptr;
    uint64_t size = 0;
    bool inflating = false;
    bool stream_ended = false;  // end of a compressed member with no more input
    z_stream zs{};
    bool zs_init = false;
    std::vector<uint8_t> in;

    size_t read_plain(uint8_t* dst, size_t n) { return std::fread(dst, 1, n, f); }

    [[noreturn]] void corrupt(const char* what) {
        fail(path + ": corrupt compressed data (" + std::string(what ? what : "zlib error") + ")");
    }

    size_t read_inflated(uint8_t* dst, size_t n) {
        size_t done = 0;
        while (done < n && !stream_ended) {
            if (zs.avail_in == 0) {
                size_t got = read_plain(in.data(), in.size());
                if (got == 0) break;  // input exhausted: truncated stream, caller reports
                zs.next_in = in.data();
                zs.avail_in = static_cast<uInt>(got);
            }
            size_t want = std::min<size_t>(n - done, 1u << 30);
            zs.next_out = dst + done;
            zs.avail_out = static_cast<uInt>(want);
            int rc = inflate(&zs, Z_NO_FLUSH);
            done += want - zs.avail_out;
            if (rc == Z_STREAM_END) {
                // A gzip file may hold several members back to back: go on if another gzip
                // header follows. Anything else after the stream (padding) is not data.
                if (zs.avail_in < 2) {
                    std::memmove(in.data(), zs.next_in, zs.avail_in);
                    size_t got = read_plain(in.data() + zs.avail_in, in.size() - zs.avail_in);
                    zs.next_in = in.data();
                    zs.avail_in += static_cast<uInt>(got);
                }
                if (zs.avail_in < 2 || zs.next_in[0] != 0x1f || zs.next_in[1] != 0x8b) {
                    stream_ended = true;
                    break;
                }
                if (inflateReset(&zs) != Z_OK) corrupt(zs.msg);
            } else if (rc == Z_BUF_ERROR) {
                if (zs.avail_in != 0 && zs.avail_out != 0) corrupt(zs.msg);
            } else if (rc != Z_OK) {
                corrupt(zs.msg);
            }
        }
        return done;
    }
};

DataReader::DataReader(const std::string& path, uint64_t offset) : impl_(new Impl) {
    impl_->path = path;
    std::error_code dec;
    if (fs::is_directory(path, dec)) fail(path + ": is a directory, not a data file");
    impl_->f = std::fopen(path.c_str(), "rb");
    if (!impl_->f) fail(path + ": cannot open: " + std::strerror(errno));
    std::error_code ec;
    impl_->size = fs::file_size(path, ec);
    if (ec) impl_->size = 0;
    if (offset > impl_->size)
        fail(path + ": truncated file: data should start at byte " + std::to_string(offset) +
             " but the file has " + std::to_string(impl_->size) + " bytes");
    if (fseeko(impl_->f, static_cast<off_t>(offset), SEEK_SET) != 0)
        fail(path + ": cannot seek: " + std::strerror(errno));
}

DataReader::~DataReader() {
    if (impl_->zs_init) inflateEnd(&impl_->zs);
    if (impl_->f) std::fclose(impl_->f);
}

uint64_t DataReader::file_size() const { return impl_->size; }
const std::string& DataReader::path() const { return impl_->path; }

bool DataReader::skip_lines(int64_t n) {
    for (int64_t i = 0; i < n; ++i) {
        int c;
        while ((c = std::fgetc(impl_->f)) != EOF && c != '\n') {
        }
        if (c == EOF) return false;
    }
    return true;
}

void DataReader::start_inflate() {
    Impl& d = *impl_;
    d.in.resize(1 << 18);
    // 15 + 32: accept both zlib and gzip headers (MetaImage uses zlib, NRRD and NIfTI gzip).
    if (inflateInit2(&d.zs, 15 + 32) != Z_OK) fail(d.path + ": cannot initialise zlib");
    d.zs_init = true;
    d.inflating = true;
}

bool DataReader::inflating() const { return impl_->inflating; }

size_t DataReader::read(uint8_t* dst, size_t n) {
    return impl_->inflating ? impl_->read_inflated(dst, n) : impl_->read_plain(dst, n);
}

uint64_t DataReader::skip(uint64_t n) {
    if (!impl_->inflating) {
        off_t here = ftello(impl_->f);
        uint64_t left = here >= 0 && static_cast<uint64_t>(here) < impl_->size
                            ? impl_->size - static_cast<uint64_t>(here)
                            : 0;
        uint64_t k = std::min(n, left);
        fseeko(impl_->f, static_cast<off_t>(k), SEEK_CUR);
        return k;
    }
    std::vector<uint8_t> junk(static_cast<size_t>(std::min<uint64_t>(n, 1 << 20)));
    uint64_t done = 0;
    while (done < n) {
        size_t got =
            read(junk.data(), static_cast<size_t>(std::min<uint64_t>(n - done, junk.size())));
        if (got == 0) break;
        done += got;
    }
    return done;
}

std::shared_ptr<std::vector<uint8_t>> read_block(DataReader& reader, size_t bytes,
                                                 const std::string& file,
                                                 const ProgressFn& progress) {
    auto buf = std::make_shared<std::vector<uint8_t>>();
    // Grow in steps: a corrupt header claiming gigabytes then fails after reading what the
    // file really holds instead of allocating (and zero-filling) the claimed size up front.
    const size_t first = 64u << 20;
    size_t have = 0;
    while (have < bytes) {
        size_t target = std::min(bytes, std::max(first, have * 2));
        buf->resize(target);
        while (have < target) {
            size_t got = reader.read(buf->data() + have, std::min<size_t>(target - have, 8u << 20));
            if (got == 0) break;
            have += got;
            if (progress) progress(0.95 * static_cast<double>(have) / static_cast<double>(bytes));
        }
        if (have < target) break;
    }
    if (have < bytes)
        fail(file + ": truncated voxel data: expected " + std::to_string(bytes) + " bytes, found " +
             std::to_string(have));
    // Inflate checks the CRC / Adler-32 only on reaching the stream's end; one more byte
    // gets it there when nothing else follows, so a corrupted stream does not pass as data.
    if (reader.inflating()) {
        uint8_t extra;
        reader.read(&extra, 1);
    }
    return buf;
}

std::vector<uint8_t> read_rest(DataReader& reader, size_t limit, const std::string& file) {
    std::vector<uint8_t> out;
    std::vector<uint8_t> chunk(1 << 20);
    for (;;) {
        size_t got = reader.read(chunk.data(), chunk.size());
        if (got == 0) break;
        if (out.size() + got > limit) fail(file + ": data is larger than expected");
        out.insert(out.end(), chunk.begin(), chunk.begin() + static_cast<long>(got));
    }
    return out;
}

template <typename T>
static bool store_checked(uint8_t* out, size_t i, double v) {
    if (std::is_integral<T>::value) {
        if (!(v >= static_cast<double>(std::numeric_limits<T>::lowest()) &&
              v <= static_cast<double>(std::numeric_limits<T>::max())))
            return false;
        T t = static_cast<T>(std::llround(v));
        std::memcpy(out + i * sizeof(T), &t, sizeof(T));
    } else {
        T t = static_cast<T>(v);
        std::memcpy(out + i * sizeof(T), &t, sizeof(T));
    }
    return true;
}

std::shared_ptr<std::vector<uint8_t>> parse_text_values(const std::vector<uint8_t>& text,
                                                        ScalarType type, size_t count,
                                                        const std::string& file) {
    auto buf = std::make_shared<std::vector<uint8_t>>(count * scalar_size(type));
    // strtod needs a terminated string; copying once is cheap next to parsing.
    std::string s(text.begin(), text.end());
    const char* p = s.c_str();
    const char* end = p + s.size();
    size_t n = 0;
    while (n < count) {
        while (p < end && (std::isspace(static_cast<unsigned char>(*p)) || *p == ',')) ++p;
        if (p >= end) break;
        char* q = nullptr;
        double v = strtod_c(p, &q);
        if (q == p)
            fail(file + ": text data: not a number at value " + std::to_string(n + 1) + ": \"" +
                 std::string(p, std::min<size_t>(20, static_cast<size_t>(end - p))) + "\"");
        p = q;
        bool ok = true;
        uint8_t* o = buf->data();
        switch (type) {
            case ScalarType::UInt8:
                ok = store_checked<uint8_t>(o, n, v);
                break;
            case ScalarType::Int8:
                ok = store_checked<int8_t>(o, n, v);
                break;
            case ScalarType::UInt16:
                ok = store_checked<uint16_t>(o, n, v);
                break;
            case ScalarType::Int16:
                ok = store_checked<int16_t>(o, n, v);
                break;
            case ScalarType::UInt32:
                ok = store_checked<uint32_t>(o, n, v);
                break;
            case ScalarType::Int32:
                ok = store_checked<int32_t>(o, n, v);
                break;
            case ScalarType::Float32:
                ok = store_checked<float>(o, n, v);
                break;
            case ScalarType::Float64:
                ok = store_checked<double>(o, n, v);
                break;
        }
        if (!ok)
            fail(file + ": text data: value " + format_double(v) + " does not fit type " +
                 scalar_name(type));
        ++n;
    }
    if (n < count)
        fail(file + ": truncated voxel data: expected " + std::to_string(count) +
             " values, found " + std::to_string(n));
    return buf;
}

// ---- Writing ---------------------------------------------------------------------------------

// Deflate level 1: CT volumes compress almost as well as at the default level, several
// times faster, which matters when saving hundreds of megabytes interactively.
static const int kDeflateLevel = 1;

struct AtomicFile::Impl {
    std::string path, tmp;
    std::FILE* f = nullptr;
    bool committed = false;
    bool deflating = false;
    z_stream zs{};
    std::vector<uint8_t> out;

    [[noreturn]] void io_error() { fail(path + ": cannot write: " + std::strerror(errno)); }
    void raw(const void* p, size_t n) {
        if (n && std::fwrite(p, 1, n, f) != n) io_error();
    }
    void pump(int flush) {
        for (;;) {
            zs.next_out = out.data();
            zs.avail_out = static_cast<uInt>(out.size());
            int rc = deflate(&zs, flush);
            if (rc == Z_STREAM_ERROR) fail(path + ": zlib deflate failed");
            raw(out.data(), out.size() - zs.avail_out);
            if (flush == Z_FINISH ? rc == Z_STREAM_END : zs.avail_out != 0) break;
        }
    }
};

AtomicFile::AtomicFile(const std::string& path) : impl_(new Impl) {
    impl_->path = path;
    impl_->tmp = path + ".tmp";
    impl_->f = std::fopen(impl_->tmp.c_str(), "wb");
    if (!impl_->f) fail(path + ": cannot create " + impl_->tmp + ": " + std::strerror(errno));
}

AtomicFile::~AtomicFile() {
    if (impl_->deflating) deflateEnd(&impl_->zs);
    if (impl_->f) std::fclose(impl_->f);
    if (!impl_->committed) std::remove(impl_->tmp.c_str());
}

void AtomicFile::write(const void* data, size_t n) {
    Impl& d = *impl_;
    if (!d.deflating) return d.raw(data, n);
    const uint8_t* p = static_cast<const uint8_t*>(data);
    while (n > 0) {
        size_t k = std::min<size_t>(n, 1u << 30);
        d.zs.next_in = const_cast<Bytef*>(p);
        d.zs.avail_in = static_cast<uInt>(k);
        d.pump(Z_NO_FLUSH);
        p += k;
        n -= k;
    }
}

void AtomicFile::begin_deflate(bool gzip_wrapper) {
    Impl& d = *impl_;
    d.zs = z_stream{};
    // windowBits 15 + 16 writes a gzip wrapper, plain 15 a zlib one.
    if (deflateInit2(&d.zs, kDeflateLevel, Z_DEFLATED, gzip_wrapper ? 31 : 15, 8,
                     Z_DEFAULT_STRATEGY) != Z_OK)
        fail(d.path + ": cannot initialise zlib");
    d.out.resize(1 << 18);
    d.deflating = true;
}

void AtomicFile::end_deflate() {
    Impl& d = *impl_;
    if (!d.deflating) return;
    d.zs.next_in = nullptr;
    d.zs.avail_in = 0;
    d.pump(Z_FINISH);
    deflateEnd(&d.zs);
    d.deflating = false;
}

void AtomicFile::commit() {
    Impl& d = *impl_;
    end_deflate();
    if (std::fflush(d.f) != 0) d.io_error();
    int rc = std::fclose(d.f);
    d.f = nullptr;
    if (rc != 0) d.io_error();
    if (std::rename(d.tmp.c_str(), d.path.c_str()) != 0)
        fail(d.path + ": cannot rename " + d.tmp + " into place: " + std::strerror(errno));
    d.committed = true;
}

std::vector<uint8_t> deflate_bytes(const uint8_t* data, size_t n, bool gzip_wrapper) {
    z_stream zs{};
    if (deflateInit2(&zs, kDeflateLevel, Z_DEFLATED, gzip_wrapper ? 31 : 15, 8,
                     Z_DEFAULT_STRATEGY) != Z_OK)
        fail("zlib: cannot initialise deflate");
    std::vector<uint8_t> out(deflateBound(&zs, static_cast<uLong>(n)) + 64);
    size_t in_done = 0, out_done = 0;
    int rc = Z_OK;
    while (rc != Z_STREAM_END) {
        size_t k = std::min<size_t>(n - in_done, 1u << 30);
        zs.next_in = const_cast<Bytef*>(data + in_done);
        zs.avail_in = static_cast<uInt>(k);
        if (out.size() - out_done < (1u << 16)) out.resize(out.size() * 2);
        size_t room = std::min<size_t>(out.size() - out_done, 1u << 30);
        zs.next_out = out.data() + out_done;
        zs.avail_out = static_cast<uInt>(room);
        rc = deflate(&zs, in_done + k == n ? Z_FINISH : Z_NO_FLUSH);
        if (rc == Z_STREAM_ERROR) {
            deflateEnd(&zs);
            fail("zlib: deflate failed");
        }
        in_done += k - zs.avail_in;
        out_done += room - zs.avail_out;
    }
    deflateEnd(&zs);
    out.resize(out_done);
    return out;
}

// ---- Patterns --------------------------------------------------------------------------------

// Splits a pattern around its single integer conversion; the parts are used literally, so a
// user's pattern is never handed to printf.
struct IndexPattern {
    std::string prefix, suffix;
    int width = 0;
    bool zero_pad = false;
};

static IndexPattern parse_index_pattern(const std::string& pattern, const std::string& file) {
    IndexPattern ip;
    std::string* part = &ip.prefix;
    int conversions = 0;
    for (size_t i = 0; i < pattern.size(); ++i) {
        char c = pattern[i];
        if (c != '%') {
            *part += c;
            continue;
        }
        if (i + 1 < pattern.size() && pattern[i + 1] == '%') {
            *part += '%';
            ++i;
            continue;
        }
        size_t j = i + 1;
        if (j < pattern.size() && pattern[j] == '0') {
            ip.zero_pad = true;
            ++j;
        }
        int w = 0;
        while (j < pattern.size() && std::isdigit(static_cast<unsigned char>(pattern[j])) &&
               w < 100)
            w = w * 10 + (pattern[j++] - '0');
        if (j >= pattern.size() || (pattern[j] != 'd' && pattern[j] != 'i' && pattern[j] != 'u'))
            fail(file + ": file name pattern \"" + pattern +
                 "\": only an integer conversion like %d or %04d is allowed");
        ip.width = w;
        ++conversions;
        part = &ip.suffix;
        i = j;
    }
    if (conversions != 1)
        fail(file + ": file name pattern \"" + pattern +
             "\" must hold exactly one integer conversion such as %03d");
    return ip;
}

static std::string apply_pattern(const IndexPattern& ip, int64_t index) {
    std::string num = std::to_string(index < 0 ? -index : index);
    std::string sign = index < 0 ? "-" : "";
    int pad = ip.width - static_cast<int>(num.size() + sign.size());
    if (pad > 0) {
        if (ip.zero_pad)
            num = sign + std::string(static_cast<size_t>(pad), '0') + num;
        else
            num = std::string(static_cast<size_t>(pad), ' ') + sign + num;
    } else {
        num = sign + num;
    }
    return ip.prefix + num + ip.suffix;
}

std::string format_index_pattern(const std::string& pattern, int64_t index,
                                 const std::string& file) {
    return apply_pattern(parse_index_pattern(pattern, file), index);
}

std::vector<std::string> expand_index_pattern(const std::string& pattern, int64_t min, int64_t max,
                                              int64_t step, const std::string& file) {
    IndexPattern ip = parse_index_pattern(pattern, file);
    if (step == 0 || (max - min) / step < 0 || (max - min) / step > 1000000)
        fail(file + ": bad file list range " + std::to_string(min) + " " + std::to_string(max) +
             " " + std::to_string(step));
    std::vector<std::string> out;
    for (int64_t i = min; step > 0 ? i <= max : i >= max; i += step)
        out.push_back(apply_pattern(ip, i));
    return out;
}

Mat4 matrix_from_axes(const Vec3 axes[3], Vec3 origin, bool two_d) {
    Vec3 a2 = axes[2];
    if (two_d) {
        a2 = normalize(cross(axes[0], axes[1]));
        if (length(a2) == 0) a2 = {0, 0, 1};
    }
    Vec3 cols[3] = {axes[0], axes[1], a2};
    Mat4 m;
    for (int r = 0; r < 3; ++r) {
        for (int c = 0; c < 3; ++c) m(r, c) = cols[c][r];
        m(r, 3) = origin[r];
    }
    return m;
}

}  // namespace io_detail
}  // namespace mvr
