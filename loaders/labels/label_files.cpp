// Label description files. The format follows from the content (never from the extension):
//   ITK-SNAP      IDX R G B A VIS MSH "LABEL"        (the only one that quotes the name)
//   3D Slicer     value name r g b a                 (colour table .ctbl / .txt, 0..255)
//   FreeSurfer    value name r g b a                 (FreeSurferColorLUT.txt: the fourth
//                                                     number is transparency, 0 = opaque)
//   AAL           index name code                    (aal.nii.txt; the code is AAL's own)
//   index name    value name                         (any atlas's plain list)
//   3D Slicer CSV LabelValue,Name,Color_R,...,Type_CodingScheme,Type_CodeValue,Type_CodeMeaning
//                                                    (Slicer 5's colour table with terminology;
//                                                     the header line names the columns)
//   MRIcron/ImageJ .lut: 768 bytes, 256 reds then 256 greens then 256 blues (binary; colours
//                  for values 0..255, no names)
// The first data line decides; every later line must have the same shape, else the error
// names the file, the line and the shape expected. A FreeSurfer LUT is told from a Slicer
// table by its header comment ("FreeSurfer", "#No. Label Name") or, failing that, by every
// fourth number being 0 (which in a Slicer table would hide every label).
#include <cctype>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <iterator>
#include <set>
#include <sstream>

#include "plugin/base/numbers.h"
#include "loaders/image_io.h"
#include "loaders/labels/labels.h"
#include "plugin/base/error.h"

