// One log for the whole product: engine messages, Embree device errors and
// OpenImageIO errors all arrive here. Thread-safe. By default messages go to
// stderr; tests and the editor may install a sink to capture them.
#pragma once

#include <functional>
#include <string>

namespace nimbus {

enum class LogLevel { Info, Warning, Error };

using LogSink = std::function<void(LogLevel, const std::string&)>;

void log(LogLevel level, const std::string& message);
inline void logInfo(const std::string& m) { log(LogLevel::Info, m); }
inline void logWarning(const std::string& m) { log(LogLevel::Warning, m); }
inline void logError(const std::string& m) { log(LogLevel::Error, m); }

// Replaces the sink (nullptr restores stderr); returns the previous one.
LogSink setLogSink(LogSink sink);
// Messages below this level are dropped (default: Info is shown).
void setLogLevel(LogLevel minimum);

}  // namespace nimbus
