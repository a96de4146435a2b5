// stream/proxy.h: the XSUB/XPUB forwarder behind `kinematch proxy`.
//
// A thin wrapper of zmq_proxy_steerable: publishers (replay, cameras, or the
// match PUBs of N `serve --shard` processes) connect to the XSUB frontend,
// subscribers (the shards' frame SUBs, or watch clients) connect to the XPUB
// backend; subscriptions travel back upstream, so a publisher only sends
// what some subscriber wants. The counters are libzmq's own (the STATISTICS
// command of the steerable proxy's control socket): messages and bytes
// received and sent on each side (a multipart [topic][payload] message
// counts once, its bytes are both parts).
// The backend's XPUB drops a subscriber's messages once its queue holds
// `hwm` messages, as any PUB does; those are not counted here (compare
// frontend.in with the subscribers' own counts).
//
// Thread safety: Start/Stop from one thread; Counters() from any.

#ifndef KINEMATCH_STREAM_PROXY_H_
#define KINEMATCH_STREAM_PROXY_H_

#include <cstdint>
#include <memory>
#include <string>

#include "core/status.h"
#include "core/thread_annotations.h"
#include "stream/zmq_device.h"

namespace kinematch {

struct ProxyOptions {
  std::string frontend;  // XSUB, e.g. tcp://127.0.0.1:5555 (publishers)
  std::string backend;   // XPUB, e.g. tcp://127.0.0.1:5556 (subscribers)
  bool frontend_connect = false;  // connect instead of bind (chained proxies)
  bool backend_connect = false;
  int hwm = 100000;  // messages queued per peer, both sides

  // Both endpoints set, hwm >= 0 (0: no limit), and not one endpoint for
  // both sides (the same ipc:// path, or tcp:// port on loopback: it would
  // forward to itself). Start() also refuses a side that connects to the
  // other's bound endpoint (a loopback host or a wildcard's resolved port);
  // another local address of the machine is not recognised.
  bool IsValid(std::string* error) const;
};

struct ProxySideCounters {
  uint64_t in_messages = 0, in_bytes = 0, out_messages = 0, out_bytes = 0;
};

struct ProxyCounters {
  ProxySideCounters frontend;  // in: published parts; out: subscriptions
  ProxySideCounters backend;   // in: subscriptions; out: forwarded parts
};

// Not copyable or movable: it owns the sockets and the forwarding thread
// (docs/design.md, Copying).
class Proxy : public ZmqDevice {
 public:
  Proxy();
  ~Proxy();  // Stop()

  // Binds (or connects) both sides and starts forwarding in a thread.
  // Stop() (ZmqDevice) ends forwarding and closes the sockets.
  Status Start(const ProxyOptions& options);

  // Zero before Start and after Stop (the last figures are kept).
  ProxyCounters Counters();

 private:
  // The last figures (Counters), then TERMINATE on the steering socket.
  void Interrupt() override;
  void Close() override;

  struct Impl;
  std::unique_ptr<Impl> impl_;
  Mutex control_mu_;  // serialises the steering socket (impl_->steer)
  ProxyCounters last_ GUARDED_BY(control_mu_);
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_PROXY_H_
