#pragma once

#include <spdlog/spdlog.h>

#include <memory>

namespace patrol::api {

/// The logger of component `name` ("api", "jobs", ...) when the daemon set one up, else
/// spdlog's default (tests, the fuzzer).
inline std::shared_ptr<spdlog::logger> component_logger(const char* name) {
  auto l = spdlog::get(name);
  return l ? l : spdlog::default_logger();
}

inline std::shared_ptr<spdlog::logger> logger() { return component_logger("api"); }

}  // namespace patrol::api
