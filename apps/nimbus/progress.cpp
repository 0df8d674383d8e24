#include "progress.h"

#include <unistd.h>

namespace nimbus::app {

Progress::Progress(std::string label, size_t total, FILE* out)
    : label_(std::move(label)), total_(total), out_(out), terminal_(isatty(fileno(out)) != 0),
      start_(std::chrono::steady_clock::now()), lastLine_(start_) {}

void Progress::update(size_t done, const std::string& detail) {
  const auto now = std::chrono::steady_clock::now();
  const double elapsed = std::chrono::duration<double>(now - start_).count();
  const double fraction = total_ ? double(done) / double(total_) : 1.0;
  const double eta = done ? elapsed / double(done) * double(total_ - done) : 0.0;
  if (terminal_) {
    constexpr int kWidth = 30;
    const int filled = int(fraction * kWidth + 0.5);
    std::string bar(size_t(filled), '#');
    bar.resize(kWidth, '.');
    std::fprintf(out_, "\r%s [%s] %zu/%zu %3.0f%%  eta %.1fs  %s\x1b[K", label_.c_str(), bar.c_str(), done, total_,
                 100.0 * fraction, eta, detail.c_str());
  } else if (done == total_ || done == 1 || std::chrono::duration<double>(now - lastLine_).count() >= 2.0) {
    // Plain lines, at most one every two seconds, plus the first and last.
    std::fprintf(out_, "%s %zu/%zu (%.0f%%) %s\n", label_.c_str(), done, total_, 100.0 * fraction, detail.c_str());
    lastLine_ = now;
  }
  std::fflush(out_);
}

void Progress::finish() {
  if (terminal_) std::fprintf(out_, "\n");
  std::fflush(out_);
}

}  // namespace nimbus::app
