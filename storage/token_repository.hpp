#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "storage/database.hpp"

namespace patrol::storage {

enum class Role { kViewer, kOperator, kAdmin };
const char* to_string(Role role);
std::optional<Role> parse_role(const std::string& name);

struct Token {
  std::int64_t id = 0;
  std::string name;
  Role role = Role::kViewer;
  std::string hash;  ///< SHA-256 of the secret (raw 32 bytes); the secret itself is never stored
  double created_at = 0.0;
  std::optional<double> revoked_at;
};

/// API tokens, stored hashed. Creating one is audited in the same transaction.
class TokenRepository {
 public:
  explicit TokenRepository(Database& db) : db_(db) {}

  Token create(const std::string& name, Role role, const std::string& hash,
               const std::string& actor, double now);
  /// The unrevoked token with this hash.
  std::optional<Token> find_by_hash(const std::string& hash);
  std::vector<Token> list();
  bool revoke(const std::string& name, const std::string& actor, double now);
  /// True when at least one unrevoked token exists (else only the simulated loopback
  /// default may run without authentication).
  bool any_active();

 private:
  Database& db_;
};

}  // namespace patrol::storage
