// stream/bridge.cc
#include "stream/bridge.h"

#include <arpa/inet.h>
#include <netdb.h>
#include <netinet/in.h>
#include <poll.h>
#include <spdlog/spdlog.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstring>
#include <thread>

#include "adapters/vendor/vendor.h"
#include "core/escape.h"
#include "stream/replayer.h"

namespace kinematch {

StatusOr<BridgeUrl> ParseBridgeUrl(const std::string& url) {
  const size_t sep = url.find("://");
  if (sep == std::string::npos) {
    return Status::InvalidArgument("'" + EscapeText(url, 64) +
                                   "' is not SCHEME://HOST:PORT");
  }
  BridgeUrl out;
  out.scheme = url.substr(0, sep);
  if (VendorDefaultPort(out.scheme) == 0) {
    std::string known;
    for (const std::string& s : VendorSchemes()) {
      known += (known.empty() ? "" : ", ") + s;
    }
    return Status::InvalidArgument("unknown source '" +
                                   EscapeText(out.scheme, 32) +
                                   "://' (known: " + known + ")");
  }
  const std::string rest = url.substr(sep + 3);
  const size_t colon = rest.rfind(':');
  out.host = colon == std::string::npos ? rest : rest.substr(0, colon);
  if (out.host.empty()) {
    return Status::InvalidArgument(EscapeText(url, 64) +
                                   ": no host (0.0.0.0 listens on all)");
  }
  out.port = VendorDefaultPort(out.scheme);
  if (colon != std::string::npos) {
    const std::string p = rest.substr(colon + 1);
    char* end = nullptr;
    const long v = std::strtol(p.c_str(), &end, 10);
    if (p.empty() || *end != 0 || v < 0 || v > 65535) {
      return Status::InvalidArgument(
          EscapeText(url, 64) +
          ": the port must be a number in 1-65535 (0: any free one)");
    }
    out.port = static_cast<int>(v);
  }
  return out;
}

bool BridgeOptions::IsValid(std::string* error) const {
  auto fail = [error](const char* m) {
    if (error) *error = m;
    return false;
  };
  auto finite_nonnegative = [](double x) { return std::isfinite(x) && x >= 0; };
  if (from.port < 0 || from.port > 65535) return fail("no source port");
  if (session.size() > kMaxSessionName) {
    return fail("the session prefix is over 128 bytes");
  }
  if (!finite_nonnegative(fps) || (fps > 0 && !SourceFpsInRange(fps))) {
    return fail("fps must be 0 (the vendor's or estimated) or in [1, 1000]");
  }
  if (!finite_nonnegative(skeleton_every_seconds) ||
      !finite_nonnegative(log_interval_seconds) ||
      !finite_nonnegative(stats_every_seconds) ||
      !(subject_timeout_seconds > 0) ||
      !std::isfinite(subject_timeout_seconds)) {
    return fail("bridge periods must be finite and >= 0 (timeout > 0)");
  }
  if (max_subjects < 1) return fail("max_subjects must be >= 1");
  return true;
}

uint64_t BridgeStats::dropped_total() const {
  uint64_t n = 0;
  for (const auto& [reason, count] : drops) n += count;
  return n;
}

struct Bridge::Subject {
  std::string session;
  std::shared_ptr<const VendorSkeleton> vendor_skeleton;
  Skeleton skeleton;  // names and parents for FrameData
  uint64_t seq = 0;   // last published
  bool have_number = false;
  uint64_t last_number = 0;
  int backwards_run = 0;
  uint64_t backwards_last = 0;
  double fps = 0;                    // 0 until known
  std::vector<VendorFrame> waiting;  // until the rate is known
  std::vector<double> times;         // for the estimate
  int frames_since_skeleton = -1;
  uint64_t last_seen_us = 0;
  bool skeleton_changed = true;
};

Bridge::Bridge(BridgeOptions options, std::unique_ptr<VendorDecoder> decoder,
               FramePublisher* publisher)
    : options_(std::move(options)),
      decoder_(std::move(decoder)),
      publisher_(publisher) {}

Bridge::~Bridge() {
  if (fd_ >= 0) ::close(fd_);
}

Status Bridge::Open() {
  if (std::string e; !options_.IsValid(&e)) return Status::InvalidArgument(e);
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  if (int rc = ::getaddrinfo(options_.from.host.c_str(), nullptr, &hints, &res);
      rc != 0 || res == nullptr) {
    return Status::InvalidArgument("cannot resolve host " +
                                   EscapeText(options_.from.host, 64) + ": " +
                                   gai_strerror(rc));
  }
  sockaddr_in addr = *reinterpret_cast<sockaddr_in*>(res->ai_addr);
  ::freeaddrinfo(res);
  const bool multicast = IN_MULTICAST(ntohl(addr.sin_addr.s_addr));
  fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd_ < 0)
    return Status::IoError(std::string("socket: ") + strerror(errno));
  const int one = 1;
  ::setsockopt(fd_, SOL_SOCKET, SO_REUSEADDR, &one, sizeof(one));
  ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &options_.rcvbuf_bytes,
               sizeof(options_.rcvbuf_bytes));
  sockaddr_in bind_addr = addr;
  bind_addr.sin_port = htons(static_cast<uint16_t>(options_.from.port));
  if (multicast) bind_addr.sin_addr.s_addr = htonl(INADDR_ANY);
  if (::bind(fd_, reinterpret_cast<sockaddr*>(&bind_addr), sizeof(bind_addr)) !=
      0) {
    return Status::IoError(
        "cannot listen on udp " + EscapeText(options_.from.host, 64) + ":" +
        std::to_string(options_.from.port) + ": " + strerror(errno));
  }
  if (multicast) {
    ip_mreq m{};
    m.imr_multiaddr = addr.sin_addr;
    m.imr_interface.s_addr = htonl(INADDR_ANY);
    if (!options_.interface.empty() &&
        ::inet_pton(AF_INET, options_.interface.c_str(), &m.imr_interface) !=
            1) {
      return Status::InvalidArgument("interface " +
                                     EscapeText(options_.interface, 64) +
                                     " is not an IPv4 address");
    }
    if (::setsockopt(fd_, IPPROTO_IP, IP_ADD_MEMBERSHIP, &m, sizeof(m)) != 0) {
      return Status::IoError("cannot join multicast group " +
                             EscapeText(options_.from.host, 64) + ": " +
                             strerror(errno));
    }
  }
  sockaddr_in bound{};
  socklen_t len = sizeof(bound);
  ::getsockname(fd_, reinterpret_cast<sockaddr*>(&bound), &len);
  port_ = ntohs(bound.sin_port);
  return Status::Ok();
}

