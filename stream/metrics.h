// stream/metrics.h: `serve --http`: /metrics, /healthz and /sessions.
//
// /metrics is the Prometheus text format (version 0.0.4) of a
// ServiceStats snapshot (FormatPrometheus, a pure function the tests check
// against the counters); /healthz answers 200 "ok" once the service is
// ready (index loaded, sockets attached) and 503 before and while stopping;
// /sessions is JSON of the live sessions (FormatSessionsJson). The server
// (stream/http_server.h: one asynchronous thread, bounded headers, bodies,
// connections and timeouts; loopback unless options.allow_any_address)
// reads the service only through Snapshot(), Sessions() and ready(), so a
// scrape never blocks ingest for longer than a snapshot copy. More routes
// (`GET /ws`, tools/cli/ws_gateway.h) go on routes() before Start().
//
// Thread safety: Start/Stop/set_service from one thread.

#ifndef KINEMATCH_STREAM_METRICS_H_
#define KINEMATCH_STREAM_METRICS_H_

#include <atomic>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "stream/http_server.h"
#include "stream/service.h"

namespace kinematch {

// The Prometheus exposition of `stats` (shard: "I/N", "0/1" unsharded).
std::string FormatPrometheus(const ServiceStats& stats, bool ready,
                             const std::string& shard);
// The HTTP server's own counters (kinematch_http_*), after the service's on
// /metrics.
std::string FormatHttpPrometheus(const http::ServerStats& stats);
// {"shard": "I/N", "sessions": [{"name", "fps", "joints", "last_seq",
// "source_frames", "idle_seconds"}, ...]}.
std::string FormatSessionsJson(const std::vector<SessionInfo>& sessions,
                               const std::string& shard);

// Not copyable or movable: it owns the HTTP server (docs/design.md, Copying).
class HttpServer {
 public:
  HttpServer();
  ~HttpServer();

  // address: "HOST:PORT" (PORT 0 picks a free one; HOST loopback unless
  // options.allow_any_address). Serves 503 until set_service() names a
  // ready service.
  Status Start(const std::string& address, const std::string& shard,
               const http::ServerOptions& options = {});
  void set_service(const Service* service) { service_.store(service); }
  void Stop();
  int port() const { return port_; }
  // The server, to add routes before Start().
  http::Server* routes() { return &server_; }
  http::ServerStats stats() const { return server_.stats(); }

 private:
  http::Server server_;
  std::atomic<const Service*> service_{nullptr};
  std::string shard_;
  int port_ = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_METRICS_H_
