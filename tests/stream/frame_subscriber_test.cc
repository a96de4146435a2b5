// tests/stream/frame_subscriber_test.cc: the subscriber's bound on message
// size (issue 9: bytes per session). A peer that sends more than
// max_message_bytes never gets that message through; small messages still do.
// Open's errors, and the publisher's, name the socket and the endpoint.
#include "stream/frame_subscriber.h"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <string>
#include <zmq.hpp>

#include "stream/match_publisher.h"

namespace kinematch {
namespace {

// Publishes [topic][4096 bytes] and [topic][1 byte] in turns to a limited
// (1 KB) and an unlimited subscriber until both have seen what they can
// (bounded deadline), recording the largest payload each received.
TEST(FrameSubscriber, MessagesOverTheLimitNeverArrive) {
  FrameSubscriber limited, open;
  SubscriberOptions o;
  o.endpoint = "tcp://127.0.0.1:*";
  o.poll_timeout_ms = 10;
  o.max_message_bytes = 1024;
  ASSERT_TRUE(limited.Open(o).ok());
  o.max_message_bytes = 0;  // no limit
  ASSERT_TRUE(open.Open(o).ok());
  zmq::context_t context(1);
  zmq::socket_t pub_limited(context, zmq::socket_type::pub);
  zmq::socket_t pub_open(context, zmq::socket_type::pub);
  pub_limited.set(zmq::sockopt::linger, 0);
  pub_open.set(zmq::sockopt::linger, 0);
  pub_limited.connect(limited.endpoint());
  pub_open.connect(open.endpoint());
  const std::string big(4096, 'b'), small = "s";
  size_t largest_limited = 0, largest_open = 0;
  int small_limited = 0, small_open = 0;
  const auto end = std::chrono::steady_clock::now() + std::chrono::seconds(60);
  while ((small_limited < 3 || largest_open < big.size()) &&
         std::chrono::steady_clock::now() < end) {
    for (zmq::socket_t* pub : {&pub_limited, &pub_open}) {
      for (const std::string* p : {&big, &small}) {
        pub->send(zmq::buffer(std::string("frame.x")),
                  zmq::send_flags::sndmore);
        pub->send(zmq::buffer(*p), zmq::send_flags::none);
      }
    }
    std::string_view topic, payload;
    while (limited.Receive(&topic, &payload) ==
           FrameSubscriber::Result::kMessage) {
      largest_limited = std::max(largest_limited, payload.size());
      if (payload == small) ++small_limited;
    }
    while (open.Receive(&topic, &payload) ==
           FrameSubscriber::Result::kMessage) {
      largest_open = std::max(largest_open, payload.size());
      if (payload == small) ++small_open;
    }
  }
  EXPECT_GE(small_limited, 3) << "small messages stopped arriving";
  EXPECT_LE(largest_limited, 1024u);
  // The same traffic without the limit does deliver the big message.
  EXPECT_EQ(largest_open, big.size());
  EXPECT_GT(small_open, 0);
}

// Both sockets name themselves and the endpoint in an error: bad options
// before anything opens, ZeroMQ's refusal of the address after. Neither
// is open afterwards (a Receive is kClosed).
TEST(FrameSubscriber, OpenErrorsNameTheSocketAndTheEndpoint) {
  FrameSubscriber sub;
  SubscriberOptions so;
  so.endpoint = "tcp://127.0.0.1:*";
  so.rcvhwm = -1;
  Status st = sub.Open(so);
  EXPECT_EQ(st.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(st.message(),
            "frames endpoint tcp://127.0.0.1:*: rcvhwm must be >= 0 (0: no "
            "limit)");
  so.rcvhwm = 1000;
  so.endpoint = "nonsense://here";
  st = sub.Open(so);
  EXPECT_EQ(st.code(), Status::Code::kIoError);
  EXPECT_EQ(st.message().rfind("frames endpoint nonsense://here: ", 0), 0u)
      << st.message();
  std::string_view topic, payload;
  EXPECT_EQ(sub.Receive(&topic, &payload), FrameSubscriber::Result::kClosed);

  MatchPublisher pub;
  PublisherOptions po;
  po.endpoint = "tcp://127.0.0.1:*";
  po.linger_ms = -2;
  st = pub.Open(po);
  EXPECT_EQ(st.code(), Status::Code::kInvalidArgument);
  EXPECT_EQ(st.message(),
            "publish endpoint tcp://127.0.0.1:*: linger must be >= -1 ms (-1: "
            "forever)");
  po.linger_ms = 0;
  po.endpoint = "nonsense://here";
  st = pub.Open(po);
  EXPECT_EQ(st.code(), Status::Code::kIoError);
  EXPECT_EQ(st.message().rfind("publish endpoint nonsense://here: ", 0), 0u)
      << st.message();
  EXPECT_FALSE(pub.Publish("match.x", "payload"));
  EXPECT_EQ(pub.dropped(), 1u);
}

}  // namespace
}  // namespace kinematch
