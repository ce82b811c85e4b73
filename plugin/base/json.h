// A small JSON reader and writer that keeps the line of every value, so that config errors
// can say "file:line: message". Used by scene configs and transfer-function files.
#pragma once

#include <map>
#include <memory>
#include <set>
#include <string>
#include <utility>
#include <vector>

namespace mvr::json {

enum class Type { Null, Bool, Number, String, Array, Object };
const char* type_name(Type t);

struct Value {
    Type type = Type::Null;
    int line = 0;
    bool boolean = false;
    double number = 0;
    std::string string;
    std::vector<Value> array;
    std::vector<std::pair<std::string, Value>> object;  // in file order

    Value() = default;
    static Value make_null() { return Value(); }
    static Value make_bool(bool b);
    static Value make_number(double d);
    static Value make_string(std::string s);
    static Value make_array();
    static Value make_object();

    bool is_null() const { return type == Type::Null; }
    bool is_number() const { return type == Type::Number; }
    bool is_string() const { return type == Type::String; }
    bool is_array() const { return type == Type::Array; }
    bool is_object() const { return type == Type::Object; }
    bool is_bool() const { return type == Type::Bool; }

    const Value* find(const std::string& key) const;
    Value& set(const std::string& key, Value v);  // object: insert or replace
    Value& push(Value v);                          // array: append
};

// Parses text; syntax errors throw mvr::Error "file:line: ...".
Value parse(const std::string& text, const std::string& file);
// Reads and parses a file; a missing file throws "file: cannot open ...".
Value parse_file(const std::string& path);
// Pretty-printed JSON. Numbers are written with round-trip precision.
std::string dump(const Value& v, int indent = 2);

// Typed access to one JSON object with schema checks. Each get marks a key as known;
// finish() fails on keys nobody asked for, naming the allowed ones.
class ObjectReader {
public:
    ObjectReader(const Value& v, std::string file, std::string what);
    const Value* get(const std::string& key);  // nullptr when absent
    const Value& require(const std::string& key);
    bool has(const std::string& key) const { return v_.find(key) != nullptr; }

    double number(const std::string& key, double fallback);
    double number_required(const std::string& key);
    int integer(const std::string& key, int fallback);
    bool boolean(const std::string& key, bool fallback);
    std::string string(const std::string& key, const std::string& fallback);
    std::string string_required(const std::string& key);
    // A fixed-length array of numbers.
    std::vector<double> numbers(const std::string& key, size_t n, std::vector<double> fallback);
    void finish();

    const std::string& file() const { return file_; }
    const Value& value() const { return v_; }
    [[noreturn]] void error(const Value& at, const std::string& message) const;

private:
    const Value& v_;
    std::string file_, what_;
    std::set<std::string> known_;
};

// Helpers for values outside an ObjectReader.
double as_number(const Value& v, const std::string& file, const std::string& what);
int as_integer(const Value& v, const std::string& file, const std::string& what);
const std::string& as_string(const Value& v, const std::string& file, const std::string& what);
std::vector<double> as_numbers(const Value& v, const std::string& file, const std::string& what,
                               size_t n);  // n == 0: any length

}  // namespace mvr::json
