#pragma once

#include <cstdint>
#include <string>
#include <string_view>

namespace patrol::webhooks {

/// Standard Webhooks signing (https://www.standardwebhooks.com): the receiver checks
/// `webhook-signature: v1,<base64 HMAC-SHA256(key, "<id>.<timestamp>.<body>")>`.
/// The secret is "whsec_" + base64 of the key bytes; a secret without the prefix is
/// taken as base64 too, as the reference libraries do.
class Signer {
 public:
  /// Throws std::invalid_argument when the secret is not valid base64 or is empty.
  explicit Signer(std::string_view secret);

  std::string sign(std::string_view message_id, std::int64_t timestamp,
                   std::string_view body) const;

 private:
  std::string key_;
};

/// A new random secret in the "whsec_" format (24 key bytes from the OS's CSPRNG).
std::string generate_secret();

std::string base64_encode(std::string_view bytes);
/// Throws std::invalid_argument on characters outside the standard alphabet or bad padding.
std::string base64_decode(std::string_view text);

}  // namespace patrol::webhooks
