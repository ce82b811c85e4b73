// Every input the fuzzers found (tests/fuzz/regressions/<target>/) loads to one clean error
// naming the file, found before anything is allocated from its lying sizes (no "out of
// memory"; under ASan an oversized allocation aborts the test).
#include <gtest/gtest.h>

#include <filesystem>
#include <string>

#include "loaders/image_io.h"
#include "plugin/base/error.h"
#include "tests/test_util.h"

namespace fs = std::filesystem;

TEST(FuzzRegressions, EveryFoundInputEndsInACleanError) {
    const fs::path root = mvr::testing::source_path("tests/fuzz/regressions");
    int n = 0;
    for (const auto& e : fs::recursive_directory_iterator(root)) {
        if (!e.is_regular_file()) continue;
        const std::string path = e.path().string();
        ++n;
        try {
            mvr::load_image(path);
            ADD_FAILURE() << path << ": loaded";
        } catch (const mvr::Error& err) {
            const std::string what = err.what();
            EXPECT_NE(what.find(path), std::string::npos) << what;
            EXPECT_EQ(what.find("out of memory"), std::string::npos) << what;
        }
    }
    EXPECT_GE(n, 1) << "no regression inputs under " << root;
}
