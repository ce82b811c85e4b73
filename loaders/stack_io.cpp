// 2D slice stacks (PNG, TIFF, BMP) through OpenCV. A stack carries no geometry: spacing,
// origin and rescale come from LoadOptions::stack, the direction is the identity.
#include <fnmatch.h>

#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <opencv2/core.hpp>
#include <opencv2/imgcodecs.hpp>

#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::io_detail {

namespace {

bool is_image_name(const std::string& name) {
    std::string ext = lowercase(fs::path(name).extension().string());
    return ext == ".png" || ext == ".tif" || ext == ".tiff" || ext == ".bmp";
}

// "slice2" < "slice10": runs of digits compare by value.
bool natural_less(const std::string& a, const std::string& b) {
    size_t i = 0, j = 0;
    while (i < a.size() && j < b.size()) {
        bool da = std::isdigit(static_cast<unsigned char>(a[i]));
        bool db = std::isdigit(static_cast<unsigned char>(b[j]));
        if (da && db) {
            size_t i2 = i, j2 = j;
            while (i2 < a.size() && std::isdigit(static_cast<unsigned char>(a[i2]))) ++i2;
            while (j2 < b.size() && std::isdigit(static_cast<unsigned char>(b[j2]))) ++j2;
            // Compare the numbers without leading zeros: by length, then digit by digit.
            size_t za = i, zb = j;
            while (za + 1 < i2 && a[za] == '0') ++za;
            while (zb + 1 < j2 && b[zb] == '0') ++zb;
            if (i2 - za != j2 - zb) return i2 - za < j2 - zb;
            int c = a.compare(za, i2 - za, b, zb, j2 - zb);
            if (c != 0) return c < 0;
            i = i2;
            j = j2;
        } else {
            if (a[i] != b[j]) return a[i] < b[j];
            ++i;
            ++j;
        }
    }
    if (a.size() - i != b.size() - j) return a.size() - i < b.size() - j;
    return a < b;  // e.g. "01" vs "1": any fixed order
}

std::vector<std::string> stack_files(const std::string& path) {
    std::vector<std::string> files;
    std::error_code ec;
    if (fs::is_directory(path, ec)) {
        std::vector<std::string> names;
        for (const auto& e : fs::directory_iterator(path, ec))
            if (e.is_regular_file(ec) && is_image_name(e.path().filename().string()))
                names.push_back(e.path().filename().string());
        if (ec) fail(path + ": cannot list directory: " + ec.message());
        std::sort(names.begin(), names.end(), natural_less);
        for (const auto& n : names) files.push_back(join_path(path, n));
        if (files.empty()) fail(path + ": no image files (.png .tif .tiff .bmp) in directory");
        return files;
    }
    if (path.find('%') != std::string::npos) {
        // Numbering starts at 0 or 1 and runs until the first missing file.
        int64_t start = -1;
        for (int64_t s : {0, 1})
            if (fs::exists(format_index_pattern(path, s, path), ec)) {
                start = s;
                break;
            }
        if (start < 0)
            fail(path + ": no slice found (tried " + format_index_pattern(path, 0, path) + " and " +
                 format_index_pattern(path, 1, path) + ")");
        for (int64_t i = start;; ++i) {
            std::string f = format_index_pattern(path, i, path);
            if (!fs::exists(f, ec)) break;
            files.push_back(f);
        }
        return files;
    }
    std::string dir = parent_dir(path);
    std::string pattern = fs::path(path).filename().string();
    if (dir.find_first_of("*?[") != std::string::npos)
        fail(path + ": wildcards are only allowed in the file name, not in the directory");
    std::vector<std::string> names;
    for (const auto& e : fs::directory_iterator(dir.empty() ? "." : dir, ec)) {
        std::string n = e.path().filename().string();
        if (e.is_regular_file(ec) && fnmatch(pattern.c_str(), n.c_str(), 0) == 0)
            names.push_back(n);
    }
    if (ec) fail(path + ": cannot list directory " + dir + ": " + ec.message());
    std::sort(names.begin(), names.end(), natural_less);
    for (const auto& n : names) files.push_back(join_path(dir, n));
    if (files.empty()) fail(path + ": no file matches the pattern");
    return files;
}

bool depth_to_scalar(int depth, ScalarType* t) {
    switch (depth) {
        case CV_8U:
            *t = ScalarType::UInt8;
            return true;
        case CV_8S:
            *t = ScalarType::Int8;
            return true;
        case CV_16U:
            *t = ScalarType::UInt16;
            return true;
        case CV_16S:
            *t = ScalarType::Int16;
            return true;
        case CV_32S:
            *t = ScalarType::Int32;
            return true;
        case CV_32F:
            *t = ScalarType::Float32;
            return true;
        case CV_64F:
            *t = ScalarType::Float64;
            return true;
        default:
            return false;
    }
}

cv::Mat read_slice(const std::string& file) {
    cv::Mat m;
    try {
        m = cv::imread(file, cv::IMREAD_UNCHANGED);
    } catch (const cv::Exception& e) {
        fail(file + ": cannot read image: " + e.what());
    }
    if (m.empty()) fail(file + ": cannot read image (unsupported or corrupt file)");
    if (m.channels() != 1)
        fail(file + ": colour image (" + std::to_string(m.channels()) +
             " channels); slices must be greyscale");
    return m;
}

}  // namespace