namespace mvr {

namespace {

bool to_double(const std::string& s, double* v) {
    if (s.empty()) return false;
    char* end = nullptr;
    *v = strtod_c(s.c_str(), &end);
    return *end == 0 && std::isfinite(*v);
}

bool to_int(const std::string& s, int* v) {
    double d;
    if (!to_double(s, &d) || d != std::floor(d) || std::fabs(d) > 2147483647.0) return false;
    *v = static_cast<int>(d);
    return true;
}

bool is_int(const std::string& s) {
    int v;
    return to_int(s, &v);
}

std::vector<std::string> words(const std::string& line) {
    std::istringstream ss(line);
    std::vector<std::string> w;
    std::string t;
    while (ss >> t) w.push_back(t);
    return w;
}

enum class Kind { Unknown, ItkSnap, ColourTable, Aal, IndexName, Csv };

// One CSV line: fields separated by commas; a field in double quotes may hold commas ("" is
// a quote).
std::vector<std::string> csv_fields(const std::string& line) {
    std::vector<std::string> out(1);
    bool quoted = false;
    for (size_t i = 0; i < line.size(); ++i) {
        char c = line[i];
        if (quoted) {
            if (c == '"' && i + 1 < line.size() && line[i + 1] == '"') out.back() += '"', ++i;
            else if (c == '"') quoted = false;
            else out.back() += c;
        } else if (c == '"') {
            quoted = true;
        } else if (c == ',') {
            out.emplace_back();
        } else {
            out.back() += c;
        }
    }
    for (auto& f : out) {
        size_t a = f.find_first_not_of(" \t"), b = f.find_last_not_of(" \t");
        f = a == std::string::npos ? "" : f.substr(a, b - a + 1);
    }
    return out;
}

struct CsvColumns {
    int value = -1, name = -1, r = -1, g = -1, b = -1, a = -1, scheme = -1, code = -1, meaning = -1;
    size_t count = 0;
};

CsvColumns csv_header(const std::string& path, int lineno, const std::vector<std::string>& h) {
    CsvColumns c;
    c.count = h.size();
    for (size_t i = 0; i < h.size(); ++i) {
        const std::string& x = h[i];
        int k = static_cast<int>(i);
        if (x == "LabelValue") c.value = k;
        else if (x == "Name") c.name = k;
        else if (x == "Color_R") c.r = k;
        else if (x == "Color_G") c.g = k;
        else if (x == "Color_B") c.b = k;
        else if (x == "Color_A") c.a = k;
        else if (x == "Type_CodingScheme") c.scheme = k;
        else if (x == "Type_CodeValue") c.code = k;
        else if (x == "Type_CodeMeaning") c.meaning = k;
    }
    if (c.value < 0 || c.name < 0)
        fail_at(path, lineno, "a CSV colour table needs the columns LabelValue and Name");
    return c;
}

LabelInfo parse_csv(const std::string& path, int lineno, const std::string& line, const CsvColumns& c) {
    std::vector<std::string> f = csv_fields(line);
    if (f.size() != c.count)
        fail_at(path, lineno,
                "expected " + std::to_string(c.count) + " comma-separated fields (as the header), found " +
                    std::to_string(f.size()));
    LabelInfo L;
    if (!to_int(f[static_cast<size_t>(c.value)], &L.value) || L.value < 0)
        fail_at(path, lineno, "bad LabelValue " + f[static_cast<size_t>(c.value)]);
    L.name = f[static_cast<size_t>(c.name)];
    const int cols[4] = {c.r, c.g, c.b, c.a};
    double rgba[4] = {1, 1, 1, 1};
    for (int i = 0; i < 4; ++i) {
        if (cols[i] < 0 || f[static_cast<size_t>(cols[i])].empty()) continue;
        int x;
        if (!to_int(f[static_cast<size_t>(cols[i])], &x) || x < 0 || x > 255)
            fail_at(path, lineno, "colour/alpha " + f[static_cast<size_t>(cols[i])] + " is not in 0..255");
        rgba[i] = x / 255.0;
    }
    L.color = {rgba[0], rgba[1], rgba[2]};
    L.opacity = rgba[3];
    if (c.scheme >= 0 && c.code >= 0 && !f[static_cast<size_t>(c.code)].empty()) {
        L.code = f[static_cast<size_t>(c.scheme)] + ":" + f[static_cast<size_t>(c.code)];
        if (c.meaning >= 0) L.code_meaning = f[static_cast<size_t>(c.meaning)];
    }
    return L;
}

LabelInfo parse_itksnap(const std::string& path, int lineno, const std::string& line) {
    size_t q1 = line.find('"');
    size_t q2 = q1 == std::string::npos ? q1 : line.rfind('"');
    if (q1 == std::string::npos || q2 == q1)
        fail_at(path, lineno, "expected IDX R G B A VIS MSH \"LABEL\" (label name in quotes)");
    std::vector<std::string> w = words(line.substr(0, q1));
    if (w.size() != 7)
        fail_at(path, lineno,
                "expected 7 numbers (IDX R G B A VIS MSH) before the label name, found " +
                    std::to_string(w.size()));
    LabelInfo L;
    int rgb[3], vis, msh;
    double a;
    if (!to_int(w[0], &L.value) || L.value < 0) fail_at(path, lineno, "bad label index " + w[0]);
    for (int c = 0; c < 3; ++c)
        if (!to_int(w[1 + c], &rgb[c]) || rgb[c] < 0 || rgb[c] > 255)
            fail_at(path, lineno, "colour component " + w[1 + c] + " is not in 0..255");
    if (!to_double(w[4], &a) || a < 0 || a > 1)
        fail_at(path, lineno, "opacity " + w[4] + " is not in 0..1");
    if (!to_int(w[5], &vis) || (vis != 0 && vis != 1))
        fail_at(path, lineno, "visibility " + w[5] + " is not 0 or 1");
    if (!to_int(w[6], &msh)) fail_at(path, lineno, "mesh flag " + w[6] + " is not a number");
    L.color = {rgb[0] / 255.0, rgb[1] / 255.0, rgb[2] / 255.0};
    L.opacity = a;
    L.visible = vis != 0;
    L.name = line.substr(q1 + 1, q2 - q1 - 1);
    return L;
}

// Slicer and FreeSurfer: the fourth number is kept raw in `opacity` until the file is read.
LabelInfo parse_colour_table(const std::string& path, int lineno, const std::vector<std::string>& w) {
    if (w.size() < 6)
        fail_at(path, lineno,
                "expected \"value name r g b a\", found " + std::to_string(w.size()) + " fields");
    LabelInfo L;
    if (!to_int(w[0], &L.value) || L.value < 0) fail_at(path, lineno, "bad label value " + w[0]);
    L.name = w[1];
    int c[4];
    for (int i = 0; i < 4; ++i)
        if (!to_int(w[2 + i], &c[i]) || c[i] < 0 || c[i] > 255)
            fail_at(path, lineno, "colour/alpha " + w[2 + i] + " is not in 0..255");
    L.color = {c[0] / 255.0, c[1] / 255.0, c[2] / 255.0};
    L.opacity = c[3];
    L.visible = true;
    return L;
}

LabelInfo parse_index_name(const std::string& path, int lineno, const std::vector<std::string>& w,
                           Kind kind) {
    const size_t want = kind == Kind::Aal ? 3 : 2;
    const char* shape = kind == Kind::Aal ? "\"index name code\" (AAL)" : "\"index name\"";
    if (w.size() != want)
        fail_at(path, lineno,
                std::string("expected ") + shape + ", found " + std::to_string(w.size()) +
                    " fields");
    LabelInfo L;
    if (!to_int(w[0], &L.value) || L.value < 0) fail_at(path, lineno, "bad label index " + w[0]);
    L.name = w[1];
    if (kind == Kind::Aal) {
        if (!is_int(w[2])) fail_at(path, lineno, "AAL code " + w[2] + " is not an integer");
        L.code = "AAL:" + w[2];
    }
    return L;
}

struct Parsed {
    std::vector<LabelInfo> labels;
    std::string format;
};

// A 768-byte file that is not text: a binary colour LUT.
bool read_binary_lut(const std::string& path, Parsed* p) {
    std::ifstream in(path, std::ios::binary);
    std::string bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (bytes.size() != 768) return false;
    bool text = true;
    for (unsigned char c : bytes) text = text && (c >= 0x20 || c == '\t' || c == '\n' || c == '\r');
    if (text) return false;
    for (int v = 0; v < 256; ++v) {
        LabelInfo L;
        L.value = v;
        L.color = {static_cast<unsigned char>(bytes[static_cast<size_t>(v)]) / 255.0,
                   static_cast<unsigned char>(bytes[static_cast<size_t>(256 + v)]) / 255.0,
                   static_cast<unsigned char>(bytes[static_cast<size_t>(512 + v)]) / 255.0};
        p->labels.push_back(L);
    }
    p->format = "MRIcron/ImageJ binary LUT (colours, no names)";
    return true;
}

Parsed parse(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path + ": cannot open label description file");
    {
        Parsed lut;
        if (read_binary_lut(path, &lut)) return lut;
    }
    Kind kind = Kind::Unknown;
    CsvColumns csv;
    bool freesurfer_header = false;
    Parsed p;
    std::set<int> seen;
    std::string line;
    int lineno = 0;
    while (std::getline(in, line)) {
        ++lineno;
        if (!line.empty() && line.back() == '\r') line.pop_back();
        if (lineno == 1 && line.size() >= 3 && static_cast<unsigned char>(line[0]) == 0xEF &&
            static_cast<unsigned char>(line[1]) == 0xBB &&
            static_cast<unsigned char>(line[2]) == 0xBF)
            line.erase(0, 3);  // UTF-8 byte order mark
        for (unsigned char ch : line)
            if (ch < 0x20 && ch != '\t')
                fail_at(path, lineno, "binary data in a label description file");
        size_t first = line.find_first_not_of(" \t");
        if (first == std::string::npos) continue;
        if (line[first] == '#') {
            if (line.find("FreeSurfer") != std::string::npos ||
                line.find("No. Label Name") != std::string::npos)
                freesurfer_header = true;
            continue;
        }
        std::vector<std::string> w = words(line);
        if (kind == Kind::Unknown && line.compare(first, 11, "LabelValue,") == 0) {
            kind = Kind::Csv;
            csv = csv_header(path, lineno, csv_fields(line));
            continue;
        }
        if (kind == Kind::Unknown) {
            if (line.find('"') != std::string::npos)
                kind = Kind::ItkSnap;
            else if (w.size() >= 6)
                kind = Kind::ColourTable;
            else if (w.size() == 3 && is_int(w[0]) && is_int(w[2]))
                kind = Kind::Aal;
            else if (w.size() == 2 && is_int(w[0]))
                kind = Kind::IndexName;
            else
                fail_at(path, lineno,
                        "not a label description line: expected ITK-SNAP's IDX R G B A VIS MSH "
                        "\"LABEL\", a colour table's \"value name r g b a\" (3D Slicer, "
                        "FreeSurfer), \"index name code\" (AAL) or \"index name\"; found " +
                            std::to_string(w.size()) + " fields");
        }
        LabelInfo L;
        switch (kind) {
            case Kind::ItkSnap: L = parse_itksnap(path, lineno, line); break;
            case Kind::ColourTable: L = parse_colour_table(path, lineno, w); break;
            case Kind::Csv: L = parse_csv(path, lineno, line, csv); break;
            default: L = parse_index_name(path, lineno, w, kind); break;
        }
        if (!seen.insert(L.value).second)
            fail_at(path, lineno, "label value " + std::to_string(L.value) + " listed twice");
        p.labels.push_back(L);
    }
    if (p.labels.empty()) fail(path + ": no label descriptions in the file");
    switch (kind) {
        case Kind::ItkSnap: p.format = "ITK-SNAP label description"; break;
        case Kind::Aal: p.format = "index name code (AAL)"; break;
        case Kind::IndexName: p.format = "index name"; break;
        case Kind::Csv: p.format = "3D Slicer CSV colour table"; break;
        default: {
            bool all_zero = p.labels.size() > 1;
            for (const auto& L : p.labels) all_zero = all_zero && L.opacity == 0;
            bool fs = freesurfer_header || all_zero;
            p.format = fs ? "FreeSurfer colour LUT" : "3D Slicer colour table";
            for (auto& L : p.labels) L.opacity = fs ? 1.0 - L.opacity / 255.0 : L.opacity / 255.0;
        }
    }
    return p;
}

}  // namespace

