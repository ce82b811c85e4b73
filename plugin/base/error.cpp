#include "error.h"

namespace mvr {

std::string located(const std::string& file, int line, const std::string& message) {
    std::string out = file.empty() ? std::string("<input>") : file;
    if (line > 0) out += ":" + std::to_string(line);
    return out + ": " + message;
}

void fail(const std::string& message) { throw Error(message); }

void fail_at(const std::string& file, int line, const std::string& message) {
    throw Error(located(file, line, message));
}

}  // namespace mvr
