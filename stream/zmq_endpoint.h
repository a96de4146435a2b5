// stream/zmq_endpoint.h: binding or connecting a ZeroMQ socket, and opening
// one with its options and CURVE, shared by the subscriber and the publisher
// (EndpointSocket, EndpointOptionsValid); ZeroMQ's errors as Status, shared
// with the proxy and the shard router.
//
// Thread safety: as the socket's (one thread at a time).

#ifndef KINEMATCH_STREAM_ZMQ_ENDPOINT_H_
#define KINEMATCH_STREAM_ZMQ_ENDPOINT_H_

#include <string>
#include <zmq.hpp>

#include "core/status.h"
#include "stream/curve.h"

namespace kinematch {

// Connects `socket` to `endpoint` when `connect`, else binds it there.
// Returns the endpoint in use: the resolved one after a bind (a wildcard
// port "tcp://127.0.0.1:*" becomes the port the system chose).
// Throws zmq::error_t as the socket calls do; callers convert it to Status.
inline std::string AttachSocket(zmq::socket_t& socket,
                                const std::string& endpoint, bool connect) {
  if (connect) {
    socket.connect(endpoint);
    return endpoint;
  }
  socket.bind(endpoint);
  return socket.get(zmq::sockopt::last_endpoint);
}

// Runs `calls`, ZeroMQ socket calls that throw zmq::error_t, and returns Ok,
// or IoError naming `what` with ZeroMQ's message ("router backend
// tcp://127.0.0.1:5555: Address already in use").
template <typename Calls>
Status CatchZmq(const std::string& what, Calls calls) {
  try {
    calls();
  } catch (const zmq::error_t& e) {
    return Status::IoError(what + ": " + e.what());
  }
  return Status::Ok();
}

// Binds or connects one side of a device (Proxy, ShardRouter) on `endpoint`
// (AttachSocket) and puts the endpoint in use in *in_use. A ZeroMQ error is
// IoError naming the side and the endpoint, as CatchZmq(side + " " +
// endpoint).
inline Status AttachSide(const std::string& side, zmq::socket_t& socket,
                         const std::string& endpoint, bool connect,
                         std::string* in_use) {
  return CatchZmq(side + " " + endpoint,
                  [&] { *in_use = AttachSocket(socket, endpoint, connect); });
}

// The checks SubscriberOptions::IsValid and PublisherOptions::IsValid
// share, in this order: options.endpoint is set ("<name> is empty"), the
// queue bound `hwm` is >= 0 ("<hwm_name> must be >= 0 (0: no limit)"),
// `timeout_ms` is >= -1 (`timeout_error` otherwise), and options.curve is
// valid (CurveOptions::IsValid's message).
template <typename Options>
bool EndpointOptionsValid(const Options& options, const char* name,
                          const char* hwm_name, int hwm, int timeout_ms,
                          const char* timeout_error, std::string* error) {
  if (options.endpoint.empty()) {
    return InvalidOption(error, std::string(name) + " is empty");
  }
  if (hwm < 0) {
    return InvalidOption(error,
                         std::string(hwm_name) + " must be >= 0 (0: no limit)");
  }
  if (timeout_ms < -1) return InvalidOption(error, timeout_error);
  return options.curve.IsValid(error);
}

// A socket in a context of its own, with the ZAP handler that a CURVE server
// starts in that context: the state of FrameSubscriber and MatchPublisher.
// The members are destroyed socket first, then the handler, then the
// context.
struct EndpointSocket {
  explicit EndpointSocket(zmq::socket_type type) : socket(context, type) {}

  // Opens the socket on options.endpoint (SubscriberOptions,
  // PublisherOptions): checks the options (IsValid), starts the CURVE
  // server's ZAP handler (StartCurve), sets CURVE on the socket, then calls
  // configure(socket) for the socket's own options, then binds or connects
  // it (AttachSocket; the endpoint in use goes to *endpoint). An error names
  // the socket as `name` and the endpoint ("frames endpoint tcp://..."):
  // InvalidArgument for options that are not valid, IoError for ZeroMQ's.
  template <typename Options, typename Configure>
  Status Open(const Options& options, const char* name, Configure configure,
              std::string* endpoint) {
    const std::string what = std::string(name) + " " + options.endpoint;
    if (std::string e; !options.IsValid(&e)) {
      return Status::InvalidArgument(what + ": " + e);
    }
    if (Status st = StartCurve(options.curve, what, &context, &zap); !st.ok()) {
      return st;
    }
    Status st = CatchZmq(what, [&] {
      ApplyCurve(options.curve, &socket);
      configure(socket);
      *endpoint = AttachSocket(socket, options.endpoint, options.connect);
    });
    if (st.ok()) open = true;
    return st;
  }

  // Closes the socket (when open) and stops the ZAP handler; idempotent.
  void Close() {
    if (open) {
      socket.close();
      open = false;
    }
    zap.Stop();
  }

  zmq::context_t context{1};
  ZapHandler zap;  // CURVE server only; before the socket, after the context
  zmq::socket_t socket;
  bool open = false;
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_ZMQ_ENDPOINT_H_
