// stream/http_server.cc: Boost.Beast stays inside this file (it compiles
// slowly; nothing else includes it).
#include "stream/http_server.h"

#include <spdlog/spdlog.h>

#include <boost/asio.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <boost/beast/websocket.hpp>
#include <charconv>
#include <chrono>
#include <cmath>
#include <deque>
#include <map>
#include <mutex>
#include <optional>
#include <thread>

namespace kinematch::http {

namespace net = boost::asio;
namespace beast = boost::beast;
namespace bhttp = boost::beast::http;
namespace bws = boost::beast::websocket;
using tcp = boost::asio::ip::tcp;
using error_code = boost::system::error_code;

bool ServerOptions::IsValid(std::string* error) const {
  auto fail = [&](const char* m) {
    if (error) *error = m;
    return false;
  };
  if (max_header_bytes < 1024) return fail("max header bytes must be >= 1024");
  if (max_connections < 1) return fail("max connections must be >= 1");
  if (max_streams < 0) return fail("max streams must be >= 0");
  if (!(request_timeout_seconds > 0) || !(io_timeout_seconds > 0) ||
      !(ws_idle_timeout_seconds > 0)) {
    return fail("timeouts must be > 0");
  }
  if (max_queue_messages < 1 || max_queue_bytes < 1) {
    return fail("stream queue bounds must be >= 1");
  }
  if (max_ws_message_bytes < 1) return fail("WebSocket message bound >= 1");
  return true;
}

bool SplitHostPort(const std::string& address, std::string* host, int* port) {
  const size_t colon = address.rfind(':');
  if (colon == std::string::npos || colon == 0) return false;
  std::string h = address.substr(0, colon);
  if (h.size() >= 2 && h.front() == '[' && h.back() == ']') {
    h = h.substr(1, h.size() - 2);
  }
  if (h.empty()) return false;
  int p = -1;
  const char* b = address.data() + colon + 1;
  const char* e = address.data() + address.size();
  auto r = std::from_chars(b, e, p);
  if (b == e || r.ec != std::errc() || r.ptr != e || p < 0 || p > 65535) {
    return false;
  }
  *host = h;
  *port = p;
  return true;
}

namespace {

std::chrono::milliseconds Ms(double seconds) {
  return std::chrono::milliseconds(
      static_cast<int64_t>(std::llround(seconds * 1000)));
}

std::string PeerOf(const tcp::socket& s) {
  error_code ec;
  const tcp::endpoint ep = s.remote_endpoint(ec);
  if (ec) return "?";
  return ep.address().to_string() + ":" + std::to_string(ep.port());
}

// Bytes a client sent after a refusal are read and dropped (up to this
// many, for up to 2 s) before the socket closes, so that the kernel does not
// answer them with a reset that destroys the refusal before it is read.
constexpr size_t kLingerBytes = 1 << 20;

}  // namespace

// Every connection, as the server tracks it (stop, eviction).
class Connection {
 public:
  virtual ~Connection() = default;
  // Closes the socket now (pending operations end with an error).
  virtual void Abort() = 0;
};

struct Route {
  enum Kind { kGet, kPost, kEvents, kWebSocket } kind = kGet;
  Handler handler;
  StreamHandler stream;
  WebSocketHandler ws;
};

struct Server::Impl {
  ServerOptions options;
  std::map<std::string, Route> routes;
  // Counters (written on the server thread, read anywhere).
  std::atomic<uint64_t> connections{0}, connections_open{0}, evicted{0},
      refused{0}, requests{0}, bad_requests{0}, timeouts{0}, streams_open{0},
      streams_dropped{0}, ws_messages_in{0}, ws_closed_protocol{0};
  std::atomic<uint64_t> next_peer_id{1};

  // Declared before the sockets that use it, so that it outlives them.
  net::io_context ioc{1};
  std::optional<net::executor_work_guard<net::io_context::executor_type>> work;
  std::optional<tcp::acceptor> acceptor;
  std::thread thread;
  // Server thread only: every connection; those waiting for a request
  // header, by when they began to wait (the oldest first: evicted first).
  uint64_t next_key = 1;
  std::map<uint64_t, std::weak_ptr<Connection>> all;
  std::map<uint64_t, std::weak_ptr<Connection>> waiting;
  bool stopping = false;

