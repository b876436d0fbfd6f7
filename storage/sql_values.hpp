#pragma once

#include <SQLiteCpp/Statement.h>

#include <cstdint>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace patrol::storage {

/// Binds an optional value: NULL when empty.
template <typename T>
void bind_optional(SQLite::Statement& q, int index, const std::optional<T>& value) {
  if (value) {
    q.bind(index, *value);
  } else {
    q.bind(index);
  }
}

/// Binds bytes as a BLOB; an empty span is an empty BLOB, not NULL (SQLite binds NULL
/// for a null pointer, which a NOT NULL column would refuse).
inline void bind_blob(SQLite::Statement& q, int index, std::span<const std::uint8_t> bytes) {
  static constexpr std::uint8_t kNone = 0;
  q.bind(index, bytes.empty() ? &kNone : bytes.data(), static_cast<int>(bytes.size()));
}

inline std::vector<std::uint8_t> blob_of(const SQLite::Column& c) {
  const auto* data = static_cast<const std::uint8_t*>(c.getBlob());
  return {data, data + c.getBytes()};
}

inline std::optional<std::int64_t> optional_int64(const SQLite::Column& c) {
  if (c.isNull()) return std::nullopt;
  return c.getInt64();
}

inline std::optional<double> optional_double(const SQLite::Column& c) {
  if (c.isNull()) return std::nullopt;
  return c.getDouble();
}

inline std::optional<std::string> optional_string(const SQLite::Column& c) {
  if (c.isNull()) return std::nullopt;
  return c.getString();
}

}  // namespace patrol::storage
