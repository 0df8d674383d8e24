#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "nimbus/engine/json_reader.h"

namespace nimbus {
namespace {

TEST(JsonReader, TypedMembersRangesAndUnknownKeys) {
  const auto j = nlohmann::json::parse(R"({"a": 2, "b": "x", "c": [1, 2, 3], "fov": 190, "colour": [1,1,1],
                                           "n": 2.5, "k": "soft", "o": {"p": 1}})");
  JsonDiagnostics d("f.json");
  JsonObjectReader r(j, "/thing", d);
  EXPECT_EQ(r.number("a", 0.0), 2.0);
  EXPECT_EQ(r.number("b", 7.0), 7.0);  // wrong type: reported, fallback
  EXPECT_EQ(r.vec3Value("c", vec3(0)), vec3(1, 2, 3));
  EXPECT_EQ(r.numberInRange("fov", 45.0, 0.0, 180.0, true, true), 45.0);
  EXPECT_EQ(r.integer("n", 1, 0, 10), 1);
  EXPECT_EQ(r.choice("k", "hard", {"hard", "soft"}), "soft");
  EXPECT_EQ(r.number("missing", 3.0), 3.0);
  auto o = r.object("o");
  ASSERT_TRUE(o);
  o->finish();  // "p" unread
  r.finish();   // "colour" unread
  const std::string all = d.errors().format();
  EXPECT_NE(all.find("f.json: /thing/b: expected a number, got a string"), std::string::npos) << all;
  EXPECT_NE(all.find("f.json: /thing/fov: must be in (0, 180), got 190"), std::string::npos) << all;
  EXPECT_NE(all.find("/thing/n: expected an integer, got 2.5"), std::string::npos) << all;
  EXPECT_NE(all.find("/thing/o/p: unknown key 'p'"), std::string::npos) << all;
  EXPECT_NE(all.find("/thing/colour: unknown key 'colour'"), std::string::npos) << all;
  EXPECT_EQ(d.count(), 5u) << all;
}

TEST(JsonReader, PointerEscapingAndSuggestions) {
  EXPECT_EQ(jsonPointerEscape("a/b~c"), "a~1b~0c");
  EXPECT_EQ(closestMatch("camra", {"camera", "sun", "sky"}), "camera");
  EXPECT_EQ(closestMatch("Transfrom", {"transform", "mesh"}), "transform");
  EXPECT_EQ(closestMatch("zzzzzz", {"camera", "sun"}), "");
}

TEST(JsonReader, SyntaxErrorsGiveLineAndColumn) {
  auto r = JsonDocument::parse("{\n  \"a\": 1,\n  \"b\": ]\n}", "bad.json");
  ASSERT_FALSE(r.ok());
  EXPECT_NE(r.error().format().find("bad.json: line 3, column 8"), std::string::npos) << r.error().format();
  auto missing = JsonDocument::load("/nonexistent/scene.json");
  ASSERT_FALSE(missing.ok());
  EXPECT_NE(missing.error().format().find("/nonexistent/scene.json: no such file"), std::string::npos);
}

TEST(JsonReader, NotAnObject) {
  const auto j = nlohmann::json::parse("[1, 2]");
  JsonDiagnostics d("f.json");
  JsonObjectReader r(j, "/entities/0", d);
  EXPECT_FALSE(r.has("x"));
  EXPECT_NE(d.errors().format().find("/entities/0: expected an object, got an array"), std::string::npos);
}

}  // namespace
}  // namespace nimbus
