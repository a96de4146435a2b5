// stream/shard_router.cc
#include "stream/shard_router.h"

#include <zmq.hpp>

#include "stream/shard.h"
#include "stream/zmq_endpoint.h"

namespace kinematch {

struct ShardRouter::Impl {
  zmq::context_t context{1};
  zmq::socket_t frontend{context, zmq::socket_type::xsub};
  zmq::socket_t backend{context, zmq::socket_type::xpub};
};

bool ShardRouterOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) { return InvalidOption(error, m); };
  if (frontend.empty()) return fail("router frontend endpoint is empty");
  if (backend.empty()) return fail("router backend endpoint is empty");
  if (shards < 1 || shards > 4096) {
    return fail("router shards must be in [1, 4096]");
  }
  if (hwm < 0) return fail("router hwm must be >= 0 (0: no limit)");
  return true;
}

ShardRouter::ShardRouter() = default;
ShardRouter::~ShardRouter() { Stop(); }

Status ShardRouter::Start(const ShardRouterOptions& options) {
  if (running()) return Status::InvalidArgument("router already running");
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  impl_ = std::make_unique<Impl>();
  shards_ = options.shards;
  {
    MutexLock lock(&counts_mu_);
    counts_ = ShardRouterCounters();
    counts_.routed.assign(shards_, 0);
  }
  Status st = CatchZmq("router frontend " + options.frontend, [&] {
    for (zmq::socket_t* s : {&impl_->frontend, &impl_->backend}) {
      s->set(zmq::sockopt::sndhwm, options.hwm);
      s->set(zmq::sockopt::rcvhwm, options.hwm);
      s->set(zmq::sockopt::linger, 0);
    }
    frontend_endpoint_ = AttachSocket(impl_->frontend, options.frontend,
                                      options.frontend_connect);
    // Everything the sources publish comes here once.
    const char subscribe_all = 1;
    impl_->frontend.send(zmq::buffer(&subscribe_all, 1), zmq::send_flags::none);
  });
  if (st.ok()) {
    st = AttachSide("router backend", impl_->backend, options.backend,
                    options.backend_connect, &backend_endpoint_);
  }
  if (!st.ok()) {
    impl_.reset();
    return st;
  }
  stop_.store(false);
  thread_ = std::thread([this] { Loop(); });
  return Status::Ok();
}

void ShardRouter::Loop() {
  zmq::socket_t& in = impl_->frontend;
  zmq::socket_t& out = impl_->backend;
  zmq::pollitem_t items[] = {{in.handle(), 0, ZMQ_POLLIN, 0},
                             {out.handle(), 0, ZMQ_POLLIN, 0}};
  zmq::message_t topic, payload, extra;
  std::string routed;
  try {
    while (!stop_.load(std::memory_order_relaxed)) {
      zmq::poll(items, 2, std::chrono::milliseconds(50));
      MutexLock lock(&counts_mu_);
      if (items[1].revents & ZMQ_POLLIN) {
        // (Un)subscriptions of the shards: the XPUB filters with them.
        while (out.recv(extra, zmq::recv_flags::dontwait)) {
          ++counts_.subscriptions;
        }
      }
      if (!(items[0].revents & ZMQ_POLLIN)) continue;
      // Up to a batch per wake-up, so the subscriptions and stop_ are seen.
      for (int n = 0; n < 4096; ++n) {
        if (!in.recv(topic, zmq::recv_flags::dontwait)) break;
        bool two_parts = topic.more() && in.recv(payload) && !payload.more();
        if (!two_parts) {
          while (in.get(zmq::sockopt::rcvmore)) (void)in.recv(extra);
          ++counts_.malformed;
          continue;
        }
        ++counts_.in_messages;
        counts_.in_bytes += topic.size() + payload.size();
        int shard = 0;
        if (RouteFrameTopic(topic.to_string_view(), shards_, &routed, &shard)) {
          out.send(zmq::buffer(routed), zmq::send_flags::sndmore);
          ++counts_.routed[shard];
        } else {
          out.send(topic, zmq::send_flags::sndmore);
          ++counts_.passed;
        }
        out.send(payload, zmq::send_flags::none);  // moved, not copied
      }
    }
  } catch (const zmq::error_t&) {
    // A socket error: routing stops; Stop() cleans up.
  }
}

ShardRouterCounters ShardRouter::Counters() const {
  MutexLock lock(&counts_mu_);
  return counts_;
}

void ShardRouter::Interrupt() { stop_.store(true); }

void ShardRouter::Close() { impl_.reset(); }  // the sockets and the context

}  // namespace kinematch
