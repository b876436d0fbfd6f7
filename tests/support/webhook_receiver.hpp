#pragma once

// A webhook receiver for tests: an HTTP server on a free loopback port that records every
// request and answers as the test tells it (status, delay, redirect).

#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <chrono>
#include <functional>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace patrol::testing {

class WebhookReceiver {
 public:
  struct Request {
    std::string target;
    std::map<std::string, std::string> headers;  ///< lower-case names
    std::string body;
  };
  struct Answer {
    int status = 204;
    std::chrono::milliseconds delay{0};
    std::string location;  ///< set with a 3xx status
  };

  /// Answers every request with 204.
  WebhookReceiver() : WebhookReceiver([](const Request&) { return Answer{204, {}, {}}; }) {}

  explicit WebhookReceiver(std::function<Answer(const Request&)> answer)
      : answer_(std::move(answer)),
        acceptor_(io_, {boost::asio::ip::make_address("127.0.0.1"), 0}) {
    thread_ = std::thread([this] { serve(); });
  }

  ~WebhookReceiver() {
    stopping_ = true;
    boost::system::error_code ec;
    boost::asio::ip::tcp::socket poke(io_);
    poke.connect(acceptor_.local_endpoint(), ec);  // unblocks accept()
    thread_.join();
  }

  unsigned short port() const { return acceptor_.local_endpoint().port(); }
  std::string url(const std::string& path = "/hook") const {
    return "http://127.0.0.1:" + std::to_string(port()) + path;
  }

  std::vector<Request> requests() const {
    std::lock_guard lock(mutex_);
    return requests_;
  }

 private:
  void serve() {
    namespace http = boost::beast::http;
    while (!stopping_) {
      boost::asio::ip::tcp::socket socket(io_);
      boost::system::error_code ec;
      acceptor_.accept(socket, ec);
      if (ec || stopping_) continue;
      boost::beast::flat_buffer buffer;
      http::request<http::string_body> req;
      http::read(socket, buffer, req, ec);
      if (ec) continue;
      Request r{std::string(req.target()), {}, req.body()};
      for (const auto& field : req) {
        std::string name(field.name_string());
        for (auto& c : name) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
        r.headers[name] = std::string(field.value());
      }
      const Answer a = answer_(r);
      {
        std::lock_guard lock(mutex_);
        requests_.push_back(r);
      }
      std::this_thread::sleep_for(a.delay);
      http::response<http::string_body> res{static_cast<http::status>(a.status), 11};
      if (!a.location.empty()) res.set(http::field::location, a.location);
      res.prepare_payload();
      http::write(socket, res, ec);
    }
  }

  std::function<Answer(const Request&)> answer_;
  boost::asio::io_context io_;
  boost::asio::ip::tcp::acceptor acceptor_;
  mutable std::mutex mutex_;
  std::vector<Request> requests_;
  bool stopping_ = false;
  std::thread thread_;
};

}  // namespace patrol::testing
