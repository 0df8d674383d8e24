// Systems: functions over the components they need, one concern each.
//
// A system is registered with the component types of its view. Before running
// it, the scheduler checks that the view is non-empty; when it is empty the
// system is skipped and the profiler records it as "not run", so a scene
// without (say) clouds spends nothing on them.
#pragma once

#include <functional>
#include <string>
#include <string_view>
#include <vector>

#include "nimbus/engine/ecs.h"
#include "nimbus/engine/profiler.h"

namespace nimbus {

struct FrameTime {
  uint64_t frameIndex = 0;
  double seconds = 0.0;       // scene time
  double deltaSeconds = 0.0;  // since the previous frame (0 on the first)
};

class SystemScheduler {
 public:
  // A system may report derived data it rebuilt through profiler.built().
  using Fn = std::function<void(Registry&, const FrameTime&, Profiler&)>;

  // Registers fn to run in the update phase over the entities holding Cs.
  template <class... Cs>
  void add(std::string name, Fn fn) {
    System s;
    s.name = std::move(name);
    s.fn = std::move(fn);
    s.hasWork = [](const Registry& r) { return !r.view<Cs...>().empty(); };
    (s.components.push_back(std::string(detail::componentName<Cs>())), ...);
    systems_.push_back(std::move(s));
  }

  // Runs the systems in registration order; each is timed as "update/<name>"
  // or recorded as not run.
  void run(Registry& registry, const FrameTime& time, Profiler& profiler) const;

  struct Info {
    std::string name;
    std::vector<std::string> components;
    bool wouldRun = false;
  };
  std::vector<Info> describe(const Registry& registry) const;

 private:
  struct System {
    std::string name;
    std::vector<std::string> components;
    Fn fn;
    std::function<bool(const Registry&)> hasWork;
  };
  std::vector<System> systems_;
};

}  // namespace nimbus
