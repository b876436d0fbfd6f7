#pragma once

#include <cstdint>
#include <optional>
#include <utility>
#include <vector>

namespace patrol::storage {

/// A page of a list, newest first; pass `next_cursor` back to get the following page.
template <typename T>
struct Page {
  std::vector<T> items;
  std::optional<std::int64_t> next_cursor;
};

/// The page of `rows` fetched newest first with LIMIT limit + 1: the extra row, when
/// there is one, says a next page exists, and the last kept row's id is its cursor.
template <typename T>
Page<T> make_page(std::vector<T> rows, int limit) {
  Page<T> page{std::move(rows), std::nullopt};
  if (static_cast<int>(page.items.size()) > limit) {
    page.items.resize(static_cast<std::size_t>(limit));
    page.next_cursor = page.items.back().id;
  }
  return page;
}

}  // namespace patrol::storage
