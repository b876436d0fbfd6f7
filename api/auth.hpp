#pragma once

#include <chrono>
#include <cstddef>
#include <map>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>

#include "api/http.hpp"
#include "storage/token_repository.hpp"

namespace patrol::api {

/// Who is asking, as the bearer token (or the unauthenticated simulated default) says.
struct Principal {
  std::string name;  ///< the token's name; audit rows carry it
  storage::Role role = storage::Role::kViewer;
  bool anonymous = false;  ///< no token: only on loopback in the simulated default
};

/// True when `role` includes everything `needed` may do (viewer < operator < admin).
bool role_allows(storage::Role role, storage::Role needed);

/// A new API token: "ptk_" and 32 bytes from the OS's CSPRNG in base64url (no padding).
std::string generate_token();
/// SHA-256 of a token (32 raw bytes), as the token table stores it.
std::string hash_token(std::string_view token);
/// Compares in time that depends only on the lengths (CRYPTO_memcmp).
bool constant_time_equal(std::string_view a, std::string_view b);

/// Bearer-token authentication (RFC 6750) against the token table.
class Authenticator {
 public:
  /// `allow_anonymous`: requests without a token act as an anonymous admin while no
  /// token exists at all (the daemon enables it only for simulated hardware on loopback).
  Authenticator(storage::TokenRepository& tokens, bool allow_anonymous)
      : tokens_(tokens), allow_anonymous_(allow_anonymous) {}

  /// The principal of `req`; throws a 401 ApiError carrying WWW-Authenticate when the
  /// token is missing, malformed, unknown or revoked.
  Principal authenticate(const Request& req);
  /// Throws a 403 ApiError (WWW-Authenticate: error="insufficient_scope") unless
  /// `principal` has `needed`.
  static void require(const Principal& principal, storage::Role needed);

  bool anonymous_allowed() const { return allow_anonymous_; }

 private:
  storage::TokenRepository& tokens_;
  bool allow_anonymous_;
};

/// Short-lived, single-use tickets for the websocket handshake: a browser cannot set an
/// Authorization header on a websocket, and a token in a URL ends up in logs and
/// histories, so the client trades its token for a ticket over REST and puts that in
/// the URL instead.
class TicketStore {
 public:
  using Clock = std::chrono::steady_clock;
  TicketStore(std::chrono::seconds ttl, std::size_t max_outstanding)
      : ttl_(ttl), max_outstanding_(max_outstanding) {}

  /// A new ticket for `principal`; nullopt when `max_outstanding` unexpired tickets exist.
  std::optional<std::string> issue(const Principal& principal, Clock::time_point now);
  /// The principal a ticket was issued to, once; nullopt when unknown, used or expired.
  std::optional<Principal> redeem(const std::string& ticket, Clock::time_point now);
  std::chrono::seconds ttl() const { return ttl_; }

 private:
  struct Entry {
    Principal principal;
    Clock::time_point expires;
  };
  void prune(Clock::time_point now);

  std::chrono::seconds ttl_;
  std::size_t max_outstanding_;
  std::mutex mutex_;
  std::map<std::string, Entry> tickets_;  ///< by ticket hash, so a dump holds no live ticket
};

}  // namespace patrol::api
