#include "json.h"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <sstream>

#include "error.h"

namespace mvr::json {

const char* type_name(Type t) {
    switch (t) {
        case Type::Null: return "null";
        case Type::Bool: return "a boolean";
        case Type::Number: return "a number";
        case Type::String: return "a string";
        case Type::Array: return "an array";
        case Type::Object: return "an object";
    }
    return "?";
}

Value Value::make_bool(bool b) {
    Value v;
    v.type = Type::Bool;
    v.boolean = b;
    return v;
}
Value Value::make_number(double d) {
    Value v;
    v.type = Type::Number;
    v.number = d;
    return v;
}
Value Value::make_string(std::string s) {
    Value v;
    v.type = Type::String;
    v.string = std::move(s);
    return v;
}
Value Value::make_array() {
    Value v;
    v.type = Type::Array;
    return v;
}
Value Value::make_object() {
    Value v;
    v.type = Type::Object;
    return v;
}

const Value* Value::find(const std::string& key) const {
    if (type != Type::Object) return nullptr;
    for (const auto& kv : object)
        if (kv.first == key) return &kv.second;
    return nullptr;
}

Value& Value::set(const std::string& key, Value v) {
    for (auto& kv : object)
        if (kv.first == key) return kv.second = std::move(v);
    object.emplace_back(key, std::move(v));
    return object.back().second;
}

Value& Value::push(Value v) {
    array.push_back(std::move(v));
    return array.back();
}

namespace {

class Parser {
public:
    Parser(const std::string& text, const std::string& file) : s_(text), file_(file) {}

    Value document() {
        skip_ws();
        Value v = value(0);
        skip_ws();
        if (pos_ < s_.size()) error("unexpected text after the JSON value");
        return v;
    }

private:
    const std::string& s_;
    const std::string& file_;
    size_t pos_ = 0;
    int line_ = 1;

    [[noreturn]] void error(const std::string& msg) { fail_at(file_, line_, msg); }

    void skip_ws() {
        while (pos_ < s_.size()) {
            char c = s_[pos_];
            if (c == '\n') {
                ++line_;
                ++pos_;
            } else if (c == ' ' || c == '\t' || c == '\r') {
                ++pos_;
            } else {
                break;
            }
        }
    }

    Value value(int depth) {
        if (depth > 200) error("JSON nested too deeply");
        if (pos_ >= s_.size()) error("unexpected end of file, expected a value");
        char c = s_[pos_];
        Value v;
        v.line = line_;
        if (c == '{') {
            v.type = Type::Object;
            ++pos_;
            skip_ws();
            if (peek() == '}') {
                ++pos_;
                return v;
            }
            for (;;) {
                skip_ws();
                if (peek() != '"') error("expected a string key in object");
                int key_line = line_;
                std::string key = string_literal();
                for (const auto& kv : v.object)
                    if (kv.first == key) fail_at(file_, key_line, "duplicate key \"" + key + "\"");
                skip_ws();
                if (peek() != ':') error("expected ':' after key \"" + key + "\"");
                ++pos_;
                skip_ws();
                Value item = value(depth + 1);
                v.object.emplace_back(std::move(key), std::move(item));
                skip_ws();
                if (peek() == ',') {
                    ++pos_;
                    continue;
                }
                if (peek() == '}') {
                    ++pos_;
                    return v;
                }
                error("expected ',' or '}' in object");
            }
        }
        if (c == '[') {
            v.type = Type::Array;
            ++pos_;
            skip_ws();
            if (peek() == ']') {
                ++pos_;
                return v;
            }
            for (;;) {
                skip_ws();
                v.array.push_back(value(depth + 1));
                skip_ws();
                if (peek() == ',') {
                    ++pos_;
                    continue;
                }
                if (peek() == ']') {
                    ++pos_;
                    return v;
                }
                error("expected ',' or ']' in array");
            }
        }
        if (c == '"') {
            v.type = Type::String;
            v.string = string_literal();
            return v;
        }
        if (literal("true")) {
            v.type = Type::Bool;
            v.boolean = true;
            return v;
        }
        if (literal("false")) {
            v.type = Type::Bool;
            return v;
        }
        if (literal("null")) return v;
        if (c == '-' || (c >= '0' && c <= '9')) {
            v.type = Type::Number;
            v.number = number();
            return v;
        }
        if (literal("NaN") || literal("Infinity") || literal("-Infinity"))
            error("NaN and Infinity are not valid JSON numbers");
        error(std::string("unexpected character '") + c + "'");
    }

