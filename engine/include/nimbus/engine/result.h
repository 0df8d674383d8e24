// Results for operations that can fail on bad input (files, user edits).
//
// An Error carries one or more Diagnostics, each naming the file and the place
// in it (a JSON pointer such as "/entities/3/camera/fov", or a line:column),
// like pbrt's FileLoc. Library code never exits or throws for bad input; the
// CLI prints the diagnostics and returns a non-zero status.
#pragma once

#include <optional>
#include <string>
#include <utility>
#include <variant>
#include <vector>

#include "nimbus/engine/check.h"

namespace nimbus {

struct Diagnostic {
  std::string file;     // path as given by the user; empty for in-memory input
  std::string where;    // JSON pointer ("/entities/0/camera"), "line 3, column 7", or empty
  std::string message;  // what is wrong, and what was expected

  // "file: where: message", leaving out empty parts.
  std::string format() const;
};

class Error {
 public:
  Error() = default;
  explicit Error(Diagnostic d) { diagnostics_.push_back(std::move(d)); }
  Error(std::string file, std::string where, std::string message)
      : Error(Diagnostic{std::move(file), std::move(where), std::move(message)}) {}

  void add(Diagnostic d) { diagnostics_.push_back(std::move(d)); }
  void append(const Error& other) {
    diagnostics_.insert(diagnostics_.end(), other.diagnostics_.begin(), other.diagnostics_.end());
  }
  bool empty() const { return diagnostics_.empty(); }
  const std::vector<Diagnostic>& diagnostics() const { return diagnostics_; }
  // One diagnostic per line.
  std::string format() const;

 private:
  std::vector<Diagnostic> diagnostics_;
};

// Either a value or an Error. Use ok() before value(); value() on an error is a
// broken invariant and aborts with the error text.
template <class T>
class [[nodiscard]] Result {
 public:
  Result(T value) : data_(std::move(value)) {}  // NOLINT: implicit by design
  Result(Error error) : data_(std::move(error)) { NIMBUS_CHECK(!std::get<Error>(data_).empty()); }

  bool ok() const { return std::holds_alternative<T>(data_); }
  explicit operator bool() const { return ok(); }

  T& value() & {
    NIMBUS_CHECK_MSG(ok(), error().format());
    return std::get<T>(data_);
  }
  const T& value() const& {
    NIMBUS_CHECK_MSG(ok(), error().format());
    return std::get<T>(data_);
  }
  T&& value() && {
    NIMBUS_CHECK_MSG(ok(), error().format());
    return std::get<T>(std::move(data_));
  }
  T* operator->() { return &value(); }
  const T* operator->() const { return &value(); }
  T& operator*() { return value(); }
  const T& operator*() const { return value(); }

  const Error& error() const {
    NIMBUS_CHECK(!ok());
    return std::get<Error>(data_);
  }

 private:
  std::variant<T, Error> data_;
};

// Result of an operation with no value.
struct Ok {};
using Status = Result<Ok>;

}  // namespace nimbus
