// Invariant checks that stay on in release builds (pbrt's CHECK, Filament's
// ASSERT_PRECONDITION). A failed check is a programmer error: it prints the
// file, line, expression and the values involved, then aborts. Bad *input*
// never reaches these; it is reported through nimbus::Result instead.
#pragma once

#include <sstream>
#include <string>

namespace nimbus::detail {
[[noreturn]] void checkFailed(const char* file, int line, const std::string& message);

template <class A, class B>
std::string formatCheckOp(const char* exprA, const char* op, const char* exprB, const A& a, const B& b) {
  std::ostringstream out;
  out << exprA << " " << op << " " << exprB << " (" << a << " vs " << b << ")";
  return out.str();
}
}  // namespace nimbus::detail

#define NIMBUS_CHECK(cond)                                                              \
  do {                                                                                  \
    if (!(cond)) ::nimbus::detail::checkFailed(__FILE__, __LINE__, "CHECK(" #cond ")"); \
  } while (0)

#define NIMBUS_CHECK_MSG(cond, msg)                                                     \
  do {                                                                                  \
    if (!(cond)) {                                                                      \
      std::ostringstream nimbusCheckStream_;                                            \
      nimbusCheckStream_ << "CHECK(" #cond "): " << msg;                                \
      ::nimbus::detail::checkFailed(__FILE__, __LINE__, nimbusCheckStream_.str());      \
    }                                                                                   \
  } while (0)

#define NIMBUS_CHECK_OP(a, op, b)                                                             \
  do {                                                                                        \
    const auto& nimbusA_ = (a);                                                               \
    const auto& nimbusB_ = (b);                                                               \
    if (!(nimbusA_ op nimbusB_))                                                              \
      ::nimbus::detail::checkFailed(__FILE__, __LINE__,                                       \
                                    ::nimbus::detail::formatCheckOp(#a, #op, #b, nimbusA_, nimbusB_)); \
  } while (0)

#define NIMBUS_CHECK_EQ(a, b) NIMBUS_CHECK_OP(a, ==, b)
#define NIMBUS_CHECK_NE(a, b) NIMBUS_CHECK_OP(a, !=, b)
#define NIMBUS_CHECK_LT(a, b) NIMBUS_CHECK_OP(a, <, b)
#define NIMBUS_CHECK_LE(a, b) NIMBUS_CHECK_OP(a, <=, b)
#define NIMBUS_CHECK_GT(a, b) NIMBUS_CHECK_OP(a, >, b)
#define NIMBUS_CHECK_GE(a, b) NIMBUS_CHECK_OP(a, >=, b)
