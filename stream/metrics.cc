// stream/metrics.cc
#include "stream/metrics.h"

#include <charconv>
#include <nlohmann/json.hpp>

#include "stream/session_manager.h"

namespace kinematch {

namespace {

void Metric(std::string* out, const char* name, const char* type,
            const char* help) {
  *out += "# HELP ";
  *out += name;
  *out += ' ';
  *out += help;
  *out += "\n# TYPE ";
  *out += name;
  *out += ' ';
  *out += type;
  *out += '\n';
}

void Value(std::string* out, const std::string& series, double v) {
  char buf[64];
  auto r = std::to_chars(buf, buf + sizeof(buf), v);
  *out += series;
  *out += ' ';
  out->append(buf, r.ptr);
  *out += '\n';
}

void Counter(std::string* out, const char* name, const char* help, uint64_t v) {
  Metric(out, name, "counter", help);
  Value(out, name, static_cast<double>(v));
}

void Counter(std::string* out, const char* name, const char* help, double v) {
  Metric(out, name, "counter", help);
  Value(out, name, v);
}

void Gauge(std::string* out, const char* name, const char* help, double v) {
  Metric(out, name, "gauge", help);
  Value(out, name, v);
}

// Seconds buckets over a microsecond histogram (bucket edges are
// multiples of 10 us, so each `le` counts samples below it). Fine below
// 10 ms, where the live path's latencies lie, so that a quantile read from
// the buckets (PromQL's histogram_quantile; `bench stream --client-process`)
// is within about a third of a bucket of the exact one.
void Histogram(std::string* out, const char* name, const char* help,
               const LatencyHistogram& h) {
  static const double kEdges[] = {0.0001, 0.0002, 0.0003, 0.0005, 0.00075,
                                  0.001,  0.0015, 0.002,  0.003,  0.005,
                                  0.0075, 0.01,   0.02,   0.05,   0.1};
  Metric(out, name, "histogram", help);
  const std::string base = name;
  for (double e : kEdges) {
    char le[32];
    auto r = std::to_chars(le, le + sizeof(le), e);
    Value(out, base + "_bucket{le=\"" + std::string(le, r.ptr) + "\"}",
          static_cast<double>(
              h.CountAtMost(static_cast<int64_t>(e * 1e6 + 0.5))));
  }
  Value(out, base + "_bucket{le=\"+Inf\"}", static_cast<double>(h.count()));
  Value(out, base + "_sum", static_cast<double>(h.sum_us()) / 1e6);
  Value(out, base + "_count", static_cast<double>(h.count()));
}

}  // namespace

std::string FormatPrometheus(const ServiceStats& s, bool ready,
                             const std::string& shard) {
  std::string out;
  out.reserve(8192);
  Metric(&out, "kinematch_info", "gauge", "constant 1, labelled by shard");
  Value(&out, "kinematch_info{shard=\"" + shard + "\"}", 1);
  Gauge(&out, "kinematch_ready",
        "1 once the index is loaded and the sockets are attached",
        ready ? 1 : 0);
  Counter(&out, "kinematch_frames_received_total",
          "messages received on the frame socket, every topic and shard",
          s.ingest.messages + s.frames_other_shard);
  Counter(&out, "kinematch_frames_other_shard_total",
          "frames of sessions another shard serves, dropped before decoding "
          "(not an error)",
          s.frames_other_shard);
  Counter(&out, "kinematch_frames_accepted_total",
          "frames fed to a session's analyser", s.ingest.frames_accepted);
  Metric(&out, "kinematch_frames_dropped_total", "counter",
         "frames of this shard's sessions dropped, by reason");
  for (int r = 0; r < static_cast<int>(DropReason::kCount); ++r) {
    Value(&out,
          std::string("kinematch_frames_dropped_total{reason=\"") +
              DropReasonName(static_cast<DropReason>(r)) + "\"}",
          static_cast<double>(s.ingest.drops[static_cast<size_t>(r)]));
  }
  Counter(&out, "kinematch_seq_gap_frames_total",
          "frames missing between accepted seqs (lost before serve)",
          s.ingest.seq_gap_frames);
  Gauge(&out, "kinematch_sessions", "live sessions",
        static_cast<double>(s.sessions_active));
  Counter(&out, "kinematch_sessions_created_total", "sessions started",
          s.ingest.sessions_created);
  Counter(&out, "kinematch_sessions_reset_total",
          "sessions restarted by a new skeleton or rate",
          s.ingest.sessions_reset);
  Counter(&out, "kinematch_sessions_expired_total",
          "sessions dropped after the idle timeout", s.ingest.sessions_expired);
  Counter(&out, "kinematch_intervals_closed_total", "kinetic intervals closed",
          s.ingest.intervals_closed);
  Counter(&out, "kinematch_match_requests_total", "searches scheduled",
          s.match_requests);
  Counter(&out, "kinematch_searches_total",
          "Database::Search calls (a MatchSet of --window-mode anchored or "
          "suffixes may search several windows)",
          s.searches);
  Counter(&out, "kinematch_events_published_total",
          "Recognition events sent (event.<session>)", s.events_published);
  Counter(&out, "kinematch_match_coalesced_total",
          "requests folded into a session's next window", s.match_coalesced);
  Counter(&out, "kinematch_matchsets_published_total", "MatchSets sent",
          s.matches_published);
  Counter(&out, "kinematch_matchsets_dropped_total",
          "MatchSets the publisher refused (--matches-nodrop and a full "
          "queue, or a socket error)",
          s.matches_dropped);
  Counter(&out, "kinematch_drained_messages_total",
          "messages ingested while draining on stop", s.drained_messages);
  Histogram(&out, "kinematch_latency_seconds",
            "frame arrival to MatchSet sent, service clock", s.latency);
  Histogram(&out, "kinematch_search_seconds", "Database::Search time",
            s.search_time);
  Histogram(&out, "kinematch_queue_wait_seconds",
            "a MatchSet's newest frame's arrival to its task's start (other "
            "sessions' tasks before it)",
            s.queue_wait);
  Histogram(&out, "kinematch_analysis_seconds",
            "a MatchSet's task: its frames fed to the analyser",
            s.analysis_time);
  Histogram(&out, "kinematch_window_seconds",
            "a MatchSet's task: building its window", s.window_time);
  Histogram(&out, "kinematch_publish_seconds",
            "a MatchSet's encoding and send, events included", s.publish_time);
  Histogram(&out, "kinematch_arrival_lag_seconds",
            "a MatchSet's newest frame's capture_time_us to its arrival "
            "(meaningful only for a source on this host's monotonic clock)",
            s.arrival_lag);
  Counter(&out, "kinematch_tasks_total", "session tasks the workers ran",
          s.tasks);
  Counter(&out, "kinematch_frames_analyzed_total",
          "frames those tasks fed to the analysers", s.frames_analyzed);
  Counter(&out, "kinematch_task_analysis_seconds_total",
          "those tasks' analysis time",
          static_cast<double>(s.task_analysis_us) / 1e6);
  Counter(&out, "kinematch_ingest_frames_analyzed_total",
          "frames the ingest thread analysed itself (their session had no "
          "task queued or running)",
          s.ingest_frames_analyzed);
  Counter(&out, "kinematch_ingest_analysis_seconds_total", "that analysis time",
          static_cast<double>(s.ingest_analysis_us) / 1e6);
  Gauge(&out, "kinematch_index_motions", "motions in the index served",
        static_cast<double>(s.index_motions));
  Gauge(&out, "kinematch_index_frames", "feature frames in the index served",
        static_cast<double>(s.index_frames));
  Counter(&out, "kinematch_index_swaps_total", "index reloads that took effect",
          s.index_swaps);
  return out;
}

std::string FormatSessionsJson(const std::vector<SessionInfo>& sessions,
                               const std::string& shard) {
  nlohmann::json list = nlohmann::json::array();
  for (const SessionInfo& i : sessions) {
    // Session names are client bytes: dump() escapes them (invalid UTF-8
    // is replaced, never echoed raw).
    list.push_back({{"name", i.name},
                    {"fps", i.fps},
                    {"joints", i.joints},
                    {"last_seq", i.last_seq},
                    {"source_frames", i.source_frames},
                    {"idle_seconds", i.idle_seconds}});
  }
  nlohmann::json doc = {{"shard", shard}, {"sessions", std::move(list)}};
  return doc.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) +
         "\n";
}

