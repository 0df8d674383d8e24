// One cache for derived data (tables, gradients, bricks, masks, per-terrain
// and per-cloud state), shared by the subsystems: entries are found by a
// typed key compared exactly (identity + version of what they derive from,
// content hashes, settings as numbers, never printed text), built on first
// use, and dropped after a frame that did not use them. An entry may also
// name an owner (the asset it was derived from) by weak pointer: when the
// owner is gone, a new object at the same address does not inherit it.
//
// Threads: one owner thread (the update/extract thread) calls everything;
// the values handed out are shared and immutable, except the few mutable
// states that the owner thread alone changes (docs/architecture.md).
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <utility>

namespace nimbus {

template <class Key>
class DerivedCache {
 public:
  // The value stored under `key`, or nullptr (also when its owner is gone or
  // is another object than `owner`, in which case the entry is dropped).
  template <class T>
  std::shared_ptr<T> find(const Key& key, const std::shared_ptr<const void>& owner = nullptr) {
    auto it = entries_.find(key);
    if (it == entries_.end()) return nullptr;
    if (owner && it->second.owner.lock() != owner) {
      entries_.erase(it);
      return nullptr;
    }
    it->second.lastUsed = frame_;
    return std::static_pointer_cast<T>(it->second.data);
  }
  // The value under `key` (and `owner`) without marking it used or
  // dropping anything: for readers of what was prepared this frame
  // (extractors).
  template <class T>
  std::shared_ptr<const T> peek(const Key& key, const std::shared_ptr<const void>& owner = nullptr) const {
    auto it = entries_.find(key);
    if (it == entries_.end() || (owner && it->second.owner.lock() != owner)) return nullptr;
    return std::static_pointer_cast<const T>(it->second.data);
  }
  // The last entry in key order whose key satisfies `match` and whose
  // owner is `owner`, with its key, without marking it used: for updating
  // the data of an older version of an asset instead of rebuilding it.
  template <class T, class Match>
  std::pair<Key, std::shared_ptr<const T>> findLast(Match&& match, const std::shared_ptr<const void>& owner) const {
    for (auto it = entries_.rbegin(); it != entries_.rend(); ++it)
      if (match(it->first) && it->second.owner.lock() == owner)
        return {it->first, std::static_pointer_cast<const T>(it->second.data)};
    return {Key{}, nullptr};
  }
  template <class T>
  std::shared_ptr<T> store(const Key& key, std::shared_ptr<T> value, const std::shared_ptr<const void>& owner,
                           size_t bytes) {
    entries_[key] = Entry{std::const_pointer_cast<void>(std::shared_ptr<const void>(value)), owner, bytes, frame_};
    return value;
  }
  void erase(const Key& key) { entries_.erase(key); }
  // Call once per frame before use: drops what the previous frame did not use.
  void beginFrame() {
    ++frame_;
    for (auto it = entries_.begin(); it != entries_.end();) {
      if (it->second.lastUsed + 1 < frame_)
        it = entries_.erase(it);
      else
        ++it;
    }
  }
  size_t entryCount() const { return entries_.size(); }
  size_t bytesHeld() const {
    size_t n = 0;
    for (const auto& [k, e] : entries_) n += e.bytes;
    return n;
  }
  // fn(key, bytes stored) for each entry, in key order.
  template <class Fn>
  void forEachSize(Fn&& fn) const {
    for (const auto& [k, e] : entries_) fn(k, e.bytes);
  }
  // fn(key, value, bytes stored) for each entry, in key order; T is the
  // type every value of this cache has (or void).
  template <class T = void, class Fn>
  void forEach(Fn&& fn) const {
    for (const auto& [k, e] : entries_) fn(k, *std::static_pointer_cast<const T>(e.data), e.bytes);
  }

 private:
  struct Entry {
    std::shared_ptr<void> data;
    std::weak_ptr<const void> owner;
    size_t bytes = 0;
    uint64_t lastUsed = 0;
  };
  std::map<Key, Entry> entries_;
  uint64_t frame_ = 0;
};

}  // namespace nimbus
