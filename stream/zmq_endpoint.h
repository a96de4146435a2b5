// stream/zmq_endpoint.h: binding or connecting a ZeroMQ socket, shared by the
// subscriber and the publisher.
//
// Thread safety: as the socket's (one thread at a time).

#ifndef KINEMATCH_STREAM_ZMQ_ENDPOINT_H_
#define KINEMATCH_STREAM_ZMQ_ENDPOINT_H_

#include <string>
#include <zmq.hpp>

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

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_ZMQ_ENDPOINT_H_
