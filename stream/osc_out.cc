// stream/osc_out.cc
#include "stream/osc_out.h"

#include <lo/lo.h>
#include <netdb.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>

#include <algorithm>
#include <chrono>
#include <cstring>
#include <limits>
#include <type_traits>

#include "adapters/wire/wire_codec.h"
#include "stream/curve.h"

// Wire v1.4's Recognition (issue 21's event.<session> payload). Declared
// here so that this file compiles against a schema without it; the code
// that reads it (EventMessage below) is compiled only when the generated
// header defines the type.
namespace kinematch::wire {
struct Recognition;
}  // namespace kinematch::wire

namespace kinematch {

namespace {

constexpr size_t kSessionBytes = kMaxSessionName;  // 128
constexpr size_t kLabelBytes = 64;
constexpr size_t kMotionBytes = 128;
constexpr size_t kReasonBytes = 64;
constexpr size_t kDetailBytes = 256;
constexpr size_t kMinPacketBytes = 1024;
constexpr size_t kBundleHeaderBytes = 16;  // "#bundle\0" + timetag
constexpr int64_t kFailureLogPeriodUs = 10'000'000;

int64_t NowUs() {
  return std::chrono::duration_cast<std::chrono::microseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

template <typename T, typename = void>
struct IsDefined : std::false_type {};
template <typename T>
struct IsDefined<T, std::void_t<decltype(sizeof(T))>> : std::true_type {};

// An OSC string argument: NUL bytes as '?', at most `max` bytes, cut at a
// UTF-8 boundary; keep_tail keeps the end behind "..." (motion paths).
std::string Cut(std::string_view s, size_t max, bool keep_tail, uint64_t* cut) {
  std::string out;
  if (s.size() <= max) {
    out.assign(s);
  } else {
    ++*cut;
    if (keep_tail) {
      size_t b = s.size() - (max - 3);
      while (b < s.size() &&
             (static_cast<unsigned char>(s[b]) & 0xC0) == 0x80) {
        ++b;
      }
      out = "...";
      out.append(s.substr(b));
    } else {
      size_t e = max;
      while (e > 0 && (static_cast<unsigned char>(s[e]) & 0xC0) == 0x80) --e;
      out.assign(s.substr(0, e));
    }
  }
  std::replace(out.begin(), out.end(), '\0', '?');
  return out;
}
std::string Cut(const flatbuffers::String* s, size_t max, bool keep_tail,
                uint64_t* cut) {
  return s == nullptr ? std::string()
                      : Cut(s->string_view(), max, keep_tail, cut);
}

// seq mod 2^31: never negative, and it keeps increasing until it wraps.
int32_t Seq31(uint64_t v) { return static_cast<int32_t>(v & 0x7fffffffULL); }
// Counts and frames: saturated at 2^31 - 1.
int32_t Sat31(uint64_t v) {
  return static_cast<int32_t>(
      std::min<uint64_t>(v, std::numeric_limits<int32_t>::max()));
}

struct MessageFree {
  void operator()(lo_message m) const { lo_message_free(m); }
};
struct BundleFree {
  void operator()(lo_bundle b) const { lo_bundle_free_recursive(b); }
};
using Message = std::unique_ptr<std::remove_pointer_t<lo_message>, MessageFree>;
using Bundle = std::unique_ptr<std::remove_pointer_t<lo_bundle>, BundleFree>;

Message NewMessage() { return Message(lo_message_new()); }

// "/kinematch/matchset ,siiisi".
Message MatchSetMessage(const std::string& session, const wire::MatchSet& set,
                        int32_t count) {
  Message m = NewMessage();
  if (!m) return m;
  lo_message_add_string(m.get(), session.c_str());
  lo_message_add_int32(m.get(), Seq31(set.seq()));
  lo_message_add_int32(m.get(), Seq31(set.window_first_seq()));
  lo_message_add_int32(m.get(), Sat31(set.window_frames()));
  lo_message_add_string(m.get(), wire::EnumNameMatchReason(set.reason()));
  lo_message_add_int32(m.get(), count);
  return m;
}

// Recognition payloads once the schema defines them (wire v1.4); nullptr
// for any other payload, and always in a build whose schema lacks it.
// "/kinematch/event ,sssfiis": session label motion confidence first_seq
// last_seq state. RecognitionState: Started = 0, Ended = 1.
template <typename R = wire::Recognition>
Message EventMessage(const wire::Envelope& env, uint64_t* cut) {
  if constexpr (IsDefined<R>::value) {
    if (env.payload_type() != wire::PayloadTraits<R>::enum_value ||
        env.payload_type() == wire::Payload::NONE) {
      return nullptr;
    }
    const R* r = static_cast<const R*>(env.payload());
    if (r == nullptr) return nullptr;
    Message m = NewMessage();
    if (!m) return m;
    const int state = static_cast<int>(r->state());
    lo_message_add_string(m.get(),
                          Cut(r->session(), kSessionBytes, false, cut).c_str());
    lo_message_add_string(m.get(),
                          Cut(r->label(), kLabelBytes, false, cut).c_str());
    lo_message_add_string(m.get(),
                          Cut(r->motion(), kMotionBytes, true, cut).c_str());
    lo_message_add_float(m.get(), r->confidence());
    lo_message_add_int32(m.get(), Seq31(r->first_seq()));
    lo_message_add_int32(m.get(), Seq31(r->last_seq()));
    lo_message_add_string(m.get(), state == 0   ? "started"
                                   : state == 1 ? "ended"
                                                : "unknown");
    return m;
  } else {
    (void)env;
    (void)cut;
    return nullptr;
  }
}

}  // namespace

bool ParseOscUrl(std::string_view url, OscTarget* out, std::string* error) {
  auto fail = [&](const std::string& why) {
    *error = std::string(url) + ": " + why;
    return false;
  };
  constexpr std::string_view kScheme = "udp://";
  if (url.rfind(kScheme, 0) != 0) {
    const size_t s = url.find("://");
    if (s == std::string_view::npos) {
      return fail(
          "not an OSC URL: it needs udp://HOST:PORT" +
          std::string(url.find(':') != std::string_view::npos
                          ? " (did you mean udp://" + std::string(url) + "?)"
                          : ""));
    }
    return fail("OSC goes over udp:// only, not " +
                std::string(url.substr(0, s)) + ":// (udp://HOST:PORT)");
  }
  std::string_view rest = url.substr(kScheme.size());
  if (rest.empty()) return fail("no host (udp://HOST:PORT)");
  std::string_view host, port;
  if (rest[0] == '[') {
    const size_t close = rest.find(']');
    if (close == std::string_view::npos) {
      return fail("an IPv6 address needs its closing ']'");
    }
    host = rest.substr(1, close - 1);
    if (close + 1 >= rest.size() || rest[close + 1] != ':') {
      return fail("no port (udp://HOST:PORT)");
    }
    port = rest.substr(close + 2);
  } else {
    const size_t colon = rest.rfind(':');
    if (colon == std::string_view::npos) {
      return fail("no port (udp://HOST:PORT)");
    }
    host = rest.substr(0, colon);
    port = rest.substr(colon + 1);
    if (host.find(':') != std::string_view::npos) {
      return fail("an IPv6 address goes in brackets (udp://[::1]:PORT)");
    }
  }
  if (host.empty()) return fail("no host (udp://HOST:PORT)");
  if (host.find_first_of("/?#@ ") != std::string_view::npos) {
    return fail("the host " + std::string(host) + " is not a host name");
  }
  if (port.empty()) return fail("no port (udp://HOST:PORT)");
  if (port.find('/') != std::string_view::npos) {
    return fail(
        "nothing may follow the port (the OSC addresses are fixed: "
        "/kinematch/...)");
  }
  int value = 0;
  for (char c : port) {
    if (c < '0' || c > '9' || value > 65535) {
      return fail("the port must be a number in 1-65535, not " +
                  std::string(port));
    }
    value = value * 10 + (c - '0');
  }
  if (value < 1 || value > 65535) {
    return fail("the port must be a number in 1-65535, not " +
                std::string(port));
  }
  out->url = std::string(url);
  out->host = std::string(host);
  out->port = value;
  return true;
}

std::vector<std::string> SplitOscUrls(const std::vector<std::string>& values) {
  std::vector<std::string> out;
  for (const std::string& v : values) {
    size_t b = 0;
    while (b <= v.size()) {
      size_t e = v.find(',', b);
      if (e == std::string::npos) e = v.size();
      if (e > b) out.push_back(v.substr(b, e - b));
      b = e + 1;
    }
  }
  return out;
}

std::string OscOutFlagError(const std::vector<std::string>& values,
                            bool matches_connect) {
  if (values.empty()) return "";
  const std::vector<std::string> urls = SplitOscUrls(values);
  if (urls.empty()) return "--osc-out: no URL (udp://HOST:PORT)";
  if (urls.size() > kOscMaxTargets) {
    return "--osc-out: " + std::to_string(urls.size()) + " targets, at most " +
           std::to_string(kOscMaxTargets);
  }
  for (const std::string& url : urls) {
    OscTarget t;
    if (std::string e; !ParseOscUrl(url, &t, &e)) return "--osc-out " + e;
  }
  if (matches_connect) {
    return "--osc-out relays from the bound --matches endpoint, so it does "
           "not go with --matches-connect (run it on a serve that binds)";
  }
  return "";
}

StatusOr<std::string> ConnectableEndpoint(const std::string& bound) {
  if (bound.rfind("inproc://", 0) == 0) {
    return Status::InvalidArgument(
        "--osc-out needs a tcp:// or ipc:// --matches endpoint, not " + bound +
        " (another ZeroMQ context cannot reach inproc://)");
  }
  for (const char* any : {"tcp://0.0.0.0:", "tcp://*:", "tcp://[::]:"}) {
    const size_t n = std::strlen(any);
    if (bound.compare(0, n, any) == 0) {
      return "tcp://127.0.0.1:" + bound.substr(n);
    }
  }
  return bound;
}

// ---------------------------------------------------------------------------
// OscSender

struct OscSender::Impl {
  std::vector<lo_address> addresses;  // one per target
  size_t max_packet_bytes = kOscMaxPacketBytes;
  uint64_t failures_unlogged = 0;
  int64_t last_failure_log_us = 0;

