#include "storage/token_repository.hpp"

#include <gtest/gtest.h>

#include "storage/audit_log.hpp"
#include "temp_dir.hpp"

namespace patrol::storage {
namespace {

using patrol::testing::TempDir;

TEST(TokenRepository, FindsByHashUntilRevoked) {
  TempDir dir;
  Database db(dir / "p.db");
  TokenRepository tokens(db);
  EXPECT_FALSE(tokens.any_active());
  const std::string hash("\x01\x00\xff\x10", 4);  // binary, with a NUL inside
  tokens.create("control-room", Role::kOperator, hash, "admin", 1.0);
  EXPECT_TRUE(tokens.any_active());
  const auto found = tokens.find_by_hash(hash);
  ASSERT_TRUE(found.has_value());
  EXPECT_EQ(found->name, "control-room");
  EXPECT_EQ(found->role, Role::kOperator);
  EXPECT_EQ(found->hash, hash);
  EXPECT_FALSE(tokens.find_by_hash(std::string("\x01\x00\xff\x11", 4)).has_value());
  EXPECT_TRUE(tokens.revoke("control-room", "admin", 2.0));
  EXPECT_FALSE(tokens.find_by_hash(hash).has_value());
  EXPECT_FALSE(tokens.any_active());
  EXPECT_EQ(AuditLog(db).list(10).size(), 2U);
}

TEST(TokenRepository, NamesAreUnique) {
  TempDir dir;
  Database db(dir / "p.db");
  TokenRepository tokens(db);
  tokens.create("a", Role::kViewer, "h1", "admin", 1.0);
  try {
    tokens.create("a", Role::kAdmin, "h2", "admin", 1.0);
    FAIL() << "duplicate name accepted";
  } catch (const StorageError& e) {
    EXPECT_EQ(e.kind(), StorageErrorKind::kConstraint);
  }
  EXPECT_EQ(tokens.list().size(), 1U);
}

TEST(Role, ParsesItsOwnNames) {
  for (Role r : {Role::kViewer, Role::kOperator, Role::kAdmin}) {
    EXPECT_EQ(parse_role(to_string(r)), r);
  }
  EXPECT_FALSE(parse_role("root").has_value());
}

}  // namespace
}  // namespace patrol::storage
