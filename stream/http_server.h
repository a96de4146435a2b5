// stream/http_server.h: the one small HTTP/1.1 + WebSocket server behind
// `serve --http` (stream/metrics.h) and `watch --http`
// (tools/viewer/live_view.h), on Boost.Beast/Asio (Debian libboost-dev).
//
// One thread runs an io_context; every connection is asynchronous, so a slow
// reader, an idle keep-alive connection or an open event stream holds a
// socket and a few kilobytes, never a thread. Bounds (ServerOptions):
//   - a request's header is at most max_header_bytes (431 and close beyond);
//     it must arrive whole within request_timeout_seconds of the previous
//     response (or of the accept), or the connection is closed: one byte a
//     second does not keep it;
//   - a body: routes registered with Get() take none (a request to them
//     with Content-Length > 0 or chunked is answered 413, one with another
//     method 405, and closed, before any of the body is read); Post()
//     routes take at most max_body_bytes, refused (413) from Content-Length
//     before reading;
//   - malformed requests (bad method, HTTP/9.9, a TLS hello) are answered
//     400 at once and the connection closed;
//   - at most max_connections connections: at the bound, a new one evicts
//     the oldest connection that is still waiting for its request (event
//     streams and WebSockets are never evicted for it), or is closed at once
//     when there is none;
//   - at most max_streams event streams and WebSockets together (503
//     beyond);
//   - each stream's queue of unsent messages is at most max_queue_bytes and
//     max_queue_messages: a client that does not read is dropped, and the
//     reason logged and counted ("slow consumer"), rather than buffered;
//   - a WebSocket message is at most max_ws_message_bytes (closed with
//     1009 "message too big" beyond); a WebSocket that sends nothing, not
//     even a pong to the server's pings, for ws_idle_timeout_seconds is
//     closed (half-open connections).
// The address is a loopback one unless allow_any_address.
//
// Handlers run on the server's thread: they must be quick (copy a
// snapshot, format it). Peer::Send may be called from any thread.
//
// Thread safety: route registration and Start before serving; Stop from
// the thread that called Start; Peer methods from any thread; stats() from
// any.

#ifndef KINEMATCH_STREAM_HTTP_SERVER_H_
#define KINEMATCH_STREAM_HTTP_SERVER_H_

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "core/status.h"

namespace kinematch::http {

struct ServerOptions {
  size_t max_header_bytes = 16 << 10;
  size_t max_body_bytes = 64 << 10;  // Post() routes
  int max_connections = 512;
  int max_streams = 64;  // event streams + WebSockets
  // To receive one request header, from the accept or the previous
  // response (a keep-alive connection idle this long is closed).
  double request_timeout_seconds = 10;
  // To receive a Post() body, and to write a response.
  double io_timeout_seconds = 10;
  size_t max_queue_bytes = 16 << 20;  // per stream, unsent
  size_t max_queue_messages = 1024;   // per stream, unsent
  size_t max_ws_message_bytes = 1 << 20;
  double ws_idle_timeout_seconds = 30;  // pinged at half of it
  bool allow_any_address = false;       // else loopback only

  bool IsValid(std::string* error) const;
};

struct Request {
  std::string method;  // "GET"
  std::string path;    // "/a" (the target up to '?')
  std::string query;   // after '?', raw
  std::string body;
  std::string authorization;  // the Authorization header, "" when absent
  std::string peer;           // "127.0.0.1:54321"
};

struct Response {
  int status = 200;
  std::string content_type = "text/plain; charset=utf-8";
  std::string body;
  std::vector<std::pair<std::string, std::string>> headers;
};

using Handler = std::function<void(const Request&, Response*)>;

// An open event stream or WebSocket.
class Peer {
 public:
  virtual ~Peer() = default;
  // Queues one message (an event stream: bytes written as they are, e.g.
  // "event: x\ndata: ...\n\n"; a WebSocket: one text or binary message).
  // False when the peer is closed, or is dropped now because its queue
  // passed its bound.
  virtual bool Send(std::shared_ptr<const std::string> message,
                    bool binary = false) = 0;
  bool Send(std::string message, bool binary = false) {
    return Send(std::make_shared<const std::string>(std::move(message)),
                binary);
  }
  // Closes (a WebSocket with close code 1008 and `reason`, cut to 120
  // bytes); the reason is logged.
  virtual void Close(const std::string& reason) = 0;
  virtual bool open() const = 0;
  // Unique for the server's life.
  virtual uint64_t id() const = 0;
  virtual const std::string& peer_address() const = 0;
};

// Event streams (text/event-stream): on_open gets the peer once the
// response header is written; the stream ends when the client closes,
// Close() is called or the server stops.
using StreamHandler = std::function<void(const std::shared_ptr<Peer>&)>;

struct WebSocketHandler {
  // Optional: refuse the upgrade (fill *refusal, return false).
  std::function<bool(const Request&, Response* refusal)> accept;
  std::function<void(const std::shared_ptr<Peer>&)> on_open;
  // One whole message (text: binary == false). Runs on the server thread.
  std::function<void(const std::shared_ptr<Peer>&, std::string_view data,
                     bool binary)>
      on_message;
  // Once, with why ("client closed", "slow consumer: ...", ...).
  std::function<void(const std::shared_ptr<Peer>&, const std::string& reason)>
      on_close;
};

struct ServerStats {
  uint64_t connections = 0;         // accepted
  uint64_t connections_open = 0;    // now
  uint64_t evicted = 0;             // closed to admit a newer connection
  uint64_t refused = 0;             // 503: no room
  uint64_t requests = 0;            // answered by a handler
  uint64_t bad_requests = 0;        // 400, 404, 405, 413, 431
  uint64_t timeouts = 0;            // closed for a slow or idle client
  uint64_t streams_open = 0;        // now
  uint64_t streams_dropped = 0;     // slow consumers
  uint64_t ws_messages_in = 0;      // WebSocket messages received
  uint64_t ws_closed_protocol = 0;  // too big, bad frames
};

// Not copyable or movable: it owns the listening socket and the I/O threads
// (docs/design.md, Copying).
class Server {
 public:
  Server();
  ~Server();  // Stop()

  // Exact paths. Before Start().
  void Get(const std::string& path, Handler handler);
  void Post(const std::string& path, Handler handler);
  void Events(const std::string& path, StreamHandler on_open);
  void WebSocket(const std::string& path, WebSocketHandler handler);

  // address: "HOST:PORT" (PORT 0: a free one; HOST a name or an address,
  // IPv6 in brackets). InvalidArgument for a bad address or a non-loopback
  // one without allow_any_address; IoError when it cannot bind.
  Status Start(const std::string& address, const ServerOptions& options = {});
  // Closes every connection and joins the thread.
  void Stop();
  int port() const { return port_; }
  // Whether the bound address is a loopback one.
  bool loopback() const { return loopback_; }
  ServerStats stats() const;

  struct Impl;  // stream/http_server.cc's

 private:
  std::unique_ptr<Impl> impl_;
  int port_ = 0;
  bool loopback_ = true;
};

// "HOST:PORT" split; false when PORT is not 0..65535 or HOST is empty.
// "[::1]:80" gives host "::1".
bool SplitHostPort(const std::string& address, std::string* host, int* port);

}  // namespace kinematch::http

#endif  // KINEMATCH_STREAM_HTTP_SERVER_H_
