// Errors inside mvr. Code below the I/O boundary throws mvr::Error with a message that
// already names the file and position ("file:line: what is wrong"); the CLI, the viewer and
// the VTK mapper catch it and report, so nothing unwinds through a host program.
#pragma once

#include <stdexcept>
#include <string>

namespace mvr {

class Error : public std::runtime_error {
public:
    explicit Error(const std::string& message) : std::runtime_error(message) {}
};

// "file:line: message", or "file: message" when the line is unknown (0).
std::string located(const std::string& file, int line, const std::string& message);

[[noreturn]] void fail(const std::string& message);
[[noreturn]] void fail_at(const std::string& file, int line, const std::string& message);

}  // namespace mvr
