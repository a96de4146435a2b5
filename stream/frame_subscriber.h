// stream/frame_subscriber.h: the ZeroMQ SUB edge of the live service.
//
// Receives [topic][payload] multipart messages. By default it subscribes to
// every topic (so unknown topics reach the session manager and are counted
// rather than silently filtered) and hands out views of the last message, valid
// until the next Receive(). zmq::error_t never leaves this class: Open()
// returns a Status; Receive() reports a malformed multipart as kMalformed.
//
// With options.curve set the socket is a CURVE server (the service: only
// authorised publishers get frames in) or client (watch); stream/curve.h.
//
// Thread safety: not thread-safe; one thread owns a subscriber.

#ifndef KINEMATCH_STREAM_FRAME_SUBSCRIBER_H_
#define KINEMATCH_STREAM_FRAME_SUBSCRIBER_H_

#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"
#include "stream/curve.h"

namespace kinematch {

struct SubscriberOptions {
  std::string endpoint;  // e.g. tcp://127.0.0.1:5555, tcp://127.0.0.1:*
  bool connect = false;  // connect (to an XPUB proxy) instead of bind
  // Receive high-water mark, messages. Frames beyond it are dropped by
  // ZeroMQ; the session manager sees them as seq gaps.
  int rcvhwm = 100000;
  int poll_timeout_ms = 20;  // Receive() waits at most this long
  // Largest message accepted (ZMQ_MAXMSGSIZE), bytes; <= 0: no limit. A
  // frame of a 1000-joint rig with 256-byte names is about 270 KB; ZeroMQ
  // drops the connection of a peer that sends more (it reconnects), so one
  // client cannot make the service buffer gigabytes for a single message.
  int64_t max_message_bytes = int64_t{4} << 20;
  // Topic prefixes to subscribe to; empty = every topic (the service).
  std::vector<std::string> topics;
  CurveOptions curve;  // none by default (plain TCP)

  // An endpoint, rcvhwm >= 0, poll_timeout_ms >= -1 (-1: wait forever),
  // and valid CURVE options.
  bool IsValid(std::string* error) const;
};

// Not copyable or movable: it owns the socket (docs/design.md, Copying).
class FrameSubscriber {
 public:
  enum class Result { kMessage, kTimeout, kMalformed, kClosed };

  FrameSubscriber();
  ~FrameSubscriber();

  Status Open(const SubscriberOptions& options);
  // The endpoint actually bound (resolves tcp://host:* to the port chosen).
  const std::string& endpoint() const { return endpoint_; }

  // Waits up to poll_timeout_ms (wait = false: not at all, kTimeout when
  // nothing is queued). kMessage: *topic, *payload view the message until
  // the next call. kMalformed: a message that is not exactly two parts
  // (drained and discarded).
  Result Receive(std::string_view* topic, std::string_view* payload,
                 bool wait = true);
  void Close();

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::string endpoint_;
};

// Clients (kinematch watch, tests) read MatchSets through the same edge.
using MatchSubscriber = FrameSubscriber;

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_FRAME_SUBSCRIBER_H_
