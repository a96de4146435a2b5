// stream/frame_subscriber.cc
#include "stream/frame_subscriber.h"

#include <zmq.hpp>

#include "stream/zmq_endpoint.h"

namespace kinematch {

struct FrameSubscriber::Impl : EndpointSocket {
  Impl() : EndpointSocket(zmq::socket_type::sub) {}
  zmq::message_t topic;
  zmq::message_t payload;
  zmq::message_t extra;
};

FrameSubscriber::FrameSubscriber() : impl_(std::make_unique<Impl>()) {}
FrameSubscriber::~FrameSubscriber() { Close(); }

bool SubscriberOptions::IsValid(std::string* error) const {
  return EndpointOptionsValid(
      *this, "frames endpoint", "rcvhwm", rcvhwm, poll_timeout_ms,
      "poll timeout must be >= -1 ms (-1: wait forever)", error);
}

Status FrameSubscriber::Open(const SubscriberOptions& options) {
  auto configure = [&options](zmq::socket_t& socket) {
    socket.set(zmq::sockopt::rcvhwm, options.rcvhwm);
    socket.set(zmq::sockopt::rcvtimeo, options.poll_timeout_ms);
    socket.set(zmq::sockopt::linger, 0);
    if (options.max_message_bytes > 0) {
      socket.set(zmq::sockopt::maxmsgsize, options.max_message_bytes);
    }
    if (options.topics.empty()) socket.set(zmq::sockopt::subscribe, "");
    for (const std::string& t : options.topics) {
      socket.set(zmq::sockopt::subscribe, t);
    }
  };
  return impl_->Open(options, "frames endpoint", configure, &endpoint_);
}

FrameSubscriber::Result FrameSubscriber::Receive(std::string_view* topic,
                                                 std::string_view* payload,
                                                 bool wait) {
  if (!impl_->open) return Result::kClosed;
  try {
    if (!impl_->socket.recv(impl_->topic, wait ? zmq::recv_flags::none
                                               : zmq::recv_flags::dontwait)) {
      return Result::kTimeout;  // EAGAIN: nothing within the timeout
    }
    if (!impl_->topic.more()) return Result::kMalformed;
    // The rest of a multipart message is already here (atomic delivery).
    if (!impl_->socket.recv(impl_->payload, zmq::recv_flags::dontwait)) {
      return Result::kMalformed;
    }
    if (impl_->payload.more()) {
      while (impl_->socket.recv(impl_->extra, zmq::recv_flags::dontwait) &&
             impl_->extra.more()) {
      }
      return Result::kMalformed;
    }
  } catch (const zmq::error_t& e) {
    if (e.num() == ETERM) return Result::kClosed;
    return Result::kMalformed;
  }
  *topic = std::string_view(static_cast<const char*>(impl_->topic.data()),
                            impl_->topic.size());
  *payload = std::string_view(static_cast<const char*>(impl_->payload.data()),
                              impl_->payload.size());
  return Result::kMessage;
}

void FrameSubscriber::Close() { impl_->Close(); }

}  // namespace kinematch