  void Accept();
};

namespace {

// What an event stream and a WebSocket share: the Peer and the Connection
// they are, their place in the server's counts and table, the bound on what
// is queued for them, and a finish that happens once, whatever ends them
// first (Finish; Abort is Finish("server stopping")).
class PeerSlot : public Peer, public Connection {
 public:
  bool open() const override { return open_.load(); }
  uint64_t id() const override { return id_; }
  const std::string& peer_address() const override { return peer_; }
  void Abort() override { Finish("server stopping"); }

 protected:
  PeerSlot(Server::Impl* s, std::string peer, uint64_t key)
      : s_(s),
        peer_(std::move(peer)),
        id_(s->next_peer_id.fetch_add(1)),
        key_(key) {}

  // Any thread: counts a message of `size` bytes into the queue. False when
  // that passes the bound: the first caller to see it (the slot is closed
  // to sends from then on) gets the reason in `why`, later ones nothing.
  bool Enqueue(size_t size, std::string* why) {
    if (!open_.load()) return false;
    const size_t bytes = queued_bytes_.fetch_add(size) + size;
    const size_t msgs = queued_msgs_.fetch_add(1) + 1;
    if (bytes <= s_->options.max_queue_bytes &&
        msgs <= s_->options.max_queue_messages) {
      return true;
    }
    if (open_.exchange(false)) {  // once, whichever thread sees it first
      s_->streams_dropped.fetch_add(1);
      *why = "slow consumer: " + std::to_string(msgs) + " messages, " +
             std::to_string(bytes) + " bytes unsent";
    }
    return false;
  }
  // Server thread: a message of `size` bytes has left the queue.
  void Dequeued(size_t size) {
    queued_bytes_.fetch_sub(size);
    queued_msgs_.fetch_sub(1);
  }
  // Server thread: the first call gives the slot's counts back, leaves the
  // server's table and logs a reason that is not a plain close (`what`
  // names the kind); true only then.
  bool Release(const char* what, const std::string& reason) {
    if (finished_) return false;
    finished_ = true;
    open_.store(false);
    s_->streams_open.fetch_sub(1);
    s_->connections_open.fetch_sub(1);
    s_->all.erase(key_);
    if (reason != "client closed" && reason != "server stopping") {
      spdlog::info("http: {} {} ({}) closed: {}", what, id_, peer_, reason);
    }
    return true;
  }

  // Server thread: ends the connection (once: Release), with `reason`.
  virtual void Finish(const std::string& reason) = 0;

  Server::Impl* s_;
  std::string peer_;
  uint64_t id_, key_;
  std::atomic<bool> open_{false};
  // Server thread only.
  bool finished_ = false;

