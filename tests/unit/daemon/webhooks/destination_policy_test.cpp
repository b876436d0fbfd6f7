#include "daemon/webhooks/destination_policy.hpp"

#include <gtest/gtest.h>

namespace patrol::webhooks {
namespace {

namespace ip = boost::asio::ip;

std::string refusal(const DestinationPolicy& p, const std::string& url,
                    const std::vector<std::string>& addresses) {
  std::vector<ip::address> resolved;
  for (const auto& a : addresses) resolved.push_back(ip::make_address(a));
  try {
    p.permitted(parse_url(url), resolved);
  } catch (const DestinationRefused& e) {
    return e.what();
  }
  return "";
}

TEST(ParseUrl, SplitsWhatAClientNeeds) {
  const Url u = parse_url("HTTPS://Alarms.Example.com:8443/hooks/in?x=1");
  EXPECT_TRUE(u.tls);
  EXPECT_EQ(u.host, "alarms.example.com");
  EXPECT_EQ(u.port, 8443);
  EXPECT_EQ(u.target, "/hooks/in?x=1");
  const Url v = parse_url("http://[::1]?a=b");
  EXPECT_EQ(v.host, "::1");
  EXPECT_EQ(v.port, 80);
  EXPECT_EQ(v.target, "/?a=b");
}

TEST(ParseUrl, RefusesWhatCouldMisleadTheClient) {
  for (const char* bad :
       {"ftp://host/", "file:///etc/passwd", "http://user:pw@host/", "http://host:0/",
        "http://host:99999/", "http:///path", "http://host/#frag", "http://[::1/"}) {
    EXPECT_THROW(parse_url(bad), DestinationRefused) << bad;
  }
}

TEST(DestinationPolicy, MetadataAndLinkLocalAreNeverAllowed) {
  DestinationPolicy p;
  p.allowed_hosts = {"metadata.internal"};
  p.allowed_networks = {parse_network("0.0.0.0/0"), parse_network("::/0")};
  p.allow_loopback = true;
  EXPECT_NE(refusal(p, "http://metadata.internal/", {"169.254.169.254"}).find("link-local"),
            std::string::npos);
  EXPECT_FALSE(refusal(p, "http://x/", {"::ffff:169.254.169.254"}).empty());
  EXPECT_FALSE(refusal(p, "http://x/", {"fe80::1"}).empty());
  EXPECT_FALSE(refusal(p, "http://x/", {"0.0.0.0"}).empty());
  EXPECT_FALSE(refusal(p, "http://x/", {"224.0.0.1"}).empty());
}

TEST(DestinationPolicy, LoopbackOnlyWhenConfigured) {
  DestinationPolicy p;
  EXPECT_NE(refusal(p, "http://127.0.0.1:9000/", {"127.0.0.1"}).find("loopback"),
            std::string::npos);
  p.allow_loopback = true;
  EXPECT_EQ(refusal(p, "http://127.0.0.1:9000/", {"127.0.0.1"}), "");
  EXPECT_EQ(refusal(p, "http://[::1]:9000/", {"::1"}), "");
}

TEST(DestinationPolicy, AllowListByHostOrNetwork) {
  DestinationPolicy p;
  p.allowed_hosts = {"alarms.example.com"};
  p.allowed_networks = {parse_network("10.20.0.0/16"), parse_network("fd00::/8")};
  EXPECT_EQ(refusal(p, "https://alarms.example.com/", {"203.0.113.5"}), "");
  EXPECT_EQ(refusal(p, "http://receiver/", {"10.20.3.4"}), "");
  EXPECT_EQ(refusal(p, "http://receiver/", {"fd12::7"}), "");
  EXPECT_NE(refusal(p, "http://receiver/", {"10.21.0.1"}).find("allow-list"), std::string::npos);
  EXPECT_NE(refusal(p, "http://evil.example.net/", {"203.0.113.5"}).find("evil.example.net"),
            std::string::npos);
}

TEST(DestinationPolicy, ConnectsOnlyToThePermittedAddresses) {
  DestinationPolicy p;
  p.allowed_networks = {parse_network("10.0.0.0/8")};
  const auto ok = p.permitted(parse_url("http://mixed/"),
                              {ip::make_address("169.254.169.254"), ip::make_address("10.1.1.1")});
  ASSERT_EQ(ok.size(), 1U);
  EXPECT_EQ(ok[0].to_string(), "10.1.1.1");
}

TEST(ParseNetwork, AcceptsCidrAndBareAddresses) {
  EXPECT_NO_THROW(parse_network("192.168.0.0/24"));
  EXPECT_NO_THROW(parse_network("2001:db8::/32"));
  EXPECT_NO_THROW(parse_network("10.1.2.3"));
  EXPECT_THROW(parse_network("10.1.2.3/33"), std::invalid_argument);
  EXPECT_THROW(parse_network("not-a-net"), std::invalid_argument);
}

}  // namespace
}  // namespace patrol::webhooks
