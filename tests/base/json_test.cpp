// The JSON reader every config and TF file goes through: the line of every value (config
// errors say file:line), exact numbers through dump and parse, clean errors on bad text.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <string>

#include "plugin/base/error.h"
#include "plugin/base/json.h"

using namespace mvr;

namespace {

std::string parse_error(const std::string& text) {
    try {
        json::parse(text, "t.json");
    } catch (const Error& e) {
        return e.what();
    }
    return "";
}

}  // namespace

TEST(Json, EveryValueKeepsItsLine) {
    const json::Value v = json::parse("{\n  \"a\": 1,\n  \"b\": [\n    true,\n    \"x\"\n  ],\n  \"c\": {\"d\": null}\n}", "t.json");
    ASSERT_TRUE(v.is_object());
    EXPECT_EQ(v.line, 1);
    EXPECT_EQ(v.find("a")->line, 2);
    const json::Value* b = v.find("b");
    ASSERT_TRUE(b && b->is_array());
    EXPECT_EQ(b->line, 3);
    ASSERT_EQ(b->array.size(), 2u);
    EXPECT_EQ(b->array[0].line, 4);
    EXPECT_EQ(b->array[1].line, 5);
    EXPECT_EQ(b->array[1].string, "x");
    EXPECT_EQ(v.find("c")->find("d")->line, 7);
    EXPECT_TRUE(v.find("c")->find("d")->is_null());
    EXPECT_EQ(v.find("nope"), nullptr);
}

TEST(Json, SyntaxErrorsNameFileAndLine) {
    struct Case {
        const char* text;
        const char* line;
    };
    for (const Case& c : {Case{"{\n\"a\": 1,\n}", "t.json:3:"}, Case{"[1,\n2\n", "t.json:"},
                          Case{"{\"a\" 1}", "t.json:1:"}, Case{"\n\n[tru]", "t.json:3:"},
                          Case{"{\"a\": \"unterminated\n}", "t.json:"}, Case{"", "t.json"},
                          Case{"[1] 2", "t.json:1:"}, Case{"{\"a\": 01x}", "t.json:1:"}}) {
        const std::string e = parse_error(c.text);
        EXPECT_FALSE(e.empty()) << "accepted: " << c.text;
        EXPECT_NE(e.find(c.line), std::string::npos) << c.text << " -> " << e;
    }
}

TEST(Json, DeepNestingIsAnErrorNotACrash) {
    const std::string deep = std::string(100000, '[') + std::string(100000, ']');
    const std::string e = parse_error(deep);
    EXPECT_NE(e.find("nested too deeply"), std::string::npos) << e;
    const std::string ok = std::string(100, '[') + std::string(100, ']');
    EXPECT_NO_THROW(json::parse(ok, "t.json"));
}

TEST(Json, NumbersAndStringsRoundTripExactly) {
    json::Value v = json::Value::make_object();
    const double values[] = {0.1, 1.0 / 3.0, -2.5e-300, 1.7976931348623157e308, 4096, -0.0, 5e-324};
    json::Value arr = json::Value::make_array();
    for (double d : values) arr.push(json::Value::make_number(d));
    v.set("n", arr);
    v.set("s", json::Value::make_string("quote \" backslash \\ tab \t newline \n unicode \xc3\xa9"));
    v.set("b", json::Value::make_bool(false));
    const json::Value back = json::parse(json::dump(v), "dump");
    const json::Value* n = back.find("n");
    ASSERT_TRUE(n && n->is_array());
    ASSERT_EQ(n->array.size(), std::size(values));
    for (size_t i = 0; i < std::size(values); ++i) {
        EXPECT_EQ(n->array[i].number, values[i]) << i;
        EXPECT_EQ(std::signbit(n->array[i].number), std::signbit(values[i])) << i;
    }
    EXPECT_EQ(back.find("s")->string, v.find("s")->string);
    EXPECT_TRUE(back.find("b")->is_bool());
    EXPECT_FALSE(back.find("b")->boolean);
    // Order of keys is the file's.
    ASSERT_EQ(back.object.size(), 3u);
    EXPECT_EQ(back.object[0].first, "n");
    EXPECT_EQ(back.object[2].first, "b");
}

TEST(Json, ObjectReaderNamesUnknownKeysAndBadTypes) {
    const json::Value v = json::parse("{\n \"size\": 3,\n \"name\": \"x\",\n \"colour\": 1\n}", "t.json");
    {
        json::ObjectReader r(v, "t.json", "\"thing\"");
        EXPECT_EQ(r.integer("size", 0), 3);
        EXPECT_EQ(r.string("name", ""), "x");
        try {
            r.finish();
            ADD_FAILURE() << "unknown key accepted";
        } catch (const Error& e) {
            const std::string m = e.what();
            EXPECT_NE(m.find("t.json:4:"), std::string::npos) << m;
            EXPECT_NE(m.find("colour"), std::string::npos) << m;
            EXPECT_NE(m.find("size"), std::string::npos) << "lists the known keys: " << m;
        }
    }
    {
        json::ObjectReader r(v, "t.json", "\"thing\"");
        try {
            r.number("name", 0);
            ADD_FAILURE() << "a string read as a number";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("t.json:3:"), std::string::npos) << e.what();
        }
        try {
            r.string_required("missing");
            ADD_FAILURE() << "a missing required key";
        } catch (const Error& e) {
            EXPECT_NE(std::string(e.what()).find("missing"), std::string::npos) << e.what();
        }
    }
    const json::Value frac = json::parse("{\"k\": 2.5}", "t.json");
    json::ObjectReader r(frac, "t.json", "\"thing\"");
    EXPECT_THROW(r.integer("k", 0), Error) << "2.5 is not an integer";
}

TEST(Json, NonFiniteNumbersAreRefused) {
    // JSON has no NaN or infinity; an overflowing literal is not a number either.
    EXPECT_FALSE(parse_error("[NaN]").empty());
    EXPECT_FALSE(parse_error("[Infinity]").empty());
    const std::string e = parse_error("[1e999]");
    if (e.empty()) {
        const json::Value v = json::parse("[1e999]", "t.json");
        EXPECT_TRUE(std::isfinite(v.array[0].number)) << "1e999 parsed as infinity";
    }
}