 private:
  std::atomic<size_t> queued_bytes_{0}, queued_msgs_{0};
};

// An event stream: a raw socket after the response header.
class StreamPeer : public PeerSlot,
                   public std::enable_shared_from_this<StreamPeer> {
 public:
  StreamPeer(Server::Impl* s, tcp::socket socket, std::string peer,
             uint64_t key)
      : PeerSlot(s, std::move(peer), key),
        socket_(std::move(socket)),
        timer_(s->ioc) {}

  void Start(const StreamHandler& on_open) {
    s_->streams_open.fetch_add(1);
    open_.store(true);
    Send(std::make_shared<const std::string>(
             "HTTP/1.1 200 OK\r\nContent-Type: text/event-stream\r\n"
             "Cache-Control: no-cache\r\nConnection: close\r\n\r\n"),
         false);
    ReadLoop();
    if (on_open) on_open(shared_from_this());
  }

  bool Send(std::shared_ptr<const std::string> m, bool) override {
    if (m == nullptr) return false;
    std::string why;
    if (!Enqueue(m->size(), &why)) {
      if (!why.empty()) Close(why);
      return false;
    }
    net::post(s_->ioc, [self = shared_from_this(), m = std::move(m)] {
      if (self->finished_) return;
      self->queue_.push_back(m);
      if (!self->writing_) self->Write();
    });
    return true;
  }

  void Close(const std::string& reason) override {
    net::post(s_->ioc,
              [self = shared_from_this(), reason] { self->Finish(reason); });
  }

 private:
  void Write() {
    writing_ = true;
    timer_.expires_after(Ms(s_->options.io_timeout_seconds));
    timer_.async_wait([self = shared_from_this()](error_code ec) {
      if (!ec && self->writing_) {
        self->s_->timeouts.fetch_add(1);
        self->Finish("write timeout");
      }
    });
    net::async_write(socket_, net::buffer(*queue_.front()),
                     [self = shared_from_this()](error_code ec, size_t) {
                       self->OnWrite(ec);
                     });
  }
  void OnWrite(error_code ec) {
    writing_ = false;
    timer_.cancel();
    if (!queue_.empty()) {
      Dequeued(queue_.front()->size());
      queue_.pop_front();
    }
    if (ec) return Finish("write failed: " + ec.message());
    if (!finished_ && !queue_.empty()) Write();
  }
  // The client sends nothing on an event stream: a read ends when it
  // closes. What it sends anyway is dropped.
  void ReadLoop() {
    socket_.async_read_some(net::buffer(scratch_),
                            [self = shared_from_this()](error_code ec, size_t) {
                              if (ec) return self->Finish("client closed");
                              self->ReadLoop();
                            });
  }
  void Finish(const std::string& reason) override {
    if (!Release("event stream", reason)) return;
    error_code ec;
    timer_.cancel();
    socket_.shutdown(tcp::socket::shutdown_both, ec);
    socket_.close(ec);
  }

  tcp::socket socket_;
  net::steady_timer timer_;
  // Server thread only.
  std::deque<std::shared_ptr<const std::string>> queue_;
  bool writing_ = false;
  char scratch_[512];
};

class WsPeer : public PeerSlot, public std::enable_shared_from_this<WsPeer> {
 public:
  WsPeer(Server::Impl* s, beast::tcp_stream stream, std::string peer,
         uint64_t key, const WebSocketHandler* handler)
      : PeerSlot(s, std::move(peer), key),
        ws_(std::move(stream)),
        handler_(handler) {}

  void Start(bhttp::request<bhttp::string_body> req) {
    s_->streams_open.fetch_add(1);
    req_ = std::move(req);
    beast::get_lowest_layer(ws_).expires_never();
    bws::stream_base::timeout t;
    t.handshake_timeout = Ms(s_->options.io_timeout_seconds);
    t.idle_timeout = Ms(s_->options.ws_idle_timeout_seconds);
    t.keep_alive_pings = true;
    ws_.set_option(t);
    ws_.read_message_max(s_->options.max_ws_message_bytes);
    ws_.set_option(bws::stream_base::decorator([](bws::response_type& r) {
      r.set(bhttp::field::server, "kinematch");
    }));
    ws_.async_accept(req_, [self = shared_from_this()](error_code ec) {
      if (ec) return self->Finish("handshake failed: " + ec.message());
      self->open_.store(true);
      if (self->handler_->on_open) self->handler_->on_open(self);
      self->Read();
    });
  }

  bool Send(std::shared_ptr<const std::string> m, bool binary) override {
    if (m == nullptr) return false;
    std::string why;
    if (!Enqueue(m->size(), &why)) {
      if (!why.empty()) {
        net::post(s_->ioc,
                  [self = shared_from_this(), why] { self->Finish(why); });
      }
      return false;
    }
    net::post(s_->ioc, [self = shared_from_this(), m = std::move(m), binary] {
      if (self->finished_) return;
      self->queue_.push_back({m, binary});
      if (!self->writing_) self->Write();
    });
    return true;
  }

  // Closes after what is queued (close code 1008 and the reason).
  void Close(const std::string& reason) override {
    net::post(s_->ioc, [self = shared_from_this(), reason] {
      if (self->finished_ || self->closing_) return;
      self->closing_ = true;
      self->close_reason_ = reason.substr(0, 120);
      if (!self->writing_) self->SendClose();
    });
  }

