#include "nimbus/engine/log.h"

#include <cstdio>
#include <mutex>

namespace nimbus {

namespace {
std::mutex& logMutex() {
  static std::mutex m;
  return m;
}
LogSink& sinkRef() {
  static LogSink sink;
  return sink;
}
LogLevel& levelRef() {
  static LogLevel level = LogLevel::Info;
  return level;
}
}  // namespace

void log(LogLevel level, const std::string& message) {
  std::lock_guard<std::mutex> lock(logMutex());
  if (level < levelRef()) return;
  if (sinkRef()) {
    sinkRef()(level, message);
    return;
  }
  const char* prefix = level == LogLevel::Error ? "error: " : level == LogLevel::Warning ? "warning: " : "";
  std::fprintf(stderr, "nimbus: %s%s\n", prefix, message.c_str());
}

LogSink setLogSink(LogSink sink) {
  std::lock_guard<std::mutex> lock(logMutex());
  LogSink previous = std::move(sinkRef());
  sinkRef() = std::move(sink);
  return previous;
}

void setLogLevel(LogLevel minimum) {
  std::lock_guard<std::mutex> lock(logMutex());
  levelRef() = minimum;
}

}  // namespace nimbus
