// stream/zmq_device.h: what the two ZeroMQ devices (stream/proxy.h,
// stream/shard_router.h) share: an XSUB frontend, where the publishers
// connect, and an XPUB backend, where the subscribers connect, each bound or
// connected at Start (the device's own), the endpoints in use, and the
// thread that moves messages from one side to the other until Stop.
//
// A device stops in its own way (Interrupt: the proxy's steering socket, the
// router's flag) and then closes its sockets (Close); Stop() is the order
// both follow, so running() is false only once the thread has returned and
// the sockets are closed.
//
// Thread safety: Start, Stop, running() and the endpoints from one thread.

#ifndef KINEMATCH_STREAM_ZMQ_DEVICE_H_
#define KINEMATCH_STREAM_ZMQ_DEVICE_H_

#include <string>
#include <thread>

namespace kinematch {

class ZmqDevice {
 public:
  // Makes the thread return (Interrupt), joins it, closes the sockets
  // (Close); idempotent.
  void Stop() {
    if (!running()) return;
    Interrupt();
    thread_.join();
    Close();
  }
  bool running() const { return thread_.joinable(); }

  // Resolved endpoints (ephemeral ports filled in).
  const std::string& frontend_endpoint() const { return frontend_endpoint_; }
  const std::string& backend_endpoint() const { return backend_endpoint_; }

 protected:
  ZmqDevice() = default;
  // REQUIRES: !running(). A device's own destructor calls Stop(), while its
  // Interrupt and Close can still run.
  ~ZmqDevice() = default;

  // Stop(), while the thread runs: makes it return soon.
  virtual void Interrupt() = 0;
  // Stop(), after the thread has returned: closes the sockets.
  virtual void Close() = 0;

  std::thread thread_;  // started by the device's Start
  std::string frontend_endpoint_, backend_endpoint_;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_ZMQ_DEVICE_H_