 private:
  struct Out {
    std::shared_ptr<const std::string> m;
    bool binary;
  };
  void Read() {
    ws_.async_read(buffer_, [self = shared_from_this()](error_code ec, size_t) {
      self->OnRead(ec);
    });
  }
  void OnRead(error_code ec) {
    if (ec) {
      std::string why;
      if (ec == bws::error::closed) {
        why = "client closed";
      } else if (ec == bws::error::message_too_big ||
                 ec == bws::error::buffer_overflow) {
        s_->ws_closed_protocol.fetch_add(1);
        why = "message over " +
              std::to_string(s_->options.max_ws_message_bytes) + " bytes";
      } else if (ec == beast::error::timeout) {
        s_->timeouts.fetch_add(1);
        why = "idle: no data and no pong for " +
              std::to_string(s_->options.ws_idle_timeout_seconds) + " s";
      } else if (ec.category() ==
                     bws::make_error_code(bws::error::closed).category() ||
                 ec == bws::condition::protocol_violation) {
        s_->ws_closed_protocol.fetch_add(1);
        why = "protocol error: " + ec.message();
      } else {
        why = ec.message();
      }
      return Finish(why);
    }
    s_->ws_messages_in.fetch_add(1);
    const auto data = buffer_.data();
    if (handler_->on_message && !closing_) {
      handler_->on_message(
          shared_from_this(),
          std::string_view(static_cast<const char*>(data.data()), data.size()),
          !ws_.got_text());
    }
    buffer_.consume(buffer_.size());
    if (!finished_) Read();
  }
  void Write() {
    writing_ = true;
    ws_.binary(queue_.front().binary);
    ws_.async_write(net::buffer(*queue_.front().m),
                    [self = shared_from_this()](error_code ec, size_t) {
                      self->OnWrite(ec);
                    });
  }
  void OnWrite(error_code ec) {
    writing_ = false;
    if (!queue_.empty()) {
      Dequeued(queue_.front().m->size());
      queue_.pop_front();
    }
    if (ec) return Finish("write failed: " + ec.message());
    if (finished_) return;
    if (!queue_.empty()) return Write();
    if (closing_) SendClose();
  }
  void SendClose() {
    writing_ = true;  // no more writes
    ws_.async_close(
        bws::close_reason(bws::close_code::policy_error, close_reason_),
        [self = shared_from_this()](error_code) {
          self->Finish(self->close_reason_);
        });
  }
  void Finish(const std::string& reason) override {
    if (!Release("WebSocket", reason)) return;
    if (handler_->on_close) handler_->on_close(shared_from_this(), reason);
    error_code ec;
    beast::get_lowest_layer(ws_).socket().shutdown(tcp::socket::shutdown_both,
                                                   ec);
    beast::get_lowest_layer(ws_).socket().close(ec);
  }

  bws::stream<beast::tcp_stream> ws_;
  beast::flat_buffer buffer_;
  bhttp::request<bhttp::string_body> req_;
  const WebSocketHandler* handler_;
  // Server thread only.
  std::deque<Out> queue_;
  bool writing_ = false;
  bool closing_ = false;
  std::string close_reason_;
};

// One HTTP connection: requests in turn, until it closes or becomes an
// event stream or a WebSocket.
class HttpConnection : public Connection,
                       public std::enable_shared_from_this<HttpConnection> {
 public:
  HttpConnection(Server::Impl* s, tcp::socket socket, uint64_t key)
      : s_(s),
        stream_(std::move(socket)),
        buffer_(s->options.max_header_bytes + 4096),
        key_(key) {
    peer_ = PeerOf(stream_.socket());
  }
  void Start() { ReadHeader(); }
  void Abort() override {
    Unwait();
    Finish();
  }

 private:
  void Unwait() {
    if (wait_key_ != 0) s_->waiting.erase(wait_key_);
    wait_key_ = 0;
  }
  void Finish() {
    if (finished_) return;
    finished_ = true;
    Unwait();
    s_->connections_open.fetch_sub(1);
    s_->all.erase(key_);
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_both, ec);
    stream_.close();
  }
  void ReadHeader() {
    parser_.emplace();
    parser_->header_limit(
        static_cast<std::uint32_t>(s_->options.max_header_bytes));
    parser_->body_limit(s_->options.max_body_bytes);
    wait_key_ = s_->next_key++;
    s_->waiting[wait_key_] = weak_from_this();
    stream_.expires_after(Ms(s_->options.request_timeout_seconds));
    bhttp::async_read_header(
        stream_, buffer_, *parser_,
        [self = shared_from_this()](error_code ec, size_t) {
          self->OnHeader(ec);
        });
  }

