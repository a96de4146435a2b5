// stream/proxy.cc
#include "stream/proxy.h"

#include <cstring>
#include <filesystem>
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

namespace {

// An endpoint reduced to what names the same socket: "ipc://" + an absolute,
// normalised path; "tcp://" + host + ":" + port with every loopback or
// wildcard host ("localhost", 127.x, ::1, 0.0.0.0, *) as "local"; anything
// else as written. "" for a wildcard port (":*", ":0"): every bind of one
// gets a port of its own.
std::string Canonical(const std::string& endpoint) {
  const size_t sep = endpoint.find("://");
  if (sep == std::string::npos) return endpoint;
  const std::string scheme = endpoint.substr(0, sep);
  const std::string rest = endpoint.substr(sep + 3);
  if (scheme == "ipc" && !rest.empty() && rest[0] != '@') {
    std::error_code ec;
    const std::filesystem::path p = std::filesystem::absolute(rest, ec);
    return "ipc://" + (ec ? rest : p.lexically_normal().string());
  }
  if (scheme == "tcp") {
    const size_t colon = rest.rfind(':');
    if (colon == std::string::npos) return endpoint;
    const std::string port = rest.substr(colon + 1);
    if (port == "*" || port == "0") return "";
    std::string host = rest.substr(0, colon);
    if (host.size() >= 2 && host.front() == '[' && host.back() == ']') {
      host = host.substr(1, host.size() - 2);
    }
    const size_t semi = host.rfind(';');  // "source;host" form: the host
    if (semi != std::string::npos) host = host.substr(semi + 1);
    if (host == "localhost" || host == "*" || host == "0.0.0.0" ||
        host == "::" || host == "::1" || host.rfind("127.", 0) == 0) {
      host = "local";
    }
    return "tcp://" + host + ":" + port;
  }
  return endpoint;
}

Status ForwardsToItself(const std::string& what, const std::string& a,
                        const std::string& b) {
  return Status::InvalidArgument(
      "proxy " + what + " (" + a + " and " + b +
      "): it would forward to itself and reach nobody; give the two sides "
      "different endpoints");
}

// A side that connects (`connect`) to the other side's own bound endpoint
// (`other` unset, `other_in_use` resolved, a wildcard port included) would
// feed the proxy its own output: InvalidArgument as ForwardsToItself.
Status ConnectsToOwn(const std::string& what, bool connect, bool other,
                     const std::string& endpoint,
                     const std::string& other_in_use) {
  if (connect && !other && Canonical(endpoint) == Canonical(other_in_use)) {
    return ForwardsToItself(what, endpoint, other_in_use);
  }
  return Status::Ok();
}

}  // namespace

Proxy::Proxy() = default;
Proxy::~Proxy() { Stop(); }

bool ProxyOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (frontend.empty()) return fail("proxy frontend endpoint is empty");
  if (backend.empty()) return fail("proxy backend endpoint is empty");
  if (hwm < 0) return fail("proxy hwm must be >= 0 (0: no limit)");
  if (frontend_connect == backend_connect && !Canonical(frontend).empty() &&
      Canonical(frontend) == Canonical(backend)) {
    if (error) {
      *error = ForwardsToItself(frontend_connect
                                    ? "frontend and backend connect to one "
                                      "endpoint"
                                    : "frontend and backend bind one endpoint",
                                frontend, backend)
                   .message();
    }
    return false;
  }
  return true;
}

Status Proxy::Start(const ProxyOptions& options) {
  if (running()) return Status::InvalidArgument("proxy already running");
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  impl_ = std::make_unique<Impl>();
  Status st = CatchZmq("proxy frontend " + options.frontend, [&] {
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
  });
  if (st.ok()) {
    st = ConnectsToOwn("backend connects to its own frontend",
                       options.backend_connect, options.frontend_connect,
                       options.backend, frontend_endpoint_);
  }
  if (st.ok()) {
    st = AttachSide("proxy backend", impl_->backend, options.backend,
                    options.backend_connect, &backend_endpoint_);
  }
  if (st.ok()) {
    st = ConnectsToOwn("frontend connects to its own backend",
                       options.frontend_connect, options.backend_connect,
                       options.frontend, backend_endpoint_);
  }
  if (!st.ok()) {
    impl_.reset();
    return st;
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

void Proxy::Interrupt() {
  Counters();  // keep the final figures
  MutexLock lock(&control_mu_);
  try {
    impl_->steer.send(zmq::str_buffer("TERMINATE"), zmq::send_flags::none);
  } catch (const zmq::error_t&) {
  }
}

void Proxy::Close() { impl_.reset(); }  // the sockets and the context

}  // namespace kinematch