Status Bridge::Run(const std::atomic<bool>* stop) {
  if (fd_ < 0) return Status::InvalidArgument("Bridge::Run before Open");
  std::vector<uint8_t> buf(65536);
  uint64_t next_expiry = 0;
  const uint64_t stats_every =
      static_cast<uint64_t>(options_.stats_every_seconds * 1e6);
  uint64_t next_stats = stats_every > 0 ? WallMicros() + stats_every : 0;
  while (stop == nullptr || !stop->load()) {
    pollfd p{fd_, POLLIN, 0};
    const int r = ::poll(&p, 1, 100);
    const uint64_t now = WallMicros();
    if (r > 0) {
      // Drain what is queued before checking the clock again.
      for (int i = 0; i < 256; ++i) {
        const ssize_t n = ::recv(fd_, buf.data(), buf.size(), MSG_DONTWAIT);
        if (n < 0) break;
        HandleDatagram(buf.data(), static_cast<size_t>(n), WallMicros());
      }
    } else if (r < 0 && errno != EINTR) {
      return Status::IoError(std::string("poll: ") + strerror(errno));
    }
    if (now >= next_expiry) {
      ExpireSubjects(now);
      next_expiry = now + 100000;
    }
    if (stats_every > 0 && now >= next_stats) {
      spdlog::info("{}", StatsLine());
      next_stats = now + stats_every;
    }
  }
  return Status::Ok();
}