    char peek() const { return pos_ < s_.size() ? s_[pos_] : '\0'; }

    bool literal(const char* word) {
        size_t n = std::char_traits<char>::length(word);
        if (s_.compare(pos_, n, word) == 0) {
            pos_ += n;
            return true;
        }
        return false;
    }

    double number() {
        size_t start = pos_;
        if (peek() == '-') ++pos_;
        if (!std::isdigit(static_cast<unsigned char>(peek()))) error("malformed number");
        while (std::isdigit(static_cast<unsigned char>(peek()))) ++pos_;
        if (peek() == '.') {
            ++pos_;
            if (!std::isdigit(static_cast<unsigned char>(peek()))) error("malformed number");
            while (std::isdigit(static_cast<unsigned char>(peek()))) ++pos_;
        }
        if (peek() == 'e' || peek() == 'E') {
            ++pos_;
            if (peek() == '+' || peek() == '-') ++pos_;
            if (!std::isdigit(static_cast<unsigned char>(peek()))) error("malformed number");
            while (std::isdigit(static_cast<unsigned char>(peek()))) ++pos_;
        }
        std::string text = s_.substr(start, pos_ - start);
        // from_chars, not strtod: the decimal point is '.' whatever LC_NUMERIC a host
        // program set (Qt applications such as ParaView take it from the environment, and
        // strtod then reads "0.5" as 0 under de_DE).
        double d = 0.0;
        auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), d);
        if (ec == std::errc::result_out_of_range) error("number out of range: " + text);
        if (ec != std::errc() || end != text.data() + text.size()) error("malformed number");
        if (!std::isfinite(d)) error("number out of range: " + text);
        return d;
    }

