// The JSON reader and writer (scene configs, TFs, saved scenes) and the loaders' headers under
// a host program's locale:
// a Qt host such as ParaView calls setlocale(LC_ALL, "") and a German user then has ',' as
// the decimal point, which strtod and printf follow. Numbers must read and write the same.
#include <gtest/gtest.h>

#include <clocale>
#include <cstdlib>
#include <filesystem>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/json.h"
#include "tests/test_util.h"

namespace {

// Switches LC_NUMERIC to de_DE.UTF-8 (',' as decimal point), compiled into the build tree
// from Debian's `locales` sources when the system has not generated it. Restores "C" after.
class CommaLocale {
public:
    CommaLocale() {
        if (!std::setlocale(LC_NUMERIC, "de_DE.UTF-8")) {
            std::string dir = std::string(MVR_BINARY_DIR) + "/test_tmp/locale";
            std::filesystem::create_directories(dir);
            std::string cmd = "localedef -i de_DE -f UTF-8 '" + dir + "/de_DE.UTF-8' >/dev/null 2>&1";
            if (std::system(cmd.c_str()) == 0) {
                setenv("LOCPATH", dir.c_str(), 1);
                std::setlocale(LC_NUMERIC, "de_DE.UTF-8");
            }
        }
        const char* now = std::setlocale(LC_NUMERIC, nullptr);
        ok_ = now && std::string(now) == "de_DE.UTF-8" && std::localeconv()->decimal_point[0] == ',';
    }
    ~CommaLocale() { std::setlocale(LC_NUMERIC, "C"); }
    bool ok() const { return ok_; }

private:
    bool ok_ = false;
};

}  // namespace

TEST(JsonLocale, NumbersReadAndWriteTheSameUnderACommaLocale) {
    CommaLocale de;
    if (!de.ok()) GTEST_SKIP() << "no de_DE.UTF-8 locale (Debian package locales)";
    mvr::json::Value v = mvr::json::parse("{\"a\": 0.5, \"b\": [1.25e-3, -2.75, 3]}", "test.json");
    EXPECT_EQ(v.find("a")->number, 0.5);
    EXPECT_EQ(v.find("b")->array[0].number, 1.25e-3);
    EXPECT_EQ(v.find("b")->array[1].number, -2.75);
    std::string text = mvr::json::dump(v);
    EXPECT_NE(text.find("0.5"), std::string::npos) << text;
    EXPECT_EQ(text.find("0,5"), std::string::npos) << text;
    EXPECT_NE(text.find("0.00125"), std::string::npos) << text;
}

TEST(JsonLocale, HeaderNumbersReadAndWriteTheSameUnderACommaLocale) {
    CommaLocale de;
    if (!de.ok()) GTEST_SKIP() << "no de_DE.UTF-8 locale (Debian package locales)";
    std::string dir = mvr::testing::temp_dir("locale_nrrd");
    std::string text =
        "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 2 2 2\nspacings: 0.5 0.25 1.5\n"
        "encoding: raw\n\n";
    text += std::string(8, '\x07');
    mvr::testing::write_text(dir + "/a.nrrd", text);
    mvr::LoadedImage li = mvr::load_image(dir + "/a.nrrd");
    mvr::Vec3 s = li.grid.spacing();
    EXPECT_DOUBLE_EQ(s.x, 0.5);
    EXPECT_DOUBLE_EQ(s.y, 0.25);
    EXPECT_DOUBLE_EQ(s.z, 1.5);
    // Written again: the header says 0.5, not 0,5, and reads back the same.
    mvr::save_image(li.grid, dir + "/b.nrrd");
    std::string header = mvr::testing::read_text(dir + "/b.nrrd");
    EXPECT_EQ(header.find("0,5"), std::string::npos) << header.substr(0, 300);
    EXPECT_DOUBLE_EQ(mvr::load_image(dir + "/b.nrrd").grid.spacing().y, 0.25);
}
