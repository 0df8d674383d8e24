// A small entity-component registry (our own: Debian has no EnTT or flecs).
//
// - Entity: a 32-bit slot index plus a 32-bit generation. Destroying an entity
//   bumps its slot's generation, so stale handles are detected (alive() is
//   false, get() aborts, tryGet() returns nullptr).
// - Components: plain structs stored in one sparse set per type (a sparse
//   index -> dense position array, with dense arrays of entities and
//   components). Insertion appends, removal swaps the last element in, so
//   iteration order depends only on the sequence of operations: deterministic.
// - Views: registry.view<A, B>() iterates the smallest of the pools involved
//   and tests membership in the others.
// - Context: one instance per type of world-level data (asset caches,
//   playback state), registry.context<T>().
//
// Thread safety: none. The registry is touched only by the update and
// extract phases on the main thread; renderers read the extracted frame.
#pragma once

#include <algorithm>
#include <any>
#include <array>
#include <concepts>
#include <cstdint>
#include <memory>
#include <string_view>
#include <tuple>
#include <typeindex>
#include <typeinfo>
#include <unordered_map>
#include <utility>
#include <vector>

#include "nimbus/engine/check.h"

namespace nimbus {

struct Entity {
  static constexpr uint32_t kInvalidIndex = 0xffffffffu;
  uint32_t index = kInvalidIndex;
  uint32_t generation = 0;

  bool valid() const { return index != kInvalidIndex; }
  friend bool operator==(const Entity&, const Entity&) = default;
};

namespace detail {
// Dense per-process ids for component types, assigned on first use.
uint32_t nextComponentTypeId();
template <class T>
uint32_t componentTypeId() {
  static const uint32_t id = nextComponentTypeId();
  return id;
}

// The name a component type shows in `nimbus info` and the profiler: the
// type's kName if it has one.
template <class T>
constexpr std::string_view componentName() {
  if constexpr (requires { T::kName; }) {
    return T::kName;
  } else {
    return "component";
  }
}
}  // namespace detail

class PoolBase {
 public:
  virtual ~PoolBase() = default;
  virtual void erase(Entity e) = 0;
  virtual std::string_view name() const = 0;

  bool contains(Entity e) const {
    if (e.index >= sparse_.size()) return false;
    const uint32_t slot = sparse_[e.index];
    return slot != 0 && dense_[slot - 1] == e;
  }
  size_t size() const { return dense_.size(); }
  const std::vector<Entity>& entities() const { return dense_; }

 protected:
  std::vector<uint32_t> sparse_;  // entity index -> dense position + 1; 0 = absent
  std::vector<Entity> dense_;
};

template <class T>
class Pool final : public PoolBase {
 public:
  template <class... Args>
  T& emplace(Entity e, Args&&... args) {
    if (e.index >= sparse_.size()) sparse_.resize(e.index + 1, 0);
    uint32_t& slot = sparse_[e.index];
    if (slot != 0 && dense_[slot - 1] == e) {  // replace an existing component
      data_[slot - 1] = T{std::forward<Args>(args)...};
      return data_[slot - 1];
    }
    dense_.push_back(e);
    data_.push_back(T{std::forward<Args>(args)...});
    slot = static_cast<uint32_t>(dense_.size());
    return data_.back();
  }

  void erase(Entity e) override {
    if (!contains(e)) return;
    const uint32_t pos = sparse_[e.index] - 1;
    const uint32_t last = static_cast<uint32_t>(dense_.size()) - 1;
    if (pos != last) {
      dense_[pos] = dense_[last];
      data_[pos] = std::move(data_[last]);
      sparse_[dense_[pos].index] = pos + 1;
    }
    dense_.pop_back();
    data_.pop_back();
    sparse_[e.index] = 0;
  }

  T* find(Entity e) { return contains(e) ? &data_[sparse_[e.index] - 1] : nullptr; }
  const T* find(Entity e) const { return contains(e) ? &data_[sparse_[e.index] - 1] : nullptr; }
  T& at(size_t densePos) { return data_[densePos]; }
  std::string_view name() const override { return detail::componentName<T>(); }

 private:
  std::vector<T> data_;
};

class Registry;

// Entities holding every component in Cs. Cheap to make; do not add or remove
// components of these types while iterating. A view from a const Registry
// is a ConstView: it hands out const components only (so the extract phase,
// which sees a const registry, cannot change the world; tested in
// test_ecs.cpp).
template <bool Const, class... Cs>
class BasicView {
  static_assert(sizeof...(Cs) >= 1, "a view needs at least one component type");
  using Pool_ = std::conditional_t<Const, const PoolBase, PoolBase>;
  template <class C>
  using Ref = std::conditional_t<Const, const C&, C&>;

 public:
  explicit BasicView(std::array<Pool_*, sizeof...(Cs)> pools) : pools_(pools) {}

  // fn(Entity, Cs&...) (const Cs& for a ConstView) for each entity holding
  // all Cs, in the dense order of the smallest pool.
  template <class Fn>
    requires std::invocable<Fn&, Entity, Ref<Cs>...>
  void each(Fn&& fn) const {
    const PoolBase* smallest = smallestPool();
    if (!smallest) return;
    for (const Entity e : smallest->entities()) {
      if (!containsAll(e)) continue;
      fn(e, get<Cs>(e)...);
    }
  }

  bool empty() const {
    const PoolBase* smallest = smallestPool();
    if (!smallest) return true;
    for (const Entity e : smallest->entities())
      if (containsAll(e)) return false;
    return true;
  }

  size_t count() const {
    size_t n = 0;
    each([&](Entity, Ref<Cs>...) { ++n; });
    return n;
  }

