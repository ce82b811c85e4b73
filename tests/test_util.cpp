#include "tests/test_util.h"

#include <gtest/gtest.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <unistd.h>

namespace fs = std::filesystem;

namespace mvr::testing {

std::string source_path(const std::string& rel) { return std::string(MVR_SOURCE_DIR) + "/" + rel; }
std::string itk_data(const std::string& name) { return std::string(MVR_ITK_DATA) + "/" + name; }
std::string nibabel_data(const std::string& name) {
    return std::string(MVR_NIBABEL_DATA) + "/" + name;
}

bool require_file(const std::string& path, const std::string& package) {
    if (fs::exists(path)) return true;
    ADD_FAILURE() << path << " is missing: install the Debian package " << package
                  << " (scripts/install_deps.sh does)";
    return false;
}

std::string temp_dir(const std::string& tag) {
    static std::atomic<int> counter{0};
    fs::path p = fs::path(MVR_BINARY_DIR) / "test_tmp" /
                 (tag + "_" + std::to_string(::getpid()) + "_" + std::to_string(counter++));
    fs::remove_all(p);
    fs::create_directories(p);
    return p.string();
}

std::string read_text(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    std::stringstream ss;
    ss << in.rdbuf();
    return ss.str();
}

void write_text(const std::string& path, const std::string& text) {
    std::ofstream out(path, std::ios::binary);
    out << text;
}

}  // namespace mvr::testing
