// NRRD (.nrrd attached, .nhdr detached) after the teem format definition, including the
// key/value fields 3D Slicer writes into segmentations (.seg.nrrd).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <optional>
#include <sstream>
#include <unordered_map>

#include "plugin/base/numbers.h"
#include "loaders/image_io.h"
#include "plugin/base/error.h"

namespace fs = std::filesystem;

namespace mvr::io_detail {

namespace {

// A NRRD header line: field "name: value" or key/value "key:=value".
struct Field {
    std::string value;
    int line = 0;
};

struct NrrdHeader {
    std::string path;
    std::map<std::string, Field> fields;  // names lower-case without spaces
    std::vector<std::pair<std::string, std::string>> key_values;
    std::vector<std::string> list_files;  // names following "data file: LIST"
    bool has_data_offset = false;         // a blank line ended the header
    uint64_t data_offset = 0;

    const Field* get(const std::string& name) const {
        auto it = fields.find(name);
        return it == fields.end() ? nullptr : &it->second;
    }
    [[noreturn]] void error(const Field* f, const std::string& msg) const {
        fail_at(path, f ? f->line : 0, msg);
    }
    std::string key_value(const std::string& key) const {
        for (const auto& kv : key_values)
            if (kv.first == key) return kv.second;
        return "";
    }
};

std::string unescape(const std::string& s) {
    std::string out;
    for (size_t i = 0; i < s.size(); ++i) {
        if (s[i] == '\\' && i + 1 < s.size()) {
            char n = s[++i];
            out += n == 'n' ? '\n' : n;
        } else {
            out += s[i];
        }
    }
    return out;
}

std::string escape(const std::string& s) {
    std::string out;
    for (char c : s) {
        if (c == '\\')
            out += "\\\\";
        else if (c == '\n')
            out += "\\n";
        else if (c == '\r')
            continue;
        else
            out += c;
    }
    return out;
}

std::string normalize_field(const std::string& name) {
    std::string out;
    for (char c : name)
        if (c != ' ') out += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return out;
}

NrrdHeader read_header(const std::string& path) {
    NrrdHeader H;
    H.path = path;
    std::FILE* f = std::fopen(path.c_str(), "rb");
    if (!f) fail(path + ": cannot open: " + std::strerror(errno));
    struct Closer {
        std::FILE* f;
        ~Closer() { std::fclose(f); }
    } closer{f};

    char magic[8] = {0};
    if (std::fread(magic, 1, 8, f) != 8 || std::memcmp(magic, "NRRD000", 7) != 0 ||
        !std::isdigit(static_cast<unsigned char>(magic[7])))
        fail(path + ": not a NRRD file (bad magic, expected \"NRRD000x\")");
    std::fseek(f, 0, SEEK_SET);

    // A header is text of modest size; the limit keeps a binary file without newlines from
    // being read as one enormous line.
    const size_t max_header = 64u << 20;
    std::string line;
    size_t total = 0;
    int lineno = 0;
    bool in_list = false;
    for (;;) {
        line.clear();
        int c;
        while ((c = std::fgetc(f)) != EOF && c != '\n') {
            line += static_cast<char>(c);
            if (++total > max_header) fail(path + ": NRRD header too long (no blank line?)");
        }
        ++total;
        bool eof = c == EOF;
        if (eof && line.empty()) break;
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (lineno == 1) {
            if (eof) break;
            continue;  // the magic
        }
        if (line.empty()) {
            H.has_data_offset = true;
            H.data_offset = static_cast<uint64_t>(ftello(f));
            break;
        }
        if (in_list) {
            H.list_files.push_back(trim(line));
        } else if (line[0] == '#') {
            // comment
        } else {
            size_t colon = line.find(':');
            if (colon == std::string::npos || colon == 0)
                fail_at(path, lineno, "malformed NRRD header line \"" + line + "\"");
            if (colon + 1 < line.size() && line[colon + 1] == '=') {
                H.key_values.emplace_back(unescape(line.substr(0, colon)),
                                          unescape(line.substr(colon + 2)));
            } else {
                std::string name = normalize_field(line.substr(0, colon));
                std::string value = trim(line.substr(colon + 1));
                if (H.fields.count(name))
                    fail_at(path, lineno, "NRRD field \"" + name + "\" given twice");
                H.fields[name] = {value, lineno};
                if (name == "datafile") {
                    std::istringstream ss(value);
                    std::string first;
                    ss >> first;
                    if (first == "LIST") in_list = true;
                }
            }
        }
        if (eof) break;
    }
    return H;
}

bool parse_type(const std::string& raw, ScalarType* t, bool* known_unsupported) {
    std::string s = lowercase(trim(raw));
    *known_unsupported = false;
    static const std::map<std::string, ScalarType> names = {
        {"signed char", ScalarType::Int8},
        {"int8", ScalarType::Int8},
        {"int8_t", ScalarType::Int8},
        {"uchar", ScalarType::UInt8},
        {"unsigned char", ScalarType::UInt8},
        {"uint8", ScalarType::UInt8},
        {"uint8_t", ScalarType::UInt8},
        {"short", ScalarType::Int16},
        {"short int", ScalarType::Int16},
        {"signed short", ScalarType::Int16},
        {"signed short int", ScalarType::Int16},
        {"int16", ScalarType::Int16},
        {"int16_t", ScalarType::Int16},
        {"ushort", ScalarType::UInt16},
        {"unsigned short", ScalarType::UInt16},
        {"unsigned short int", ScalarType::UInt16},
        {"uint16", ScalarType::UInt16},
        {"uint16_t", ScalarType::UInt16},
        {"int", ScalarType::Int32},
        {"signed int", ScalarType::Int32},
        {"int32", ScalarType::Int32},
        {"int32_t", ScalarType::Int32},
        {"uint", ScalarType::UInt32},
        {"unsigned int", ScalarType::UInt32},
        {"uint32", ScalarType::UInt32},
        {"uint32_t", ScalarType::UInt32},
        {"float", ScalarType::Float32},
        {"double", ScalarType::Float64},
    };
    auto it = names.find(s);
    if (it != names.end()) {
        *t = it->second;
        return true;
    }
    static const char* unsupported[] = {
        "longlong", "long long", "long long int", "signed long long",   "signed long long int",
        "int64",    "int64_t",   "ulonglong",     "unsigned long long", "unsigned long long int",
        "uint64",   "uint64_t",  "block"};
    for (const char* u : unsupported)
        if (s == u) *known_unsupported = true;
    return false;
}

const char* nrrd_type_name(ScalarType t) {
    switch (t) {
        case ScalarType::Int8:
            return "signed char";
        case ScalarType::UInt8:
            return "unsigned char";
        case ScalarType::Int16:
            return "short";
        case ScalarType::UInt16:
            return "unsigned short";
        case ScalarType::Int32:
            return "int";
        case ScalarType::UInt32:
            return "unsigned int";
        case ScalarType::Float32:
            return "float";
        case ScalarType::Float64:
            return "double";
    }
    return "?";
}

std::vector<std::string> split_ws(const std::string& s) {
    std::istringstream ss(s);
    std::vector<std::string> out;
    std::string w;
    while (ss >> w) out.push_back(w);
    return out;
}

bool parse_int(const std::string& s, int64_t* v) {
    if (s.empty()) return false;
    char* end = nullptr;
    errno = 0;
    long long x = std::strtoll(s.c_str(), &end, 10);
    if (errno || *end) return false;
    *v = x;
    return true;
}

bool parse_num(const std::string& s, double* v) {
    if (s.empty()) return false;
    char* end = nullptr;
    *v = strtod_c(s.c_str(), &end);
    return *end == 0;
}

// "(1,0,0) (0,1,0) none" -> one optional vector per entry.
std::vector<std::optional<std::vector<double>>> parse_vectors(const NrrdHeader& H, const Field* f) {
    std::vector<std::optional<std::vector<double>>> out;
    const std::string& s = f->value;
    size_t i = 0;
    while (i < s.size()) {
        if (std::isspace(static_cast<unsigned char>(s[i]))) {
            ++i;
            continue;
        }
        if (s.compare(i, 4, "none") == 0) {
            out.emplace_back(std::nullopt);
            i += 4;
            continue;
        }
        if (s[i] != '(') H.error(f, "cannot parse vector list \"" + s + "\"");
        size_t close = s.find(')', i);
        if (close == std::string::npos) H.error(f, "missing ')' in \"" + s + "\"");
        std::vector<double> v;
        std::string inner = s.substr(i + 1, close - i - 1);
        std::stringstream ss(inner);
        std::string item;
        while (std::getline(ss, item, ',')) {
            double x;
            if (!parse_num(trim(item), &x) || !std::isfinite(x))
                H.error(f, "bad number \"" + trim(item) + "\" in \"" + s + "\"");
            v.push_back(x);
        }
        out.emplace_back(v);
        i = close + 1;
    }
    return out;
}

bool is_spatial_kind(const std::string& k) {
    return k == "domain" || k == "space" || k == "???" || k == "none" || k.empty();
}

struct SegmentFields {
    LabelInfo info;
    std::string id;
    int64_t label_value = -1;  // -1: absent (old one-segment-per-layer files)
    int64_t layer = -1;
};

std::vector<SegmentFields> parse_segments(const NrrdHeader& H) {
    std::map<int, SegmentFields> by_index;
    for (const auto& kv : H.key_values) {
        const std::string& k = kv.first;
        if (k.compare(0, 7, "Segment") != 0) continue;
        size_t p = 7;
        int idx = 0;
        size_t digits = 0;
        while (p < k.size() && std::isdigit(static_cast<unsigned char>(k[p])) && digits < 7) {
            idx = idx * 10 + (k[p++] - '0');
            ++digits;
        }
        if (digits == 0 || p >= k.size() || k[p] != '_') continue;
        std::string what = k.substr(p + 1);
        SegmentFields& s = by_index[idx];
        const std::string& v = kv.second;
        if (what == "ID") {
            s.id = v;
        } else if (what == "Name") {
            s.info.name = v;
        } else if (what == "Color") {
            std::istringstream ss(v);
            double r, g, b;
            if (ss >> r >> g >> b)
                s.info.color = {std::clamp(r, 0.0, 1.0), std::clamp(g, 0.0, 1.0),
                                std::clamp(b, 0.0, 1.0)};
        } else if (what == "Tags") {
            // Slicer's terminology: "...|TerminologyEntry:CONTEXT~CATEGORY~TYPE~...|" with
            // each code as SCHEME^VALUE^MEANING; the segmented property type is the third.
            size_t p0 = v.find("TerminologyEntry:");
            if (p0 != std::string::npos) {
                std::string e = v.substr(p0 + 17, v.find('|', p0) - (p0 + 17));
                std::vector<std::string> parts;
                for (size_t a = 0;;) {
                    size_t b = e.find('~', a);
                    parts.push_back(e.substr(a, b == std::string::npos ? b : b - a));
                    if (b == std::string::npos) break;
                    a = b + 1;
                }
                if (parts.size() > 2) {
                    const std::string& t = parts[2];
                    size_t c1 = t.find('^'), c2 = c1 == std::string::npos ? c1 : t.find('^', c1 + 1);
                    if (c2 != std::string::npos && c2 > c1 + 1) {
                        s.info.code = t.substr(0, c1) + ":" + t.substr(c1 + 1, c2 - c1 - 1);
                        s.info.code_meaning = t.substr(c2 + 1);
                    }
                }
            }
        } else if (what == "LabelValue") {
            int64_t x;
            if (!parse_int(trim(v), &x))
                fail(H.path + ": bad " + k + " \"" + v + "\" (expected an integer)");
            s.label_value = x;
        } else if (what == "Layer") {
            int64_t x;
            if (!parse_int(trim(v), &x) || x < 0)
                fail(H.path + ": bad " + k + " \"" + v + "\" (expected a layer index)");
            s.layer = x;
        }
    }
    std::vector<SegmentFields> out;
    for (auto& [idx, s] : by_index) {
        if (s.info.name.empty())
            s.info.name = s.id.empty() ? "Segment_" + std::to_string(idx) : s.id;
        out.push_back(s);
    }
    return out;
}

// Merges the layers of a Slicer segmentation into one label grid. `layers` is the number of
// values per voxel (interleaved, fastest axis). Each segment gets its LabelValue unless an
// earlier segment already uses it (layers reuse values), then the next free one.
template <typename T>
void merge_layers(const std::vector<uint8_t>& src, size_t voxels, int layers,
                  std::vector<SegmentFields>& segs, Grid& out, std::vector<std::string>& notes) {
    std::vector<int64_t> assigned(segs.size());
    std::vector<int64_t> used;
    int64_t max_used = 0;
    for (const auto& s : segs) max_used = std::max(max_used, s.label_value);
    bool remapped = false;
    for (size_t i = 0; i < segs.size(); ++i) {
        int64_t want = segs[i].label_value;
        if (want <= 0 || std::find(used.begin(), used.end(), want) != used.end()) {
            want = ++max_used;
            remapped = true;
        }
        used.push_back(want);
        assigned[i] = want;
    }
    int64_t top = std::max<int64_t>(1, max_used);
    out.type =
        top <= 255 ? ScalarType::UInt8 : (top <= 65535 ? ScalarType::UInt16 : ScalarType::Int32);
    out.allocate();

    // Per layer: stored value -> merged label.
    std::vector<std::unordered_map<int64_t, int64_t>> maps(static_cast<size_t>(layers));
    for (size_t i = 0; i < segs.size(); ++i) {
        int64_t layer = segs[i].layer;
        if (layer >= layers) continue;
        int64_t stored = segs[i].label_value > 0 ? segs[i].label_value : 1;
        maps[static_cast<size_t>(layer)][stored] = assigned[i];
    }
    const T* in = reinterpret_cast<const T*>(src.data());
    size_t overlaps = 0, unnamed = 0;
    for (size_t v = 0; v < voxels; ++v) {
        int64_t label = 0;
        for (int L = 0; L < layers; ++L) {
            int64_t x = static_cast<int64_t>(in[v * static_cast<size_t>(layers) + L]);
            if (x == 0) continue;
            auto it = maps[static_cast<size_t>(L)].find(x);
            int64_t m = it != maps[static_cast<size_t>(L)].end() ? it->second : x;
            if (it == maps[static_cast<size_t>(L)].end()) ++unnamed;
            if (label != 0) ++overlaps;
            label = m;  // later layers win
        }
        out.set_stored(v, static_cast<double>(label));
    }
    for (size_t i = 0; i < segs.size(); ++i) segs[i].info.value = static_cast<int>(assigned[i]);
    notes.push_back("segmentation with " + std::to_string(layers) +
                    " layers merged into one label map; " + std::to_string(overlaps) +
                    " voxels overlapped (the later layer won)");
    if (remapped) notes.push_back("segment label values changed to keep them unique across layers");
    if (unnamed)
        notes.push_back(std::to_string(unnamed) +
                        " voxels carry values not named by any segment (kept as they are)");
}

// One detached data file or the attached data: everything after the header.
struct DataSource {
    std::string path;
    uint64_t offset = 0;
};

std::shared_ptr<std::vector<uint8_t>> read_source(const NrrdHeader& H, const DataSource& src,
                                                  const std::string& encoding, ScalarType type,
                                                  size_t bytes, int64_t line_skip,
                                                  int64_t byte_skip, const ProgressFn& progress) {
    std::error_code ec;
    if (!fs::exists(src.path, ec)) fail("data file \"" + src.path + "\" not found");
    DataReader r(src.path, src.offset);
    if (line_skip > 0 && !r.skip_lines(line_skip))
        fail(src.path + ": truncated voxel data: expected " + std::to_string(bytes) +
             " bytes, found 0 (file ends within the " + std::to_string(line_skip) +
             " skipped lines)");
    if (encoding == "raw") {
        if (byte_skip == -1) {
            // -1: the data are the last bytes of the file.
            if (r.file_size() < bytes)
                fail(src.path + ": truncated voxel data: expected " + std::to_string(bytes) +
                     " bytes, found " + std::to_string(r.file_size()));
            DataReader tail(src.path, r.file_size() - bytes);
            return read_block(tail, bytes, src.path, progress);
        }
        r.skip(static_cast<uint64_t>(byte_skip));
        return read_block(r, bytes, src.path, progress);
    }
    if (encoding == "gzip") {
        r.start_inflate();
        if (byte_skip > 0 &&
            r.skip(static_cast<uint64_t>(byte_skip)) < static_cast<uint64_t>(byte_skip))
            fail(src.path + ": truncated voxel data: expected " + std::to_string(bytes) +
                 " bytes, found 0");
        return read_block(r, bytes, src.path, progress);
    }
    size_t elem = scalar_size(type);
    size_t count = bytes / elem;
    if (encoding == "text") {
        // Text needs at most ~25 characters per value; bound the read accordingly.
        auto text = read_rest(r, std::max<size_t>(count * 64, 1 << 20), src.path);
        return parse_text_values(text, type, count, src.path);
    }
    // hex: two digits per byte, white space anywhere.
    auto text = read_rest(r, std::max<size_t>(bytes * 8, 1 << 20), src.path);
    auto buf = std::make_shared<std::vector<uint8_t>>(bytes);
    size_t n = 0;
    int half = -1;
    for (uint8_t ch : text) {
        if (n >= bytes) break;
        if (std::isspace(ch)) continue;
        int v =
            std::isdigit(ch) ? ch - '0' : (std::isxdigit(ch) ? std::tolower(ch) - 'a' + 10 : -1);
        if (v < 0) fail(src.path + ": hex data: invalid character");
        if (half < 0) {
            half = v;
        } else {
            (*buf)[n++] = static_cast<uint8_t>(half * 16 + v);
            half = -1;
        }
    }
    if (n < bytes)
        fail(src.path + ": truncated voxel data: expected " + std::to_string(bytes) +
             " bytes, found " + std::to_string(n));
    return buf;
}

}  // namespace

LoadedImage load_nrrd(const std::string& path, const LoadOptions& options) {
    NrrdHeader H = read_header(path);
    LoadedImage out;
    auto need = [&](const char* name) -> const Field& {
        const Field* f = H.get(name);
        if (!f) fail(path + ": NRRD header lacks the required field \"" + name + "\"");
        return *f;
    };

    // Type and dimension.
    const Field& ftype = need("type");
    ScalarType type;
    bool known_unsupported;
    if (!parse_type(ftype.value, &type, &known_unsupported))
        H.error(&ftype, std::string(known_unsupported ? "unsupported" : "unknown") +
                            " NRRD type \"" + ftype.value + "\"");
    const Field& fdim = need("dimension");
    int64_t D;
    if (!parse_int(fdim.value, &D) || D < 1 || D > 16)
        H.error(&fdim, "invalid dimension \"" + fdim.value + "\"");
    const Field& fsizes = need("sizes");
    std::vector<std::string> size_words = split_ws(fsizes.value);
    if (static_cast<int64_t>(size_words.size()) != D)
        H.error(&fsizes, "sizes has " + std::to_string(size_words.size()) +
                             " entries for dimension " + std::to_string(D));
    std::vector<int64_t> sizes;
    for (const auto& w : size_words) {
        int64_t s;
        if (!parse_int(w, &s) || s <= 0) H.error(&fsizes, "invalid size \"" + w + "\"");
        sizes.push_back(s);
    }
    size_t total_bytes = checked_block_bytes(path, sizes, scalar_size(type));

    // Encoding and byte order.
    std::string encoding;
    {
        const Field* f = &need("encoding");
        std::string e = lowercase(f->value);
        if (e == "raw")
            encoding = "raw";
        else if (e == "gzip" || e == "gz")
            encoding = "gzip";
        else if (e == "text" || e == "txt" || e == "ascii")
            encoding = "text";
        else if (e == "hex")
            encoding = "hex";
        else if (e == "bzip2" || e == "bz2")
            H.error(f, "bzip2-encoded NRRD is not supported (recompress with gzip)");
        else
            H.error(f, "unknown NRRD encoding \"" + f->value + "\"");
    }
    bool file_little = host_is_little_endian();
    if (const Field* f = H.get("endian")) {
        std::string e = lowercase(f->value);
        if (e == "little")
            file_little = true;
        else if (e == "big")
            file_little = false;
        else
            H.error(f, "unknown endian \"" + f->value + "\"");
    } else if (scalar_size(type) > 1 && encoding != "text") {
        out.notes.push_back("no endian field: assumed the byte order of this machine");
    }
    int64_t line_skip = 0, byte_skip = 0;
    if (const Field* f = H.get("lineskip"))
        if (!parse_int(f->value, &line_skip) || line_skip < 0)
            H.error(f, "invalid line skip \"" + f->value + "\"");
    if (const Field* f = H.get("byteskip")) {
        if (!parse_int(f->value, &byte_skip) || byte_skip < -1)
            H.error(f, "invalid byte skip \"" + f->value + "\"");
        if (byte_skip == -1 && encoding != "raw")
            H.error(f, "byte skip -1 is only allowed with raw encoding");
    }

    // Space.
    int space_dim = 0;
    Vec3 flip{1, 1, 1};  // file space -> LPS
    if (const Field* f = H.get("space")) {
        std::string s = lowercase(f->value);
        if (s == "left-posterior-superior" || s == "lps") {
            space_dim = 3;
        } else if (s == "right-anterior-superior" || s == "ras") {
            space_dim = 3;
            flip = {-1, -1, 1};
        } else if (s == "left-anterior-superior" || s == "las") {
            space_dim = 3;
            flip = {1, -1, 1};
        } else if (s == "scanner-xyz" || s == "3d-right-handed" || s == "3d-left-handed") {
            space_dim = 3;
            out.notes.push_back("NRRD space \"" + f->value + "\" treated as LPS");
        } else {
            H.error(f, "unsupported NRRD space \"" + f->value + "\"");
        }
        if (H.get("spacedimension")) H.error(f, "both \"space\" and \"space dimension\" given");
    } else if (const Field* f = H.get("spacedimension")) {
        int64_t sd;
        if (!parse_int(f->value, &sd) || sd < 2 || sd > 3)
            H.error(f, "unsupported space dimension \"" + f->value + "\"");
        space_dim = static_cast<int>(sd);
        out.notes.push_back("NRRD space of dimension " + f->value +
                            " without a name: treated as LPS");
    }

    std::vector<std::string> kinds;
    if (const Field* f = H.get("kinds")) {
        kinds = split_ws(f->value);
        for (auto& k : kinds) k = lowercase(k);
        if (static_cast<int64_t>(kinds.size()) != D)
            H.error(f, "kinds has " + std::to_string(kinds.size()) + " entries for dimension " +
                           std::to_string(D));
    }
    std::vector<std::optional<std::vector<double>>> dirs;
    const Field* fdirs = H.get("spacedirections");
    if (fdirs) {
        if (space_dim == 0) H.error(fdirs, "space directions without a space");
        dirs = parse_vectors(H, fdirs);
        if (static_cast<int64_t>(dirs.size()) != D)
            H.error(fdirs, "space directions has " + std::to_string(dirs.size()) +
                               " entries for dimension " + std::to_string(D));
        for (const auto& d : dirs)
            if (d && static_cast<int>(d->size()) != space_dim)
                H.error(fdirs, "space direction vectors must have " + std::to_string(space_dim) +
                                   " components");
    }

    // Which axes are spatial: the space directions say it; else the kinds; else the first
    // three.
    std::vector<bool> spatial(static_cast<size_t>(D));
    for (int64_t a = 0; a < D; ++a) {
        if (fdirs)
            spatial[a] = dirs[a].has_value();
        else if (!kinds.empty())
            spatial[a] = is_spatial_kind(kinds[a]);
        else
            spatial[a] = a < 3;
    }
    std::vector<int> sp_axes, other_axes;
    for (int a = 0; a < D; ++a) (spatial[a] ? sp_axes : other_axes).push_back(a);
    if (sp_axes.size() < 2 || sp_axes.size() > 3)
        fail(path + ": NRRD with " + std::to_string(sp_axes.size()) +
             " spatial axes; only 2D and 3D images are supported");
    if (other_axes.size() > 1)
        fail(path + ": NRRD with " + std::to_string(other_axes.size()) +
             " non-spatial axes is not supported");
    int components = 1;   // interleaved values per voxel (axis 0 non-spatial)
    int64_t volumes = 1;  // outermost non-spatial axis
    if (!other_axes.empty()) {
        int a = other_axes[0];
        if (a == 0 && sizes[0] > 65536)
            fail(path + ": NRRD with " + std::to_string(sizes[0]) + " values per voxel");
        else if (a == 0)
            components = static_cast<int>(sizes[0]);
        else if (a == D - 1)
            volumes = sizes[a];
        else
            fail(path + ": NRRD with a non-spatial axis in the middle is not supported");
    }
    std::vector<SegmentFields> segs = parse_segments(H);
    if (components > 1 && segs.empty())
        fail(path + ": NRRD with " + std::to_string(components) +
             " values per voxel (axis 0 kind \"" + (kinds.empty() ? "" : kinds[0]) +
             "\") is not supported; only scalar images");
    if (!segs.empty() && !scalar_is_integer(type))
        H.error(&ftype, "segmentation with non-integer type \"" + ftype.value + "\"");

    // Geometry.
    bool two_d = sp_axes.size() == 2;
    Vec3 axes[3] = {{1, 0, 0}, {0, 1, 0}, {0, 0, 1}};
    Vec3 origin{0, 0, 0};
    if (fdirs) {
        for (size_t i = 0; i < sp_axes.size(); ++i) {
            const auto& v = *dirs[sp_axes[i]];
            Vec3 x{v[0], v[1], space_dim == 3 ? v[2] : 0.0};
            axes[i] = {x.x * flip.x, x.y * flip.y, x.z * flip.z};
        }
        if (const Field* f = H.get("spaceorigin")) {
            auto o = parse_vectors(H, f);
            if (o.size() != 1 || !o[0] || static_cast<int>(o[0]->size()) != space_dim)
                H.error(f, "invalid space origin \"" + f->value + "\"");
            const auto& v = *o[0];
            origin = {v[0] * flip.x, v[1] * flip.y, space_dim == 3 ? v[2] * flip.z : 0.0};
        }
    } else {
        std::vector<double> spacing(static_cast<size_t>(D), 1.0);
        if (const Field* f = H.get("spacings")) {
            auto w = split_ws(f->value);
            if (static_cast<int64_t>(w.size()) != D)
                H.error(f, "spacings has " + std::to_string(w.size()) + " entries");
            for (int64_t a = 0; a < D; ++a) {
                double s;
                if (!parse_num(w[a], &s)) s = std::nan("");  // "nan" for non-spatial axes
                spacing[a] = std::isfinite(s) && s != 0 ? std::fabs(s) : 1.0;
            }
            out.notes.push_back(
                "no space information: spacings used, identity direction, "
                "origin 0 (LPS assumed)");
        } else {
            out.notes.push_back("no space information: unit spacing, origin 0 (LPS assumed)");
        }
        for (size_t i = 0; i < sp_axes.size(); ++i) {
            Vec3 e{0, 0, 0};
            e[static_cast<int>(i)] = spacing[sp_axes[i]];
            axes[i] = e;
        }
    }
    if (const Field* f = H.get("spaceunits")) {
        for (const auto& u : split_ws(f->value))
            if (u != "\"mm\"" && u != "mm" && u != "none" && u != "\"none\"")
                out.notes.push_back("NRRD space units " + f->value + " (treated as millimetres)");
    }

    // Data files.
    std::vector<DataSource> sources;
    std::string dir = parent_dir(path);
    if (const Field* f = H.get("datafile")) {
        std::vector<std::string> w = split_ws(f->value);
        if (!w.empty() && w[0] == "LIST") {
            for (const auto& n : H.list_files)
                if (!n.empty()) sources.push_back({join_path(dir, n), 0});
            if (sources.empty()) H.error(f, "data file LIST names no files");
        } else if (w.size() >= 4 && w[0].find('%') != std::string::npos) {
            int64_t mn, mx, st;
            if (!parse_int(w[1], &mn) || !parse_int(w[2], &mx) || !parse_int(w[3], &st))
                H.error(f, "bad data file pattern \"" + f->value + "\"");
            for (const auto& n : expand_index_pattern(w[0], mn, mx, st, path))
                sources.push_back({join_path(dir, n), 0});
        } else {
            sources.push_back({join_path(dir, f->value), 0});
        }
    } else {
        if (!H.has_data_offset)
            fail(path + ": NRRD header ends without a blank line and names no data file");
        sources.push_back({path, H.data_offset});
    }

    // We need only the first volume; files each hold an equal share of the whole.
    size_t per_volume = total_bytes / static_cast<size_t>(volumes);
    if (total_bytes % sources.size() != 0)
        fail(path + ": " + std::to_string(sources.size()) +
             " data files cannot share the data evenly");
    size_t per_file = total_bytes / sources.size();
    auto data = std::make_shared<std::vector<uint8_t>>();
    for (size_t i = 0; i < sources.size() && data->size() < per_volume; ++i) {
        size_t want = std::min(per_file, per_volume - data->size());
        ProgressFn pf;
        if (options.progress) {
            size_t base = data->size();
            pf = [&options, base, want, per_volume](double x) {
                options.progress((base + x * want) / static_cast<double>(per_volume));
            };
        }
        // Reading `want` from a file that holds `per_file` is fine for raw and gzip; text
        // and hex parse only what they need.
        std::shared_ptr<std::vector<uint8_t>> part;
        try {
            part = read_source(H, sources[i], encoding, type, want, line_skip, byte_skip, pf);
        } catch (const Error& e) {
            // Problems in a detached file also name the header that points to it.
            if (sources[i].path == path) throw;
            fail(path + ": " + e.what());
        }
        if (data->empty())
            data = part;
        else
            data->insert(data->end(), part->begin(), part->end());
    }
    if (volumes > 1)
        out.notes.push_back("NRRD with " + std::to_string(volumes) +
                            " volumes: loaded the first volume only");
    if (scalar_size(type) > 1 && encoding != "text" && file_little != host_is_little_endian())
        swap_bytes(data->data(), data->size() / scalar_size(type), scalar_size(type));

    Grid& g = out.grid;
    for (size_t i = 0; i < 3; ++i)
        g.dims[i] = i < sp_axes.size() ? static_cast<int>(sizes[sp_axes[i]]) : 1;
    for (size_t i = 0; i < sp_axes.size(); ++i)
        if (sizes[sp_axes[i]] > std::numeric_limits<int>::max())
            fail(path + ": image dimension too large");
    g.index_to_world = matrix_from_axes(axes, origin, two_d);
    g.type = type;

    if (!segs.empty()) {
        for (size_t i = 0; i < segs.size(); ++i) {
            if (segs[i].layer < 0) segs[i].layer = components > 1 ? static_cast<int64_t>(i) : 0;
            if (segs[i].layer >= components)
                fail(path + ": segment \"" + segs[i].info.name + "\" is in layer " +
                     std::to_string(segs[i].layer) + " but the file has " +
                     std::to_string(components));
        }
        bool need_merge = components > 1;
        for (const auto& s : segs)
            if (s.label_value < 0) need_merge = true;  // old format: values are 1 per layer
        if (!need_merge) {
            g.data = data;
            for (auto& s : segs) s.info.value = static_cast<int>(s.label_value);
        } else {
            size_t voxels = g.voxel_count();
            std::vector<uint8_t>& src = *data;
            switch (scalar_size(type)) {
                case 1:
                    type == ScalarType::Int8
                        ? merge_layers<int8_t>(src, voxels, components, segs, g, out.notes)
                        : merge_layers<uint8_t>(src, voxels, components, segs, g, out.notes);
                    break;
                case 2:
                    type == ScalarType::Int16
                        ? merge_layers<int16_t>(src, voxels, components, segs, g, out.notes)
                        : merge_layers<uint16_t>(src, voxels, components, segs, g, out.notes);
                    break;
                default:
                    type == ScalarType::Int32
                        ? merge_layers<int32_t>(src, voxels, components, segs, g, out.notes)
                        : merge_layers<uint32_t>(src, voxels, components, segs, g, out.notes);
                    break;
            }
        }
        for (const auto& s : segs) out.segments.push_back(s.info);
    } else {
        g.data = data;
    }

    // mvr writes its rescale as key/value pairs; NRRD itself has no such field.
    std::string slope = H.key_value("mvr_rescale_slope"),
                inter = H.key_value("mvr_rescale_intercept");
    double x;
    if (parse_num(slope, &x) && std::isfinite(x) && x != 0) g.rescale_slope = x;
    if (parse_num(inter, &x) && std::isfinite(x)) g.rescale_intercept = x;
    return out;
}

namespace {

std::string vec_text(Vec3 v) {
    return "(" + format_double(v.x) + "," + format_double(v.y) + "," + format_double(v.z) + ")";
}

// Bounding box (i0 i1 j0 j1 k0 k1) of each label value, for Slicer's Segment<N>_Extent.
std::map<int64_t, std::array<int, 6>> label_extents(const Grid& g) {
    std::map<int64_t, std::array<int, 6>> ext;
    size_t v = 0;
    for (int k = 0; k < g.dims[2]; ++k)
        for (int j = 0; j < g.dims[1]; ++j)
            for (int i = 0; i < g.dims[0]; ++i, ++v) {
                int64_t x = static_cast<int64_t>(g.stored(v));
                if (x == 0) continue;
                auto it = ext.find(x);
                if (it == ext.end()) {
                    ext[x] = {i, i, j, j, k, k};
                } else {
                    auto& e = it->second;
                    const int ijk[3] = {i, j, k};
                    for (int a = 0; a < 3; ++a) {
                        e[2 * a] = std::min(e[2 * a], ijk[a]);
                        e[2 * a + 1] = std::max(e[2 * a + 1], ijk[a]);
                    }
                }
            }
    return ext;
}

}  // namespace

void save_nrrd(const Grid& g, const std::string& path, const SaveOptions& options, bool overwrite) {
    std::string lower = lowercase(path);
    bool detached = lower.size() >= 5 && lower.compare(lower.size() - 5, 5, ".nhdr") == 0;
    if (!options.segments.empty() && !scalar_is_integer(g.type))
        fail(path + ": a segmentation needs integer labels, not " +
             std::string(scalar_name(g.type)));

    std::ostringstream h;
    h << "NRRD0004\n";
    h << "# Complete NRRD file format specification at:\n";
    h << "# http://teem.sourceforge.net/nrrd/format.html\n";
    h << "type: " << nrrd_type_name(g.type) << "\n";
    h << "dimension: 3\n";
    h << "space: left-posterior-superior\n";
    h << "sizes: " << g.dims[0] << " " << g.dims[1] << " " << g.dims[2] << "\n";
    h << "space directions:";
    for (int c = 0; c < 3; ++c)
        h << " "
          << vec_text({g.index_to_world(0, c), g.index_to_world(1, c), g.index_to_world(2, c)});
    h << "\n";
    h << "kinds: domain domain domain\n";
    h << "endian: " << (host_is_little_endian() ? "little" : "big") << "\n";
    h << "encoding: " << (options.compress ? "gzip" : "raw") << "\n";
    h << "space origin: " << vec_text(g.origin()) << "\n";
    std::string data_name;
    if (detached) {
        std::string stem = fs::path(path).filename().string();
        stem = stem.substr(0, stem.size() - 5);
        data_name = stem + (options.compress ? ".raw.gz" : ".raw");
        h << "data file: " << data_name << "\n";
    }
    if (g.rescale_slope != 1.0 || g.rescale_intercept != 0.0) {
        h << "mvr_rescale_slope:=" << format_double(g.rescale_slope) << "\n";
        h << "mvr_rescale_intercept:=" << format_double(g.rescale_intercept) << "\n";
    }
    if (!options.segments.empty()) {
        // The fields 3D Slicer reads a segmentation from: one layer, each segment's voxels
        // hold its LabelValue.
        auto ext = label_extents(g);
        h << "Segmentation_MasterRepresentation:=Binary labelmap\n";
        h << "Segmentation_ContainedRepresentationNames:=Binary labelmap|\n";
        h << "Segmentation_ReferenceImageExtentOffset:=0 0 0\n";
        int n = 0;
        for (const auto& s : options.segments) {
            std::string p = "Segment" + std::to_string(n++) + "_";
            auto it = ext.find(s.value);
            std::array<int, 6> e =
                it != ext.end() ? it->second : std::array<int, 6>{0, -1, 0, -1, 0, -1};
            h << p << "Color:=" << format_double(s.color[0]) << " " << format_double(s.color[1])
              << " " << format_double(s.color[2]) << "\n";
            h << p << "ColorAutoGenerated:=0\n";
            h << p << "Extent:=" << e[0] << " " << e[1] << " " << e[2] << " " << e[3] << " " << e[4]
              << " " << e[5] << "\n";
            h << p << "ID:=Segment_" << s.value << "\n";
            h << p << "LabelValue:=" << s.value << "\n";
            h << p << "Layer:=0\n";
            h << p << "Name:=" << escape(s.name) << "\n";
            h << p << "NameAutoGenerated:=0\n";
            if (s.code.size() > 4 && s.code.compare(0, 4, "SCT:") == 0) {
                // The property type as Slicer writes it (category "Tissue", a general code).
                h << p << "Tags:=TerminologyEntry:Segmentation category and type - DICOM master "
                          "list~SCT^85756007^Tissue~SCT^"
                  << s.code.substr(4) << "^" << escape(s.code_meaning.empty() ? s.name : s.code_meaning)
                  << "~^^~Anatomic codes - DICOM master list~^^~^^|\n";
            } else {
                h << p << "Tags:=|\n";
            }
        }
    }

    if (detached) {
        std::string data_path = join_path(parent_dir(path), data_name);
        std::error_code ec;
        if (!overwrite && fs::exists(data_path, ec))
            fail(data_path + ": file exists (not overwriting)");
        // Data first, so a header never names a data file that is not there.
        AtomicFile d(data_path);
        if (options.compress) d.begin_deflate(true);
        d.write(g.data->data(), g.bytes());
        d.commit();
        AtomicFile f(path);
        f.write(h.str());
        f.commit();
    } else {
        h << "\n";
        AtomicFile f(path);
        f.write(h.str());
        if (options.compress) f.begin_deflate(true);
        f.write(g.data->data(), g.bytes());
        f.commit();
    }
}

}  // namespace mvr::io_detail