  void OnHeader(error_code ec) {
    Unwait();
    if (finished_) return;
    if (ec) {
      if (ec == beast::error::timeout) {
        s_->timeouts.fetch_add(1);
        return Finish();
      }
      if (ec == bhttp::error::header_limit ||
          ec == beast::http::error::buffer_overflow) {
        return Refuse(431, "request header over " +
                               std::to_string(s_->options.max_header_bytes) +
                               " bytes\n");
      }
      if (ec == bhttp::error::body_limit) {
        return Refuse(413, "body over " +
                               std::to_string(s_->options.max_body_bytes) +
                               " bytes\n");
      }
      if (ec.category() ==
              bhttp::make_error_code(bhttp::error::end_of_stream).category() &&
          ec != bhttp::error::end_of_stream &&
          ec != bhttp::error::partial_message) {
        return Refuse(400, "bad request: " + ec.message() + "\n");
      }
      return Finish();  // closed, reset
    }
    const auto& req = parser_->get();
    const std::string target(req.target());
    const size_t q = target.find('?');
    const std::string path = target.substr(0, q);
    const bool has_body =
        parser_->chunked() ||
        (parser_->content_length() && *parser_->content_length() > 0);
    auto it = s_->routes.find(path);
    if (it == s_->routes.end()) {
      return Reply(404, "not found\n", has_body || !req.keep_alive());
    }
    const Route& route = it->second;
    const bool post = route.kind == Route::kPost;
    if (req.method() != (post ? bhttp::verb::post : bhttp::verb::get)) {
      return Reply(405, std::string(post ? "POST" : "GET") + " only\n",
                   has_body || !req.keep_alive(), post ? "POST" : "GET");
    }
    if (!post && has_body) {
      return Refuse(413, "this path takes no body\n");
    }
    if (post && parser_->content_length() &&
        *parser_->content_length() > s_->options.max_body_bytes) {
      return Refuse(413, "body over " +
                             std::to_string(s_->options.max_body_bytes) +
                             " bytes\n");
    }
    Request r;
    r.method = std::string(req.method_string());
    r.path = path;
    if (q != std::string::npos) r.query = target.substr(q + 1);
    r.authorization = std::string(req[bhttp::field::authorization]);
    r.peer = peer_;
    if (route.kind == Route::kEvents || route.kind == Route::kWebSocket) {
      if (route.kind == Route::kWebSocket && !bws::is_upgrade(req)) {
        return Reply(426, "WebSocket only (Upgrade: websocket)\n", true);
      }
      if (s_->streams_open.load() >=
          static_cast<uint64_t>(s_->options.max_streams)) {
        return Reply(503,
                     "too many open streams (" +
                         std::to_string(s_->options.max_streams) + ")\n",
                     true);
      }
      if (route.kind == Route::kWebSocket && route.ws.accept) {
        Response refusal;
        if (!route.ws.accept(r, &refusal)) {
          return Reply(refusal.status, refusal.body, true);
        }
      }
      return HandOff(route);
    }
    if (post) {
      stream_.expires_after(Ms(s_->options.io_timeout_seconds));
      bhttp::async_read(stream_, buffer_, *parser_,
                        [self = shared_from_this(), r = std::move(r)](
                            error_code ec, size_t) mutable {
                          if (ec == bhttp::error::body_limit) {
                            return self->Refuse(413, "body too large\n");
                          }
                          if (ec) return self->Finish();
                          r.body = std::move(self->parser_->get().body());
                          self->Handle(r);
                        });
      return;
    }
    Handle(r);
  }

  void Handle(const Request& r) {
    const Route& route = s_->routes.at(r.path);
    Response res;
    try {
      route.handler(r, &res);
    } catch (const std::exception& e) {
      spdlog::error("http: {} {}: {}", r.method, r.path, e.what());
      res = Response();
      res.status = 500;
      res.body = "internal error\n";
    }
    s_->requests.fetch_add(1);
    auto msg = std::make_shared<bhttp::response<bhttp::string_body>>();
    msg->version(11);
    msg->result(static_cast<unsigned>(res.status));
    msg->set(bhttp::field::content_type, res.content_type);
    for (const auto& [k, v] : res.headers) msg->set(k, v);
    msg->body() = std::move(res.body);
    msg->keep_alive(parser_->get().keep_alive());
    msg->prepare_payload();
    Send(msg, !msg->keep_alive());
  }

