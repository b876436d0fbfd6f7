#include "api/auth.hpp"

#include <openssl/crypto.h>
#include <openssl/rand.h>
#include <openssl/sha.h>

#include <array>
#include <boost/beast/core/string.hpp>
#include <boost/beast/http/field.hpp>
#include <stdexcept>

#include "api/problem.hpp"

namespace patrol::api {
namespace {

constexpr std::string_view kTokenPrefix = "ptk_";
constexpr std::size_t kSecretBytes = 32;
constexpr std::string_view kRealm = "patrold";

std::string random_base64url(std::size_t bytes) {
  std::string raw(bytes, '\0');
  if (RAND_bytes(reinterpret_cast<unsigned char*>(raw.data()), static_cast<int>(bytes)) != 1) {
    throw std::runtime_error("the OS random generator failed");
  }
  static constexpr char kAlphabet[] =
      "ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789-_";
  std::string out;
  std::uint32_t acc = 0;
  int bits = 0;
  for (const char c : raw) {
    acc = (acc << 8U) | static_cast<unsigned char>(c);
    bits += 8;
    while (bits >= 6) {
      bits -= 6;
      out.push_back(kAlphabet[(acc >> static_cast<unsigned>(bits)) & 0x3FU]);
    }
  }
  if (bits > 0) out.push_back(kAlphabet[(acc << static_cast<unsigned>(6 - bits)) & 0x3FU]);
  return out;
}

ApiError unauthorized(const std::string& detail, const char* error) {
  std::string challenge = "Bearer realm=\"" + std::string(kRealm) + "\"";
  if (error != nullptr) challenge += ", error=\"" + std::string(error) + "\"";
  return std::move(
      ApiError(http::status::unauthorized, "unauthorized", "Authentication required", detail)
          .with_header("WWW-Authenticate", challenge));
}

}  // namespace

bool role_allows(storage::Role role, storage::Role needed) {
  return static_cast<int>(role) >= static_cast<int>(needed);
}

std::string generate_token() { return std::string(kTokenPrefix) + random_base64url(kSecretBytes); }

std::string hash_token(std::string_view token) {
  std::array<unsigned char, SHA256_DIGEST_LENGTH> digest{};
  SHA256(reinterpret_cast<const unsigned char*>(token.data()), token.size(), digest.data());
  return {reinterpret_cast<const char*>(digest.data()), digest.size()};
}

bool constant_time_equal(std::string_view a, std::string_view b) {
  return a.size() == b.size() && CRYPTO_memcmp(a.data(), b.data(), a.size()) == 0;
}

Principal Authenticator::authenticate(const Request& req) {
  const std::string_view header = to_std(req[http::field::authorization]);
  if (header.empty()) {
    if (allow_anonymous_ && !tokens_.any_active())
      return {"anonymous", storage::Role::kAdmin, true};
    throw unauthorized("this request needs a bearer token (Authorization: Bearer <token>)",
                       nullptr);
  }
  constexpr std::string_view kScheme = "Bearer ";
  if (header.size() <= kScheme.size() ||
      !boost::beast::iequals(boost::beast::string_view(header.data(), kScheme.size()),
                             boost::beast::string_view(kScheme.data(), kScheme.size()))) {
    throw unauthorized("the Authorization header must use the Bearer scheme", "invalid_request");
  }
  const std::string_view token(header.substr(kScheme.size()));
  if (!token.starts_with(kTokenPrefix) || token.size() > 256) {
    throw unauthorized("the bearer token is malformed", "invalid_token");
  }
  // The lookup goes by the SHA-256 of the token through an index, so its timing can tell
  // at most how much of a digest matched, which says nothing about a secret (preimage
  // resistance); the final comparison of the digests is constant time anyway.
  const std::string digest = hash_token(token);
  const auto found = tokens_.find_by_hash(digest);
  if (!found || !constant_time_equal(found->hash, digest)) {
    throw unauthorized("the bearer token is unknown or revoked", "invalid_token");
  }
  return {found->name, found->role, false};
}

void Authenticator::require(const Principal& principal, storage::Role needed) {
  if (role_allows(principal.role, needed)) return;
  throw std::move(
      ApiError(http::status::forbidden, "forbidden", "Role not sufficient",
               "this needs the " + std::string(storage::to_string(needed)) + " role; token '" +
                   principal.name + "' has " + storage::to_string(principal.role))
          .with_header("WWW-Authenticate",
                       "Bearer realm=\"" + std::string(kRealm) + "\", error=\"insufficient_scope\"")
          .with("required_role", storage::to_string(needed)));
}

void TicketStore::prune(Clock::time_point now) {
  for (auto it = tickets_.begin(); it != tickets_.end();) {
    it = it->second.expires <= now ? tickets_.erase(it) : std::next(it);
  }
}

std::optional<std::string> TicketStore::issue(const Principal& principal, Clock::time_point now) {
  std::lock_guard lock(mutex_);
  prune(now);
  if (tickets_.size() >= max_outstanding_) return std::nullopt;
  std::string ticket = random_base64url(kSecretBytes);
  tickets_[hash_token(ticket)] = {principal, now + ttl_};
  return ticket;
}

std::optional<Principal> TicketStore::redeem(const std::string& ticket, Clock::time_point now) {
  std::lock_guard lock(mutex_);
  const auto it = tickets_.find(hash_token(ticket));
  if (it == tickets_.end()) return std::nullopt;
  Entry entry = std::move(it->second);
  tickets_.erase(it);  // single use, even when expired
  if (entry.expires <= now) return std::nullopt;
  return entry.principal;
}

}  // namespace patrol::api
