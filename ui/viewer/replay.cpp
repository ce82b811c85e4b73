#include "plugin/base/numbers.h"
#include "ui/viewer/replay.h"

#include <algorithm>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "plugin/base/error.h"

namespace mvr::viewer {

namespace {

double number(const std::string& s, const std::string& file, int line, const char* what) {
    char* end = nullptr;
    double v = strtod_c(s.c_str(), &end);
    if (s.empty() || *end)
        fail_at(file, line, std::string(what) + " must be a number, got \"" + s + "\"");
    return v;
}

}  // namespace

std::vector<ReplayEvent> parse_replay(const std::string& text, const std::string& file) {
    std::vector<ReplayEvent> out;
    std::istringstream in(text);
    std::string raw;
    int line = 0;
    while (std::getline(in, raw)) {
        ++line;
        auto hash = raw.find('#');
        if (hash != std::string::npos) raw.resize(hash);
        std::istringstream ls(raw);
        std::vector<std::string> w;
        for (std::string t; ls >> t;) w.push_back(t);
        if (w.empty()) continue;
        if (w.size() < 2) fail_at(file, line, "expected \"FRAME KIND ...\"");
        ReplayEvent e;
        e.line = line;
        double f = number(w[0], file, line, "FRAME");
        if (f < 0 || f != static_cast<int>(f)) fail_at(file, line, "FRAME must be an integer >= 0");
        e.frame = static_cast<int>(f);
        e.kind = w[1];
        if (e.kind == "mouse") {
            if (w.size() != 5 && w.size() != 6)
                fail_at(file, line, "mouse needs X Y BUTTONS [shift|ctrl]");
            if (w.size() == 6) {
                if (w[5] != "shift" && w[5] != "ctrl")
                    fail_at(file, line,
                            "mouse modifier must be shift or ctrl, got \"" + w[5] + "\"");
                e.args.push_back(w[5]);
            }
            e.x = number(w[2], file, line, "X");
            e.y = number(w[3], file, line, "Y");
            e.buttons = static_cast<int>(number(w[4], file, line, "BUTTONS"));
            if (e.buttons < 0 || e.buttons > 7) fail_at(file, line, "BUTTONS must be 0..7");
        } else if (e.kind == "wheel") {
            if (w.size() != 3) fail_at(file, line, "wheel needs DY");
            e.x = number(w[2], file, line, "DY");
        } else if (e.kind == "key") {
            if (w.size() < 3 || w.size() > 4) fail_at(file, line, "key needs NAME [shift|ctrl]");
            if (w.size() == 4 && w[3] != "shift" && w[3] != "ctrl")
                fail_at(file, line, "key modifier must be shift or ctrl, got \"" + w[3] + "\"");
            e.args.assign(w.begin() + 2, w.end());
        } else if (e.kind == "do") {
            if (w.size() < 3) fail_at(file, line, "do needs a COMMAND");
            e.args.assign(w.begin() + 2, w.end());
        } else {
            fail_at(file, line, "unknown event \"" + e.kind + "\" (mouse, wheel, key, do)");
        }
        out.push_back(std::move(e));
    }
    std::stable_sort(out.begin(), out.end(),
                     [](const ReplayEvent& a, const ReplayEvent& b) { return a.frame < b.frame; });
    return out;
}

std::vector<ReplayEvent> load_replay(const std::string& path) {
    std::ifstream f(path, std::ios::binary);
    if (!f) fail(path + ": cannot open the replay file");
    std::stringstream ss;
    ss << f.rdbuf();
    return parse_replay(ss.str(), path);
}

std::string format_event(const ReplayEvent& e) {
    std::ostringstream o;
    o << e.frame << ' ' << e.kind;
    if (e.kind == "mouse")
        o << ' ' << e.x << ' ' << e.y << ' ' << e.buttons;
    else if (e.kind == "wheel")
        o << ' ' << e.x;
    for (const auto& a : e.args) o << ' ' << a;
    return o.str();
}

}  // namespace mvr::viewer
