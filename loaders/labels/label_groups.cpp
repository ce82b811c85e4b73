// The automatic grouping of labels into tissues, driven by data/label_groups.tsv (compiled
// in by loaders/CMakeLists.txt as kLabelGroupsTsv). The table's format is described at its
// top; a malformed table fails at its first use with "data/label_groups.tsv:LINE: ...".
#include <algorithm>
#include <cctype>
#include <set>
#include <sstream>
#include <unordered_map>

#include "loaders/labels/label_groups_data.h"  // generated: kLabelGroupsTsv
#include "loaders/labels/labels.h"
#include "plugin/base/error.h"

namespace mvr {

namespace {

constexpr const char* kSource = "data/label_groups.tsv";

std::string lower(std::string s) {
    for (char& c : s) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
    return s;
}

// "Urinary_Bladder", "urinary bladder", "urinary-bladder" -> "urinarybladder".
std::string squash(const std::string& s) {
    std::string out;
    for (unsigned char c : s)
        if (c != '_' && c != '-' && c != ' ' && c != '.' && c != '\t')
            out += static_cast<char>(std::tolower(c));
    return out;
}

// Words of a name: runs of letters and digits, lower case; pure numbers dropped.
std::vector<std::string> name_words(const std::string& s) {
    std::vector<std::string> out;
    std::string w;
    auto flush = [&] {
        bool digits = !w.empty() && std::all_of(w.begin(), w.end(), [](unsigned char c) {
            return std::isdigit(c);
        });
        if (!w.empty() && !digits) out.push_back(w);
        w.clear();
    };
    for (unsigned char c : s) {
        if (std::isalnum(c))
            w += static_cast<char>(std::tolower(c));
        else
            flush();
    }
    flush();
    return out;
}

struct WordRule {
    std::string word;
    bool prefix = false;
    std::string group;
};

struct Table {
    std::vector<LabelGroupDef> groups;
    std::unordered_map<std::string, std::string> names;  // squashed name -> group
    std::unordered_map<std::string, std::pair<std::string, std::string>> codes;  // -> group, meaning
    std::vector<WordRule> words;
};

const Table& table() {
    static const Table t = [] {
        Table t;
        std::istringstream in(kLabelGroupsTsv);
        std::string line;
        int lineno = 0;
        std::set<std::string> group_names;
        while (std::getline(in, line)) {
            ++lineno;
            size_t hash = line.find('#');
            if (hash != std::string::npos) line.erase(hash);
            std::istringstream ls(line);
            std::string kind, group, pattern;
            if (!(ls >> kind)) continue;
            if (!(ls >> group >> pattern))
                fail_at(kSource, lineno, "expected KIND GROUP PATTERN");
            std::string rest;
            std::getline(ls, rest);
            rest.erase(0, rest.find_first_not_of(" \t"));
            if (kind == "group") {
                if (!group_names.insert(group).second)
                    fail_at(kSource, lineno, "group \"" + group + "\" defined twice");
                t.groups.push_back({group, pattern, rest});
                continue;
            }
            if (!group_names.count(group))
                fail_at(kSource, lineno, "unknown group \"" + group + "\" (define it first)");
            if (kind == "name") {
                if (!t.names.emplace(squash(pattern), group).second)
                    fail_at(kSource, lineno, "name \"" + pattern + "\" listed twice");
            } else if (kind == "code") {
                if (pattern.find(':') == std::string::npos)
                    fail_at(kSource, lineno, "code \"" + pattern + "\" must be SCHEME:VALUE");
                if (!t.codes.emplace(pattern, std::make_pair(group, rest)).second)
                    fail_at(kSource, lineno, "code " + pattern + " listed twice");
            } else if (kind == "word") {
                WordRule w;
                w.prefix = pattern.back() == '*';
                w.word = lower(w.prefix ? pattern.substr(0, pattern.size() - 1) : pattern);
                w.group = group;
                t.words.push_back(w);
            } else {
                fail_at(kSource, lineno, "unknown kind \"" + kind + "\" (group, name, code, word)");
            }
        }
        // "skip" last: groups are drawn in table order.
        std::stable_partition(t.groups.begin(), t.groups.end(),
                              [](const LabelGroupDef& g) { return g.name != "skip"; });
        return t;
    }();
    return t;
}

bool has_group(const std::string& g) {
    for (const auto& d : table().groups)
        if (d.name == g) return true;
    return false;
}

std::string group_list() {
    std::string s;
    for (const auto& d : table().groups) s += (s.empty() ? "" : ", ") + d.name;
    return s;
}

// By the name rules, then the word rules; false when nothing matches.
bool match_name(const std::string& name, std::string* group, std::string* why) {
    const Table& t = table();
    if (name.empty()) return false;
    auto it = t.names.find(squash(name));
    if (it != t.names.end()) {
        *group = it->second;
        *why = "name \"" + name + "\"";
        return true;
    }
    std::vector<std::string> w = name_words(name);
    for (const auto& r : t.words)
        for (const auto& x : w)
            if (r.prefix ? x.compare(0, r.word.size(), r.word) == 0 : x == r.word) {
                *group = r.group;
                *why = "word \"" + r.word + (r.prefix ? "*" : "") + "\" in \"" + name + "\"";
                return true;
            }
    return false;
}

}  // namespace

const std::vector<LabelGroupDef>& label_groups() { return table().groups; }

const char* label_groups_source() { return kSource; }

LabelAssignment group_label(const LabelInfo& label) {
    const Table& t = table();
    LabelAssignment a;
    a.value = label.value;
    a.name = label.name;
    if (!label.code.empty()) {
        auto it = t.codes.find(label.code);
        if (it != t.codes.end()) {
            a.group = it->second.first;
            a.why = "code " + label.code + " (" + it->second.second + ")";
            return a;
        }
    }
    if (match_name(label.name, &a.group, &a.why)) return a;
    if (!label.code_meaning.empty() && match_name(label.code_meaning, &a.group, &a.why)) {
        a.why = "terminology " + label.code + " " + a.why;
        return a;
    }
    a.group = "other";
    a.why = label.name.empty() ? "no name" : "no rule matches \"" + label.name + "\"";
    return a;
}

std::vector<LabelAssignment> group_labels(const std::vector<int64_t>& values,
                                          const std::vector<LabelInfo>& names,
                                          const std::map<std::string, std::string>& moves) {
    std::map<int64_t, const LabelInfo*> by_value;
    for (const auto& n : names) by_value[n.value] = &n;
    std::map<std::string, int64_t> by_name;
    for (const auto& n : names) by_name.emplace(n.name, n.value);
    std::map<int64_t, std::pair<std::string, std::string>> moved;  // value -> group, key
    for (const auto& [key, group] : moves) {
        if (!has_group(group))
            fail("\"move\": unknown group \"" + group + "\" for \"" + key + "\" (" + group_list() +
                 ")");
        int64_t v = 0;
        auto it = by_name.find(key);
        if (it != by_name.end()) {
            v = it->second;
        } else {
            char* end = nullptr;
            long long x = std::strtoll(key.c_str(), &end, 10);
            if (key.empty() || *end) fail("\"move\": no label is called \"" + key + "\"");
            v = x;
        }
        moved[v] = {group, key};
    }
    std::vector<LabelAssignment> out;
    std::set<int64_t> present(values.begin(), values.end());
    for (const auto& [v, m] : moved)
        if (!present.count(v))
            fail("\"move\": label \"" + m.second + "\" (value " + std::to_string(v) +
                 ") has no voxels in the label map");
    for (int64_t v : present) {
        if (v == 0) continue;
        LabelInfo L;
        auto it = by_value.find(v);
        if (it != by_value.end()) L = *it->second;
        L.value = static_cast<int>(v);
        if (it == by_value.end()) L.name.clear();
        LabelAssignment a = group_label(L);
        auto mv = moved.find(v);
        if (mv != moved.end()) {
            a.why = "moved by the config (the table says " + a.group + ": " + a.why + ")";
            a.group = mv->second.first;
        }
        out.push_back(a);
    }
    return out;
}

std::vector<int64_t> label_values_present(const Grid& g) {
    if (g.type == ScalarType::UInt8 || g.type == ScalarType::UInt16) {
        // A dense count over the stored type: one pass, no per-voxel conversion.
        std::vector<bool> seen(g.type == ScalarType::UInt8 ? 256 : 65536, false);
        const size_t n = g.voxel_count();
        if (g.type == ScalarType::UInt8) {
            const uint8_t* d = g.as<uint8_t>();
            for (size_t v = 0; v < n; ++v) seen[d[v]] = true;
        } else {
            const uint16_t* d = g.as<uint16_t>();
            for (size_t v = 0; v < n; ++v) seen[d[v]] = true;
        }
        std::vector<int64_t> out;
        for (size_t l = 1; l < seen.size(); ++l)
            if (seen[l]) out.push_back(static_cast<int64_t>(l));
        return out;
    }
    std::set<int64_t> out;
    std::vector<bool> seen(65536, false);
    for (size_t v = 0; v < g.voxel_count(); ++v) {
        int64_t l = static_cast<int64_t>(g.stored(v));
        if (l >= 0 && l < 65536) {
            if (seen[static_cast<size_t>(l)]) continue;
            seen[static_cast<size_t>(l)] = true;
        }
        out.insert(l);
    }
    out.erase(0);
    return {out.begin(), out.end()};
}

}  // namespace mvr
