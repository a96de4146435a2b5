// tools/viewer/live_view.h: the live page behind `kinematch watch --http`.
//
// An HTTP server on a loopback address (stream/http_server.h: one
// asynchronous thread, so open event streams hold no worker) serving
//   /        the viewer page (tools/viewer) in live mode, with the current
//            state inline;
//   /events  Server-Sent Events: an "event: state" with the whole page state
//            (JSON) whenever it changed (at most 10 per second), and a
//            comment line every second to keep the connection open; one
//            pusher thread writes them to every open stream (a page that
//            does not read is dropped when its queue passes the bound);
//   /state   the current state as JSON.
// The state, per session, is what a mocap technician checks during a take:
// the actor's current skeleton (when the watch also subscribes to the frame
// stream), beside the current top matches (label, distance, matched window
// on the motion's timeline of kinetic intervals and Gaussian segments, and,
// given the index, the match's pose at the end of its matched window: the
// pose the service thinks corresponds to now), plus the last status
// messages (started, dropped and why, expired).
// A session the service expired (SessionStatus "expired") leaves the page
// (its status line stays in the log), and at most kMaxLiveSessions are kept:
// past that the least recently updated one is dropped, which the log (and
// stderr, the first time and every 1000th) says.
//
// Thread safety: the On* methods may be called from one thread while the
// server and pusher threads read; a mutex guards the state.

#ifndef KINEMATCH_TOOLS_VIEWER_LIVE_VIEW_H_
#define KINEMATCH_TOOLS_VIEWER_LIVE_VIEW_H_

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <map>
#include <memory>
#include <string>
#include <thread>
#include <vector>

#include "adapters/motion_io.h"
#include "adapters/wire/wire_codec.h"
#include "core/database.h"
#include "core/status.h"
#include "core/thread_annotations.h"
#include "tools/cli/json.h"

namespace kinematch::http {
class Server;
class Peer;
}  // namespace kinematch::http

namespace kinematch::tools {

// Sessions the live page keeps at most.
inline constexpr size_t kMaxLiveSessions = 256;

// Not copyable or movable: it owns the server and the pusher thread
// (docs/design.md, Copying).
class LiveView {
 public:
  LiveView();
  ~LiveView();

  // listen: "127.0.0.1:PORT" (PORT 0: any free port). db: optional index
  // (match poses and timelines); must outlive the view.
  // root: where the index's motion files are (full-body match poses; the
  // stored features otherwise).
  Status Start(const std::string& listen, const Database* db,
               const std::string& root = "", double amc_fps = kDefaultAmcFps);
  int port() const { return port_; }
  void Stop();

  void OnMatchSet(const MatchSetData& set);
  void OnStatus(const SessionStatusData& status);
  // A frame of the frame stream (skeleton mapped as the service does).
  void OnFrame(const FrameView& frame);

 private:
  struct SessionView {
    std::vector<int> mapping;  // body joint -> rig joint; empty: unmapped
    std::vector<std::string> names;
    // The current pose: kBodyJointCount x 3, body sizes (NaN: unknown);
    // empty: none yet.
    std::vector<float> pose;
    uint64_t seq = 0;
    MatchSetData matches;
    bool have_matches = false;
    std::string last_status;
    bool alert = false;    // last status: dropped or expired
    uint64_t touched = 0;  // of touch_clock_ at the last update
  };
  // The session's view, made when new (evicting the least recently updated
  // past kMaxLiveSessions), marked as updated now.
  SessionView& Touch(const std::string& name) REQUIRES(mu_);
  void Changed() REQUIRES(mu_);
  // state_ as of version_ (rebuilt only when something changed).
  void RefreshState() REQUIRES(mu_);
  std::string StateJson() REQUIRES(mu_);
  Json MatchFigure(const MatchData& m, int rank) REQUIRES(mu_);
  // The pusher thread: the state to every event stream on a change (at most
  // ten a second), a keepalive comment after a quiet second.
  void PushLoop();

  const Database* db_ = nullptr;
  std::unique_ptr<http::Server> server_;
  std::thread pusher_;
  int port_ = 0;
  Mutex peers_mu_;
  std::vector<std::shared_ptr<http::Peer>> peers_ GUARDED_BY(peers_mu_);

  Mutex mu_;
  std::condition_variable cv_;
  std::map<std::string, SessionView> sessions_ GUARDED_BY(mu_);
  uint64_t touch_clock_ GUARDED_BY(mu_) = 0;
  uint64_t evicted_ GUARDED_BY(mu_) = 0;
  std::deque<std::string> log_ GUARDED_BY(mu_);
  uint64_t version_ GUARDED_BY(mu_) = 0;
  std::string state_ GUARDED_BY(mu_) = "{}";
  uint64_t state_version_ GUARDED_BY(mu_) = 0;
  bool stopping_ GUARDED_BY(mu_) = false;
  std::map<std::string, int> motion_ids_;  // name -> db id
  std::string root_;
  double amc_fps_ = kDefaultAmcFps;
  struct Reloaded {
    bool ok = false;
    BodyMotion body;
    float ground = 0;
  };
  std::map<int, Reloaded> bodies_ GUARDED_BY(mu_);  // at most 64
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_VIEWER_LIVE_VIEW_H_
