#include "daemon/webhooks/signature.hpp"

#include <gtest/gtest.h>

#include <stdexcept>

namespace patrol::webhooks {
namespace {

TEST(Signature, ReproducesTheStandardWebhooksTestVector) {
  // The vector the Standard Webhooks reference libraries test against: a receiver's
  // library accepts our signatures only if this matches byte for byte.
  const Signer signer("whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw");
  EXPECT_EQ(signer.sign("msg_p5jXN8AQM9LWM0D4loKWxJek", 1614265330, R"({"test": 2432232314})"),
            "v1,g0hM9SsE+OTPJTGt/tmIKtSyZlE3uFJELVlNIOLJ1OE=");
  // The prefix is optional, as in the reference implementations.
  EXPECT_EQ(Signer("MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw")
                .sign("msg_p5jXN8AQM9LWM0D4loKWxJek", 1614265330, R"({"test": 2432232314})"),
            "v1,g0hM9SsE+OTPJTGt/tmIKtSyZlE3uFJELVlNIOLJ1OE=");
}

TEST(Signature, AnyChangeChangesTheSignature) {
  const Signer signer("whsec_MfKQ9r8GKYqrTwjUPD8ILPZIo2LaLaSw");
  const std::string base = signer.sign("msg_1", 100, "{}");
  EXPECT_NE(signer.sign("msg_2", 100, "{}"), base);
  EXPECT_NE(signer.sign("msg_1", 101, "{}"), base);
  EXPECT_NE(signer.sign("msg_1", 100, "{ }"), base);
}

TEST(Signature, RejectsBadSecrets) {
  EXPECT_THROW(Signer("whsec_"), std::invalid_argument);
  EXPECT_THROW(Signer("whsec_not base64!"), std::invalid_argument);
}

TEST(Signature, GeneratedSecretsAreUsableAndDistinct) {
  const std::string a = generate_secret();
  const std::string b = generate_secret();
  EXPECT_TRUE(a.starts_with("whsec_"));
  EXPECT_EQ(a.size(), 6U + 32U);  // 24 bytes are 32 base64 characters
  EXPECT_NE(a, b);
  EXPECT_NO_THROW(Signer{a});
}

TEST(Base64, RoundTripsEveryLengthAndRejectsJunk) {
  std::string bytes;
  for (int n = 0; n < 10; ++n) {
    EXPECT_EQ(base64_decode(base64_encode(bytes)), bytes) << n;
    bytes.push_back(static_cast<char>(0xF0 + n));
  }
  EXPECT_EQ(base64_encode("foob"), "Zm9vYg==");
  EXPECT_THROW(base64_decode("abc"), std::invalid_argument);
  EXPECT_THROW(base64_decode("ab$="), std::invalid_argument);
}

}  // namespace
}  // namespace patrol::webhooks