std::vector<LabelInfo> load_label_descriptions(const std::string& path) {
    if (is_builtin_label_names(path)) return builtin_label_names(path);
    return parse(path).labels;
}

std::string label_description_format(const std::string& path) {
    if (is_builtin_label_names(path)) return "TotalSegmentator class list (built in)";
    return parse(path).format;
}

std::string itksnap_label_text(const std::vector<LabelInfo>& labels) {
    std::string text = "# ITK-SNAP Label Description File, written by mvr\n"
                       "# IDX   -R-  -G-  -B-  -A--  VIS MSH  LABEL\n"
                       "    0     0    0    0     0  0  0    \"Clear Label\"\n";
    for (const auto& l : labels) {
        if (l.value == 0) continue;  // the Clear Label above
        // ITK-SNAP reads the name up to the last quote: quotes inside it are kept as they are.
        char line[512];
        std::snprintf(line, sizeof line, "%5d %5d %4d %4d %5.2f  %d  1    \"%s\"\n", l.value,
                      static_cast<int>(std::lround(l.color[0] * 255)),
                      static_cast<int>(std::lround(l.color[1] * 255)),
                      static_cast<int>(std::lround(l.color[2] * 255)), l.opacity,
                      l.visible ? 1 : 0, l.name.c_str());
        text += line;
    }
    return text;
}

}  // namespace mvr