  // The first entity in iteration order, or an invalid entity.
  Entity front() const {
    const PoolBase* smallest = smallestPool();
    if (smallest)
      for (const Entity e : smallest->entities())
        if (containsAll(e)) return e;
    return Entity{};
  }

 private:
  const PoolBase* smallestPool() const {
    const PoolBase* best = nullptr;
    for (const PoolBase* p : pools_) {
      if (!p) return nullptr;  // a type never stored: the view is empty
      if (!best || p->size() < best->size()) best = p;
    }
    return best;
  }
  bool containsAll(Entity e) const {
    for (const PoolBase* p : pools_)
      if (!p->contains(e)) return false;
    return true;
  }
  template <class C>
  Ref<C> get(Entity e) const {
    constexpr size_t i = indexOf<C>();
    using P = std::conditional_t<Const, const Pool<C>, Pool<C>>;
    return *static_cast<P*>(pools_[i])->find(e);
  }
  template <class C>
  static constexpr size_t indexOf() {
    size_t i = 0, found = 0;
    ((std::is_same_v<C, Cs> ? (found = i, ++i) : ++i), ...);
    return found;
  }

  std::array<Pool_*, sizeof...(Cs)> pools_;
};

template <class... Cs>
using View = BasicView<false, Cs...>;
template <class... Cs>
using ConstView = BasicView<true, Cs...>;

class Registry {
 public:
  Registry() = default;
  Registry(const Registry&) = delete;
  Registry& operator=(const Registry&) = delete;
  Registry(Registry&&) = default;
  Registry& operator=(Registry&&) = default;

  // A new entity; it reuses a destroyed one's index unless `reuseIndex` is
  // false (the editor: indices name entities in the saved scene).
  Entity create(bool reuseIndex = true);
  // Removes all of e's components and invalidates the handle. No-op on a dead entity.
  void destroy(Entity e);
  bool alive(Entity e) const {
    return e.index < generations_.size() && generations_[e.index] == e.generation && live_[e.index];
  }
  size_t entityCount() const { return liveCount_; }
  // The live entities, in index order.
  std::vector<Entity> entities() const {
    std::vector<Entity> out;
    out.reserve(liveCount_);
    for (uint32_t i = 0; i < uint32_t(live_.size()); ++i)
      if (live_[i]) out.push_back(Entity{i, generations_[i]});
    return out;
  }

  template <class T, class... Args>
  T& emplace(Entity e, Args&&... args) {
    NIMBUS_CHECK_MSG(alive(e), "emplace on a dead entity (index " << e.index << ")");
    return pool<T>().emplace(e, std::forward<Args>(args)...);
  }
  template <class T>
  void remove(Entity e) {
    if (Pool<T>* p = findPool<T>()) p->erase(e);
  }
  template <class T>
  bool has(Entity e) const {
    const Pool<T>* p = findPool<T>();
    return p && p->contains(e);
  }
  template <class T>
  T* tryGet(Entity e) {
    Pool<T>* p = findPool<T>();
    return p ? p->find(e) : nullptr;
  }
  template <class T>
  const T* tryGet(Entity e) const {
    const Pool<T>* p = findPool<T>();
    return p ? p->find(e) : nullptr;
  }
  template <class T>
  T& get(Entity e) {
    T* c = tryGet<T>(e);
    NIMBUS_CHECK_MSG(c, "entity " << e.index << " has no " << detail::componentName<T>() << " component");
    return *c;
  }
  template <class T>
  const T& get(Entity e) const {
    const T* c = tryGet<T>(e);
    NIMBUS_CHECK_MSG(c, "entity " << e.index << " has no " << detail::componentName<T>() << " component");
    return *c;
  }
  template <class T>
  size_t count() const {
    const Pool<T>* p = findPool<T>();
    return p ? p->size() : 0;
  }

  template <class... Cs>
  View<Cs...> view() {
    return View<Cs...>({static_cast<PoolBase*>(findPool<Cs>())...});
  }
  template <class... Cs>
  ConstView<Cs...> view() const {
    return ConstView<Cs...>({static_cast<const PoolBase*>(findPool<Cs>())...});
  }

  // Names of the components e holds, in component-type order.
  std::vector<std::string_view> componentNames(Entity e) const;

  // World-level singletons: created on first access with T{}.
  template <class T>
  T& context() {
    auto [it, inserted] = context_.try_emplace(std::type_index(typeid(T)));
    if (inserted) it->second = std::make_shared<T>();
    return *std::static_pointer_cast<T>(it->second);
  }
  template <class T>
  const T* findContext() const {
    auto it = context_.find(std::type_index(typeid(T)));
    return it == context_.end() ? nullptr : static_cast<const T*>(it->second.get());
  }

 private:
  template <class T>
  Pool<T>& pool() {
    const uint32_t id = detail::componentTypeId<T>();
    if (id >= pools_.size()) pools_.resize(id + 1);
    if (!pools_[id]) pools_[id] = std::make_unique<Pool<T>>();
    return *static_cast<Pool<T>*>(pools_[id].get());
  }
  template <class T>
  Pool<T>* findPool() const {
    const uint32_t id = detail::componentTypeId<T>();
    return id < pools_.size() ? static_cast<Pool<T>*>(pools_[id].get()) : nullptr;
  }

  std::vector<uint32_t> generations_;
  std::vector<uint8_t> live_;
  std::vector<uint32_t> freeList_;
  size_t liveCount_ = 0;
  std::vector<std::unique_ptr<PoolBase>> pools_;
  std::unordered_map<std::type_index, std::shared_ptr<void>> context_;
};

}  // namespace nimbus
