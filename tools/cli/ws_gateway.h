// tools/cli/ws_gateway.h: `GET /ws` on `serve --http`: a WebSocket client is
// one more source and one more subscriber of the service, not a second
// service. docs/wire.md "JSON over WebSocket" is the prose spec.
//
// In (client -> service), one message each:
//   {"type":"frame","session":S,"seq":N,"fps":F,"positions":[x,y,z,...],
//    "skeleton":{"joints":[names],"parents":[ints]},"capture_time_us":T}
//       (skeleton on a session's first frame and when the rig changes, as on
//       the wire; capture_time_us optional), or a binary message holding a
//       KMW1 Frame Envelope as ZeroMQ clients send it. Either becomes the
//       wire Envelope of topic frame.<session> and goes into the service
//       with Service::Inject on the HTTP server's thread (no socket, no
//       thread between), so the service's validation, limits, session
//       table and drop reasons apply as to any ZeroMQ client, and its
//       SessionStatus tells the subscribers why a frame was dropped;
//   {"type":"subscribe","session":PREFIX}, {"type":"unsubscribe",...}:
//       the sessions whose names start with PREFIX ("" = all), at most
//       max_subscriptions per client.
// Out (service -> client): the service's MatchSets, SessionStatus and
//   Recognition events of the subscribed sessions, handed over by the
//   service as it publishes them (ServiceOptions::local_sink, on the
//   publishing worker's thread: converted to JSON there, only when a client
//   wants it, and queued to the HTTP thread's writes), each one text message
//   of exactly the JSON of `watch --json` (tools/cli/wire_json.h); and the
//   gateway's own replies: {"type":"subscribed","session":P},
//   {"type":"unsubscribed","session":P}, {"type":"error","error":WHY}.
// So a frame takes the hops a ZeroMQ one does (network thread, then a
// worker), and so does a MatchSet (worker, then network thread).
// A message the gateway refuses (malformed JSON, a missing field, too many
// subscriptions, a binary message that is not a Frame) gets an error
// reply; after max_refusals of them the client is closed ("too many refused
// messages"). Size, queue and idle bounds are the HTTP server's
// (stream/http_server.h): a client that does not read is dropped as a slow
// consumer, never buffered without bound, and never slows the service.
// With CURVE on (either service endpoint a CURVE server), /ws is refused
// (403) unless the HTTP server is bound to a loopback address: CURVE
// authenticates ZeroMQ clients, and the WebSocket has no keys, so only
// local processes may use it. /ws answers 503 until Start.
//
// Thread safety: Prepare, Register, Start, Stop from one thread; the
// handlers run on the HTTP server's thread, the sink on the service's.

#ifndef KINEMATCH_TOOLS_CLI_WS_GATEWAY_H_
#define KINEMATCH_TOOLS_CLI_WS_GATEWAY_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "adapters/wire/wire_codec.h"
#include "core/status.h"
#include "core/thread_annotations.h"
#include "stream/http_server.h"
#include "stream/service.h"
#include "tools/cli/ws_request.h"

namespace kinematch::tools {

struct WsGatewayOptions {
  size_t max_subscriptions = 64;  // per client
  int max_refusals = 100;         // error replies before the client closes
};

struct WsGatewayStats {
  uint64_t clients = 0;        // WebSockets opened
  uint64_t frames_json = 0;    // JSON frames forwarded
  uint64_t frames_binary = 0;  // binary Envelopes forwarded
  uint64_t refused = 0;        // messages answered with an error
  uint64_t relayed = 0;        // messages sent to clients (all clients)
  uint64_t send_failed = 0;    // frames the service did not take (stopped)
};

// Not copyable or movable: the HTTP server's WebSocket handlers hold its
// address (docs/design.md, Copying).
class WsGateway {
 public:
  explicit WsGateway(const WsGatewayOptions& options = {});
  ~WsGateway();  // Stop()

  // Before the Service is made from *service: sets its local_sink to the
  // gateway's relay and notes whether CURVE is on.
  void Prepare(ServiceOptions* service);
  // GET /ws on `server` (before the server's Start; must outlive the
  // gateway's use, i.e. stop the server before the gateway).
  void Register(http::Server* server);
  // After Service::Start: /ws opens, frames go to `service` (which must
  // outlive the HTTP server's handlers: stop the server before destroying
  // the service).
  void Start(Service* service);
  // Stops relaying and closes the clients (either order with the service's
  // and the server's Stop is safe).
  void Stop();
  bool ready() const { return ready_.load(); }
  WsGatewayStats stats() const;

 private:
  struct Client {
    std::shared_ptr<http::Peer> peer;
    std::vector<std::string> prefixes;
    int refusals = 0;
  };
  void OnMessage(const std::shared_ptr<http::Peer>& peer, std::string_view data,
                 bool binary);
  // An error reply; closes the client after max_refusals.
  void Refuse(const std::shared_ptr<http::Peer>& peer, const std::string& why);
  // A JSON message; "" when done, else why it was refused.
  std::string OnJson(const std::shared_ptr<http::Peer>& peer,
                     std::string_view text);
  // A frame Envelope into the service.
  bool Forward(std::string_view session, std::string_view envelope);
  // ServiceOptions::local_sink: one published message to its subscribers.
  void OnPublished(std::string_view topic, std::string_view payload);
  // Adds n to one counter of stats_ (from any thread).
  void Count(uint64_t WsGatewayStats::*counter, uint64_t n = 1);

  WsGatewayOptions options_;
  http::Server* server_ = nullptr;
  bool curve_ = false;
  std::atomic<Service*> service_{nullptr};
  std::atomic<bool> ready_{false};
  // Server thread only: reused for every JSON frame.
  WireEncoder encoder_;
  WsRequest request_;
  std::string topic_;

  Mutex mu_;
  std::map<uint64_t, Client> clients_ GUARDED_BY(mu_);

  mutable Mutex stats_mu_;
  WsGatewayStats stats_ GUARDED_BY(stats_mu_);
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_WS_GATEWAY_H_
