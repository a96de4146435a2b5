// tests/stream/proxy_test.cc: the XSUB/XPUB proxy (stream/proxy.h)
// forwards frames and counts them.
#include "stream/proxy.h"

#include <gtest/gtest.h>

#include <string>

#include "stream/match_publisher.h"
#include "tests/stream/loopback_test_util.h"

namespace kinematch {
namespace {

using ::kinematch::testing::WaitFor;

// ---------------------------------------------------------------------------
// The proxy.

TEST(Proxy, ForwardsAndCountsMessages) {
  Proxy proxy;
  ProxyOptions o;
  o.frontend = "tcp://127.0.0.1:*";
  o.backend = "tcp://127.0.0.1:*";
  ASSERT_TRUE(proxy.Start(o).ok());
  MatchSubscriber sub;
  SubscriberOptions so;
  so.endpoint = proxy.backend_endpoint();
  so.connect = true;
  so.topics = {"frame.a"};
  so.poll_timeout_ms = 20;
  ASSERT_TRUE(sub.Open(so).ok());
  ASSERT_TRUE(WaitFor([&] {
    return proxy.Counters().backend.in_messages >= 1;
  })) << "the subscription never reached the proxy";
  FramePublisher pub;
  PublisherOptions po;
  po.endpoint = proxy.frontend_endpoint();
  po.connect = true;
  ASSERT_TRUE(pub.Open(po).ok());
  // The publisher only learns the subscription after connecting: send until
  // the first message comes through, then count a known batch.
  int received = 0;
  std::string_view topic, payload;
  ASSERT_TRUE(WaitFor([&] {
    pub.Publish("frame.a", "probe");
    return sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage;
  }));
  while (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
  }
  const ProxyCounters before = proxy.Counters();
  for (int i = 0; i < 50; ++i) {
    ASSERT_TRUE(pub.Publish("frame.a", "0123456789", true));
    ASSERT_TRUE(pub.Publish("frame.b", "x", true));  // nobody wants it
  }
  ASSERT_TRUE(WaitFor([&] {
    if (sub.Receive(&topic, &payload) == MatchSubscriber::Result::kMessage) {
      EXPECT_EQ(topic, "frame.a");
      EXPECT_EQ(payload, "0123456789");
      ++received;
    }
    return received == 50;
  }));
  const ProxyCounters after = proxy.Counters();
  // frame.b is filtered at the publisher (subscriptions travel upstream).
  EXPECT_EQ(after.frontend.in_messages - before.frontend.in_messages, 50u);
  EXPECT_EQ(after.backend.out_messages - before.backend.out_messages, 50u);
  EXPECT_EQ(after.backend.out_bytes - before.backend.out_bytes, 50u * (7 + 10));
  proxy.Stop();
  EXPECT_FALSE(proxy.running());
  EXPECT_EQ(proxy.Counters().backend.out_messages, after.backend.out_messages);
}

}  // namespace
}  // namespace kinematch
