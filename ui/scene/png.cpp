#include "ui/scene/png.h"

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <opencv2/imgcodecs.hpp>

#include "plugin/base/error.h"

namespace mvr {

void write_png(const Image& im, const float bg[3], const std::string& path) {
    Image o = over_background(im, bg);
    cv::Mat m(o.height, o.width, CV_8UC3);
    for (int y = 0; y < o.height; ++y)
        for (int x = 0; x < o.width; ++x) {
            const float* p = o.pixel(x, y);
            auto q = [](float v) {
                if (!(v > 0)) return uint8_t{0};
                if (v >= 1) return uint8_t{255};
                return static_cast<uint8_t>(std::lround(v * 255.0f));
            };
            m.at<cv::Vec3b>(y, x) = cv::Vec3b(q(p[2]), q(p[1]), q(p[0]));  // OpenCV is BGR
        }
    namespace fs = std::filesystem;
    fs::path target(path);
    if (target.has_parent_path() && !fs::exists(target.parent_path()))
        fail(path + ": cannot write: folder " + target.parent_path().string() + " does not exist");
    std::string tmp = path + ".tmp.png";
    bool ok = false;
    try {
        ok = cv::imwrite(tmp, m);
    } catch (const cv::Exception& e) {
        ok = false;
    }
    if (!ok) {
        std::error_code ec;
        fs::remove(tmp, ec);
        fail(path + ": cannot write PNG");
    }
    std::error_code ec;
    fs::rename(tmp, target, ec);
    if (ec) fail(path + ": cannot write PNG: " + ec.message());
}

Image read_png(const std::string& path) {
    cv::Mat m = cv::imread(path, cv::IMREAD_COLOR);
    if (m.empty()) fail(path + ": cannot read as an image");
    Image im(m.cols, m.rows);
    for (int y = 0; y < m.rows; ++y)
        for (int x = 0; x < m.cols; ++x) {
            cv::Vec3b v = m.at<cv::Vec3b>(y, x);
            float* p = im.pixel(x, y);
            p[0] = v[2] / 255.0f;
            p[1] = v[1] / 255.0f;
            p[2] = v[0] / 255.0f;
            p[3] = 1.0f;
        }
    return im;
}

}  // namespace mvr
