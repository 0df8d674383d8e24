#include "nimbus/engine/ecs.h"

#include <atomic>

namespace nimbus {

uint32_t detail::nextComponentTypeId() {
  static std::atomic<uint32_t> next{0};
  return next++;
}

Entity Registry::create(bool reuseIndex) {
  Entity e;
  if (reuseIndex && !freeList_.empty()) {
    e.index = freeList_.back();
    freeList_.pop_back();
    e.generation = generations_[e.index];
    live_[e.index] = 1;
  } else {
    e.index = static_cast<uint32_t>(generations_.size());
    e.generation = 0;
    generations_.push_back(0);
    live_.push_back(1);
  }
  ++liveCount_;
  return e;
}

void Registry::destroy(Entity e) {
  if (!alive(e)) return;
  for (auto& pool : pools_)
    if (pool) pool->erase(e);
  live_[e.index] = 0;
  ++generations_[e.index];
  freeList_.push_back(e.index);
  --liveCount_;
}

std::vector<std::string_view> Registry::componentNames(Entity e) const {
  std::vector<std::string_view> names;
  for (const auto& pool : pools_)
    if (pool && pool->contains(e)) names.push_back(pool->name());
  return names;
}

}  // namespace nimbus
