#pragma once

// Grid cell indices and a flat hash map keyed by them, shared by core/ndt (model cells)
// and core/visibility (ray-count voxels).

#include <Eigen/Core>
#include <bit>
#include <cassert>
#include <cmath>
#include <cstddef>
#include <cstdint>
#include <optional>
#include <vector>

namespace patrol {

/// Integer coordinates of a grid cell: cell (x, y, z) covers
/// [x s, (x+1) s) x [y s, (y+1) s) x [z s, (z+1) s) for cell size s.
struct CellIndex {
  std::int32_t x = 0;
  std::int32_t y = 0;
  std::int32_t z = 0;
  friend bool operator==(const CellIndex&, const CellIndex&) = default;
};

namespace ndt_detail {

// 21 bits per axis: +-2^20 cells, i.e. +-262 km at 0.25 m, in one 63-bit key whose order
// is (x, y, z) lexicographic. The all-ones key is never produced and marks empty slots.
constexpr int kKeyBits = 21;
constexpr std::int32_t kCellLimit = 1 << (kKeyBits - 1);
constexpr std::uint64_t kEmptyKey = ~std::uint64_t{0};

inline bool in_key_range(const CellIndex& c) {
  return c.x >= -kCellLimit && c.x < kCellLimit && c.y >= -kCellLimit && c.y < kCellLimit &&
         c.z >= -kCellLimit && c.z < kCellLimit;
}

/// The key of `c`; `c` must be in_key_range.
inline std::uint64_t pack(const CellIndex& c) {
  assert(in_key_range(c));
  // Widened before the offset (in range it cannot overflow 32 bits, but says so).
  const auto u = [](std::int32_t v) {
    return static_cast<std::uint64_t>(std::int64_t{v} + std::int64_t{kCellLimit});
  };
  return (u(c.x) << (2 * kKeyBits)) | (u(c.y) << kKeyBits) | u(c.z);
}

/// floor(v) for |v| < 2^31, without the libm call x86-64 makes for std::floor below SSE4.1.
inline std::int32_t floor_int(float v) {
  const auto i = static_cast<std::int32_t>(v);  // rounds toward zero
  return v < static_cast<float>(i) ? i - 1 : i;
}

/// The cell of a key made by pack().
inline CellIndex unpack(std::uint64_t key) {
  constexpr std::uint64_t kMask = (std::uint64_t{1} << kKeyBits) - 1;
  const auto s = [](std::uint64_t v) { return static_cast<std::int32_t>(v) - kCellLimit; };
  return CellIndex{s((key >> (2 * kKeyBits)) & kMask), s((key >> kKeyBits) & kMask),
                   s(key & kMask)};
}

/// The cell holding `p` (no value for non-finite or out-of-range coordinates).
inline std::optional<CellIndex> cell_of(const Eigen::Vector3f& p, float inv_cell_size) {
  const Eigen::Vector3f q = p * inv_cell_size;
  constexpr auto kLimit = static_cast<float>(kCellLimit);
  // Also false for NaN: every comparison with NaN is false.
  if (!(std::abs(q.x()) < kLimit && std::abs(q.y()) < kLimit && std::abs(q.z()) < kLimit)) {
    return std::nullopt;
  }
  return CellIndex{floor_int(q.x()), floor_int(q.y()), floor_int(q.z())};
}

/// Open addressing with linear probing: one cache line per lookup in the common case,
/// where std::unordered_map chases a node pointer. Grows at half load.
template <typename Value>
class FlatCellMap {
 public:
  explicit FlatCellMap(std::size_t expected = 16) { rehash(expected); }

  std::size_t size() const { return size_; }

  const Value* find(std::uint64_t key) const {
    for (std::size_t i = slot_of(key);; i = (i + 1) & mask_) {
      const Slot& s = slots_[i];
      if (s.key == key) return &s.value;
      if (s.key == kEmptyKey) return nullptr;
    }
  }

  Value* find(std::uint64_t key) {
    return const_cast<Value*>(static_cast<const FlatCellMap&>(*this).find(key));
  }

  /// Calls f(key, value) for every entry, in slot order (not key order).
  template <typename F>
  void for_each(F&& f) const {
    for (const Slot& s : slots_) {
      if (s.key != kEmptyKey) f(s.key, s.value);
    }
  }

  /// Bytes held by the table (slots, including the empty ones).
  std::size_t memory_bytes() const { return slots_.capacity() * sizeof(Slot); }

  /// The value of `key`, inserting `value` first if the key is new; `inserted` says which.
  Value& find_or_insert(std::uint64_t key, const Value& value, bool& inserted) {
    if (2 * (size_ + 1) > slots_.size()) rehash(2 * (size_ + 1));
    for (std::size_t i = slot_of(key);; i = (i + 1) & mask_) {
      Slot& s = slots_[i];
      if (s.key == key) {
        inserted = false;
        return s.value;
      }
      if (s.key == kEmptyKey) {
        s = Slot{key, value};
        ++size_;
        inserted = true;
        return s.value;
      }
    }
  }

 private:
  struct Slot {
    std::uint64_t key = kEmptyKey;
    Value value{};
  };

  std::size_t slot_of(std::uint64_t key) const {
    // Fibonacci hashing: neighbouring cells differ in the low bits of the key, the
    // multiplication spreads them over the high bits that pick the slot.
    return static_cast<std::size_t>((key * 0x9E3779B97F4A7C15ULL) >> shift_);
  }

  void rehash(std::size_t expected) {
    const std::size_t capacity = std::bit_ceil(std::max<std::size_t>(2 * expected, 16));
    std::vector<Slot> old = std::move(slots_);
    slots_.assign(capacity, Slot{});
    mask_ = capacity - 1;
    shift_ = 64 - std::countr_zero(capacity);
    size_ = 0;
    for (const Slot& s : old) {
      if (s.key == kEmptyKey) continue;
      for (std::size_t i = slot_of(s.key);; i = (i + 1) & mask_) {
        if (slots_[i].key == kEmptyKey) {
          slots_[i] = s;
          ++size_;
          break;
        }
      }
    }
  }

  std::vector<Slot> slots_;
  std::size_t mask_ = 0;
  int shift_ = 64;
  std::size_t size_ = 0;
};

}  // namespace ndt_detail
}  // namespace patrol