    static void put_utf8(std::string& out, unsigned cp) {
        if (cp < 0x80) {
            out += static_cast<char>(cp);
        } else if (cp < 0x800) {
            out += static_cast<char>(0xC0 | (cp >> 6));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else if (cp < 0x10000) {
            out += static_cast<char>(0xE0 | (cp >> 12));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        } else {
            out += static_cast<char>(0xF0 | (cp >> 18));
            out += static_cast<char>(0x80 | ((cp >> 12) & 0x3F));
            out += static_cast<char>(0x80 | ((cp >> 6) & 0x3F));
            out += static_cast<char>(0x80 | (cp & 0x3F));
        }
    }

    unsigned hex4() {
        if (pos_ + 4 > s_.size()) error("truncated \\u escape");
        unsigned v = 0;
        for (int i = 0; i < 4; ++i) {
            char h = s_[pos_++];
            v <<= 4;
            if (h >= '0' && h <= '9') v |= h - '0';
            else if (h >= 'a' && h <= 'f') v |= h - 'a' + 10;
            else if (h >= 'A' && h <= 'F') v |= h - 'A' + 10;
            else error("bad \\u escape");
        }
        return v;
    }

    std::string string_literal() {
        ++pos_;  // opening quote
        std::string out;
        for (;;) {
            if (pos_ >= s_.size()) error("unterminated string");
            char c = s_[pos_++];
            if (c == '"') return out;
            if (c == '\n') error("newline inside a string");
            if (c != '\\') {
                out += c;
                continue;
            }
            if (pos_ >= s_.size()) error("unterminated string");
            char e = s_[pos_++];
            switch (e) {
                case '"': out += '"'; break;
                case '\\': out += '\\'; break;
                case '/': out += '/'; break;
                case 'b': out += '\b'; break;
                case 'f': out += '\f'; break;
                case 'n': out += '\n'; break;
                case 'r': out += '\r'; break;
                case 't': out += '\t'; break;
                case 'u': {
                    unsigned cp = hex4();
                    if (cp >= 0xD800 && cp < 0xDC00 && s_.compare(pos_, 2, "\\u") == 0) {
                        pos_ += 2;
                        unsigned lo = hex4();
                        cp = 0x10000 + ((cp - 0xD800) << 10) + (lo - 0xDC00);
                    }
                    put_utf8(out, cp);
                    break;
                }
                default: error(std::string("bad escape '\\") + e + "' in string");
            }
        }
    }
};

void dump_string(std::string& out, const std::string& s) {
    out += '"';
    for (unsigned char c : s) {
        switch (c) {
            case '"': out += "\\\""; break;
            case '\\': out += "\\\\"; break;
            case '\n': out += "\\n"; break;
            case '\t': out += "\\t"; break;
            case '\r': out += "\\r"; break;
            default:
                if (c < 0x20) {
                    char buf[8];
                    std::snprintf(buf, sizeof buf, "\\u%04x", c);
                    out += buf;
                } else {
                    out += static_cast<char>(c);
                }
        }
    }
    out += '"';
}

void dump_number(std::string& out, double d) {
    // to_chars, not snprintf: locale independent (see number()). The shortest %g-style text
    // (6 to 17 significant digits) that reads back as d.
    char buf[40];
    char* end = buf;
    if (d == std::floor(d) && std::fabs(d) < 1e15) {
        end = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::fixed, 0).ptr;
    } else {
        for (int p = 6; p <= 17; ++p) {
            end = std::to_chars(buf, buf + sizeof buf, d, std::chars_format::general, p).ptr;
            double back = 0.0;
            std::from_chars(buf, end, back);
            if (back == d) break;
        }
    }
    out.append(buf, end);
}

bool is_flat(const Value& v) {
    if (v.type != Type::Array) return false;
    for (const auto& e : v.array)
        if (e.type == Type::Array || e.type == Type::Object) return false;
    return v.array.size() <= 16;
}

void dump_value(std::string& out, const Value& v, int indent, int level) {
    std::string pad(static_cast<size_t>(indent * (level + 1)), ' ');
    std::string pad_end(static_cast<size_t>(indent * level), ' ');
    switch (v.type) {
        case Type::Null: out += "null"; break;
        case Type::Bool: out += v.boolean ? "true" : "false"; break;
        case Type::Number: dump_number(out, v.number); break;
        case Type::String: dump_string(out, v.string); break;
        case Type::Array:
            if (v.array.empty()) {
                out += "[]";
            } else if (is_flat(v)) {
                out += '[';
                for (size_t i = 0; i < v.array.size(); ++i) {
                    if (i) out += ", ";
                    dump_value(out, v.array[i], indent, level + 1);
                }
                out += ']';
            } else {
                out += "[\n";
                for (size_t i = 0; i < v.array.size(); ++i) {
                    out += pad;
                    dump_value(out, v.array[i], indent, level + 1);
                    out += i + 1 < v.array.size() ? ",\n" : "\n";
                }
                out += pad_end + "]";
            }
            break;
        case Type::Object:
            if (v.object.empty()) {
                out += "{}";
                break;
            }
            out += "{\n";
            for (size_t i = 0; i < v.object.size(); ++i) {
                out += pad;
                dump_string(out, v.object[i].first);
                out += ": ";
                dump_value(out, v.object[i].second, indent, level + 1);
                out += i + 1 < v.object.size() ? ",\n" : "\n";
            }
            out += pad_end + "}";
            break;
    }
}

}  // namespace

Value parse(const std::string& text, const std::string& file) {
    Parser p(text, file);
    return p.document();
}

