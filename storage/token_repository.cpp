#include "storage/token_repository.hpp"

#include <SQLiteCpp/Statement.h>

#include "storage/audit_log.hpp"
#include "storage/sql_values.hpp"

namespace patrol::storage {
namespace {

constexpr const char* kColumns = "id, name, role, hash, created_at, revoked_at";

Token read_token(SQLite::Statement& q) {
  const SQLite::Column hash = q.getColumn(3);
  return {q.getColumn(0).getInt64(),
          q.getColumn(1).getString(),
          parse_role(q.getColumn(2).getString()).value_or(Role::kViewer),
          std::string(static_cast<const char*>(hash.getBlob()),
                      static_cast<std::size_t>(hash.getBytes())),
          q.getColumn(4).getDouble(),
          optional_double(q.getColumn(5))};
}

}  // namespace

const char* to_string(Role role) {
  switch (role) {
    case Role::kViewer:
      return "viewer";
    case Role::kOperator:
      return "operator";
    case Role::kAdmin:
      return "admin";
  }
  return "viewer";
}

std::optional<Role> parse_role(const std::string& name) {
  if (name == "viewer") return Role::kViewer;
  if (name == "operator") return Role::kOperator;
  if (name == "admin") return Role::kAdmin;
  return std::nullopt;
}

Token TokenRepository::create(const std::string& name, Role role, const std::string& hash,
                              const std::string& actor, double now) {
  return db_.write([&](SQLite::Database& tx) {
    SQLite::Statement q(tx, "INSERT INTO tokens(name, role, hash, created_at) VALUES (?, ?, ?, ?)");
    q.bind(1, name);
    q.bind(2, to_string(role));
    q.bind(3, hash.data(), static_cast<int>(hash.size()));
    q.bind(4, now);
    q.exec();
    AuditLog::append(tx,
                     {0, now, actor, "token.create", "token/" + name, {{"role", to_string(role)}}});
    return Token{tx.getLastInsertRowid(), name, role, hash, now, std::nullopt};
  });
}

std::optional<Token> TokenRepository::find_by_hash(const std::string& hash) {
  return db_.read([&](SQLite::Database& c) -> std::optional<Token> {
    SQLite::Statement q(c, std::string("SELECT ") + kColumns +
                               " FROM tokens WHERE hash = ? AND revoked_at IS NULL");
    q.bind(1, hash.data(), static_cast<int>(hash.size()));
    if (!q.executeStep()) return std::nullopt;
    return read_token(q);
  });
}

std::vector<Token> TokenRepository::list() {
  return db_.read([](SQLite::Database& c) {
    SQLite::Statement q(c, std::string("SELECT ") + kColumns + " FROM tokens ORDER BY id");
    std::vector<Token> out;
    while (q.executeStep()) out.push_back(read_token(q));
    return out;
  });
}

bool TokenRepository::revoke(const std::string& name, const std::string& actor, double now) {
  return db_.write([&](SQLite::Database& tx) {
    SQLite::Statement q(tx,
                        "UPDATE tokens SET revoked_at = ? WHERE name = ? AND revoked_at IS NULL");
    q.bind(1, now);
    q.bind(2, name);
    const bool revoked = q.exec() > 0;
    if (revoked) AuditLog::append(tx, {0, now, actor, "token.revoke", "token/" + name, {}});
    return revoked;
  });
}

bool TokenRepository::any_active() {
  return db_.read([](SQLite::Database& c) {
    return c.execAndGet("SELECT EXISTS(SELECT 1 FROM tokens WHERE revoked_at IS NULL)").getInt() !=
           0;
  });
}

}  // namespace patrol::storage
