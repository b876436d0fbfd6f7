#pragma once

// Starts the real patrold binary on a free loopback port with a temporary state
// directory, and talks to it over HTTP and websocket as a client would.

#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <chrono>
#include <fstream>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <vector>

#include "../unit/storage/temp_dir.hpp"

namespace patrol::testing {

namespace http = boost::beast::http;

struct Reply {
  int status = 0;
  std::map<std::string, std::string> headers;  ///< lower-case names
  std::string body;
  nlohmann::json json() const { return nlohmann::json::parse(body); }
};

/// Runs `argv` to completion; its stdout.
inline std::string run_tool(const std::vector<std::string>& argv) {
  std::string command;
  for (const auto& a : argv) command += "'" + a + "' ";
  FILE* pipe = popen((command + "2>/dev/null").c_str(), "r");
  if (pipe == nullptr) throw std::runtime_error("cannot run " + command);
  std::string out;
  char buf[256];
  while (fgets(buf, sizeof buf, pipe) != nullptr) out += buf;
  if (pclose(pipe) != 0) throw std::runtime_error(command + " failed");
  while (!out.empty() && out.back() == '\n') out.pop_back();
  return out;
}

class DaemonProcess {
 public:
  /// `config` is YAML written to <state>/patrold.yaml; listen is 127.0.0.1:0.
  DaemonProcess(const TempDir& state, const std::string& config) : state_(state) {
    std::ofstream(state_ / "patrold.yaml") << config;
  }
  ~DaemonProcess() {
    if (pid_ > 0) {
      ::kill(pid_, SIGKILL);
      ::waitpid(pid_, nullptr, 0);
    }
  }

