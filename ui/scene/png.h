// Writing rendered images as PNG (8-bit RGB of the linear values over the background, the
// way VTK shows them).
#pragma once

#include <string>

#include "plugin/core/image.h"

namespace mvr {

// Writes atomically (temporary file + rename). Throws mvr::Error naming the file on failure.
void write_png(const Image& premultiplied, const float background[3], const std::string& path);
// Reads an 8-bit PNG as an opaque linear image (for baselines and comparisons).
Image read_png(const std::string& path);

}  // namespace mvr
