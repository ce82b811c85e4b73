#include "ui/viewer/video.h"

#include <filesystem>

#include "plugin/base/error.h"

#ifdef MVR_HAVE_VIDEOIO
#include <opencv2/core.hpp>
#include <opencv2/videoio.hpp>
#endif

namespace fs = std::filesystem;

namespace mvr::viewer {

#ifdef MVR_HAVE_VIDEOIO
struct VideoWriter::Impl {
    cv::VideoWriter w;
};
bool video_supported() { return true; }
#else
struct VideoWriter::Impl {};
bool video_supported() { return false; }
#endif

VideoWriter::VideoWriter(const std::string& path, int width, int height, double fps, bool overwrite)
    : impl_(std::make_unique<Impl>()), path_(path), width_(width), height_(height) {
    if (!video_supported())
        fail(path + ": this mvr was built without OpenCV videoio (libopencv-videoio-dev)");
    if (fs::exists(path) && !overwrite) fail(path + ": exists; not overwriting it");
    tmp_ = path + ".tmp-mvr-view.avi";
#ifdef MVR_HAVE_VIDEOIO
    impl_->w.open(tmp_, cv::CAP_OPENCV_MJPEG, cv::VideoWriter::fourcc('M', 'J', 'P', 'G'), fps,
                  cv::Size(width, height));
    if (!impl_->w.isOpened()) fail(path + ": cannot open for writing a video");
#endif
}

VideoWriter::~VideoWriter() {
    if (done_) return;
#ifdef MVR_HAVE_VIDEOIO
    impl_->w.release();
#endif
    std::error_code ec;
    fs::remove(tmp_, ec);
}

void VideoWriter::add(const Image& im) {
    if (im.width != width_ || im.height != height_)
        fail(path_ + ": frame of " + std::to_string(im.width) + "x" + std::to_string(im.height) +
             " in a video of " + std::to_string(width_) + "x" + std::to_string(height_));
#ifdef MVR_HAVE_VIDEOIO
    cv::Mat m(height_, width_, CV_8UC3);
    for (int y = 0; y < height_; ++y)
        for (int x = 0; x < width_; ++x) {
            const float* p = im.pixel(x, y);
            auto* d = m.ptr<unsigned char>(y) + 3 * x;
            for (int c = 0; c < 3; ++c) {
                float v = p[2 - c];  // BGR
                d[c] = static_cast<unsigned char>(v <= 0 ? 0 : v >= 1 ? 255 : v * 255.0f + 0.5f);
            }
        }
    impl_->w.write(m);
#endif
    ++frames_;
}

void VideoWriter::finish() {
#ifdef MVR_HAVE_VIDEOIO
    impl_->w.release();
#endif
    std::error_code ec;
    fs::rename(tmp_, path_, ec);
    if (ec) fail(path_ + ": cannot write (" + ec.message() + ")");
    done_ = true;
}

}  // namespace mvr::viewer