void Bridge::Count(const std::string& reason, const std::string& detail,
                   uint64_t now_us) {
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    ++stats_.drops[reason];
  }
  if (!options_.log) return;
  if (log_limits_.size() > 64 && log_limits_.count(reason) == 0) return;
  LogLimit& l = log_limits_[reason];
  const uint64_t interval =
      static_cast<uint64_t>(options_.log_interval_seconds * 1e6);
  if (!l.logged || now_us - l.last_us >= interval) {
    spdlog::warn("bridge: dropped ({}): {}{}", reason, EscapeText(detail, 512),
                 l.suppressed ? fmt::format(" [+{} more since last report]",
                                            l.suppressed)
                              : std::string());
    l.logged = true;
    l.last_us = now_us;
    l.suppressed = 0;
  } else {
    ++l.suppressed;
  }
}

void Bridge::LogRig(const Subject& s, uint64_t now_us) {
  if (!options_.log) return;
  LogLimit& l = log_limits_["(rig)"];
  if (l.logged && now_us - l.last_us < 1000000) {
    ++l.suppressed;
    return;
  }
  l.logged = true;
  l.last_us = now_us;
  l.suppressed = 0;
  StatusOr<BodyMap> map = FindBodyMap(s.skeleton, options_.joint_map.get());
  if (map.ok()) {
    spdlog::info("bridge: session {}: {} joints, rig {}", s.session,
                 s.skeleton.num_joints(), map->rig);
  } else {
    spdlog::warn("bridge: session {}: serve will not map this rig: {}",
                 s.session, EscapeText(map.status().message(), 512));
  }
}

std::string Bridge::SessionName(const std::string& subject) const {
  std::string name;
  if (subject.empty()) {
    name = options_.session.empty() ? options_.from.scheme : options_.session;
  } else {
    name =
        options_.session.empty() ? subject : options_.session + "." + subject;
  }
  for (char& c : name) {
    const unsigned char u = static_cast<unsigned char>(c);
    if (u <= 32 || u >= 127) c = '_';
  }
  if (name.size() > kMaxSessionName) name.resize(kMaxSessionName);
  return name;
}

int Bridge::HandleDatagram(const uint8_t* data, size_t size, uint64_t now_us) {
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    ++stats_.datagrams;
  }
  frames_.clear();
  Status st = decoder_->Decode(data, size, &frames_);
  if (!st.ok()) Count(VendorDropReason(st.message()), st.message(), now_us);
  int sent = 0;
  for (VendorFrame& f : frames_) sent += HandleFrame(&f, now_us);
  return sent;
}

Bridge::Subject* Bridge::FindOrAddSubject(const std::string& subject,
                                          uint64_t now_us) {
  auto it = subjects_.find(subject);
  if (it != subjects_.end()) return it->second.get();
  if (subjects_.size() >= static_cast<size_t>(options_.max_subjects)) {
    Count("too_large",
          "subject '" + subject.substr(0, 64) + "' over the limit of " +
              std::to_string(options_.max_subjects) + " subjects",
          now_us);
    return nullptr;
  }
  auto s = std::make_unique<Subject>();
  s->session = SessionName(subject);
  s->fps = options_.fps;
  if (auto seq = last_seq_.find(s->session); seq != last_seq_.end()) {
    s->seq = seq->second;
  }
  it = subjects_.emplace(subject, std::move(s)).first;
  std::lock_guard<std::mutex> lock(stats_mu_);
  ++stats_.subjects;
  return it->second.get();
}

