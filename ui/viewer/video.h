// Turntable videos: frames (mvr Images, opaque) into a Motion-JPEG AVI with OpenCV's own
// writer (cv::CAP_OPENCV_MJPEG, no FFmpeg needed), written to a temporary file and renamed
// when finished, so a failed or interrupted video leaves no half file. No VTK, no ImGui.
#pragma once

#include <memory>
#include <string>

#include "plugin/core/image.h"

namespace mvr::viewer {

// False when this build has no OpenCV videoio (libopencv-videoio-dev).
bool video_supported();

class VideoWriter {
  public:
    // Fails (mvr::Error) when `path` exists and !overwrite, or cannot be opened.
    VideoWriter(const std::string& path, int width, int height, double fps, bool overwrite);
    ~VideoWriter();                // an unfinished video is removed
    void add(const Image& frame);  // width x height, linear RGB in [0, 1]
    void finish();                 // closes and renames into place
    int frames() const { return frames_; }

  private:
    struct Impl;
    std::unique_ptr<Impl> impl_;
    std::string path_, tmp_;
    int width_, height_, frames_ = 0;
    bool done_ = false;
};

}  // namespace mvr::viewer