  // An answer that ends the connection (the request was not read whole).
  void Refuse(int status, const std::string& body) {
    s_->bad_requests.fetch_add(1);
    Reply(status, body, true, "", true);
  }
  void Reply(int status, const std::string& body, bool close,
             const std::string& allow = "", bool counted = false) {
    if (!counted && status >= 400) s_->bad_requests.fetch_add(1);
    auto msg = std::make_shared<bhttp::response<bhttp::string_body>>();
    msg->version(11);
    msg->result(static_cast<unsigned>(status));
    msg->set(bhttp::field::content_type, "text/plain; charset=utf-8");
    if (!allow.empty()) msg->set(bhttp::field::allow, allow);
    msg->body() = body;
    msg->keep_alive(!close);
    msg->prepare_payload();
    Send(msg, close);
  }
  void Send(std::shared_ptr<bhttp::response<bhttp::string_body>> msg,
            bool close) {
    stream_.expires_after(Ms(s_->options.io_timeout_seconds));
    bhttp::async_write(
        stream_, *msg,
        [self = shared_from_this(), msg, close](error_code ec, size_t) {
          if (ec) return self->Finish();
          if (close) return self->Linger();
          self->ReadHeader();
        });
  }
  // Half-closes, then reads and drops what the client still sends (at most
  // kLingerBytes, 2 s) so that the answer is not lost to a reset.
  void Linger() {
    error_code ec;
    stream_.socket().shutdown(tcp::socket::shutdown_send, ec);
    if (ec) return Finish();
    stream_.expires_after(std::chrono::seconds(2));
    LingerRead();
  }
  void LingerRead() {
    stream_.async_read_some(
        net::buffer(scratch_),
        [self = shared_from_this()](error_code ec, size_t n) {
          self->lingered_ += n;
          if (ec || self->lingered_ > kLingerBytes) return self->Finish();
          self->LingerRead();
        });
  }

  void HandOff(const Route& route) {
    if (finished_) return;
    finished_ = true;  // the peer owns the socket and the counts now
    if (route.kind == Route::kEvents) {
      auto peer = std::make_shared<StreamPeer>(s_, stream_.release_socket(),
                                               peer_, key_);
      s_->all[key_] = peer;
      peer->Start(route.stream);
    } else {
      auto peer = std::make_shared<WsPeer>(s_, std::move(stream_), peer_, key_,
                                           &route.ws);
      s_->all[key_] = peer;
      peer->Start(parser_->release());
    }
  }

  Server::Impl* s_;
  beast::tcp_stream stream_;
  beast::flat_buffer buffer_;
  std::optional<bhttp::request_parser<bhttp::string_body>> parser_;
  std::string peer_;
  uint64_t key_;
  uint64_t wait_key_ = 0;
  bool finished_ = false;
  size_t lingered_ = 0;
  char scratch_[4096];
};

}  // namespace

void Server::Impl::Accept() {
  acceptor->async_accept([this](error_code ec, tcp::socket socket) {
    if (ec) {
      if (ec == net::error::operation_aborted || stopping) return;
      // EMFILE and the like: try again shortly, do not spin.
      auto t = std::make_shared<net::steady_timer>(ioc);
      t->expires_after(std::chrono::milliseconds(50));
      t->async_wait([this, t](error_code) {
        if (!stopping) Accept();
      });
      return;
    }
    connections.fetch_add(1);
    if (connections_open.load() >=
        static_cast<uint64_t>(options.max_connections)) {
      std::shared_ptr<Connection> victim;
      while (!waiting.empty() && victim == nullptr) {
        victim = waiting.begin()->second.lock();
        waiting.erase(waiting.begin());
      }
      if (victim != nullptr) {
        evicted.fetch_add(1);
        victim->Abort();
      } else {
        refused.fetch_add(1);
        error_code ignored;
        socket.close(ignored);
        Accept();
        return;
      }
    }
    connections_open.fetch_add(1);
    // Small messages (events, MatchSets) go out at once, not after the
    // previous one's ACK (Nagle).
    error_code nodelay_ignored;
    socket.set_option(tcp::no_delay(true), nodelay_ignored);
    const uint64_t key = next_key++;
    auto c = std::make_shared<HttpConnection>(this, std::move(socket), key);
    all[key] = c;
    c->Start();
    Accept();
  });
}

Server::Server() : impl_(std::make_unique<Impl>()) {}
Server::~Server() { Stop(); }

