#pragma once

#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "api/http.hpp"
#include "api/problem.hpp"
#include "api/services.hpp"

namespace patrol::api {

/// {"items": [...], "next_cursor": "<id>" | null}; the cursor is opaque to clients.
template <typename T, typename ToJson>
nlohmann::json page_json(const storage::Page<T>& page, ToJson&& to_json) {
  nlohmann::json items = nlohmann::json::array();
  for (const auto& item : page.items) items.push_back(to_json(item));
  return {{"items", std::move(items)},
          {"next_cursor", page.next_cursor ? nlohmann::json(std::to_string(*page.next_cursor))
                                           : nlohmann::json(nullptr)}};
}

/// 202 Accepted for a queued job, with Location at the job.
Response job_accepted(const Request& req, std::int64_t job_id);

/// Runs `submit` (which queues a job), turning QueueFull into 503 + Retry-After.
template <typename Submit>
std::int64_t submit_job(Submit&& submit) {
  try {
    return submit();
  } catch (const QueueFull& e) {
    throw service_unavailable(e.what(), e.retry_after_s());
  }
}

}  // namespace patrol::api
