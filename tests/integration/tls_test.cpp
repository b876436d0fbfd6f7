// patrold over TLS (api.tls.certificate / api.tls.key): a self-signed certificate made
// for the test with Debian's openssl, the daemon on a loopback port, and a client that
// trusts exactly that certificate. The API answers over HTTPS with TLS 1.2 or newer;
// plain HTTP on the port gets no HTTP answer; a client that does not trust the
// certificate fails its handshake; a key that does not belong to the certificate stops
// the daemon at start with a message naming the file.
#include <gtest/gtest.h>

#include <boost/asio/ssl.hpp>
#include <boost/beast/ssl.hpp>
#include <cstdio>

#include "daemon_process.hpp"

namespace patrol::testing {
namespace {

namespace ssl = boost::asio::ssl;
using http::verb;

const std::string kScene = std::string(PATROL_SOURCE_DIR) + "/hardware/sim/scenes/paper_lab.json";

/// A fresh P-256 key and a self-signed certificate for 127.0.0.1 (one day).
void make_certificate(const std::filesystem::path& key, const std::filesystem::path& cert) {
  const std::string command =
      "openssl req -x509 -newkey ec -pkeyopt ec_paramgen_curve:P-256 "
      "-nodes -days 1 -subj /CN=127.0.0.1 -addext "
      "subjectAltName=IP:127.0.0.1 -keyout '" +
      key.string() + "' -out '" + cert.string() + "' 2>/dev/null";
  ASSERT_EQ(std::system(command.c_str()), 0) << command;
}

struct TlsReply {
  int status = 0;
  std::string body;
  std::string protocol;  ///< e.g. "TLSv1.3"
};

/// GET `target` over TLS, trusting `ca` only; throws on a failed handshake.
TlsReply get_tls(unsigned short port, const std::string& target, const std::filesystem::path& ca) {
  boost::asio::io_context io;
  ssl::context ctx(ssl::context::tls_client);
  ctx.load_verify_file(ca.string());
  ctx.set_verify_mode(ssl::verify_peer);
  boost::beast::ssl_stream<boost::beast::tcp_stream> stream(io, ctx);
  boost::beast::get_lowest_layer(stream).connect(
      {boost::asio::ip::make_address("127.0.0.1"), port});
  stream.handshake(ssl::stream_base::client);
  http::request<http::empty_body> req(verb::get, target, 11);
  req.set(http::field::host, "127.0.0.1");
  req.keep_alive(false);
  boost::beast::get_lowest_layer(stream).expires_after(std::chrono::seconds(10));
  http::write(stream, req);
  boost::beast::flat_buffer buffer;
  http::response<http::string_body> res;
  http::read(stream, buffer, res);
  TlsReply r{static_cast<int>(res.result_int()), res.body(),
             SSL_get_version(stream.native_handle())};
  boost::beast::error_code ec;
  stream.shutdown(ec);  // the peer may close first; not the test's concern
  return r;
}

TEST(TlsIntegration, TheApiIsServedOverHttpsOnly) {
  TempDir state;
  make_certificate(state / "key.pem", state / "cert.pem");
  DaemonProcess daemon(state, "hardware: {mode: sim, sim: {scene: " + kScene +
                                  "}}\napi: {tls: {certificate: " + (state / "cert.pem").string() +
                                  ", key: " + (state / "key.pem").string() + "}}\n");
  daemon.start();
  EXPECT_NE(daemon.log().find("listening on https://127.0.0.1:"), std::string::npos);

  const TlsReply health = get_tls(daemon.port(), "/health", state / "cert.pem");
  EXPECT_EQ(health.status, 200) << health.body;
  EXPECT_TRUE(health.protocol == "TLSv1.2" || health.protocol == "TLSv1.3") << health.protocol;
  std::printf("[ tls      ] negotiated %s\n", health.protocol.c_str());
  const TlsReply status = get_tls(daemon.port(), "/api/v1/status", state / "cert.pem");
  EXPECT_EQ(status.status, 200) << status.body;
  EXPECT_EQ(nlohmann::json::parse(status.body)["hardware"]["acquisition"], "simulated");

  // Plain HTTP to the TLS port: no HTTP answer (the handshake fails on the first bytes).
  EXPECT_THROW(daemon.call(verb::get, "/health"), std::runtime_error);

  // A client that trusts another certificate refuses this one.
  make_certificate(state / "other-key.pem", state / "other.pem");
  EXPECT_THROW(get_tls(daemon.port(), "/health", state / "other.pem"), boost::system::system_error);

  // The daemon kept serving through all of it.
  EXPECT_EQ(get_tls(daemon.port(), "/health", state / "cert.pem").status, 200);
  EXPECT_EQ(daemon.terminate(), 0);
}

TEST(TlsIntegration, AKeyOfAnotherCertificateStopsTheDaemonAtStart) {
  TempDir state;
  make_certificate(state / "key.pem", state / "cert.pem");
  make_certificate(state / "other-key.pem", state / "other.pem");
  DaemonProcess daemon(state, "hardware: {mode: sim, sim: {scene: " + kScene +
                                  "}}\napi: {tls: {certificate: " + (state / "cert.pem").string() +
                                  ", key: " + (state / "other-key.pem").string() + "}}\n");
  try {
    daemon.start();
    FAIL() << "patrold started with a key that does not belong to its certificate";
  } catch (const std::runtime_error& e) {
    // OpenSSL checks the key against the certificate as it loads it.
    const std::string why = e.what();
    EXPECT_NE(why.find("other-key.pem: cannot load the TLS private key: key values mismatch"),
              std::string::npos)
        << why;
  }
}

}  // namespace
}  // namespace patrol::testing