bool Bridge::TrackFrameNumber(Subject* s, const VendorFrame& frame,
                              uint64_t now_us) {
  bool backwards = false;
  if (s->have_number && !frame.ordered &&
      frame.frame_number <= s->last_number) {
    const bool restart =
        s->backwards_run > 0 && frame.frame_number > s->backwards_last;
    s->backwards_run =
        restart || s->backwards_run == 0 ? s->backwards_run + 1 : 1;
    s->backwards_last = frame.frame_number;
    if (s->backwards_run >= kRebaseAfter) {
      s->backwards_run = 0;  // a restarted sender: take its numbers
    } else {
      backwards = true;
      const bool dup = frame.frame_number == s->last_number;
      Count(dup ? "duplicate" : "reordered",
            "session " + s->session + ": frame " +
                std::to_string(frame.frame_number) + " after " +
                std::to_string(s->last_number),
            now_us);
    }
  } else {
    s->backwards_run = 0;
  }
  if (!backwards) {
    s->have_number = true;
    s->last_number = frame.frame_number;
  }
  return backwards;
}

void Bridge::PublishBackwards(const Subject& s, const VendorFrame& frame,
                              uint64_t now_us) {
  // serve drops a seq at or below the last and tells the client.
  if (s.seq == 0) return;
  const std::string topic = FrameTopic(s.session);
  FrameData d;
  d.session = s.session;
  d.seq = s.seq;
  d.capture_time_us = now_us;
  d.fps = static_cast<float>(s.fps);
  d.positions = frame.positions.data();
  d.num_positions = frame.positions.size();
  publisher_->Publish(topic, encoder_.EncodeFrame(d));
}

void Bridge::TakeSkeleton(Subject* s, const VendorFrame& frame,
                          uint64_t now_us) {
  if (frame.skeleton == s->vendor_skeleton ||
      (s->vendor_skeleton != nullptr &&
       *frame.skeleton == *s->vendor_skeleton)) {
    return;
  }
  if (!s->waiting.empty() &&
      !(*s->waiting.back().skeleton == *frame.skeleton)) {
    s->waiting.clear();  // the rig changed before the rate was known
    s->times.clear();
  }
  s->vendor_skeleton = frame.skeleton;
  s->skeleton.names = frame.skeleton->names;
  s->skeleton.parents = frame.skeleton->parents;
  s->skeleton.offsets.assign(frame.skeleton->names.size(),
                             Eigen::Vector3f::Zero());
  s->skeleton_changed = true;
  LogRig(*s, now_us);
}

int Bridge::EstimateRate(Subject* s, VendorFrame* frame, uint64_t now_us) {
  s->times.push_back(frame->timestamp_s >= 0 ? frame->timestamp_s
                                             : now_us * 1e-6);
  s->waiting.push_back(std::move(*frame));
  if (s->times.size() < static_cast<size_t>(kFpsFrames + 1)) return 0;
  std::vector<double> dt;
  for (size_t i = 1; i < s->times.size(); ++i) {
    dt.push_back(s->times[i] - s->times[i - 1]);
  }
  std::nth_element(dt.begin(), dt.begin() + dt.size() / 2, dt.end());
  const double median = dt[dt.size() / 2];
  double fps = median > 0 ? 1.0 / median : 0;
  if (std::fabs(fps - std::round(fps)) <= 0.005 * fps) {
    fps = std::round(fps);
  } else {
    fps = std::round(fps * 100) / 100;
  }
  if (!SourceFpsInRange(fps)) {
    Count("malformed",
          "session " + s->session + ": frame interval gives " +
              std::to_string(fps) + " Hz, outside [1, 1000]",
          now_us);
    s->waiting.erase(s->waiting.begin());
    s->times.erase(s->times.begin());
    return 0;
  }
  s->fps = fps;
  int sent = 0;
  std::vector<VendorFrame> waiting = std::move(s->waiting);
  s->waiting.clear();
  s->times.clear();
  for (const VendorFrame& f : waiting) sent += Publish(s, f, now_us);
  return sent;
}

