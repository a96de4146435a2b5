// stream/match_publisher.cc
#include "stream/match_publisher.h"

#include <chrono>
#include <thread>
#include <zmq.hpp>

#include "stream/zmq_endpoint.h"

namespace kinematch {

struct MatchPublisher::Impl : EndpointSocket {
  Impl() : EndpointSocket(zmq::socket_type::pub) {}
};

MatchPublisher::MatchPublisher() : impl_(std::make_unique<Impl>()) {}
MatchPublisher::~MatchPublisher() { Close(); }

bool PublisherOptions::IsValid(std::string* error) const {
  return EndpointOptionsValid(*this, "publish endpoint", "sndhwm", sndhwm,
                              linger_ms,
                              "linger must be >= -1 ms (-1: forever)", error);
}

Status MatchPublisher::Open(const PublisherOptions& options) {
  MutexLock lock(&mu_);
  auto configure = [&options](zmq::socket_t& socket) {
    socket.set(zmq::sockopt::sndhwm, options.sndhwm);
    socket.set(zmq::sockopt::linger, options.linger_ms);
    if (options.nodrop) socket.set(zmq::sockopt::xpub_nodrop, 1);
  };
  return impl_->Open(options, "publish endpoint", configure, &endpoint_);
}

bool MatchPublisher::Publish(std::string_view topic, std::string_view payload,
                             bool block) {
  for (;;) {
    {
      MutexLock lock(&mu_);
      if (!impl_->open) {
        dropped_.fetch_add(1);
        return false;
      }
      try {
        auto r = impl_->socket.send(
            zmq::const_buffer(topic.data(), topic.size()),
            zmq::send_flags::sndmore | zmq::send_flags::dontwait);
        if (r) {
          // The second part of a multipart message always goes once the
          // first did (ZeroMQ queues multipart messages atomically).
          impl_->socket.send(zmq::const_buffer(payload.data(), payload.size()),
                             zmq::send_flags::none);
          sent_.fetch_add(1);
          return true;
        }
      } catch (const zmq::error_t&) {
        dropped_.fetch_add(1);
        return false;
      }
    }
    if (!block || closing_.load()) {
      dropped_.fetch_add(1);
      return false;
    }
    std::this_thread::sleep_for(std::chrono::microseconds(200));
  }
}

void MatchPublisher::Close() {
  closing_.store(true);
  MutexLock lock(&mu_);
  impl_->Close();
}

}  // namespace kinematch
