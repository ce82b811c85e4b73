// Label description files: ITK-SNAP's "IDX R G B A VIS MSH "LABEL"" and 3D Slicer's colour
// tables "value name r g b a". Which one a file is follows from its first data line: only
// ITK-SNAP quotes the name.
#include <cctype>
#include <cmath>
#include <fstream>
#include <set>
#include <sstream>

#include "plugin/base/numbers.h"
#include "loaders/image_io.h"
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

LabelInfo parse_itksnap(const std::string& path, int lineno, const std::string& line) {
    size_t q1 = line.find('"');
    size_t q2 = q1 == std::string::npos ? q1 : line.rfind('"');
    if (q1 == std::string::npos || q2 == q1)
        fail_at(path, lineno, "expected IDX R G B A VIS MSH \"LABEL\" (label name in quotes)");
    std::istringstream ss(line.substr(0, q1));
    std::vector<std::string> w;
    std::string t;
    while (ss >> t) w.push_back(t);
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

LabelInfo parse_slicer(const std::string& path, int lineno, const std::string& line) {
    std::istringstream ss(line);
    std::vector<std::string> w;
    std::string t;
    while (ss >> t) w.push_back(t);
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
    L.opacity = c[3] / 255.0;
    L.visible = true;
    return L;
}

}  // namespace

std::vector<LabelInfo> load_label_descriptions(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path + ": cannot open label description file");
    enum class Kind { Unknown, ItkSnap, Slicer } kind = Kind::Unknown;
    std::vector<LabelInfo> out;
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
        size_t first = line.find_first_not_of(" \t");
        if (first == std::string::npos || line[first] == '#') continue;
        for (unsigned char ch : line)
            if (ch < 0x20 && ch != '\t')
                fail_at(path, lineno, "binary data in a label description file");
        if (kind == Kind::Unknown)
            kind = line.find('"') != std::string::npos ? Kind::ItkSnap : Kind::Slicer;
        LabelInfo L = kind == Kind::ItkSnap ? parse_itksnap(path, lineno, line)
                                            : parse_slicer(path, lineno, line);
        if (!seen.insert(L.value).second)
            fail_at(path, lineno, "label value " + std::to_string(L.value) + " listed twice");
        out.push_back(L);
    }
    if (out.empty()) fail(path + ": no label descriptions in the file");
    return out;
}

}  // namespace mvr
