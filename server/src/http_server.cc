#include "xins/server/http_server.h"

#include <optional>

#include <boost/asio/dispatch.hpp>
#include <boost/asio/steady_timer.hpp>
#include <boost/asio/ip/address.hpp>
#include <boost/asio/ssl.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/ssl.hpp>
#include <boost/beast/version.hpp>

#include "absl/strings/ascii.h"
#include "absl/strings/str_cat.h"
#include "xins/server/status.h"

namespace xins::server {

namespace beast = boost::beast;
namespace http = beast::http;
using tcp = boost::asio::ip::tcp;

std::string HttpRequest::Header(const std::string& lower_name) const {
  auto it = headers.find(lower_name);
  return it == headers.end() ? std::string() : it->second;
}

namespace {

using RequestParser = http::request_parser<http::string_body>;

void SetLimits(const HttpServer::Limits& limits, RequestParser* parser) {
  parser->header_limit(static_cast<std::uint32_t>(limits.header_bytes));
  parser->body_limit(limits.body_bytes);
}

// A request we could not parse: 4xx with a JSON body (the connection then closes).
HttpResponse BadRequest(beast::error_code ec) {
  const bool too_big = ec == http::error::body_limit || ec == http::error::header_limit ||
                       ec == http::error::buffer_overflow;
  const std::string message = absl::StrCat("bad HTTP request: ", ec.message());
  HttpResponse r;
  r.status = too_big ? 413 : 400;
  r.body = JsonErrorBody(
      too_big ? absl::ResourceExhaustedError(message) : absl::InvalidArgumentError(message),
      r.status);
  return r;
}

HttpRequest ToHttpRequest(const http::request<http::string_body>& msg) {
  HttpRequest req;
  req.method = std::string(msg.method_string());
  req.target = std::string(msg.target());
  const auto q = req.target.find('?');
  req.path = req.target.substr(0, q);
  if (q != std::string::npos) req.query = req.target.substr(q + 1);
  for (const auto& field : msg) {
    req.headers[absl::AsciiStrToLower(std::string(field.name_string()))] =
        std::string(field.value());
  }
  req.body = msg.body();
  return req;
}

// The connection's remote IP address; empty if the socket is already gone.
std::string PeerAddress(const tcp::socket& socket) {
  boost::system::error_code ec;
  const tcp::endpoint remote = socket.remote_endpoint(ec);
  return ec ? std::string() : remote.address().to_string();
}

using TlsStream = beast::ssl_stream<beast::tcp_stream>;

// One connection: plain (Stream = beast::tcp_stream) or TLS (TlsStream, handshake first).
template <typename Stream>
class Connection : public std::enable_shared_from_this<Connection<Stream>> {
 public:
  Connection(tcp::socket socket, const AsyncHttpRouter* router, HttpServer::Limits limits,
             std::shared_ptr<const std::atomic<bool>> stopping)
      : peer_(PeerAddress(socket)),
        stream_(std::move(socket)),
        router_(router),
        limits_(limits),
        stopping_(std::move(stopping)) {}
  Connection(tcp::socket socket, boost::asio::ssl::context* tls, const AsyncHttpRouter* router,
             HttpServer::Limits limits, std::shared_ptr<const std::atomic<bool>> stopping)
      : peer_(PeerAddress(socket)),
        stream_(std::move(socket), *tls),
        router_(router),
        limits_(limits),
        stopping_(std::move(stopping)) {}

  void Start() {
    if constexpr (std::is_same_v<Stream, TlsStream>) {
      Expire();
      stream_.async_handshake(boost::asio::ssl::stream_base::server,
                              [self = this->shared_from_this()](beast::error_code ec) {
                                if (ec) return self->Close();  // not TLS, or a bad hello
                                self->Read();
                              });
    } else {
      Read();
    }
  }

 private:
  void Expire() {
    beast::get_lowest_layer(stream_).expires_after(
        std::chrono::seconds(limits_.request_timeout_s));
  }

  void Read() {
    parser_.emplace();
    SetLimits(limits_, &*parser_);
    Expire();
    http::async_read(stream_, buffer_, *parser_,
                     [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                       self->OnRead(ec);
                     });
  }

