// tools/cli/ws_gateway.cc
#include "tools/cli/ws_gateway.h"

#include <spdlog/spdlog.h>

#include <algorithm>

#include "adapters/wire/wire_codec.h"
#include "tools/cli/json.h"
#include "tools/cli/wire_json.h"
#include "tools/cli/ws_request.h"

namespace kinematch::tools {

namespace {

std::string Cut(std::string_view s, size_t n) {
  return std::string(s.substr(0, n)) + (s.size() > n ? "..." : "");
}

bool StartsWith(std::string_view s, std::string_view prefix) {
  return s.substr(0, prefix.size()) == prefix;
}

// The session a published message's topic names ("match.S", "status.S",
// "event.S"); false for another topic.
bool TopicSession(std::string_view topic, std::string_view* session) {
  for (std::string_view prefix :
       {kMatchTopicPrefix, kStatusTopicPrefix, kEventTopicPrefix}) {
    if (StartsWith(topic, prefix)) {
      *session = topic.substr(prefix.size());
      return true;
    }
  }
  return false;
}

}  // namespace

WsGateway::WsGateway(const WsGatewayOptions& options) : options_(options) {}

WsGateway::~WsGateway() { Stop(); }

void WsGateway::Prepare(ServiceOptions* service) {
  curve_ =
      service->frames.curve.is_server() || service->matches.curve.is_server();
  service->local_sink = [this](std::string_view topic,
                               std::string_view payload) {
    OnPublished(topic, payload);
  };
}

void WsGateway::Register(http::Server* server) {
  server_ = server;
  http::WebSocketHandler h;
  h.accept = [this](const http::Request&, http::Response* refusal) {
    if (curve_ && !server_->loopback()) {
      refusal->status = 403;
      refusal->body =
          "WebSocket refused: CURVE is on and --http is not a loopback "
          "address (docs/clients.md)\n";
      return false;
    }
    if (!ready_.load()) {
      refusal->status = 503;
      refusal->body = "WebSocket not available: the service is not ready\n";
      return false;
    }
    return true;
  };
  h.on_open = [this](const std::shared_ptr<http::Peer>& peer) {
    Count(&WsGatewayStats::clients);
    MutexLock lock(&mu_);
    clients_[peer->id()].peer = peer;
  };
  h.on_message = [this](const std::shared_ptr<http::Peer>& peer,
                        std::string_view data,
                        bool binary) { OnMessage(peer, data, binary); };
  h.on_close = [this](const std::shared_ptr<http::Peer>& peer,
                      const std::string&) {
    MutexLock lock(&mu_);
    clients_.erase(peer->id());
  };
  server->WebSocket("/ws", std::move(h));
}

void WsGateway::Start(Service* service) {
  service_.store(service);
  ready_.store(true);
}

void WsGateway::Stop() {
  ready_.store(false);
  MutexLock lock(&mu_);
  for (auto& [id, c] : clients_) c.peer->Close("server stopping");
  clients_.clear();
}

WsGatewayStats WsGateway::stats() const {
  MutexLock lock(&stats_mu_);
  return stats_;
}

void WsGateway::Count(uint64_t WsGatewayStats::*counter, uint64_t n) {
  MutexLock lock(&stats_mu_);
  stats_.*counter += n;
}

bool WsGateway::Forward(std::string_view session, std::string_view envelope) {
  Service* service = service_.load();
  topic_.assign(kFrameTopicPrefix.data(), kFrameTopicPrefix.size());
  topic_ += session;
  if (ready_.load() && service != nullptr &&
      service->Inject(topic_, envelope)) {
    return true;
  }
  Count(&WsGatewayStats::send_failed);
  return false;
}

void WsGateway::Refuse(const std::shared_ptr<http::Peer>& peer,
                       const std::string& why) {
  Count(&WsGatewayStats::refused);
  int refusals = 0;
  {
    MutexLock lock(&mu_);
    auto it = clients_.find(peer->id());
    if (it != clients_.end()) refusals = ++it->second.refusals;
  }
  peer->Send(JsonDump(Json{{"type", "error"}, {"error", why}}));
  if (refusals >= options_.max_refusals) {
    peer->Close("too many refused messages (" + std::to_string(refusals) + ")");
  }
}

void WsGateway::OnMessage(const std::shared_ptr<http::Peer>& peer,
                          std::string_view data, bool binary) {
  if (!binary) {
    if (std::string why = OnJson(peer, data); !why.empty()) Refuse(peer, why);
    return;
  }
  FrameView frame;
  if (Status st = DecodeFrame(data.data(), data.size(), &frame); !st.ok()) {
    return Refuse(peer, "a binary message must be a KMW1 Frame Envelope: " +
                            Cut(st.message(), 200));
  }
  if (Forward(frame.session, data)) Count(&WsGatewayStats::frames_binary);
}

std::string WsGateway::OnJson(const std::shared_ptr<http::Peer>& peer,
                              std::string_view text) {
  WsRequest& r = request_;  // server thread only: buffers reused
  if (std::string why = ParseWsRequest(text, &r); !why.empty()) return why;
  if (r.kind == WsRequest::Kind::kFrame) {
    if (Forward(r.session, encoder_.EncodeFrame(r.frame()))) {
      Count(&WsGatewayStats::frames_json);
    }
    return "";
  }
  const bool subscribe = r.kind == WsRequest::Kind::kSubscribe;
  {
    MutexLock lock(&mu_);
    auto it = clients_.find(peer->id());
    if (it == clients_.end()) return "";  // closed meanwhile
    std::vector<std::string>& p = it->second.prefixes;
    auto found = std::find(p.begin(), p.end(), r.session);
    if (subscribe && found == p.end()) {
      if (p.size() >= options_.max_subscriptions) {
        return "too many subscriptions (at most " +
               std::to_string(options_.max_subscriptions) + ")";
      }
      p.push_back(r.session);
    } else if (!subscribe && found != p.end()) {
      p.erase(found);
    }
  }
  peer->Send(JsonDump(Json{{"type", subscribe ? "subscribed" : "unsubscribed"},
                           {"session", r.session}}));
  return "";
}

void WsGateway::OnPublished(std::string_view topic, std::string_view payload) {
  if (!ready_.load(std::memory_order_relaxed)) return;
  std::string_view session;
  if (!TopicSession(topic, &session)) return;
  // Per publishing thread: who wants it, and its JSON (made only then).
  thread_local std::vector<std::shared_ptr<http::Peer>> to;
  thread_local std::string json, name;
  {
    MutexLock lock(&mu_);
    for (auto& [id, c] : clients_) {
      for (const std::string& p : c.prefixes) {
        if (StartsWith(session, p)) {
          to.push_back(c.peer);
          break;
        }
      }
    }
  }
  if (to.empty()) return;
  if (WireMessageJson(payload, &json, &name)) {
    auto message = std::make_shared<const std::string>(json);
    uint64_t relayed = 0;
    for (const std::shared_ptr<http::Peer>& peer : to) {
      if (peer->Send(message)) ++relayed;
    }
    Count(&WsGatewayStats::relayed, relayed);
  }
  to.clear();  // holds no peer past the call
}

}  // namespace kinematch::tools
