#include "nimbus/engine/json_reader.h"

#include <fstream>
#include <limits>
#include <sstream>

#include <nlohmann/json.hpp>

#include "nimbus/engine/input_file.h"

namespace nimbus {

using json = nlohmann::json;

std::string jsonPointerEscape(const std::string& key) {
  std::string out;
  for (char c : key) {
    if (c == '~')
      out += "~0";
    else if (c == '/')
      out += "~1";
    else
      out += c;
  }
  return out;
}

std::string closestMatch(const std::string& word, const std::vector<std::string>& candidates) {
  auto distance = [](const std::string& a, const std::string& b) {
    std::vector<size_t> row(b.size() + 1);
    for (size_t j = 0; j <= b.size(); ++j) row[j] = j;
    for (size_t i = 1; i <= a.size(); ++i) {
      size_t diag = row[0];
      row[0] = i;
      for (size_t j = 1; j <= b.size(); ++j) {
        const size_t up = row[j];
        const bool same = std::tolower(static_cast<unsigned char>(a[i - 1])) ==
                          std::tolower(static_cast<unsigned char>(b[j - 1]));
        row[j] = std::min({row[j] + 1, row[j - 1] + 1, diag + (same ? 0 : 1)});
        diag = up;
      }
    }
    return row[b.size()];
  };
  std::string best;
  size_t bestDistance = std::max<size_t>(2, word.size() / 3) + 1;
  for (const std::string& c : candidates) {
    const size_t d = distance(word, c);
    if (d < bestDistance) {
      bestDistance = d;
      best = c;
    }
  }
  return best;
}

JsonObjectReader::JsonObjectReader(const json& value, std::string pointer, JsonDiagnostics& diagnostics)
    : value_(&value), pointer_(std::move(pointer)), diagnostics_(&diagnostics) {
  if (!value.is_object()) {
    diagnostics.error(pointer_.empty() ? "/" : pointer_, "expected an object, got " + describeType(value));
    static const json empty = json::object();
    value_ = &empty;
  }
}

std::string JsonObjectReader::describeType(const json& v) const {
  switch (v.type()) {
    case json::value_t::null: return "null";
    case json::value_t::object: return "an object";
    case json::value_t::array: return "an array";
    case json::value_t::string: return "a string";
    case json::value_t::boolean: return "a boolean";
    case json::value_t::number_integer:
    case json::value_t::number_unsigned:
    case json::value_t::number_float: return "a number";
    default: return "an unsupported value";
  }
}

bool JsonObjectReader::has(const std::string& key) const { return value_->contains(key); }

std::string JsonObjectReader::pointer(const std::string& key) const { return pointer_ + "/" + jsonPointerEscape(key); }

void JsonObjectReader::error(const std::string& key, const std::string& message) const {
  diagnostics_->error(key.empty() ? pointer_ : pointer(key), message);
}

const json* JsonObjectReader::member(const std::string& key) {
  asked_.insert(key);
  auto it = value_->find(key);
  if (it == value_->end()) return nullptr;
  used_.insert(key);
  return &*it;
}

const json* JsonObjectReader::raw(const std::string& key) { return member(key); }

namespace {
std::string formatNumber(double x) {
  std::ostringstream s;
  s << x;
  return s.str();
}
// Values are stored as float almost everywhere: check the range there.
bool fitsFloat(double x) { return std::abs(x) <= double(std::numeric_limits<float>::max()); }
}  // namespace

std::optional<double> JsonObjectReader::number(const std::string& key) {
  const json* v = member(key);
  if (!v) return std::nullopt;
  if (!v->is_number()) {
    error(key, "expected a number, got " + describeType(*v));
    return std::nullopt;
  }
  const double x = v->get<double>();
  if (!std::isfinite(x)) {
    error(key, "expected a finite number");
    return std::nullopt;
  }
  if (!fitsFloat(x)) {
    error(key, "number " + formatNumber(x) + " is out of range (beyond a float, 3.4e38)");
    return std::nullopt;
  }
  return x;
}

double JsonObjectReader::number(const std::string& key, double fallback) { return number(key).value_or(fallback); }


std::string MemberRule::describe() const {
  auto f = [](double x) { return formatNumber(x); };
  switch (kind) {
    case Kind::Boolean:
      return "true or false";
    case Kind::Choice: {
      std::string list;
      for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
      return "one of: " + list;
    }
    case Kind::NonNegativeVec3:
      return "[x, y, z], each in [0, 1e9]";
    default:
      break;
  }
  if (std::isinf(lo) && std::isinf(hi)) return kind == Kind::Integer ? "any integer" : "any number";
  if (std::isinf(hi)) return std::string(loOpen ? "> " : ">= ") + f(lo);
  if (std::isinf(lo)) return std::string(hiOpen ? "< " : "<= ") + f(hi);
  return std::string(loOpen ? "(" : "[") + f(lo) + ", " + f(hi) + (hiOpen ? ")" : "]");
}

double JsonObjectReader::numberInRange(const std::string& key, double fallback, double lo, double hi, bool loOpen,
                                       bool hiOpen) {
  diagnostics_->rule(pointer(key), MemberRule{MemberRule::Kind::Number, lo, hi, loOpen, hiOpen, {}});
  const std::optional<double> x = number(key);
  if (!x) return fallback;
  const bool okLo = loOpen ? *x > lo : *x >= lo;
  const bool okHi = hiOpen ? *x < hi : *x <= hi;
  if (!okLo || !okHi) {
    std::string range;
    if (std::isinf(hi))
      range = std::string(loOpen ? "greater than " : "at least ") + formatNumber(lo);
    else if (std::isinf(lo))
      range = std::string(hiOpen ? "less than " : "at most ") + formatNumber(hi);
    else
      range = "in " + std::string(loOpen ? "(" : "[") + formatNumber(lo) + ", " + formatNumber(hi) +
              (hiOpen ? ")" : "]");
    error(key, "must be " + range + ", got " + formatNumber(*x));
    return fallback;
  }
  return *x;
}

std::optional<int64_t> JsonObjectReader::integer(const std::string& key) {
  const json* v = member(key);
  if (!v) return std::nullopt;
  if (v->is_number_unsigned() && v->get<uint64_t>() > uint64_t(std::numeric_limits<int64_t>::max())) {
    error(key, "integer " + std::to_string(v->get<uint64_t>()) + " is out of range");
    return std::nullopt;
  }
  if (v->is_number_integer() || v->is_number_unsigned()) return v->get<int64_t>();
  if (v->is_number_float()) {
    const double d = v->get<double>();
    if (std::isfinite(d) && d == std::floor(d) && std::abs(d) < 9.0e15) return int64_t(d);
    error(key, "expected an integer, got " + formatNumber(d));
    return std::nullopt;
  }
  error(key, "expected an integer, got " + describeType(*v));
  return std::nullopt;
}

int64_t JsonObjectReader::integer(const std::string& key, int64_t fallback, int64_t lo, int64_t hi) {
  diagnostics_->rule(pointer(key), MemberRule{MemberRule::Kind::Integer, double(lo), double(hi), false, false, {}});
  const std::optional<int64_t> x = integer(key);
  if (!x) return fallback;
  if (*x < lo || *x > hi) {
    error(key, "must be in [" + std::to_string(lo) + ", " + std::to_string(hi) + "], got " + std::to_string(*x));
    return fallback;
  }
  return *x;
}

bool JsonObjectReader::boolean(const std::string& key, bool fallback) {
  diagnostics_->rule(pointer(key), MemberRule{MemberRule::Kind::Boolean});
  const json* v = member(key);
  if (!v) return fallback;
  if (!v->is_boolean()) {
    error(key, "expected true or false, got " + describeType(*v));
    return fallback;
  }
  return v->get<bool>();
}

std::optional<std::string> JsonObjectReader::string(const std::string& key) {
  const json* v = member(key);
  if (!v) return std::nullopt;
  if (!v->is_string()) {
    error(key, "expected a string, got " + describeType(*v));
    return std::nullopt;
  }
  return v->get<std::string>();
}

std::string JsonObjectReader::string(const std::string& key, const std::string& fallback) {
  return string(key).value_or(fallback);
}

std::string JsonObjectReader::choice(const std::string& key, const std::string& fallback,
                                     const std::vector<std::string>& choices) {
  diagnostics_->rule(pointer(key), MemberRule{MemberRule::Kind::Choice, -INFINITY, INFINITY, false, false, choices});
  const std::optional<std::string> s = string(key);
  if (!s) return fallback;
  for (const std::string& c : choices)
    if (c == *s) return *s;
  std::string list;
  for (const std::string& c : choices) list += (list.empty() ? "" : ", ") + c;
  std::string message = "unknown value '" + *s + "' (expected one of: " + list + ")";
  const std::string near = closestMatch(*s, choices);
  if (!near.empty()) message += "; did you mean '" + near + "'?";
  error(key, message);
  return fallback;
}

std::optional<std::vector<double>> JsonObjectReader::numbers(const std::string& key, size_t count) {
  const json* v = member(key);
  if (!v) return std::nullopt;
  if (!v->is_array() || v->size() != count) {
    error(key, "expected an array of " + std::to_string(count) + " numbers, got " +
                   (v->is_array() ? "an array of " + std::to_string(v->size()) : describeType(*v)));
    return std::nullopt;
  }
  std::vector<double> out;
  for (size_t i = 0; i < count; ++i) {
    const json& e = (*v)[i];
    if (!e.is_number() || !std::isfinite(e.get<double>())) {
      diagnostics_->error(pointer(key) + "/" + std::to_string(i), "expected a finite number, got " + describeType(e));
      return std::nullopt;
    }
    if (!fitsFloat(e.get<double>())) {
      diagnostics_->error(pointer(key) + "/" + std::to_string(i),
                          "number " + formatNumber(e.get<double>()) + " is out of range (beyond a float, 3.4e38)");
      return std::nullopt;
    }
    out.push_back(e.get<double>());
  }
  return out;
}

std::optional<std::vector<int64_t>> JsonObjectReader::integers(const std::string& key, size_t count, int64_t lo,
                                                                int64_t hi) {
  const std::optional<std::vector<double>> v = numbers(key, count);
  if (!v) return std::nullopt;
  std::vector<int64_t> out;
  for (size_t i = 0; i < count; ++i) {
    const double x = (*v)[i];
    if (x != std::floor(x) || x < double(lo) || x > double(hi)) {
      diagnostics_->error(pointer(key) + "/" + std::to_string(i), "expected an integer in [" + std::to_string(lo) + ", " +
                                                                     std::to_string(hi) + "], got " + formatNumber(x));
      return std::nullopt;
    }
    out.push_back(int64_t(x));
  }
  return out;
}

std::optional<vec3> JsonObjectReader::vec3Value(const std::string& key) {
  const auto v = numbers(key, 3);
  if (!v) return std::nullopt;
  return vec3(float((*v)[0]), float((*v)[1]), float((*v)[2]));
}

std::optional<vec3> JsonObjectReader::point(const std::string& key) {
  const std::optional<vec3> v = vec3Value(key);
  if (!v) return std::nullopt;
  if (glm::any(glm::greaterThan(glm::abs(*v), vec3(kMaxCoordinate)))) {
    error(key, "a position must lie within 1e9 m of the origin on every axis");
    return std::nullopt;
  }
  return v;
}

vec3 JsonObjectReader::vec3Value(const std::string& key, const vec3& fallback) {
  return vec3Value(key).value_or(fallback);
}

vec3 JsonObjectReader::nonNegativeVec3(const std::string& key, const vec3& fallback) {
  diagnostics_->rule(pointer(key), MemberRule{MemberRule::Kind::NonNegativeVec3});
  const std::optional<vec3> v = vec3Value(key);
  if (!v) return fallback;
  if (v->x < 0.0f || v->y < 0.0f || v->z < 0.0f) {
    error(key, "components must be >= 0");
    return fallback;
  }
  // Colours and emission: beyond this, products along a ray overflow a float.
  if (v->x > kMaxRadiometric || v->y > kMaxRadiometric || v->z > kMaxRadiometric) {
    error(key, "components must be at most 1e9");
    return fallback;
  }
  return *v;
}

std::optional<JsonObjectReader> JsonObjectReader::object(const std::string& key) {
  const json* v = member(key);
  if (!v) return std::nullopt;
  return JsonObjectReader(*v, pointer(key), *diagnostics_);
}

void JsonObjectReader::objects(const std::string& key, const std::function<void(JsonObjectReader&, size_t)>& fn) {
  const json* v = member(key);
  if (!v) return;
  if (!v->is_array()) {
    error(key, "expected an array, got " + describeType(*v));
    return;
  }
  for (size_t i = 0; i < v->size(); ++i) {
    JsonObjectReader r((*v)[i], pointer(key) + "/" + std::to_string(i), *diagnostics_);
    fn(r, i);
  }
}

void JsonObjectReader::finish() {
  std::vector<std::string> known;
  for (const std::string& k : asked_) known.push_back(k);  // every key the reader knows, present or not
  for (auto it = value_->begin(); it != value_->end(); ++it) {
    if (used_.count(it.key())) continue;
    std::string message = "unknown key '" + it.key() + "'";
    const std::string near = closestMatch(it.key(), known);
    if (!near.empty() && near != it.key()) message += "; did you mean '" + near + "'?";
    diagnostics_->error(pointer(it.key()), message);
  }
}

JsonDocument::JsonDocument() = default;
JsonDocument::~JsonDocument() = default;

Result<std::shared_ptr<JsonDocument>> JsonDocument::parse(const std::string& text, const std::string& fileName) {
  json root = json::parse(text, nullptr, /*allow_exceptions=*/false, /*ignore_comments=*/true);
  if (root.is_discarded()) {
    // Re-parse with exceptions to get the byte position, then turn it into a line and column.
    size_t byte = 0;
    std::string what = "invalid JSON";
    try {
      const json unused = json::parse(text, nullptr, true, true);
      (void)unused;
    } catch (const json::parse_error& e) {
      byte = e.byte;
      what = e.what();
      const auto pos = what.find("syntax error");
      if (pos != std::string::npos) what = what.substr(pos);
    } catch (const json::exception& e) {
      // Number overflow ("1e999"): no position is given; find the literal.
      what = e.what();
      const auto q0 = what.find('\''), q1 = what.rfind('\'');
      if (q0 != std::string::npos && q1 > q0) {
        const std::string literal = what.substr(q0 + 1, q1 - q0 - 1);
        byte = text.find(literal) + 2;
        what = "number " + literal + " is out of range (beyond a double)";
      }
    }
    size_t line = 1, column = 1;
    for (size_t i = 0; i + 1 < byte && i < text.size(); ++i) {
      if (text[i] == '\n') {
        ++line;
        column = 1;
      } else {
        ++column;
      }
    }
    return Error(fileName, "line " + std::to_string(line) + ", column " + std::to_string(column), what);
  }
  std::shared_ptr<JsonDocument> doc(new JsonDocument());
  doc->root_ = std::make_unique<json>(std::move(root));
  doc->fileName_ = fileName;
  return doc;
}

Result<std::string> readTextFile(const std::filesystem::path& file) {
  if (Status ok = checkInputFile(file); !ok) return ok.error();
  std::ifstream in(file, std::ios::binary);
  if (!in) return Error(file.string(), "", "cannot open for reading");
  std::ostringstream s;
  s << in.rdbuf();
  if (in.bad()) return Error(file.string(), "", "read error");
  return s.str();
}

Result<std::shared_ptr<JsonDocument>> JsonDocument::load(const std::filesystem::path& file) {
  Result<std::string> text = readTextFile(file);
  if (!text) return text.error();
  return parse(*text, file.string());
}

}  // namespace nimbus