int Bridge::HandleFrame(VendorFrame* frame, uint64_t now_us) {
  {
    std::lock_guard<std::mutex> lock(stats_mu_);
    ++stats_.frames_decoded;
  }
  if (frame->skeleton == nullptr ||
      frame->positions.size() != frame->skeleton->names.size() * 3 ||
      frame->skeleton->names.empty()) {
    Count("malformed", "a decoded frame without a matching skeleton", now_us);
    return 0;
  }
  Subject* s = FindOrAddSubject(frame->subject, now_us);
  if (s == nullptr) return 0;
  s->last_seen_us = now_us;
  // Duplicates and reordering, by the vendor's frame number.
  const bool backwards = TrackFrameNumber(s, *frame, now_us);
  if (!frame->problem.empty()) {
    Count(VendorDropReason(frame->problem),
          "session " + s->session + ": " + frame->problem, now_us);
  } else if (FindBadPosition(frame->positions.data(),
                             frame->positions.size()) >= 0) {
    Count("non_finite", "session " + s->session + ": a position is not finite",
          now_us);
  }
  if (backwards) {
    PublishBackwards(*s, *frame, now_us);
    return 0;
  }
  TakeSkeleton(s, *frame, now_us);
  if (s->fps <= 0 && frame->fps > 0 && SourceFpsInRange(frame->fps)) {
    s->fps = frame->fps;
  }
  if (s->fps > 0) return Publish(s, *frame, now_us);
  // Estimate the rate from the first frames' times.
  return EstimateRate(s, frame, now_us);
}

int Bridge::Publish(Subject* s, const VendorFrame& frame, uint64_t now_us) {
  const int every =
      options_.skeleton_every_seconds > 0
          ? std::max(1, static_cast<int>(std::lround(
                            options_.skeleton_every_seconds * s->fps)))
          : 0;
  const bool send_skeleton = s->skeleton_changed ||
                             s->frames_since_skeleton < 0 ||
                             (every > 0 && s->frames_since_skeleton >= every);
  FrameData d;
  d.session = s->session;
  d.seq = ++s->seq;
  d.capture_time_us = now_us;
  d.fps = static_cast<float>(s->fps);
  d.skeleton = send_skeleton ? &s->skeleton : nullptr;
  d.positions = frame.positions.data();
  d.num_positions = frame.positions.size();
  s->frames_since_skeleton = send_skeleton ? 1 : s->frames_since_skeleton + 1;
  s->skeleton_changed = false;
  const bool ok =
      publisher_->Publish(FrameTopic(s->session), encoder_.EncodeFrame(d));
  if (!ok) {
    Count("publish_dropped", "session " + s->session + ": publisher queue full",
          now_us);
    return 0;
  }
  std::lock_guard<std::mutex> lock(stats_mu_);
  ++stats_.frames_sent;
  return 1;
}

void Bridge::ExpireSubjects(uint64_t now_us) {
  const uint64_t timeout =
      static_cast<uint64_t>(options_.subject_timeout_seconds * 1e6);
  for (auto it = subjects_.begin(); it != subjects_.end();) {
    if (now_us > it->second->last_seen_us &&
        now_us - it->second->last_seen_us > timeout) {
      if (last_seq_.size() >= 16 * static_cast<size_t>(options_.max_subjects)) {
        last_seq_.clear();
      }
      last_seq_[it->second->session] = it->second->seq;
      Count("subject_lost",
            "session " + it->second->session + ": nothing for " +
                std::to_string(options_.subject_timeout_seconds) + " s",
            now_us);
      it = subjects_.erase(it);
    } else {
      ++it;
    }
  }
}

BridgeStats Bridge::stats() const {
  std::lock_guard<std::mutex> lock(stats_mu_);
  return stats_;
}

std::string Bridge::StatsLine() const {
  const BridgeStats s = stats();
  std::string drops;
  for (const auto& [reason, n] : s.drops) {
    drops += fmt::format("{}{}={}", drops.empty() ? "" : " ", reason, n);
  }
  return fmt::format(
      "bridge: {} datagrams, {} frames decoded, {} sent, {} sessions, {} "
      "dropped{}{}{}",
      s.datagrams, s.frames_decoded, s.frames_sent, s.subjects,
      s.dropped_total(), drops.empty() ? "" : " (", drops,
      drops.empty() ? "" : ")");
}

