// MetaImage (.mha with the data in the same file, .mhd with separate .raw/.zraw), the ITK
// format. Its world is LPS, like ours.
//
// TransformMatrix element order: the values come axis by axis, i.e. the first NDims values
// are the direction of index axis 0. ITK's own example pair
// BrainProtonDensitySliceBorder20DirectionPlus30.mhd ("0.866 0.5 -0.5 0.866") and .nhdr
// ("space directions: (0.866,0.5) (-0.5,0.866)") shows it; tests/loaders checks it.
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <sstream>

#include "plugin/base/numbers.h"
#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::io_detail {

namespace {

struct MetaField {
    std::string key;  // as written
    std::string value;
    int line = 0;
};

struct MetaHeader {
    std::string path;
    std::map<std::string, MetaField> fields;  // lower-case key
    std::vector<std::string> list_files;      // names after "ElementDataFile = LIST"
    uint64_t data_offset = 0;                 // end of the ElementDataFile line

    const MetaField* get(const std::string& lower_key) const {
        auto it = fields.find(lower_key);
        return it == fields.end() ? nullptr : &it->second;
    }
    const MetaField* get_any(std::initializer_list<const char*> keys) const {
        for (const char* k : keys)
            if (const MetaField* f = get(k)) return f;
        return nullptr;
    }
};

MetaHeader read_header(const std::string& path) {
    MetaHeader H;
    H.path = path;
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) fail(path + ": cannot open: " + std::strerror(errno));
    struct Closer {
        std::FILE* f;
        ~Closer() { std::fclose(f); }
    } closer{f};
    const size_t max_header = 16u << 20;
    size_t total = 0;
    int lineno = 0;
    bool in_list = false;
    std::string line;
    for (;;) {
        line.clear();
        int c;
        while ((c = std::fgetc(f)) != EOF && c != '\n') {
            line += static_cast<char>(c);
            if (++total > max_header)
                fail(path + ": MetaImage header too long (missing ElementDataFile?)");
        }
        bool eof = c == EOF;
        if (eof && line.empty()) break;
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (in_list) {
            std::string t = trim(line);
            if (!t.empty()) H.list_files.push_back(t);
        } else if (!trim(line).empty()) {
            size_t eq = line.find('=');
            if (eq == std::string::npos) {
                if (lineno == 1) fail(path + ": not a MetaImage file (no \"Key = Value\" header)");
                fail_at(path, lineno, "malformed MetaImage header line \"" + line + "\"");
            }
            std::string key = trim(line.substr(0, eq));
            std::string value = trim(line.substr(eq + 1));
            for (unsigned char ch : key)
                if (!std::isalnum(ch) && ch != '_')
                    fail_at(path, lineno, "not a MetaImage header line: \"" + line + "\"");
            std::string lk = lowercase(key);
            H.fields[lk] = {key, value, lineno};
            if (lk == "elementdatafile") {
                H.data_offset = static_cast<uint64_t>(ftello(f));
                std::istringstream ss(value);
                std::string first;
                ss >> first;
                if (first == "LIST")
                    in_list = true;
                else
                    break;  // the data follow (LOCAL) or live elsewhere
            }
        }
        if (eof) break;
    }
    if (!H.get("elementdatafile")) fail(path + ": MetaImage header lacks ElementDataFile");
    return H;
}

std::vector<double> numbers(const MetaHeader& H, const MetaField* f, size_t count) {
    std::istringstream ss(f->value);
    std::vector<double> v;
    std::string w;
    while (ss >> w) {
        char* end = nullptr;
        double x = strtod_c(w.c_str(), &end);
        if (*end || !std::isfinite(x))
            fail_at(H.path, f->line, f->key + ": bad number \"" + w + "\"");
        v.push_back(x);
    }
    if (v.size() != count)
        fail_at(H.path, f->line,
                f->key + " has " + std::to_string(v.size()) + " values, expected " +
                    std::to_string(count));
    return v;
}

bool boolean(const MetaHeader& H, const MetaField* f) {
    if (!f) return false;
    std::string v = lowercase(f->value);
    if (v == "true" || v == "1" || v == "yes") return true;
    if (v == "false" || v == "0" || v == "no") return false;
    fail_at(H.path, f->line, f->key + ": expected True or False, found \"" + f->value + "\"");
}

