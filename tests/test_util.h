// Helpers shared by the tests: paths to the repository and to Debian's real data files, and
// a fresh temporary directory per test.
#pragma once

#include <string>

namespace mvr::testing {

std::string source_path(const std::string& rel);  // repository root + rel
std::string itk_data(const std::string& name);    // insighttoolkit5-examples Data/
std::string nibabel_data(const std::string& name);  // python3-nibabel tests/data/
// Fails the test (ASSERT-style message) when a Debian data file is missing.
bool require_file(const std::string& path, const std::string& package);
// A new empty directory under the build tree, unique per call.
std::string temp_dir(const std::string& tag);
std::string read_text(const std::string& path);
void write_text(const std::string& path, const std::string& text);

}  // namespace mvr::testing