Status ReplayVendor(const std::vector<Motion>& motions,
                    const std::vector<std::vector<int>>& mappings,
                    const std::string& scheme, const VendorOptions& vendor,
                    const std::string& host, int port,
                    const ReplayOptions& options, const std::atomic<bool>* stop,
                    ReplayStats* stats) {
  if (std::string e; !options.IsValid(&e)) return Status::InvalidArgument(e);
  if (motions.empty() || motions.size() != mappings.size()) {
    return Status::InvalidArgument("nothing to replay");
  }
  std::vector<std::unique_ptr<VendorEncoder>> encoders;
  for (size_t i = 0; i < motions.size(); ++i) {
    StatusOr<std::unique_ptr<VendorEncoder>> e =
        MakeVendorEncoder(scheme, &motions[i], mappings[i], vendor);
    if (!e.ok()) return e.status();
    encoders.push_back(std::move(*e));
  }
  addrinfo hints{};
  hints.ai_family = AF_INET;
  hints.ai_socktype = SOCK_DGRAM;
  addrinfo* res = nullptr;
  const std::string service = std::to_string(port);
  if (int rc = ::getaddrinfo(host.c_str(), service.c_str(), &hints, &res);
      rc != 0 || res == nullptr) {
    return Status::InvalidArgument("cannot resolve host " +
                                   EscapeText(host, 64) + ": " +
                                   gai_strerror(rc));
  }
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (fd < 0) {
    ::freeaddrinfo(res);
    return Status::IoError(std::string("socket: ") + strerror(errno));
  }
  const int big = 4 << 20;
  ::setsockopt(fd, SOL_SOCKET, SO_SNDBUF, &big, sizeof(big));
  const int connected = ::connect(fd, res->ai_addr, res->ai_addrlen);
  ::freeaddrinfo(res);
  if (connected != 0) {
    const std::string why = strerror(errno);
    ::close(fd);
    return Status::IoError("cannot send to udp " + EscapeText(host, 64) + ":" +
                           service + ": " + why);
  }
  auto should_stop = [&] { return stop != nullptr && stop->load(); };
  std::this_thread::sleep_for(
      std::chrono::duration<double>(options.start_delay_seconds));
  std::vector<std::vector<uint8_t>> datagrams;
  Status result = Status::Ok();
  uint64_t frames = 0;
  double clock = 0;  // seconds of the stream so far (files and loops)
  do {
    for (size_t i = 0; i < motions.size() && !should_stop(); ++i) {
      const Motion& m = motions[i];
      encoders[i]->SetTimeOffset(clock);
      clock += m.num_frames / m.fps;
      const auto t0 = std::chrono::steady_clock::now();
      for (int f = 0; f < m.num_frames && !should_stop(); ++f) {
        if (options.rate > 0) {
          std::this_thread::sleep_until(
              t0 +
              std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                  std::chrono::duration<double>(f / (m.fps * options.rate))));
        }
        datagrams.clear();
        if (Status st = encoders[i]->Encode(f, &datagrams); !st.ok()) {
          ::close(fd);
          return st;
        }
        bool ok = true;
        for (const std::vector<uint8_t>& d : datagrams) {
          ok = ::send(fd, d.data(), d.size(), 0) ==
                   static_cast<ssize_t>(d.size()) &&
               ok;
        }
        if (stats) ++(ok ? stats->frames_sent : stats->frames_dropped);
        if (options.max_frames > 0 &&
            ++frames >= static_cast<uint64_t>(options.max_frames)) {
          ::close(fd);
          return Status::Ok();
        }
      }
      if (stats) ++stats->files;
    }
  } while (options.loop && !should_stop());
  ::close(fd);
  return result;
}

}  // namespace kinematch