  void OnRead(beast::error_code ec) {
    if (ec == http::error::end_of_stream || ec == beast::error::timeout ||
        ec == boost::asio::error::operation_aborted || ec == boost::asio::error::connection_reset ||
        ec == boost::asio::error::eof || ec == boost::asio::ssl::error::stream_truncated) {
      Close();
      return;
    }
    if (ec) {
      Write(BadRequest(ec), /*keep_alive=*/false, /*version=*/11);
      return;
    }
    const auto& msg = parser_->get();
    HttpRequest req = ToHttpRequest(msg);
    req.peer = peer_;
    const bool keep_alive = msg.keep_alive();
    const unsigned version = msg.version();
    // The responder may run on another thread: the write goes back to this connection's
    // executor. It keeps the connection alive until it has run.
    (*router_)(req, [self = this->shared_from_this(), keep_alive, version](HttpResponse r) {
      auto executor = self->stream_.get_executor();
      boost::asio::dispatch(executor, [self, keep_alive, version, r = std::move(r)] {
        self->Write(r, keep_alive, version);
      });
    });
  }

  void Write(const HttpResponse& r, bool keep_alive, unsigned version) {
    if (r.next_event) {
      StartEvents(r, version);
      return;
    }
    auto res = std::make_shared<http::response<http::string_body>>(
        static_cast<http::status>(r.status), version);
    res->set(http::field::server, "xinsd");
    res->set(http::field::content_type, r.content_type);
    for (const auto& [k, v] : r.headers) res->set(k, v);
    res->keep_alive(keep_alive);
    res->body() = r.body;
    res->prepare_payload();
    Expire();
    http::async_write(stream_, *res,
                      [self = this->shared_from_this(), res, keep_alive](beast::error_code ec,
                                                                         std::size_t) {
                        if (ec || !keep_alive) {
                          self->Close();
                          return;
                        }
                        self->Read();
                      });
  }

  // Server-sent events (HttpResponse::next_event): the header, then one chunk an event, until
  // the source or the server ends it or a write fails; then the last chunk and the close.
  void StartEvents(const HttpResponse& r, unsigned version) {
    next_event_ = r.next_event;
    event_interval_ = r.event_interval;
    timer_.emplace(stream_.get_executor());
    events_ = std::make_shared<http::response<http::empty_body>>(
        static_cast<http::status>(r.status), version);
    events_->set(http::field::server, "xinsd");
    events_->set(http::field::content_type, "text/event-stream");
    events_->set(http::field::cache_control, "no-cache");
    for (const auto& [k, v] : r.headers) events_->set(k, v);
    events_->keep_alive(false);
    events_->chunked(true);
    serializer_.emplace(*events_);
    Expire();
    http::async_write_header(stream_, *serializer_,
                             [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
                               if (ec) return self->Close();
                               self->NextEvent();
                             });
  }

  void NextEvent() {
    std::optional<std::string> data;
    if (!stopping_->load()) data = next_event_();
    if (!data) {
      chunk_.clear();
      Expire();
      boost::asio::async_write(stream_, http::make_chunk_last(),
                               [self = this->shared_from_this()](beast::error_code, std::size_t) {
                                 self->Close();
                               });
      return;
    }
    chunk_ = absl::StrCat("data: ", *data, "\n\n");
    Expire();
    boost::asio::async_write(
        stream_, http::make_chunk(boost::asio::buffer(chunk_)),
        [self = this->shared_from_this()](beast::error_code ec, std::size_t) {
          if (ec) return self->Close();
          beast::get_lowest_layer(self->stream_).expires_never();
          self->timer_->expires_after(self->event_interval_);
          self->timer_->async_wait([self](beast::error_code wait) {
            if (wait) return self->Close();
            self->NextEvent();
          });
        });
  }

  void Close() {
    beast::error_code ignored;
    auto& socket = beast::get_lowest_layer(stream_).socket();
    socket.shutdown(tcp::socket::shutdown_both, ignored);
    socket.close(ignored);
  }

