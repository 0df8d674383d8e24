// Reading JSON input (scene files, camera paths, presets) with messages that
// name the file and the JSON pointer of the offending value, e.g.
//   scene.json: /entities/3/camera/fov: expected a number, got a string
// Every key an object reader does not consume is reported as unknown when
// finish() runs (pbrt's ReportUnused), with a suggestion when a known key is
// close. Readers keep going after an error so that one run lists them all.
#pragma once

#include <filesystem>
#include <cmath>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <set>
#include <string>
#include <utility>
#include <vector>

#include <nlohmann/json_fwd.hpp>

#include "nimbus/engine/math.h"
#include "nimbus/engine/result.h"

namespace nimbus {

// What a reader asked of a member: its kind and valid range or choices
// (the editor's inspector shows them beside each member, so that the limits
// shown are the ones the parser applies).
struct MemberRule {
  enum class Kind { Number, Integer, Boolean, Choice, NonNegativeVec3 } kind = Kind::Number;
  double lo = -INFINITY, hi = INFINITY;
  bool loOpen = false, hiOpen = false;
  std::vector<std::string> choices;
  std::string describe() const;  // "[0.01, 16]", "one of: a, b", ...
};

class JsonDiagnostics {
 public:
  explicit JsonDiagnostics(std::string file) : file_(std::move(file)) {}
  // Records the rule of each member read, by JSON pointer, while set.
  void recordRules(std::map<std::string, MemberRule>* rules) { rules_ = rules; }
  void rule(const std::string& pointer, MemberRule r) {
    if (rules_) (*rules_)[pointer] = std::move(r);
  }
  void error(const std::string& pointer, const std::string& message) { errors_.add({file_, pointer, message}); }
  bool ok() const { return errors_.empty(); }
  size_t count() const { return errors_.diagnostics().size(); }
  const Error& errors() const { return errors_; }
  const std::string& file() const { return file_; }

 private:
  std::string file_;
  Error errors_;
  std::map<std::string, MemberRule>* rules_ = nullptr;
};

class JsonObjectReader {
 public:
  // `value` must outlive the reader. A value that is not an object is
  // reported ("expected an object") and read as an empty one.
  JsonObjectReader(const nlohmann::json& value, std::string pointer, JsonDiagnostics& diagnostics);

  bool has(const std::string& key) const;
  // The JSON pointer of a member, for messages.
  std::string pointer(const std::string& key) const;
  const std::string& pointer() const { return pointer_; }
  JsonDiagnostics& diagnostics() const { return *diagnostics_; }
  void error(const std::string& key, const std::string& message) const;

  // Typed members. A missing key gives the fallback; a key of the wrong type
  // or out of range is reported and gives the fallback.
  std::optional<double> number(const std::string& key);
  double number(const std::string& key, double fallback);
  // Requires lo <= x <= hi (lo < x when loOpen, x < hi when hiOpen).
  double numberInRange(const std::string& key, double fallback, double lo, double hi, bool loOpen = false,
                       bool hiOpen = false);
  std::optional<int64_t> integer(const std::string& key);
  int64_t integer(const std::string& key, int64_t fallback, int64_t lo, int64_t hi);
  bool boolean(const std::string& key, bool fallback);
  std::optional<std::string> string(const std::string& key);
  std::string string(const std::string& key, const std::string& fallback);
  // One of `choices`; reported otherwise.
  std::string choice(const std::string& key, const std::string& fallback, const std::vector<std::string>& choices);
  std::optional<vec3> vec3Value(const std::string& key);
  // A position in metres: every component within +-kMaxCoordinate.
  std::optional<vec3> point(const std::string& key);
  vec3 vec3Value(const std::string& key, const vec3& fallback);
  // Every component in [0, kMaxRadiometric] (colours, emission).
  vec3 nonNegativeVec3(const std::string& key, const vec3& fallback);
  std::optional<std::vector<double>> numbers(const std::string& key, size_t count);
  // `count` integers, each in [lo, hi] (33.9 and 1e30 are reported, not cut).
  std::optional<std::vector<int64_t>> integers(const std::string& key, size_t count, int64_t lo, int64_t hi);

  std::optional<JsonObjectReader> object(const std::string& key);
  // Calls fn(reader, index) for each element of an array of objects.
  void objects(const std::string& key, const std::function<void(JsonObjectReader&, size_t)>& fn);
  // The raw member (nullptr when absent), marked as used.
  const nlohmann::json* raw(const std::string& key);

  // Reports every member that was not read. Call once, after reading.
  void finish();

 private:
  const nlohmann::json* member(const std::string& key);
  std::string describeType(const nlohmann::json& v) const;

  const nlohmann::json* value_;
  std::string pointer_;
  JsonDiagnostics* diagnostics_;
  std::set<std::string> used_;   // keys read that are present
  std::set<std::string> asked_;  // keys asked for (for "did you mean")
};

// One of `names` by its name (an unknown one is reported); `current` when
// the key is absent (the default for a new component, the current value in
// an edit).
template <class E>
E readChoice(JsonObjectReader& r, const std::string& key, E current, const std::vector<std::pair<std::string, E>>& names) {
  std::vector<std::string> choices;
  std::string now = names.front().first;
  for (const auto& [n, v] : names) {
    choices.push_back(n);
    if (v == current) now = n;
  }
  const std::string got = r.choice(key, now, choices);
  for (const auto& [n, v] : names)
    if (n == got) return v;
  return current;
}
// The name of `value` in `names` (the first name if none matches).
template <class E>
std::string choiceName(E value, const std::vector<std::pair<std::string, E>>& names) {
  for (const auto& [n, v] : names)
    if (v == value) return n;
  return names.front().first;
}

// A parsed JSON document; keeps the tree alive for its readers.
class JsonDocument {
 public:
  // Syntax errors are reported with line and column.
  static Result<std::shared_ptr<JsonDocument>> parse(const std::string& text, const std::string& fileName);
  static Result<std::shared_ptr<JsonDocument>> load(const std::filesystem::path& file);
  ~JsonDocument();
  JsonDocument(const JsonDocument&) = delete;
  JsonDocument& operator=(const JsonDocument&) = delete;

  const nlohmann::json& root() const { return *root_; }
  const std::string& fileName() const { return fileName_; }

 private:
  JsonDocument();
  std::unique_ptr<nlohmann::json> root_;
  std::string fileName_;
};

// Reads a whole file; the error names it.
Result<std::string> readTextFile(const std::filesystem::path& file);

// JSON pointer escaping of one reference token (RFC 6901): ~ -> ~0, / -> ~1.
std::string jsonPointerEscape(const std::string& key);

// The candidate closest to `word` by edit distance, when close enough to be a
// likely typo; empty otherwise.
std::string closestMatch(const std::string& word, const std::vector<std::string>& candidates);

}  // namespace nimbus