LoadedImage load_stack(const std::string& path, const LoadOptions& options) {
    std::vector<std::string> files = stack_files(path);
    LoadedImage out;
    Grid& g = out.grid;
    size_t slice_bytes = 0;
    int depth = -1;
    for (size_t k = 0; k < files.size(); ++k) {
        cv::Mat m = read_slice(files[k]);
        if (k == 0) {
            ScalarType t;
            if (!depth_to_scalar(m.depth(), &t)) fail(files[k] + ": unsupported pixel depth");
            depth = m.depth();
            g.type = t;
            g.dims = {m.cols, m.rows, static_cast<int>(files.size())};
            checked_block_bytes(path, {m.cols, m.rows, static_cast<int64_t>(files.size())},
                                scalar_size(t));
            g.allocate();
            slice_bytes = static_cast<size_t>(m.cols) * m.rows * scalar_size(t);
        } else if (m.cols != g.dims[0] || m.rows != g.dims[1]) {
            fail(files[k] + ": slice " + std::to_string(k) + " is " + std::to_string(m.cols) + "x" +
                 std::to_string(m.rows) + ", the first slice (" + files[0] + ") is " +
                 std::to_string(g.dims[0]) + "x" + std::to_string(g.dims[1]));
        } else if (m.depth() != depth) {
            fail(files[k] + ": slice " + std::to_string(k) +
                 " has a different bit depth than the first slice (" + files[0] + ")");
        }
        uint8_t* dst = g.data->data() + k * slice_bytes;
        size_t row = static_cast<size_t>(m.cols) * m.elemSize();
        for (int y = 0; y < m.rows; ++y) std::memcpy(dst + y * row, m.ptr(y), row);
        if (options.progress)
            options.progress(static_cast<double>(k + 1) / static_cast<double>(files.size()));
    }
    const StackOptions& so = options.stack;
    g.set_geometry(so.origin, so.spacing, {1, 0, 0, 0, 1, 0, 0, 0, 1});
    g.rescale_slope = so.rescale_slope;
    g.rescale_intercept = so.rescale_intercept;
    out.notes.push_back(std::to_string(files.size()) + " slices from " + files.front() + " to " +
                        files.back() + "; geometry from the stack options");
    return out;
}

void save_stack(const Grid& g, const std::string& dir, const SaveOptions& options) {
    bool eight = g.type == ScalarType::UInt8;
    double offset = eight ? 0.0 : options.stack_offset;
    size_t n = g.voxel_count();
    // Check every value first: rather no files than a stack with silently clipped slices.
    if (!eight) {
        for (size_t v = 0; v < n; ++v) {
            double x = std::round(g.stored(v) + offset);
            if (!(x >= 0 && x <= 65535)) {
                size_t i = v % g.dims[0], j = (v / g.dims[0]) % g.dims[1],
                       k = v / (static_cast<size_t>(g.dims[0]) * g.dims[1]);
                fail(dir + ": value " + format_double(g.stored(v)) + " at voxel (" +
                     std::to_string(i) + ", " + std::to_string(j) + ", " + std::to_string(k) +
                     ") plus stack offset " + format_double(offset) +
                     " does not fit a 16-bit PNG (0..65535); set the stack offset");
            }
        }
    }
    std::error_code ec;
    fs::create_directories(dir, ec);
    if (ec) fail(dir + ": cannot create directory: " + ec.message());
    int w = g.dims[0], h = g.dims[1];
    for (int k = 0; k < g.dims[2]; ++k) {
        cv::Mat m(h, w, eight ? CV_8UC1 : CV_16UC1);
        size_t base = static_cast<size_t>(k) * w * h;
        for (int y = 0; y < h; ++y) {
            if (eight) {
                std::memcpy(m.ptr(y), g.data->data() + base + static_cast<size_t>(y) * w,
                            static_cast<size_t>(w));
            } else {
                uint16_t* row = m.ptr<uint16_t>(y);
                for (int x = 0; x < w; ++x)
                    row[x] = static_cast<uint16_t>(
                        std::round(g.stored(base + static_cast<size_t>(y) * w + x) + offset));
            }
        }
        std::vector<uint8_t> png;
        try {
            if (!cv::imencode(".png", m, png)) fail(dir + ": PNG encoding failed");
        } catch (const cv::Exception& e) {
            fail(dir + ": PNG encoding failed: " + e.what());
        }
        char name[32];
        std::snprintf(name, sizeof name, "slice_%04d.png", k);
        AtomicFile f(join_path(dir, name));
        f.write(png.data(), png.size());
        f.commit();
    }
    // When overwriting a longer stack, its extra slices would otherwise join this one on
    // the next load. Only files named like ours are removed.
    for (const auto& e : fs::directory_iterator(dir, ec)) {
        std::string name = e.path().filename().string();
        if (name.size() < 14 || name.compare(0, 6, "slice_") != 0 ||
            name.compare(name.size() - 4, 4, ".png") != 0)
            continue;
        std::string digits = name.substr(6, name.size() - 10);
        if (digits.empty() || digits.size() > 9 ||
            !std::all_of(digits.begin(), digits.end(), ::isdigit))
            continue;
        if (std::stoi(digits) >= g.dims[2]) fs::remove(e.path(), ec);
    }
}

}  // namespace mvr::io_detail
