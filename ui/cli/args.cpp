#include "plugin/base/numbers.h"
#include "ui/cli/args.h"

#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "plugin/base/error.h"

namespace mvr::cli {

double to_double(const std::string& s, const std::string& what) {
    char* end = nullptr;
    double v = strtod_c(s.c_str(), &end);
    if (s.empty() || *end || !std::isfinite(v)) fail(what + " must be a number, got \"" + s + "\"");
    return v;
}

void parse_size(const std::string& s, const std::string& what, int* width, int* height, int min_side) {
    int w = 0, h = 0;
    char x = 0, rest = 0;
    if (std::sscanf(s.c_str(), "%d%c%d%c", &w, &x, &h, &rest) != 3 || (x != 'x' && x != 'X') ||
        w < min_side || h < min_side || w > 16384 || h > 16384)
        fail(what + " must be WxH with sides from " + std::to_string(min_side) +
             " to 16384, e.g. 512x512, got \"" + s + "\"");
    *width = w;
    *height = h;
}

}  // namespace mvr::cli