bool element_type(const std::string& s, ScalarType* t) {
    static const std::map<std::string, ScalarType> names = {
        {"MET_UCHAR", ScalarType::UInt8},   {"MET_CHAR", ScalarType::Int8},
        {"MET_SHORT", ScalarType::Int16},   {"MET_USHORT", ScalarType::UInt16},
        {"MET_INT", ScalarType::Int32},     {"MET_UINT", ScalarType::UInt32},
        {"MET_LONG", ScalarType::Int32},    {"MET_ULONG", ScalarType::UInt32},
        {"MET_FLOAT", ScalarType::Float32}, {"MET_DOUBLE", ScalarType::Float64},
    };
    // MET_LONG / MET_ULONG are 4 bytes in MetaIO (MET_LONG_LONG is the 8-byte one).
    auto it = names.find(s);
    if (it == names.end()) return false;
    *t = it->second;
    return true;
}

const char* met_name(ScalarType t) {
    switch (t) {
        case ScalarType::UInt8:
            return "MET_UCHAR";
        case ScalarType::Int8:
            return "MET_CHAR";
        case ScalarType::Int16:
            return "MET_SHORT";
        case ScalarType::UInt16:
            return "MET_USHORT";
        case ScalarType::Int32:
            return "MET_INT";
        case ScalarType::UInt32:
            return "MET_UINT";
        case ScalarType::Float32:
            return "MET_FLOAT";
        case ScalarType::Float64:
            return "MET_DOUBLE";
    }
    return "?";
}

}  // namespace

