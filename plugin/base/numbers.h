// Locale-independent number text. mvr runs inside host programs (ParaView and other Qt
// applications call setlocale(LC_ALL, "")), where strtod and printf follow the user's
// LC_NUMERIC: under de_DE they read "0.5" as 0 and write 0.5 as "0,5". File headers and
// configs always use '.'.
#pragma once

#include <charconv>
#include <clocale>
#include <cstdlib>
#include <string>

#include <locale.h>

namespace mvr {

// strtod in the "C" locale, whatever the process's locale is.
inline double strtod_c(const char* s, char** end) {
    static const locale_t c = newlocale(LC_ALL_MASK, "C", static_cast<locale_t>(nullptr));
    return strtod_l(s, end, c);
}

// printf's "%.*g" in the "C" locale.
inline std::string format_g(double v, int precision) {
    char buf[64];
    auto r = std::to_chars(buf, buf + sizeof buf, v, std::chars_format::general, precision);
    return std::string(buf, r.ptr);
}

}  // namespace mvr