  const std::string peer_;  // before stream_, which takes the socket
  Stream stream_;
  beast::flat_buffer buffer_;
  std::optional<RequestParser> parser_;
  const AsyncHttpRouter* router_;
  HttpServer::Limits limits_;
  const std::shared_ptr<const std::atomic<bool>> stopping_;
  // An event stream's state (StartEvents).
  std::function<std::optional<std::string>()> next_event_;
  std::chrono::milliseconds event_interval_{1000};
  std::optional<boost::asio::steady_timer> timer_;
  std::shared_ptr<http::response<http::empty_body>> events_;
  std::optional<http::response_serializer<http::empty_body>> serializer_;
  std::string chunk_;
};

}  // namespace

std::variant<HttpRequest, HttpResponse> ParseHttpRequest(std::string_view bytes,
                                                         const HttpServer::Limits& limits) {
  RequestParser parser;
  SetLimits(limits, &parser);
  parser.eager(true);
  beast::error_code ec;
  size_t used = 0;
  while (!parser.is_done() && used < bytes.size()) {
    used += parser.put(boost::asio::buffer(bytes.data() + used, bytes.size() - used), ec);
    if (ec == http::error::need_more) break;  // incomplete: the end of input decides below
    if (ec) return BadRequest(ec);
  }
  if (!parser.got_some()) return BadRequest(http::error::partial_message);  // no bytes at all
  if (!parser.is_done()) {
    ec = {};
    parser.put_eof(ec);
    if (ec || !parser.is_done()) {
      return BadRequest(ec ? ec : beast::error_code(http::error::partial_message));
    }
  }
  return ToHttpRequest(parser.get());
}

HttpServer::HttpServer(boost::asio::io_context* io, AsyncHttpRouter router, Limits limits)
    : io_(io), router_(std::move(router)), limits_(limits) {}

HttpServer::HttpServer(boost::asio::io_context* io, HttpRouter router, Limits limits)
    : HttpServer(
          io,
          AsyncHttpRouter([router = std::move(router)](const HttpRequest& req,
                                                       HttpResponder respond) {
            respond(router(req));
          }),
          limits) {}

HttpServer::~HttpServer() = default;

absl::StatusOr<std::shared_ptr<boost::asio::ssl::context>> MakeTlsContext(
    const std::string& cert_chain_pem, const std::string& private_key_pem) {
  auto tls = std::make_shared<boost::asio::ssl::context>(boost::asio::ssl::context::tls_server);
  tls->set_options(boost::asio::ssl::context::default_workarounds |
                   boost::asio::ssl::context::no_sslv2 | boost::asio::ssl::context::no_sslv3 |
                   boost::asio::ssl::context::no_tlsv1 | boost::asio::ssl::context::no_tlsv1_1 |
                   boost::asio::ssl::context::single_dh_use);
  boost::system::error_code ec;
  tls->use_certificate_chain(boost::asio::buffer(cert_chain_pem), ec);
  if (ec) {
    return absl::InvalidArgumentError(
        absl::StrCat("the TLS certificate is not a PEM certificate chain: ", ec.message()));
  }
  tls->use_private_key(boost::asio::buffer(private_key_pem), boost::asio::ssl::context::pem, ec);
  if (ec) {
    return absl::InvalidArgumentError(absl::StrCat(
        "the TLS key is not a PEM private key matching the certificate: ", ec.message()));
  }
  return tls;
}

absl::StatusOr<int> HttpServer::Listen(const std::string& host, int port) {
  boost::system::error_code ec;
  tcp::resolver resolver(*io_);
  auto results = resolver.resolve(host, std::to_string(port), ec);
  if (ec || results.empty()) {
    return absl::InvalidArgumentError(
        absl::StrCat("cannot resolve HTTP listen host '", host, "': ", ec.message()));
  }
  const tcp::endpoint endpoint = results.begin()->endpoint();
  auto acceptor = std::make_unique<tcp::acceptor>(*io_);
  acceptor->open(endpoint.protocol(), ec);
  if (!ec) acceptor->set_option(boost::asio::socket_base::reuse_address(true), ec);
  if (!ec) acceptor->bind(endpoint, ec);
  if (!ec) acceptor->listen(boost::asio::socket_base::max_listen_connections, ec);
  if (ec) {
    return absl::UnavailableError(absl::StrCat("cannot listen for HTTP on ", host, ":", port,
                                               ": ", ec.message(),
                                               " (is another xinsd running? pick another "
                                               "--http-listen port)"));
  }
  const int bound = acceptor->local_endpoint().port();
  acceptor_ = std::move(acceptor);
  Accept();
  return bound;
}

void HttpServer::Accept() {
  acceptor_->async_accept([this](beast::error_code ec, tcp::socket socket) {
    if (ec == boost::asio::error::operation_aborted || !acceptor_->is_open()) return;
    if (!ec && tls_) {
      std::make_shared<Connection<TlsStream>>(std::move(socket), tls_.get(), &router_, limits_,
                                              stopping_)
          ->Start();
    } else if (!ec) {
      std::make_shared<Connection<beast::tcp_stream>>(std::move(socket), &router_, limits_,
                                                      stopping_)
          ->Start();
    }
    Accept();
  });
}

void HttpServer::Stop() {
  stopping_->store(true);
  if (!acceptor_) return;
  boost::asio::post(*io_, [this] {
    boost::system::error_code ignored;
    acceptor_->close(ignored);
  });
}

}  // namespace xins::server