LoadedImage load_metaimage(const std::string& path, const LoadOptions& options) {
    MetaHeader H = read_header(path);
    LoadedImage out;
    auto need = [&](const char* key) -> const MetaField* {
        const MetaField* f = H.get(lowercase(key));
        if (!f) fail(path + ": MetaImage header lacks " + key);
        return f;
    };
    if (const MetaField* f = H.get("objecttype"))
        if (lowercase(f->value) != "image")
            fail_at(path, f->line, "ObjectType " + f->value + " is not an image");
    const MetaField* fnd = need("NDims");
    int nd = std::atoi(fnd->value.c_str());
    if (nd != 2 && nd != 3)
        fail_at(path, fnd->line, "NDims " + fnd->value + " not supported (only 2 or 3)");
    size_t n = static_cast<size_t>(nd);

    const MetaField* fdim = need("DimSize");
    std::vector<double> dimd = numbers(H, fdim, n);
    std::vector<int64_t> sizes;
    for (double d : dimd) {
        if (d != std::floor(d) || d <= 0 || d > std::numeric_limits<int>::max())
            fail_at(path, fdim->line, "invalid DimSize " + fdim->value);
        sizes.push_back(static_cast<int64_t>(d));
    }
    const MetaField* ftype = need("ElementType");
    ScalarType type;
    if (!element_type(ftype->value, &type))
        fail_at(path, ftype->line, "unsupported ElementType " + ftype->value);
    if (const MetaField* f = H.get("elementnumberofchannels"))
        if (std::atoi(f->value.c_str()) != 1)
            fail_at(path, f->line,
                    "ElementNumberOfChannels " + f->value + ": only single-channel images");
    size_t bytes = checked_block_bytes(path, sizes, scalar_size(type));

    // Geometry.
    std::vector<double> spacing(n, 1.0), origin(n, 0.0), dir(n * n, 0.0);
    for (size_t i = 0; i < n; ++i) dir[i * n + i] = 1;
    if (const MetaField* f = H.get("elementspacing")) spacing = numbers(H, f, n);
    if (const MetaField* f = H.get_any({"offset", "position", "origin"})) origin = numbers(H, f, n);
    if (const MetaField* f = H.get_any({"transformmatrix", "rotation", "orientation"}))
        dir = numbers(H, f, n * n);
    if (const MetaField* f = H.get("anatomicalorientation"))
        if (f->value.find('?') == std::string::npos)
            out.notes.push_back("AnatomicalOrientation " + f->value +
                                " (informational; the direction matrix defines the geometry)");
    Vec3 axes[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    for (size_t a = 0; a < n; ++a) {
        Vec3 v{0, 0, 0};
        for (size_t r = 0; r < n; ++r) v[static_cast<int>(r)] = dir[a * n + r];
        axes[a] = v * spacing[a];
    }
    Vec3 o{origin[0], origin[1], n == 3 ? origin[2] : 0.0};

    // Data.
    bool msb = boolean(H, H.get_any({"elementbyteordermsb", "binarydatabyteordermsb"}));
    bool compressed = boolean(H, H.get("compresseddata"));
    bool binary = true;
    if (const MetaField* f = H.get("binarydata")) binary = boolean(H, f);
    int64_t header_size = 0;
    if (const MetaField* f = H.get("headersize")) {
        header_size = std::atoll(f->value.c_str());
        if (header_size < -1) fail_at(path, f->line, "invalid HeaderSize " + f->value);
        if (header_size == -1 && compressed)
            fail_at(path, f->line, "HeaderSize -1 cannot be used with compressed data");
    }
    const MetaField* fdata = H.get("elementdatafile");
    std::string dir_name = parent_dir(path);
    std::vector<std::string> files;
    bool local = false;
    {
        std::istringstream ss(fdata->value);
        std::vector<std::string> w;
        std::string x;
        while (ss >> x) w.push_back(x);
        if (lowercase(fdata->value) == "local") {
            local = true;
        } else if (!w.empty() && w[0] == "LIST") {
            for (const auto& name : H.list_files) files.push_back(join_path(dir_name, name));
            if (files.empty()) fail_at(path, fdata->line, "ElementDataFile LIST names no files");
        } else if (w.size() >= 4 && w[0].find('%') != std::string::npos) {
            int64_t mn = std::atoll(w[1].c_str()), mx = std::atoll(w[2].c_str()),
                    st = std::atoll(w[3].c_str());
            for (const auto& name : expand_index_pattern(w[0], mn, mx, st, path))
                files.push_back(join_path(dir_name, name));
        } else {
            files.push_back(join_path(dir_name, fdata->value));
        }
    }

    std::shared_ptr<std::vector<uint8_t>> data;
    if (local) {
        DataReader r(path, H.data_offset);
        if (compressed) r.start_inflate();
        if (!binary) {
            auto text = read_rest(r, std::max<size_t>(bytes * 64, 1 << 20), path);
            data = parse_text_values(text, type, bytes / scalar_size(type), path);
        } else {
            data = read_block(r, bytes, path, options.progress);
        }
    } else {
        if (bytes % files.size() != 0)
            fail(path + ": " + std::to_string(files.size()) +
                 " data files cannot share the data evenly");
        size_t per_file = bytes / files.size();
        data = std::make_shared<std::vector<uint8_t>>();
        data->reserve(std::min<size_t>(bytes, 1u << 26));
        auto read_file = [&](const std::string& file) {
            std::error_code ec;
            if (!fs::exists(file, ec)) fail("data file \"" + file + "\" not found");
            uint64_t offset = header_size > 0 ? static_cast<uint64_t>(header_size) : 0;
            if (header_size == -1) {
                // -1: the data are the last bytes of the file.
                uint64_t size = fs::file_size(file, ec);
                if (ec) fail(file + ": cannot read: " + ec.message());
                if (size < per_file)
                    fail(file + ": truncated voxel data: expected " + std::to_string(per_file) +
                         " bytes, found " + std::to_string(size));
                offset = size - per_file;
            }
            DataReader r(file, offset);
            if (compressed) r.start_inflate();
            if (!binary) {
                auto text = read_rest(r, std::max<size_t>(per_file * 64, 1 << 20), file);
                return parse_text_values(text, type, per_file / scalar_size(type), file);
            }
            return read_block(r, per_file, file,
                              files.size() == 1 ? options.progress : ProgressFn{});
        };
        for (const auto& file : files) {
            std::shared_ptr<std::vector<uint8_t>> part;
            try {
                part = read_file(file);
            } catch (const Error& e) {
                // Problems in a data file also name the header that points to it.
                fail(path + ": " + e.what());
            }
            if (files.size() == 1)
                data = part;
            else
                data->insert(data->end(), part->begin(), part->end());
        }
    }
    if (binary && scalar_size(type) > 1 && msb == host_is_little_endian())
        swap_bytes(data->data(), data->size() / scalar_size(type), scalar_size(type));

    Grid& g = out.grid;
    g.dims = {static_cast<int>(sizes[0]), static_cast<int>(sizes[1]),
              n == 3 ? static_cast<int>(sizes[2]) : 1};
    g.type = type;
    g.index_to_world = matrix_from_axes(axes, o, n == 2);
    g.data = data;
    // mvr's own fields; MetaImage has no standard rescale.
    if (const MetaField* f = H.get("mvrrescaleslope")) {
        double x = strtod_c(f->value.c_str(), nullptr);
        if (std::isfinite(x) && x != 0) g.rescale_slope = x;
    }
    if (const MetaField* f = H.get("mvrrescaleintercept")) {
        double x = strtod_c(f->value.c_str(), nullptr);
        if (std::isfinite(x)) g.rescale_intercept = x;
    }
    return out;
}

void save_metaimage(const Grid& g, const std::string& path, const SaveOptions& options,
                    bool overwrite) {
    std::string lower = lowercase(path);
    bool detached = lower.size() >= 4 && lower.compare(lower.size() - 4, 4, ".mhd") == 0;
    bool compress = options.compress;
    std::vector<uint8_t> packed;
    if (compress) packed = deflate_bytes(g.data->data(), g.bytes(), false);

    Vec3 sp = g.spacing();
    auto d = g.direction();
    Vec3 o = g.origin();
    std::ostringstream h;
    h << "ObjectType = Image\n";
    h << "NDims = 3\n";
    h << "BinaryData = True\n";
    h << "BinaryDataByteOrderMSB = " << (host_is_little_endian() ? "False" : "True") << "\n";
    h << "CompressedData = " << (compress ? "True" : "False") << "\n";
    if (compress) h << "CompressedDataSize = " << packed.size() << "\n";
    h << "TransformMatrix =";
    // Axis by axis (see the top of this file).
    for (int a = 0; a < 3; ++a)
        for (int r = 0; r < 3; ++r) h << " " << format_double(d[r * 3 + a]);
    h << "\n";
    h << "Offset = " << format_double(o.x) << " " << format_double(o.y) << " " << format_double(o.z)
      << "\n";
    h << "CenterOfRotation = 0 0 0\n";
    h << "ElementSpacing = " << format_double(sp.x) << " " << format_double(sp.y) << " "
      << format_double(sp.z) << "\n";
    h << "DimSize = " << g.dims[0] << " " << g.dims[1] << " " << g.dims[2] << "\n";
    if (g.rescale_slope != 1.0 || g.rescale_intercept != 0.0) {
        h << "MvrRescaleSlope = " << format_double(g.rescale_slope) << "\n";
        h << "MvrRescaleIntercept = " << format_double(g.rescale_intercept) << "\n";
    }
    h << "ElementType = " << met_name(g.type) << "\n";

    const uint8_t* bytes = compress ? packed.data() : g.data->data();
    size_t nbytes = compress ? packed.size() : g.bytes();
    if (detached) {
        std::string stem = fs::path(path).filename().string();
        stem = stem.substr(0, stem.size() - 4);
        std::string data_name = stem + (compress ? ".zraw" : ".raw");
        std::string data_path = join_path(parent_dir(path), data_name);
        std::error_code ec;
        if (!overwrite && fs::exists(data_path, ec))
            fail(data_path + ": file exists (not overwriting)");
        h << "ElementDataFile = " << data_name << "\n";
        AtomicFile df(data_path);
        df.write(bytes, nbytes);
        df.commit();
        AtomicFile f(path);
        f.write(h.str());
        f.commit();
    } else {
        h << "ElementDataFile = LOCAL\n";
        AtomicFile f(path);
        f.write(h.str());
        f.write(bytes, nbytes);
        f.commit();
    }
}

}  // namespace mvr::io_detail
