// stream/match_publisher.h: the ZeroMQ PUB edge (matches out of the service;
// also frames out of `kinematch replay`).
//
// Publish() sends [topic][payload] without ever blocking the caller unless
// asked to: with the default lossy PUB, ZeroMQ drops messages per
// subscriber once that subscriber's queue reaches the send high-water mark
// (a slow client loses its own messages, others are unaffected, nothing is
// counted here). With nodrop (ZMQ_XPUB_NODROP) a full queue makes the send
// fail instead, and Publish() counts the drop (or, with block = true, waits:
// the replayer's backpressure).
//
// With options.curve set the socket is a CURVE server (the service: only
// authorised subscribers get matches) or client (replay); stream/curve.h.
//
// Thread safety: Publish() may be called from several threads (a mutex
// serialises the socket); Open/Close from one.

#ifndef KINEMATCH_STREAM_MATCH_PUBLISHER_H_
#define KINEMATCH_STREAM_MATCH_PUBLISHER_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>

#include "core/status.h"
#include "core/thread_annotations.h"
#include "stream/curve.h"

namespace kinematch {

struct PublisherOptions {
  std::string endpoint;  // e.g. tcp://*:5556, tcp://127.0.0.1:*
  bool connect = false;  // connect (to an XSUB proxy) instead of bind
  int sndhwm = 1000;     // per-subscriber queue, messages
  bool nodrop = false;   // ZMQ_XPUB_NODROP: count drops instead of silent
  int linger_ms = 500;   // time Close() gives queued messages to leave
  CurveOptions curve;    // none by default (plain TCP)

  // An endpoint, sndhwm >= 0, linger_ms >= -1 (-1: wait forever), and valid
  // CURVE options.
  bool IsValid(std::string* error) const;
};

// Not copyable or movable: it owns the socket (docs/design.md, Copying).
class MatchPublisher {
 public:
  MatchPublisher();
  ~MatchPublisher();

  Status Open(const PublisherOptions& options);
  const std::string& endpoint() const { return endpoint_; }

  // False when the message was dropped (nodrop and a full queue, or a
  // socket error, both counted). block: retry until sent or Close().
  bool Publish(std::string_view topic, std::string_view payload,
               bool block = false);
  void Close();

  uint64_t sent() const { return sent_.load(); }
  uint64_t dropped() const { return dropped_.load(); }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_ PT_GUARDED_BY(mu_);
  Mutex mu_;  // serialises the socket
  std::string endpoint_;
  std::atomic<uint64_t> sent_{0};
  std::atomic<uint64_t> dropped_{0};
  std::atomic<bool> closing_{false};
};

// Frames out of the replayer use the same edge.
using FramePublisher = MatchPublisher;

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_MATCH_PUBLISHER_H_