std::string FormatHttpPrometheus(const http::ServerStats& h) {
  std::string out;
  Counter(&out, "kinematch_http_connections_total", "HTTP connections accepted",
          h.connections);
  Gauge(&out, "kinematch_http_connections", "HTTP connections open",
        static_cast<double>(h.connections_open));
  Counter(&out, "kinematch_http_evicted_total",
          "connections closed to admit a newer one (at the bound)", h.evicted);
  Counter(&out, "kinematch_http_refused_total",
          "connections refused at the bound", h.refused);
  Counter(&out, "kinematch_http_requests_total", "requests answered",
          h.requests);
  Counter(&out, "kinematch_http_bad_requests_total",
          "requests refused (400, 404, 405, 413, 431)", h.bad_requests);
  Counter(&out, "kinematch_http_timeouts_total",
          "connections closed for a slow or idle client", h.timeouts);
  Gauge(&out, "kinematch_http_streams", "event streams and WebSockets open",
        static_cast<double>(h.streams_open));
  Counter(&out, "kinematch_http_streams_dropped_total",
          "event streams and WebSockets dropped as slow consumers",
          h.streams_dropped);
  Counter(&out, "kinematch_http_ws_messages_total",
          "WebSocket messages received", h.ws_messages_in);
  Counter(&out, "kinematch_http_ws_protocol_closed_total",
          "WebSockets closed for a message over the bound or a bad frame",
          h.ws_closed_protocol);
  return out;
}

HttpServer::HttpServer() = default;
HttpServer::~HttpServer() { Stop(); }

Status HttpServer::Start(const std::string& address, const std::string& shard,
                         const http::ServerOptions& options) {
  shard_ = shard;
  server_.Get("/metrics", [this](const http::Request&, http::Response* res) {
    const Service* s = service_.load();
    const ServiceStats stats = s != nullptr ? s->Snapshot() : ServiceStats();
    res->content_type = "text/plain; version=0.0.4; charset=utf-8";
    res->body = FormatPrometheus(stats, s != nullptr && s->ready(), shard_) +
                FormatHttpPrometheus(server_.stats());
  });
  server_.Get("/healthz", [this](const http::Request&, http::Response* res) {
    const Service* s = service_.load();
    const bool ok = s != nullptr && s->ready();
    res->status = ok ? 200 : 503;
    res->content_type = "text/plain";
    res->body = ok ? "ok\n" : "not ready\n";
  });
  server_.Get("/sessions", [this](const http::Request&, http::Response* res) {
    const Service* s = service_.load();
    res->content_type = "application/json";
    res->body = FormatSessionsJson(
        s != nullptr ? s->Sessions() : std::vector<SessionInfo>(), shard_);
  });
  if (Status st = server_.Start(address, options); !st.ok()) return st;
  port_ = server_.port();
  return Status::Ok();
}

void HttpServer::Stop() { server_.Stop(); }

}  // namespace kinematch
