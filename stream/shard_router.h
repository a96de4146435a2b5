// stream/shard_router.h: the routing step of `kinematch proxy
// --route-shards N`, between the frame sources and N `serve --shard I/N
// --routed-frames` processes.
//
// Sources publish "frame.<session>" to the XSUB frontend, exactly as to a
// plain proxy or a single service. The router receives each frame once and
// republishes it on the XPUB backend as "frame.<I>.<session>", I =
// ShardOf(session, N) (stream/shard.h: FNV-1a 64 of the session name, mod
// N); each shard subscribes to "frame.<I>." only, so the XPUB sends a frame
// to the one shard that owns its session and no other shard receives,
// wakes for or decodes it. The payload part is moved, not copied. A message
// whose topic is not a frame topic goes out unchanged (whoever subscribed
// to it gets it); a message that is not exactly [topic][payload] is dropped
// and counted.
//
// Upstream the frontend subscribes to every topic (a source sends each
// frame once, to the router); the subscriptions arriving on the backend
// are read and counted, not forwarded.
//
// Thread safety: Start/Stop from one thread; Counters() from any.

#ifndef KINEMATCH_STREAM_SHARD_ROUTER_H_
#define KINEMATCH_STREAM_SHARD_ROUTER_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <vector>

#include "core/status.h"
#include "core/thread_annotations.h"
#include "stream/zmq_device.h"

namespace kinematch {

struct ShardRouterOptions {
  std::string frontend;  // XSUB, e.g. tcp://*:5555 (sources)
  std::string backend;   // XPUB, e.g. tcp://*:5556 (the shards)
  bool frontend_connect = false;
  bool backend_connect = false;
  int shards = 1;    // N, in [1, 4096] (ShardSpec's range)
  int hwm = 100000;  // messages queued per peer, both sides; 0: no limit

  bool IsValid(std::string* error) const;
};

struct ShardRouterCounters {
  uint64_t in_messages = 0;      // [topic][payload] messages from the sources
  uint64_t in_bytes = 0;         // their bytes, both parts
  std::vector<uint64_t> routed;  // frames republished for shard I
  uint64_t passed = 0;           // not frame topics: forwarded unchanged
  uint64_t malformed = 0;        // not two parts: dropped
  uint64_t subscriptions = 0;    // (un)subscribe messages from the backend
};

// Not copyable or movable: it owns the sockets and the routing thread
// (docs/design.md, Copying).
class ShardRouter : public ZmqDevice {
 public:
  ShardRouter();
  ~ShardRouter();  // Stop()

  // Binds (or connects) both sides and starts routing in a thread. Stop()
  // (ZmqDevice) ends routing and closes the sockets.
  Status Start(const ShardRouterOptions& options);

  // Counts since Start (kept after Stop).
  ShardRouterCounters Counters() const;

 private:
  void Loop();
  // Sets stop_, which Loop reads at least every 50 ms.
  void Interrupt() override;
  void Close() override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::atomic<bool> stop_{false};
  int shards_ = 0;
  // Written by the routing thread, a wake-up's batch under one lock (as
  // Bridge's stats); Counters() copies it.
  mutable Mutex counts_mu_;
  ShardRouterCounters counts_ GUARDED_BY(counts_mu_);
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_SHARD_ROUTER_H_