void Server::Get(const std::string& path, Handler handler) {
  impl_->routes[path] = Route{Route::kGet, std::move(handler), {}, {}};
}
void Server::Post(const std::string& path, Handler handler) {
  impl_->routes[path] = Route{Route::kPost, std::move(handler), {}, {}};
}
void Server::Events(const std::string& path, StreamHandler on_open) {
  impl_->routes[path] = Route{Route::kEvents, {}, std::move(on_open), {}};
}
void Server::WebSocket(const std::string& path, WebSocketHandler handler) {
  impl_->routes[path] = Route{Route::kWebSocket, {}, {}, std::move(handler)};
}

Status Server::Start(const std::string& address, const ServerOptions& options) {
  if (impl_->thread.joinable()) {
    return Status::InvalidArgument("http server already started");
  }
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  std::string host;
  int port = 0;
  if (!SplitHostPort(address, &host, &port)) {
    return Status::InvalidArgument(
        "http address must be HOST:PORT with PORT 0-65535, e.g. "
        "127.0.0.1:9100 (got '" +
        address.substr(0, 64) + "')");
  }
  impl_->options = options;
  tcp::endpoint endpoint;
  {
    error_code ec;
    tcp::resolver resolver(impl_->ioc);
    auto results = resolver.resolve(host, std::to_string(port),
                                    tcp::resolver::passive, ec);
    if (ec || results.empty()) {
      return Status::InvalidArgument("http address '" + address.substr(0, 64) +
                                     "': cannot resolve " + host);
    }
    endpoint = results.begin()->endpoint();
    for (const auto& r : results) {  // prefer IPv4 (127.0.0.1 for localhost)
      if (r.endpoint().address().is_v4()) {
        endpoint = r.endpoint();
        break;
      }
    }
  }
  loopback_ = endpoint.address().is_loopback();
  if (!loopback_ && !options.allow_any_address) {
    return Status::InvalidArgument(
        "http serves on a loopback address (127.0.0.1, ::1, localhost) "
        "unless told otherwise (--http-any); got '" +
        address.substr(0, 64) + "'");
  }
  try {
    impl_->acceptor.emplace(impl_->ioc);
    impl_->acceptor->open(endpoint.protocol());
    impl_->acceptor->set_option(net::socket_base::reuse_address(true));
    impl_->acceptor->bind(endpoint);
    impl_->acceptor->listen(net::socket_base::max_listen_connections);
    port_ = impl_->acceptor->local_endpoint().port();
  } catch (const boost::system::system_error& e) {
    impl_->acceptor.reset();
    return Status::IoError("http: cannot listen on " + address.substr(0, 64) +
                           ": " + e.code().message());
  }
  impl_->stopping = false;
  impl_->work.emplace(net::make_work_guard(impl_->ioc));
  impl_->Accept();
  impl_->thread = std::thread([this] {
    for (;;) {
      try {
        impl_->ioc.run();
        return;
      } catch (const std::exception& e) {  // a handler threw: keep serving
        spdlog::error("http: {}", e.what());
      }
    }
  });
  return Status::Ok();
}

void Server::Stop() {
  if (!impl_ || !impl_->thread.joinable()) return;
  net::post(impl_->ioc, [s = impl_.get()] {
    s->stopping = true;
    error_code ec;
    if (s->acceptor) s->acceptor->close(ec);
    std::vector<std::shared_ptr<Connection>> open;
    for (auto& [key, weak] : s->all) {
      if (auto c = weak.lock()) open.push_back(std::move(c));
    }
    for (auto& c : open) c->Abort();
  });
  impl_->work.reset();
  // Aborted operations finish at once; a timer left behind must not hold
  // Stop for its whole period.
  for (int i = 0; i < 100 && !impl_->ioc.stopped(); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  impl_->ioc.stop();
  impl_->thread.join();
  impl_->all.clear();
  impl_->waiting.clear();
  impl_->acceptor.reset();
}

ServerStats Server::stats() const {
  ServerStats s;
  const Impl& i = *impl_;
  s.connections = i.connections.load();
  s.connections_open = i.connections_open.load();
  s.evicted = i.evicted.load();
  s.refused = i.refused.load();
  s.requests = i.requests.load();
  s.bad_requests = i.bad_requests.load();
  s.timeouts = i.timeouts.load();
  s.streams_open = i.streams_open.load();
  s.streams_dropped = i.streams_dropped.load();
  s.ws_messages_in = i.ws_messages_in.load();
  s.ws_closed_protocol = i.ws_closed_protocol.load();
  return s;
}

}  // namespace kinematch::http
