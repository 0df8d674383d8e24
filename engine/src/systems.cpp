#include "nimbus/engine/systems.h"

namespace nimbus {

void SystemScheduler::run(Registry& registry, const FrameTime& time, Profiler& profiler) const {
  for (const System& s : systems_) {
    const std::string key = "update/" + s.name;
    if (!s.hasWork(registry)) {
      profiler.recordNotRun(key);
      continue;
    }
    Profiler::Scope scope(profiler, key);
    s.fn(registry, time, profiler);
  }
}

std::vector<SystemScheduler::Info> SystemScheduler::describe(const Registry& registry) const {
  std::vector<Info> out;
  for (const System& s : systems_) out.push_back(Info{s.name, s.components, s.hasWork(registry)});
  return out;
}

}  // namespace nimbus
