// A progress bar on stderr for long loads and renders; silent when stderr is not a terminal.
#pragma once

#include <chrono>
#include <mutex>
#include <string>

namespace mvr {

class ProgressBar {
public:
    explicit ProgressBar(bool enabled);
    ~ProgressBar();
    // Thread-safe; redraws at most every 50 ms.
    void update(const std::string& stage, double fraction);
    void finish();  // clears the line

    static bool stderr_is_terminal();

private:
    bool enabled_, drawn_ = false;
    std::mutex mu_;
    std::chrono::steady_clock::time_point last_{};
    std::string stage_;
};

}  // namespace mvr