  ~Impl() {
    for (lo_address a : addresses) lo_address_free(a);
  }
  // Sends one serialised element to every target; counts.
  void SendBundle(lo_bundle b, OscSender* s);
  void SendMessage(const char* address, lo_message m, OscSender* s);
  void Count(int rc, size_t target, OscSender* s);
  void SendMatchSet(const wire::MatchSet& set, OscSender* s);
  void SendStatus(const wire::SessionStatus& st, OscSender* s);
};

void OscSender::Impl::Count(int rc, size_t target, OscSender* s) {
  if (rc >= 0) {
    ++s->stats_.packets_sent;
    return;
  }
  ++s->stats_.send_failures;
  ++failures_unlogged;
  const int64_t now = NowUs();
  if (last_failure_log_us == 0 ||
      now - last_failure_log_us >= kFailureLogPeriodUs) {
    const char* why = lo_address_errstr(addresses[target]);
    spdlog::warn(
        "osc out: cannot send to {}: {} (errno {}; {} failed send(s) "
        "since the last report, {} in all)",
        s->targets_[target].url, why ? why : "unknown error",
        lo_address_errno(addresses[target]), failures_unlogged,
        s->stats_.send_failures);
    failures_unlogged = 0;
    last_failure_log_us = now;
  }
}

void OscSender::Impl::SendBundle(lo_bundle b, OscSender* s) {
  for (size_t t = 0; t < addresses.size(); ++t) {
    Count(lo_send_bundle(addresses[t], b), t, s);
  }
}

void OscSender::Impl::SendMessage(const char* address, lo_message m,
                                  OscSender* s) {
  for (size_t t = 0; t < addresses.size(); ++t) {
    Count(lo_send_message(addresses[t], address, m), t, s);
  }
}

void OscSender::Impl::SendMatchSet(const wire::MatchSet& set, OscSender* s) {
  uint64_t* cut = &s->stats_.strings_cut;
  const std::string session = Cut(set.session(), kSessionBytes, false, cut);
  const auto* matches = set.matches();
  const uint32_t n = matches == nullptr ? 0 : matches->size();
  // The header's size does not depend on its count: measure it with 0.
  size_t bytes = kBundleHeaderBytes;
  {
    Message probe = MatchSetMessage(session, set, 0);
    if (!probe) return;
    bytes += 4 + lo_message_length(probe.get(), kOscMatchSetAddress);
  }
  std::vector<Message> carried;
  carried.reserve(n);
  for (uint32_t i = 0; i < n; ++i) {
    const wire::Match* match = matches->Get(i);
    if (match == nullptr) continue;
    Message m = NewMessage();
    if (!m) return;
    lo_message_add_string(m.get(), session.c_str());
    lo_message_add_int32(m.get(), static_cast<int32_t>(carried.size() + 1));
    lo_message_add_string(m.get(),
                          Cut(match->label(), kLabelBytes, false, cut).c_str());
    lo_message_add_float(m.get(), match->confidence());
    lo_message_add_string(
        m.get(), Cut(match->motion(), kMotionBytes, true, cut).c_str());
    lo_message_add_int32(m.get(), Sat31(match->start_frame()));
    lo_message_add_int32(m.get(), Sat31(match->end_frame()));
    lo_message_add_float(m.get(), match->distance());
    lo_message_add_int32(m.get(), Seq31(set.seq()));
    const size_t add = 4 + lo_message_length(m.get(), kOscMatchAddress);
    if (bytes + add > max_packet_bytes) {
      s->stats_.matches_cut += n - i;
      break;
    }
    bytes += add;
    carried.push_back(std::move(m));
  }
  lo_timetag immediately;
  immediately.sec = 0;
  immediately.frac = 1;
  Bundle bundle(lo_bundle_new(immediately));
  Message header =
      MatchSetMessage(session, set, static_cast<int32_t>(carried.size()));
  if (!bundle || !header) return;
  // The bundle frees what it holds (lo_bundle_free_recursive).
  if (lo_bundle_add_message(bundle.get(), kOscMatchSetAddress, header.get()) !=
      0) {
    return;
  }
  header.release();
  for (Message& m : carried) {
    if (lo_bundle_add_message(bundle.get(), kOscMatchAddress, m.get()) != 0) {
      return;
    }
    m.release();
  }
  ++s->stats_.match_sets;
  SendBundle(bundle.get(), s);
}

void OscSender::Impl::SendStatus(const wire::SessionStatus& st, OscSender* s) {
  uint64_t* cut = &s->stats_.strings_cut;
  Message m = NewMessage();
  if (!m) return;
  lo_message_add_string(m.get(),
                        Cut(st.session(), kSessionBytes, false, cut).c_str());
  lo_message_add_string(m.get(), SessionStateName(st.state()));
  lo_message_add_string(m.get(),
                        Cut(st.reason(), kReasonBytes, false, cut).c_str());
  lo_message_add_string(m.get(),
                        Cut(st.detail(), kDetailBytes, false, cut).c_str());
  lo_message_add_int32(m.get(), Seq31(st.seq()));
  lo_message_add_int32(m.get(), Sat31(st.frames_accepted()));
  lo_message_add_int32(m.get(), Sat31(st.frames_dropped()));
  lo_message_add_int32(m.get(), Sat31(st.suppressed()));
  ++s->stats_.statuses;
  SendMessage(kOscStatusAddress, m.get(), s);
}

OscSender::OscSender() : impl_(std::make_unique<Impl>()) {}
OscSender::~OscSender() = default;

Status OscSender::Open(const std::vector<std::string>& urls,
                       size_t max_packet_bytes) {
  if (urls.empty()) return Status::InvalidArgument("--osc-out: no target");
  if (urls.size() > kOscMaxTargets) {
    return Status::InvalidArgument("--osc-out: " + std::to_string(urls.size()) +
                                   " targets, at most " +
                                   std::to_string(kOscMaxTargets));
  }
  if (max_packet_bytes < kMinPacketBytes) {
    return Status::InvalidArgument("OSC packets must be allowed at least " +
                                   std::to_string(kMinPacketBytes) + " bytes");
  }
  std::vector<OscTarget> targets;
  for (const std::string& url : urls) {
    OscTarget t;
    if (std::string e; !ParseOscUrl(url, &t, &e)) {
      return Status::InvalidArgument("--osc-out " + e);
    }
    // Debian's liblo resolves and sends over IPv4 only (an IPv6 address
    // fails every send with "Address family for hostname not supported").
    if (t.host.find(':') != std::string::npos) {
      return Status::InvalidArgument(
          "--osc-out " + url +
          ": IPv6 targets are not supported (liblo sends over IPv4 here)");
    }
    addrinfo hints{};
    hints.ai_family = AF_INET;
    hints.ai_socktype = SOCK_DGRAM;
    hints.ai_flags = AI_NUMERICSERV;
    addrinfo* found = nullptr;
    const std::string port = std::to_string(t.port);
    if (int rc = getaddrinfo(t.host.c_str(), port.c_str(), &hints, &found);
        rc != 0) {
      return Status::InvalidArgument("--osc-out " + url +
                                     ": cannot resolve host " + t.host +
                                     " (IPv4): " + gai_strerror(rc));
    }
    freeaddrinfo(found);
    targets.push_back(std::move(t));
  }
  for (lo_address a : impl_->addresses) lo_address_free(a);
  impl_->addresses.clear();
  for (const OscTarget& t : targets) {
    lo_address a = lo_address_new_with_proto(LO_UDP, t.host.c_str(),
                                             std::to_string(t.port).c_str());
    if (a == nullptr) {
      return Status::IoError("--osc-out " + t.url +
                             ": liblo could not make an address");
    }
    impl_->addresses.push_back(a);
  }
  targets_ = std::move(targets);
  impl_->max_packet_bytes = max_packet_bytes;
  return Status::Ok();
}

void OscSender::Send(std::string_view topic, std::string_view payload) {
  (void)topic;
  ++stats_.messages;
  const wire::Envelope* env = nullptr;
  if (!VerifyEnvelope(payload.data(), payload.size(), &env).ok() ||
      env == nullptr) {
    ++stats_.undecodable;
    return;
  }
  switch (env->payload_type()) {
    case wire::Payload::MatchSet:
      if (const wire::MatchSet* set = env->payload_as_MatchSet()) {
        impl_->SendMatchSet(*set, this);
        return;
      }
      break;
    case wire::Payload::SessionStatus:
      if (const wire::SessionStatus* st = env->payload_as_SessionStatus()) {
        impl_->SendStatus(*st, this);
        return;
      }
      break;
    default:
      if (Message m = EventMessage(*env, &stats_.strings_cut)) {
        ++stats_.events;
        impl_->SendMessage(kOscEventAddress, m.get(), this);
        return;
      }
      break;
  }
  ++stats_.skipped;  // a Frame, an empty payload, a type this build lacks
}

// ---------------------------------------------------------------------------
// OscRelay

OscRelay::OscRelay() = default;
OscRelay::~OscRelay() { Stop(0); }

Status OscRelay::Prepare(const std::vector<std::string>& values,
                         PublisherOptions* matches) {
  if (Status st = sender_.Open(SplitOscUrls(values)); !st.ok()) return st;
  source_ = SubscriberOptions();
  source_.connect = true;
  source_.topics = {std::string(kMatchTopicPrefix),
                    std::string(kStatusTopicPrefix), "event."};
  if (matches->curve.is_server()) {
    std::string pub, secret;
    if (Status st = GenerateCurveKeyPair(&pub, &secret); !st.ok()) {
      return st.WithPrefix("--osc-out with CURVE");
    }
    StatusOr<std::string> server = CurvePublicKey(matches->curve.server_secret);
    if (!server.ok()) return server.status().WithPrefix("--osc-out with CURVE");
    matches->curve.authorized.push_back(pub);
    source_.curve.server_public = *server;
    source_.curve.client_secret = secret;
  }
  return Status::Ok();
}

Status OscRelay::Start(const std::string& matches_endpoint) {
  if (running()) return Status::InvalidArgument("OSC relay already started");
  StatusOr<std::string> ep = ConnectableEndpoint(matches_endpoint);
  if (!ep.ok()) return ep.status();
  source_.endpoint = *ep;
  if (Status st = subscriber_.Open(source_); !st.ok()) {
    return st.WithPrefix("--osc-out");
  }
  stop_.store(false);
  thread_ = std::thread([this] { Loop(); });
  for (const OscTarget& t : sender_.targets()) {
    spdlog::info("osc out: {} (MatchSets, status and events from {})", t.url,
                 source_.endpoint);
  }
  return Status::Ok();
}

void OscRelay::Loop() {
  int64_t quiet_since = NowUs();
  bool stopping = false;
  while (true) {
    std::string_view topic, payload;
    const FrameSubscriber::Result r = subscriber_.Receive(&topic, &payload);
    const int64_t now = NowUs();
    if (r == FrameSubscriber::Result::kClosed) break;
    if (r == FrameSubscriber::Result::kMessage) {
      sender_.Send(topic, payload);
      quiet_since = now;
    }
    if (stop_.load()) {
      if (!stopping) {
        stopping = true;
        quiet_since = std::max(quiet_since, now);
      }
      if (now - quiet_since >= 100'000 || now >= drain_until_us_.load()) break;
    }
  }
}

void OscRelay::Stop(double drain_seconds) {
  if (!running()) return;
  drain_until_us_.store(
      NowUs() + static_cast<int64_t>(std::max(0.0, drain_seconds) * 1e6));
  stop_.store(true);
  thread_.join();
  subscriber_.Close();
  const OscSenderStats& s = sender_.stats();
  spdlog::info(
      "osc out: {} MatchSet(s), {} status, {} event(s) relayed in {} "
      "packet(s); {} send failure(s), {} match(es) and {} string(s) cut for "
      "size, {} skipped, {} undecodable",
      s.match_sets, s.statuses, s.events, s.packets_sent, s.send_failures,
      s.matches_cut, s.strings_cut, s.skipped, s.undecodable);
}

}  // namespace kinematch
