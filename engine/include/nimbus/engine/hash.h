// FNV-1a over the bytes of plain values: digests for cache keys.
#pragma once

#include <cstdint>
#include <cstring>
#include <type_traits>

namespace nimbus {

struct Hasher {
  uint64_t value = 1469598103934665603ull;
  template <class T>
  Hasher& add(const T& v) {
    static_assert(std::is_trivially_copyable_v<T>, "hash plain values");
    unsigned char bytes[sizeof(T)];
    std::memcpy(bytes, &v, sizeof(T));
    for (unsigned char b : bytes) value = (value ^ b) * 1099511628211ull;
    return *this;
  }
};

}  // namespace nimbus
