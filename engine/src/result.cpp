#include "nimbus/engine/result.h"

namespace nimbus {

std::string Diagnostic::format() const {
  std::string out;
  if (!file.empty()) out += file + ": ";
  if (!where.empty()) out += where + ": ";
  out += message;
  return out;
}

std::string Error::format() const {
  std::string out;
  for (size_t i = 0; i < diagnostics_.size(); ++i) {
    if (i) out += '\n';
    out += diagnostics_[i].format();
  }
  return out;
}

}  // namespace nimbus