Value parse_file(const std::string& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path + ": cannot open file");
    std::stringstream ss;
    ss << in.rdbuf();
    return parse(ss.str(), path);
}

std::string dump(const Value& v, int indent) {
    std::string out;
    dump_value(out, v, indent, 0);
    out += '\n';
    return out;
}

// ---------------------------------------------------------------------------------------------

ObjectReader::ObjectReader(const Value& v, std::string file, std::string what)
    : v_(v), file_(std::move(file)), what_(std::move(what)) {
    if (!v.is_object())
        fail_at(file_, v.line, what_ + " must be an object, not " + type_name(v.type));
}

void ObjectReader::error(const Value& at, const std::string& message) const {
    fail_at(file_, at.line, message);
}

const Value* ObjectReader::get(const std::string& key) {
    known_.insert(key);
    return v_.find(key);
}

const Value& ObjectReader::require(const std::string& key) {
    const Value* v = get(key);
    if (!v) fail_at(file_, v_.line, what_ + " needs the key \"" + key + "\"");
    return *v;
}

double ObjectReader::number(const std::string& key, double fallback) {
    const Value* v = get(key);
    return v ? as_number(*v, file_, "\"" + key + "\"") : fallback;
}

double ObjectReader::number_required(const std::string& key) {
    return as_number(require(key), file_, "\"" + key + "\"");
}

int ObjectReader::integer(const std::string& key, int fallback) {
    const Value* v = get(key);
    return v ? as_integer(*v, file_, "\"" + key + "\"") : fallback;
}

bool ObjectReader::boolean(const std::string& key, bool fallback) {
    const Value* v = get(key);
    if (!v) return fallback;
    if (!v->is_bool())
        fail_at(file_, v->line, "\"" + key + "\" must be true or false, not " + type_name(v->type));
    return v->boolean;
}

std::string ObjectReader::string(const std::string& key, const std::string& fallback) {
    const Value* v = get(key);
    return v ? as_string(*v, file_, "\"" + key + "\"") : fallback;
}

std::string ObjectReader::string_required(const std::string& key) {
    return as_string(require(key), file_, "\"" + key + "\"");
}

std::vector<double> ObjectReader::numbers(const std::string& key, size_t n,
                                          std::vector<double> fallback) {
    const Value* v = get(key);
    return v ? as_numbers(*v, file_, "\"" + key + "\"", n) : fallback;
}

void ObjectReader::finish() {
    for (const auto& kv : v_.object) {
        if (known_.count(kv.first)) continue;
        std::string allowed;
        for (const auto& k : known_) allowed += (allowed.empty() ? "" : ", ") + k;
        fail_at(file_, kv.second.line,
                "unknown key \"" + kv.first + "\" in " + what_ + " (known keys: " + allowed + ")");
    }
}

double as_number(const Value& v, const std::string& file, const std::string& what) {
    if (!v.is_number())
        fail_at(file, v.line, what + " must be a number, not " + type_name(v.type));
    return v.number;
}

int as_integer(const Value& v, const std::string& file, const std::string& what) {
    double d = as_number(v, file, what);
    if (d != std::floor(d) || std::fabs(d) > 2147483647.0)
        fail_at(file, v.line, what + " must be an integer");
    return static_cast<int>(d);
}

const std::string& as_string(const Value& v, const std::string& file, const std::string& what) {
    if (!v.is_string())
        fail_at(file, v.line, what + " must be a string, not " + type_name(v.type));
    return v.string;
}

std::vector<double> as_numbers(const Value& v, const std::string& file, const std::string& what,
                               size_t n) {
    if (!v.is_array())
        fail_at(file, v.line, what + " must be an array of numbers, not " + type_name(v.type));
    if (n && v.array.size() != n)
        fail_at(file, v.line,
                what + " must have " + std::to_string(n) + " numbers, not " +
                    std::to_string(v.array.size()));
    std::vector<double> out;
    for (const auto& e : v.array) out.push_back(as_number(e, file, what + " element"));
    return out;
}

}  // namespace mvr::json
