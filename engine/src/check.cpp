#include "nimbus/engine/check.h"

#include <cstdio>
#include <cstdlib>

namespace nimbus::detail {
void checkFailed(const char* file, int line, const std::string& message) {
  std::fprintf(stderr, "nimbus: invariant broken at %s:%d: %s\n", file, line, message.c_str());
  std::fflush(stderr);
  std::abort();
}
}  // namespace nimbus::detail
