// A small HTTP/1.1 server on Boost.Beast, running on a Boost.Asio io_context; HTTPS only
// once EnableTls has its certificate (OpenSSL through Boost.Asio's ssl::context; the TLS
// handshake gets the same time limit as a request).
//
// Each connection reads requests (header limit 16 KiB, body limit 8 MiB, 30 s per request, so
// a slow client cannot hold a connection open) and answers each with the router's response,
// keeping the connection alive when the client asks. Malformed requests get 400 with a JSON
// body. The router runs on the io_context thread: it must not block for long. An asynchronous
// router gets a responder instead, which it may call later from any thread (exactly once): the
// connection waits for it without holding the io thread, so long work runs elsewhere (the
// worker pool) and the response is written when it is done.
#ifndef XINS_SERVER_HTTP_SERVER_H_
#define XINS_SERVER_HTTP_SERVER_H_

#include <atomic>
#include <chrono>
#include <functional>
#include <map>
#include <memory>
#include <optional>
#include <string>
#include <string_view>
#include <variant>

#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>

#include "absl/status/statusor.h"

namespace boost::asio::ssl {
class context;
}  // namespace boost::asio::ssl

namespace xins::server {

struct HttpRequest {
  std::string method;  // "GET", "POST", ...
  std::string target;  // path and query, as sent
  std::string path;    // target without the query
  std::string query;
  std::map<std::string, std::string> headers;  // lower-case names
  std::string body;
  std::string peer;  // the TCP peer's IP address

  std::string Header(const std::string& lower_name) const;
};

struct HttpResponse {
  int status = 200;
  std::string content_type = "application/json";
  std::string body;
  std::map<std::string, std::string> headers;
  // Server-sent events instead of a body (text/event-stream, chunked): next_event is called on
  // the connection's thread at once and then every event_interval, and each text it returns
  // goes out as one event ("data: <text>\n\n"; the text must hold no newline). The stream
  // ends when it returns nullopt, the client goes away or stops reading (a write that takes
  // longer than the request timeout), or the server stops; the connection closes then.
  std::function<std::optional<std::string>()> next_event;
  std::chrono::milliseconds event_interval{1000};
};

using HttpRouter = std::function<HttpResponse(const HttpRequest&)>;
// Call once, from any thread.
using HttpResponder = std::function<void(HttpResponse)>;
using AsyncHttpRouter = std::function<void(const HttpRequest&, HttpResponder)>;

class HttpServer {
 public:
  struct Limits {
    size_t header_bytes = 16 * 1024;
    size_t body_bytes = 8 * 1024 * 1024;
    int request_timeout_s = 30;
  };

  HttpServer(boost::asio::io_context* io, AsyncHttpRouter router, Limits limits);
  HttpServer(boost::asio::io_context* io, AsyncHttpRouter router)
      : HttpServer(io, std::move(router), Limits{}) {}
  HttpServer(boost::asio::io_context* io, HttpRouter router, Limits limits);
  HttpServer(boost::asio::io_context* io, HttpRouter router)
      : HttpServer(io, std::move(router), Limits{}) {}
  ~HttpServer();

  // Serve HTTPS only, with `tls` (MakeTlsContext). Call before Listen.
  void EnableTls(std::shared_ptr<boost::asio::ssl::context> tls) { tls_ = std::move(tls); }

  // Binds and starts accepting. Returns the bound port (useful with port 0).
  absl::StatusOr<int> Listen(const std::string& host, int port);

  // Stops accepting; open connections finish their current request and close (an event stream
  // at its next event).
  void Stop();

 private:
  void Accept();

  boost::asio::io_context* io_;
  AsyncHttpRouter router_;
  Limits limits_;
  std::shared_ptr<boost::asio::ssl::context> tls_;  // null: plain HTTP
  std::unique_ptr<boost::asio::ip::tcp::acceptor> acceptor_;
  // Set by Stop; the connections' event streams end when they see it.
  std::shared_ptr<std::atomic<bool>> stopping_ = std::make_shared<std::atomic<bool>>(false);
};

// A TLS server context (TLS 1.2 or newer) for this PEM certificate chain and private key;
// INVALID_ARGUMENT saying which one OpenSSL refuses.
absl::StatusOr<std::shared_ptr<boost::asio::ssl::context>> MakeTlsContext(
    const std::string& cert_chain_pem, const std::string& private_key_pem);

// One request from `bytes` (all of it, as a connection would read it), under `limits`: the
// request, or the response a connection gives bytes that are not one (400 malformed or
// incomplete, 413 over a header or body limit, with a JSON error body). For tests and the fuzz
// target; connections parse the same way.
std::variant<HttpRequest, HttpResponse> ParseHttpRequest(std::string_view bytes,
                                                         const HttpServer::Limits& limits);

}  // namespace xins::server

#endif  // XINS_SERVER_HTTP_SERVER_H_
