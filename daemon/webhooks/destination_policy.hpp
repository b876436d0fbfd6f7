#pragma once

#include <boost/asio/ip/address.hpp>
#include <boost/asio/ip/network_v4.hpp>
#include <boost/asio/ip/network_v6.hpp>
#include <cstdint>
#include <stdexcept>
#include <string>
#include <variant>
#include <vector>

namespace patrol::webhooks {

/// A webhook destination that must not be called; the message says why.
class DestinationRefused : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// An http(s) URL split into what a client needs.
struct Url {
  bool tls = false;
  std::string host;  ///< lower-case name, or an address without brackets
  std::uint16_t port = 0;
  std::string target;  ///< path and query, at least "/"
};

/// Parses "http://host[:port][/path][?query]" (or https). User info, fragments and other
/// schemes are refused, so a URL cannot smuggle credentials or point at a file.
Url parse_url(const std::string& url);

using Network = std::variant<boost::asio::ip::network_v4, boost::asio::ip::network_v6>;
/// "10.0.0.0/8", "fd00::/8", or a bare address (a /32 or /128).
Network parse_network(const std::string& text);

/// Where webhooks may go. A receiver is allowed when its host name is listed or every
/// address it resolves to lies in a listed network. Link-local (cloud metadata at
/// 169.254.169.254 among them), unspecified, multicast and broadcast addresses are never
/// allowed; loopback only when `allow_loopback`, as tests and the simulated demo need.
struct DestinationPolicy {
  std::vector<std::string> allowed_hosts;
  std::vector<Network> allowed_networks;
  bool allow_loopback = false;

  /// The addresses of `resolved` that `url` may be sent to; throws DestinationRefused
  /// when none is (naming the host and the address). Checking the resolved addresses,
  /// and connecting only to them, closes the gap a DNS answer changing between the check
  /// and the connection would open.
  std::vector<boost::asio::ip::address> permitted(
      const Url& url, const std::vector<boost::asio::ip::address>& resolved) const;
};

}  // namespace patrol::webhooks
