// Reading option values of the mvr command line: numbers and image sizes, each refused with
// the option's name and what was given.
#pragma once

#include <string>

namespace mvr::cli {

// A finite number; "OPT must be a number, got ..." otherwise (`what` names the option).
double to_double(const std::string& s, const std::string& what);

// "WxH" (or "WXH") with min_side <= W, H <= 16384.
void parse_size(const std::string& s, const std::string& what, int* width, int* height, int min_side = 1);

}  // namespace mvr::cli
