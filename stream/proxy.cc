// stream/proxy.cc
#include "stream/proxy.h"

#include <cstring>
#include <zmq.hpp>

#include "stream/zmq_endpoint.h"

namespace kinematch {

struct Proxy::Impl {
  zmq::context_t context{1};
  zmq::socket_t frontend{context, zmq::socket_type::xsub};
  zmq::socket_t backend{context, zmq::socket_type::xpub};
  zmq::socket_t control{context, zmq::socket_type::pair};  // proxy's end
  zmq::socket_t steer{context, zmq::socket_type::pair};    // our end
};

Proxy::Proxy() = default;
Proxy::~Proxy() { Stop(); }

bool ProxyOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* message) {
    if (error) *error = message;
    return false;
  };
  if (frontend.empty()) return fail("proxy frontend endpoint is empty");
  if (backend.empty()) return fail("proxy backend endpoint is empty");
  if (hwm < 0) return fail("proxy hwm must be >= 0 (0: no limit)");
  return true;
}

Status Proxy::Start(const ProxyOptions& options) {
  if (running()) return Status::InvalidArgument("proxy already running");
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  impl_ = std::make_unique<Impl>();
  try {
    for (zmq::socket_t* s : {&impl_->frontend, &impl_->backend}) {
      s->set(zmq::sockopt::sndhwm, options.hwm);
      s->set(zmq::sockopt::rcvhwm, options.hwm);
      s->set(zmq::sockopt::linger, 0);
    }
    const std::string control =
        "inproc://kinematch-proxy-control-" +
        std::to_string(reinterpret_cast<uintptr_t>(impl_.get()));
    impl_->control.bind(control);
    impl_->steer.set(zmq::sockopt::rcvtimeo, 2000);  // a dead proxy thread
    impl_->steer.set(zmq::sockopt::sndtimeo, 2000);
    impl_->steer.connect(control);
    frontend_endpoint_ = AttachSocket(impl_->frontend, options.frontend,
                                      options.frontend_connect);
  } catch (const zmq::error_t& e) {
    impl_.reset();
    return Status::IoError("proxy frontend " + options.frontend + ": " +
                           e.what());
  }
  try {
    backend_endpoint_ =
        AttachSocket(impl_->backend, options.backend, options.backend_connect);
  } catch (const zmq::error_t& e) {
    impl_.reset();
    return Status::IoError("proxy backend " + options.backend + ": " +
                           e.what());
  }
  Impl* impl = impl_.get();
  thread_ = std::thread([impl] {
    try {
      zmq::proxy_steerable(impl->frontend, impl->backend, zmq::socket_ref(),
                           impl->control);
    } catch (const zmq::error_t&) {
      // ETERM or a socket error: the proxy stops; Stop() cleans up.
    }
  });
  return Status::Ok();
}

ProxyCounters Proxy::Counters() {
  MutexLock lock(&control_mu_);
  if (!running()) return last_;
  try {
    impl_->steer.send(zmq::str_buffer("STATISTICS"), zmq::send_flags::none);
    uint64_t v[8] = {};
    for (int i = 0; i < 8; ++i) {
      zmq::message_t part;
      if (!impl_->steer.recv(part, zmq::recv_flags::none)) return last_;
      if (part.size() == sizeof(uint64_t)) {
        std::memcpy(&v[i], part.data(), sizeof(uint64_t));
      }
    }
    last_.frontend = {v[0], v[1], v[2], v[3]};
    last_.backend = {v[4], v[5], v[6], v[7]};
  } catch (const zmq::error_t&) {
    // Keep the last figures.
  }
  return last_;
}

void Proxy::Stop() {
  if (!running()) return;
  Counters();  // keep the final figures
  {
    MutexLock lock(&control_mu_);
    try {
      impl_->steer.send(zmq::str_buffer("TERMINATE"), zmq::send_flags::none);
    } catch (const zmq::error_t&) {
    }
  }
  thread_.join();
  impl_.reset();  // closes the sockets and the context
}

}  // namespace kinematch
