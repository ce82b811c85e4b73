#include "ui/cli/progress.h"

#include <unistd.h>

#include <algorithm>
#include <cstdio>

namespace mvr {

ProgressBar::ProgressBar(bool enabled) : enabled_(enabled) {}
ProgressBar::~ProgressBar() { finish(); }

bool ProgressBar::stderr_is_terminal() { return ::isatty(STDERR_FILENO) == 1; }

void ProgressBar::update(const std::string& stage, double f) {
    if (!enabled_) return;
    std::lock_guard<std::mutex> lock(mu_);
    auto now = std::chrono::steady_clock::now();
    if (stage == stage_ && f < 1.0 && now - last_ < std::chrono::milliseconds(50)) return;
    last_ = now;
    stage_ = stage;
    f = std::clamp(f, 0.0, 1.0);
    const int width = 30;
    int filled = static_cast<int>(f * width + 0.5);
    std::string bar(static_cast<size_t>(filled), '#');
    bar += std::string(static_cast<size_t>(width - filled), '.');
    std::fprintf(stderr, "\r%-10s [%s] %3d%%", stage.c_str(), bar.c_str(),
                 static_cast<int>(f * 100 + 0.5));
    std::fflush(stderr);
    drawn_ = true;
}

void ProgressBar::finish() {
    if (!enabled_ || !drawn_) return;
    std::lock_guard<std::mutex> lock(mu_);
    std::fprintf(stderr, "\r%60s\r", "");
    std::fflush(stderr);
    drawn_ = false;
}

}  // namespace mvr
