#include "daemon/webhooks/destination_policy.hpp"

#include <algorithm>
#include <cctype>
#include <charconv>

namespace patrol::webhooks {
namespace ip = boost::asio::ip;
namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

/// IPv4-mapped IPv6 (::ffff:a.b.c.d) is judged as the IPv4 address it carries.
ip::address canonical(const ip::address& a) {
  if (a.is_v6() && a.to_v6().is_v4_mapped()) {
    return ip::make_address_v4(ip::v4_mapped, a.to_v6());
  }
  return a;
}

bool never_allowed(const ip::address& a) {
  if (a.is_unspecified() || a.is_multicast()) return true;
  if (a.is_v4()) {
    const auto v4 = a.to_v4();
    return ip::make_network_v4(v4, 16).network() == ip::make_address_v4("169.254.0.0") ||
           v4 == ip::address_v4::broadcast();
  }
  return a.to_v6().is_link_local();
}

bool in_network(const ip::address& a, const Network& n) {
  if (const auto* v4 = std::get_if<ip::network_v4>(&n)) {
    return a.is_v4() &&
           ip::make_network_v4(a.to_v4(), v4->prefix_length()).canonical() == v4->canonical();
  }
  const auto& v6 = std::get<ip::network_v6>(n);
  return a.is_v6() &&
         ip::make_network_v6(a.to_v6(), v6.prefix_length()).canonical() == v6.canonical();
}

}  // namespace

Url parse_url(const std::string& text) {
  Url url;
  std::string rest;
  const std::string lowered = lower(text.substr(0, 8));
  if (lowered.starts_with("https://")) {
    url.tls = true;
    rest = text.substr(8);
  } else if (lowered.starts_with("http://")) {
    rest = text.substr(7);
  } else {
    throw DestinationRefused("webhook URL '" + text + "' must start with http:// or https://");
  }
  if (text.find('#') != std::string::npos) {
    throw DestinationRefused("webhook URL '" + text + "' must not have a fragment");
  }
  const auto path_at = rest.find_first_of("/?");
  std::string authority = rest.substr(0, path_at);
  url.target = path_at == std::string::npos ? "/" : rest.substr(path_at);
  if (url.target.front() == '?') url.target.insert(0, "/");
  if (authority.find('@') != std::string::npos) {
    throw DestinationRefused("webhook URL '" + text + "' must not carry user information");
  }
  std::string port;
  if (authority.starts_with("[")) {
    const auto close = authority.find(']');
    if (close == std::string::npos)
      throw DestinationRefused("webhook URL '" + text + "': bad IPv6 host");
    url.host = authority.substr(1, close - 1);
    if (close + 1 < authority.size()) {
      if (authority[close + 1] != ':')
        throw DestinationRefused("webhook URL '" + text + "': bad port");
      port = authority.substr(close + 2);
    }
  } else {
    const auto colon = authority.find(':');
    url.host = authority.substr(0, colon);
    if (colon != std::string::npos) port = authority.substr(colon + 1);
  }
  url.host = lower(url.host);
  if (url.host.empty()) throw DestinationRefused("webhook URL '" + text + "' has no host");
  url.port = url.tls ? 443 : 80;
  if (!port.empty()) {
    unsigned value = 0;
    const auto [ptr, ec] = std::from_chars(port.data(), port.data() + port.size(), value);
    if (ec != std::errc() || ptr != port.data() + port.size() || value == 0 || value > 65535) {
      throw DestinationRefused("webhook URL '" + text + "': bad port '" + port + "'");
    }
    url.port = static_cast<std::uint16_t>(value);
  }
  return url;
}

Network parse_network(const std::string& text) {
  boost::system::error_code ec;
  if (text.find('/') == std::string::npos) {
    const ip::address a = ip::make_address(text, ec);
    if (ec) throw std::invalid_argument("'" + text + "' is not an address or network");
    if (a.is_v4()) return ip::make_network_v4(a.to_v4(), 32);
    return ip::make_network_v6(a.to_v6(), 128);
  }
  if (text.find(':') == std::string::npos) {
    const auto n = ip::make_network_v4(text, ec);
    if (!ec) return n;
  } else {
    const auto n = ip::make_network_v6(text, ec);
    if (!ec) return n;
  }
  throw std::invalid_argument("'" + text + "' is not a network in CIDR form");
}

std::vector<ip::address> DestinationPolicy::permitted(
    const Url& url, const std::vector<ip::address>& resolved) const {
  if (resolved.empty()) throw DestinationRefused("webhook host '" + url.host + "' did not resolve");
  const bool host_listed =
      std::find(allowed_hosts.begin(), allowed_hosts.end(), url.host) != allowed_hosts.end();
  std::vector<ip::address> ok;
  std::string refused;
  for (const ip::address& raw : resolved) {
    const ip::address a = canonical(raw);
    std::string why;
    if (never_allowed(a)) {
      why = "link-local, multicast or unspecified addresses are never webhook destinations";
    } else if (a.is_loopback()) {
      if (!allow_loopback) why = "loopback is not allowed by the configuration";
    } else if (!host_listed && std::none_of(allowed_networks.begin(), allowed_networks.end(),
                                            [&](const Network& n) { return in_network(a, n); })) {
      why = "neither the host nor the address is on the webhook allow-list";
    }
    if (why.empty()) {
      ok.push_back(a);
    } else if (refused.empty()) {
      refused = a.to_string() + ": " + why;
    }
  }
  if (ok.empty()) {
    throw DestinationRefused("webhook destination '" + url.host + "' refused (" + refused + ")");
  }
  return ok;
}

}  // namespace patrol::webhooks