  /// Starts and waits for "listening on http(s)://127.0.0.1:PORT" in its log.
  void start() {
    log_ = state_ / ("patrold-" + std::to_string(starts_++) + ".log");
    pid_ = ::fork();
    if (pid_ == 0) {
      const std::string log = log_.string();
      std::freopen(log.c_str(), "w", stderr);
      const std::string config = (state_ / "patrold.yaml").string();
      const std::string dir = state_.path().string();
      ::execl(PATROLD_BINARY, PATROLD_BINARY, "--config", config.c_str(), "--listen", "127.0.0.1:0",
              "--state-dir", dir.c_str(), static_cast<char*>(nullptr));
      ::_exit(127);
    }
    const std::regex listening("listening on https?://127\\.0\\.0\\.1:([0-9]+)");
    for (int i = 0; i < 6000; ++i) {
      std::smatch m;
      const std::string text = log();
      if (std::regex_search(text, m, listening)) {
        port_ = static_cast<unsigned short>(std::stoi(m[1]));
        return;
      }
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = 0;
        throw std::runtime_error("patrold exited at start:\n" + text);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    throw std::runtime_error("patrold did not start within 60 s:\n" + log());
  }

  /// SIGTERM and the exit status (-1 when it had to be killed after 15 s).
  int terminate() {
    ::kill(pid_, SIGTERM);
    for (int i = 0; i < 1500; ++i) {
      int status = 0;
      if (::waitpid(pid_, &status, WNOHANG) == pid_) {
        pid_ = 0;
        return WIFEXITED(status) ? WEXITSTATUS(status) : 128 + WTERMSIG(status);
      }
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    return -1;
  }

  /// SIGKILL, as a power cut or the OOM killer would stop it.
  void kill_hard() {
    ::kill(pid_, SIGKILL);
    ::waitpid(pid_, nullptr, 0);
    pid_ = 0;
  }

  std::string log() const {
    std::ifstream in(log_);
    std::stringstream s;
    s << in.rdbuf();
    return s.str();
  }

  unsigned short port() const { return port_; }
  /// CPU seconds (user + system) the running daemon has used so far; -1 when unknown.
  double cpu_seconds() const {
    std::ifstream in("/proc/" + std::to_string(pid_) + "/stat");
    std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    const auto close = stat.rfind(')');
    if (close == std::string::npos) return -1.0;
    std::istringstream fields(stat.substr(close + 2));
    std::string f;
    double utime = 0, stime = 0;
    for (int i = 3; i <= 15 && fields >> f; ++i) {
      if (i == 14) utime = std::stod(f);
      if (i == 15) stime = std::stod(f);
    }
    return (utime + stime) / static_cast<double>(::sysconf(_SC_CLK_TCK));
  }
  std::filesystem::path database() const { return state_ / "patrol.db"; }

  Reply call(http::verb method, const std::string& target, const std::string& token = {},
             const std::string& body = {}) const {
    std::string raw = std::string(http::to_string(method)) + " " + target +
                      " HTTP/1.1\r\nHost: 127.0.0.1\r\nConnection: close\r\n";
    if (!token.empty()) raw += "Authorization: Bearer " + token + "\r\n";
    if (!body.empty() || method == http::verb::post) {
      raw += "Content-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
             "\r\n";
    }
    return send_raw(raw + "\r\n" + body);
  }

  /// Sends bytes as they are (for requests a client library would refuse to make).
  Reply send_raw(const std::string& raw) const { return send_raw(raw, {false}).front(); }
  /// The same for requests sent back to back on one connection: one reply per entry of
  /// `bodiless`, true where the request was a HEAD (its reply has headers only).
  std::vector<Reply> send_raw(const std::string& raw, const std::vector<bool>& bodiless) const {
    boost::asio::io_context io;
    boost::asio::ip::tcp::socket socket(io);
    socket.connect({boost::asio::ip::make_address("127.0.0.1"), port_});
    boost::beast::error_code ec;
    // The daemon may answer (413) and stop reading before all of it is sent.
    boost::asio::write(socket, boost::asio::buffer(raw), ec);
    boost::beast::flat_buffer buffer;
    std::vector<Reply> replies;
    for (const bool head : bodiless) {
      http::response_parser<http::string_body> parser;
      parser.body_limit(64 << 20);
      parser.skip(head);
      http::read(socket, buffer, parser, ec);
      if (ec) throw std::runtime_error("no answer: " + ec.message());
      Reply r;
      r.status = static_cast<int>(parser.get().result_int());
      for (const auto& f : parser.get()) {
        std::string name(f.name_string());
        for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        r.headers[name] = std::string(f.value());
      }
      r.body = parser.get().body();
      replies.push_back(std::move(r));
    }
    return replies;
  }

 private:
  const TempDir& state_;
  std::filesystem::path log_;
  int starts_ = 0;
  pid_t pid_ = 0;
  unsigned short port_ = 0;
};

/// Reads every event of the websocket on a thread of its own, with the time each arrived.
class EventReader {
 public:
  EventReader(unsigned short port, const std::string& ticket) : ws_(io_) {
    ws_.next_layer().connect({boost::asio::ip::make_address("127.0.0.1"), port});
    ws_.handshake("127.0.0.1", "/api/v1/events?since=0&ticket=" + ticket);
    thread_ = std::thread([this] {
      try {
        for (;;) {
          boost::beast::flat_buffer b;
          ws_.read(b);
          std::lock_guard lock(mutex_);
          events_.push_back(nlohmann::json::parse(boost::beast::buffers_to_string(b.data())));
          times_.push_back(std::chrono::steady_clock::now());
        }
      } catch (const std::exception&) {  // closed
      }
    });
  }
  ~EventReader() {
    boost::system::error_code ec;
    ws_.next_layer().shutdown(boost::asio::ip::tcp::socket::shutdown_both, ec);
    ws_.next_layer().close(ec);
    thread_.join();
  }
  EventReader(const EventReader&) = delete;
  EventReader& operator=(const EventReader&) = delete;
  std::vector<nlohmann::json> events() {
    std::lock_guard lock(mutex_);
    return events_;
  }
  /// When each of events() arrived.
  std::vector<std::chrono::steady_clock::time_point> times() {
    std::lock_guard lock(mutex_);
    return times_;
  }

 private:
  boost::asio::io_context io_;
  boost::beast::websocket::stream<boost::asio::ip::tcp::socket> ws_;
  std::mutex mutex_;
  std::vector<nlohmann::json> events_;
  std::vector<std::chrono::steady_clock::time_point> times_;
  std::thread thread_;
};

/// Polls a job until it ends (or `limit_s` passes); its last state.
inline nlohmann::json wait_job(const DaemonProcess& d, std::int64_t id, double limit_s,
                               const std::string& token = {}) {
  const auto t0 = std::chrono::steady_clock::now();
  nlohmann::json job;
  while (std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count() < limit_s) {
    job = d.call(http::verb::get, "/api/v1/jobs/" + std::to_string(id), token).json();
    const std::string state = job.value("state", "");
    if (state != "queued" && state != "running") return job;
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
  }
  return job;
}

}  // namespace patrol::testing
