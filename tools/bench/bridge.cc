// tools/bench/bridge.cc: `kinematch bench bridge`, what the vendor bridge
// (stream/bridge.h) adds to a datagram's way into ZeroMQ.
//
// Two relays over loopback, measured interleaved in the same run on the
// same datagrams (a real AMC take encoded by the scheme's encoder):
//   floor   a bare relay: recv() a UDP datagram, publish its bytes on a
//           FramePublisher (ZeroMQ PUB) as they are;
//   bridge  stream/bridge.h's Bridge::Run: recv(), decode, build the Frame,
//           publish.
// One sender thread sends datagram i to the floor at t0 + i / rate and to
// the bridge half a period later; one SUB socket, connected to both
// publishers, receives both in one thread and tells them apart by topic. So
// both paths see the same machine, the same preemptions, the same sockets
// and the same receiving thread, a quarter of a millisecond apart
// (measured on a shared machine, separate runs of the two paths differed by
// +-2 ms at p99; interleaved, by what the bridge adds). Latency = a
// message's arrival minus its datagram's send() (steady clock, one
// process). Rows per scheme and run: floor p50/p99, bridge p50/p99, added
// p99 = bridge p99 - floor p99 (the goal: <= 0.2 ms); then the median of
// each over --runs runs, and the bridge's own work per datagram timed in
// process (Bridge::HandleDatagram: decode, Frame, publish) in wall time and
// in the thread's CPU time, which preemption does not reach.
// --json OUT.jsonl appends one row per scheme (the medians).
#include "stream/bridge.h"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
#include <zmq.hpp>

#include "adapters/joint_map.h"
#include "adapters/motion_io.h"
#include "adapters/vendor/mvn.h"
#include "adapters/vendor/natnet.h"
#include "adapters/vendor/vendor.h"
#include "stream/match_publisher.h"
#include "tools/bench/bench.h"
#include "tools/cli/common.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

namespace {

using Clock = std::chrono::steady_clock;

double Us(Clock::time_point a, Clock::time_point b) {
  return std::chrono::duration<double, std::micro>(b - a).count();
}

int BoundUdp(int* port) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  const int big = 8 << 20;
  ::setsockopt(fd, SOL_SOCKET, SO_RCVBUF, &big, sizeof(big));
  if (::bind(fd, reinterpret_cast<sockaddr*>(&a), sizeof(a)) != 0) {
    ::close(fd);
    return -1;
  }
  socklen_t len = sizeof(a);
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&a), &len);
  *port = ntohs(a.sin_port);
  return fd;
}

// One path's latencies.
struct Latency {
  std::vector<double> us;
  size_t lost = 0;
};

// Sends datagram i to `floor_port` at t0 + i / rate and to `bridge_port`
// half a period later, while one SUB connected to both endpoints receives:
// messages on `floor_topic` are the floor's, the others the bridge's.
void MeasureInterleaved(const std::vector<std::vector<uint8_t>>& datagrams,
                        int floor_port, const std::string& floor_endpoint,
                        const std::string& floor_topic, int bridge_port,
                        const std::string& bridge_endpoint, double rate,
                        Latency* floor, Latency* bridge) {
  zmq::context_t context(1);
  zmq::socket_t sub(context, zmq::socket_type::sub);
  sub.set(zmq::sockopt::subscribe, "");
  sub.set(zmq::sockopt::rcvhwm, 1 << 20);
  sub.connect(floor_endpoint);
  sub.connect(bridge_endpoint);
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  auto udp_to = [](int port) {
    const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    sockaddr_in to{};
    to.sin_family = AF_INET;
    to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to.sin_port = htons(static_cast<uint16_t>(port));
    ::connect(fd, reinterpret_cast<sockaddr*>(&to), sizeof(to));
    return fd;
  };
  const int tx_floor = udp_to(floor_port), tx_bridge = udp_to(bridge_port);
  const size_t n = datagrams.size();
  std::vector<Clock::time_point> sent_f(n), sent_b(n), got_f(n), got_b(n);
  std::atomic<size_t> got_floor{0}, got_bridge{0};
  std::thread rx([&] {
    sub.set(zmq::sockopt::rcvtimeo, 1000);
    while (got_floor.load() < n || got_bridge.load() < n) {
      zmq::message_t topic;
      if (!sub.recv(topic)) break;
      const auto at = Clock::now();
      const bool is_floor = topic.to_string_view() == floor_topic;
      zmq::message_t part;
      while (topic.more() || part.more()) {
        if (!sub.recv(part) || !part.more()) break;
      }
      std::atomic<size_t>& count = is_floor ? got_floor : got_bridge;
      const size_t i = count.load();
      if (i < n) (is_floor ? got_f : got_b)[i] = at;
      count.fetch_add(1);
    }
  });
  const auto t0 = Clock::now();
  auto at = [&](double i) {
    return t0 + std::chrono::duration_cast<Clock::duration>(
                    std::chrono::duration<double>(i / rate));
  };
  for (size_t i = 0; i < n; ++i) {
    std::this_thread::sleep_until(at(static_cast<double>(i)));
    sent_f[i] = Clock::now();
    ::send(tx_floor, datagrams[i].data(), datagrams[i].size(), 0);
    std::this_thread::sleep_until(at(i + 0.5));
    sent_b[i] = Clock::now();
    ::send(tx_bridge, datagrams[i].data(), datagrams[i].size(), 0);
  }
  rx.join();
  ::close(tx_floor);
  ::close(tx_bridge);
  const size_t nf = std::min(n, got_floor.load()),
               nb = std::min(n, got_bridge.load());
  floor->lost = n - nf;
  bridge->lost = n - nb;
  for (size_t i = 0; i < nf; ++i) floor->us.push_back(Us(sent_f[i], got_f[i]));
  for (size_t i = 0; i < nb; ++i) {
    bridge->us.push_back(Us(sent_b[i], got_b[i]));
  }
}

double ThreadCpuUs() {
  timespec t{};
  ::clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
  return t.tv_sec * 1e6 + t.tv_nsec / 1e3;
}

// The scheme's datagrams for `frames` frames of `m` (looping; each loop a
// later clock, so frame numbers keep rising): *prelude the descriptions
// sent before the first frame (NatNet's model definition, MVN's meta
// data), *datagrams one per frame.
Status EncodeStream(const std::string& scheme, const Motion& m,
                    const std::vector<int>& map, int frames,
                    std::vector<std::vector<uint8_t>>* prelude,
                    std::vector<std::vector<uint8_t>>* datagrams) {
  Motion looped = m;
  looped.num_frames = frames;
  looped.positions.clear();
  for (int f = 0; f < frames; ++f) {
    const float* p = m.frame(f % m.num_frames);
    looped.positions.insert(looped.positions.end(), p, p + m.num_joints() * 3);
  }
  StatusOr<std::unique_ptr<VendorEncoder>> e = Status::Ok();
  if (scheme == "natnet") {
    NatNetOptions o;
    o.skeleton_name = "bench";
    o.description_every = 0;  // once, before the first frame
    e = MakeNatNetEncoderOr(looped, map, o);
  } else if (scheme == "mvn") {
    MvnOptions o;
    o.character_name = "bench";
    o.meta_every = 0;
    e = MakeMvnEncoderOr(looped, map, o);
  } else {
    VendorOptions vo;
    vo.subject = "bench";
    e = MakeVendorEncoder(scheme, &looped, map, vo);
  }
  if (!e.ok()) return e.status();
  for (int f = 0; f < frames; ++f) {
    std::vector<std::vector<uint8_t>> out;
    if (Status st = (*e)->Encode(f, &out); !st.ok()) return st;
    if (out.empty() || (f > 0 && out.size() != 1)) {
      return Status::InvalidArgument(scheme + " frames are not one datagram");
    }
    for (size_t k = 0; k + 1 < out.size(); ++k) {
      prelude->push_back(std::move(out[k]));
    }
    datagrams->push_back(std::move(out.back()));
  }
  return Status::Ok();
}

struct RunRow {
  double floor_p50, floor_p99, bridge_p50, bridge_p99, added_p99;
  size_t lost;
};

// Prints `error: <st>` and returns kExitBadInput.
int BadInput(const Status& st) {
  std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
  return kExitBadInput;
}

// Sends each of `datagrams` once, in order, to 127.0.0.1:`port`.
void SendEach(const std::vector<std::vector<uint8_t>>& datagrams, int port) {
  const int tx = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  to.sin_port = htons(static_cast<uint16_t>(port));
  for (const auto& d : datagrams) {
    ::sendto(tx, d.data(), d.size(), 0, reinterpret_cast<sockaddr*>(&to),
             sizeof(to));
  }
  ::close(tx);
}

// The floor: recv() each datagram on `fd` and publish its bytes on `pub`
// as they are, until *stop.
void RelayBytes(int fd, FramePublisher* pub, const std::atomic<bool>* stop) {
  std::vector<uint8_t> buf(65536);
  while (!stop->load()) {
    pollfd pf{fd, POLLIN, 0};
    if (::poll(&pf, 1, 100) <= 0) continue;
    const ssize_t n = ::recv(fd, buf.data(), buf.size(), 0);
    if (n <= 0) continue;
    pub->Publish("frame.floor",
                 std::string_view(reinterpret_cast<char*>(buf.data()),
                                  static_cast<size_t>(n)));
  }
}

// One scheme's encoded stream: the descriptions, then one datagram a frame.
struct EncodedStream {
  std::string scheme;
  double fps = 0;
  std::vector<std::vector<uint8_t>> prelude, datagrams;
};

// One run of both relays, interleaved: *r its row, *dropped += what the
// bridge dropped. kExitOk, or kExitBadInput with the error printed.
int MeasureRelaysOnce(const EncodedStream& s, double rate, RunRow* r,
                      uint64_t* dropped) {
  PublisherOptions p;
  p.endpoint = "tcp://127.0.0.1:*";
  p.sndhwm = 1 << 20;
  FramePublisher floor_pub, bridge_pub;
  for (FramePublisher* pub : {&floor_pub, &bridge_pub}) {
    if (Status st = pub->Open(p); !st.ok()) return BadInput(st);
  }
  // Floor: recv -> publish the bytes.
  int floor_port = 0;
  const int fd = BoundUdp(&floor_port);
  if (fd < 0) {
    std::fprintf(stderr, "error: no UDP socket on 127.0.0.1\n");
    return kExitBadInput;
  }
  std::atomic<bool> stop{false};
  std::thread floor_relay(RelayBytes, fd, &floor_pub, &stop);
  // Bridge: recv -> decode -> Frame -> publish.
  BridgeOptions o;
  o.from.scheme = s.scheme;
  o.from.host = "127.0.0.1";
  o.from.port = 0;
  o.fps = s.fps;  // no rate estimate: every datagram gives its Frame
  o.log = false;
  o.subject_timeout_seconds = 60;
  Bridge bridge(o, std::move(*MakeVendorDecoder(s.scheme)), &bridge_pub);
  if (Status st = bridge.Open(); !st.ok()) {
    std::fprintf(stderr, "error: %s\n", st.ToString().c_str());
    stop.store(true);
    floor_relay.join();
    ::close(fd);
    return kExitBadInput;
  }
  std::thread bridge_relay([&] {
    Status st = bridge.Run(&stop);
    (void)st;
  });
  // The descriptions first, to the bridge only (they give no Frame).
  SendEach(s.prelude, bridge.port());
  Latency floor, bridged;
  MeasureInterleaved(s.datagrams, floor_port, floor_pub.endpoint(),
                     "frame.floor", bridge.port(), bridge_pub.endpoint(), rate,
                     &floor, &bridged);
  stop.store(true);
  floor_relay.join();
  bridge_relay.join();
  ::close(fd);
  *dropped += bridge.stats().dropped_total();
  r->floor_p50 = Percentile(floor.us, 50);
  r->floor_p99 = Percentile(floor.us, 99);
  r->bridge_p50 = Percentile(bridged.us, 50);
  r->bridge_p99 = Percentile(bridged.us, 99);
  r->added_p99 = r->bridge_p99 - r->floor_p99;
  r->lost = floor.lost + bridged.lost;
  return kExitOk;
}

// The bridge's own work per datagram, in process (decode, Frame,
// publish), over `runs` runs: *wall in wall time, *cpu in the thread's CPU
// time, microseconds. kExitOk, or kExitBadInput with the error printed.
int MeasureBridgeWork(const EncodedStream& s, int runs,
                      std::vector<double>* wall, std::vector<double>* cpu) {
  for (int run = 0; run < runs; ++run) {
    FramePublisher pub;
    PublisherOptions p;
    p.endpoint = "tcp://127.0.0.1:*";
    p.sndhwm = 1 << 20;
    if (Status st = pub.Open(p); !st.ok()) return BadInput(st);
    BridgeOptions o;
    o.from.scheme = s.scheme;
    o.from.host = "127.0.0.1";
    o.fps = s.fps;
    o.log = false;
    Bridge bridge(o, std::move(*MakeVendorDecoder(s.scheme)), &pub);
    uint64_t now = 1000000;
    for (const auto& d : s.prelude) {
      bridge.HandleDatagram(d.data(), d.size(), now);
    }
    for (const auto& d : s.datagrams) {
      const double c0 = ThreadCpuUs();
      const auto t0 = Clock::now();
      bridge.HandleDatagram(d.data(), d.size(), now += 2000);
      wall->push_back(Us(t0, Clock::now()));
      cpu->push_back(ThreadCpuUs() - c0);
    }
  }
  return kExitOk;
}

// Measures one scheme: `runs` interleaved runs (a row each), their
// medians, the in-process work; prints them and writes the --json row.
int BenchScheme(BenchContext* ctx, const EncodedStream& s, int frames,
                double rate, int runs) {
  const std::string& scheme = s.scheme;
  std::vector<RunRow> rows;
  uint64_t dropped = 0;
  for (int run = 0; run < runs; ++run) {
    RunRow r;
    if (int rc = MeasureRelaysOnce(s, rate, &r, &dropped); rc != kExitOk) {
      return rc;
    }
    rows.push_back(r);
    std::printf(
        "  %-7s run %-2d floor p50 %7.1f p99 %7.1f us  bridge p50 %7.1f "
        "p99 %7.1f us  added p99 %7.1f us  lost %zu\n",
        scheme.c_str(), run + 1, r.floor_p50, r.floor_p99, r.bridge_p50,
        r.bridge_p99, r.added_p99, r.lost);
  }
  auto median_of = [&rows](double RunRow::*field) {
    std::vector<double> v;
    for (const RunRow& r : rows) v.push_back(r.*field);
    return Median(v);
  };
  size_t lost = 0;
  for (const RunRow& r : rows) lost += r.lost;
  const double fp50 = median_of(&RunRow::floor_p50),
               fp99 = median_of(&RunRow::floor_p99),
               bp50 = median_of(&RunRow::bridge_p50),
               bp99 = median_of(&RunRow::bridge_p99),
               added = median_of(&RunRow::added_p99);
  std::printf(
      "  %-7s median floor p50 %7.1f p99 %7.1f us  bridge p50 %7.1f p99 "
      "%7.1f us  added p99 %7.1f us  (goal <= 200 us; lost %zu, %llu "
      "dropped)\n",
      scheme.c_str(), fp50, fp99, bp50, bp99, added, lost,
      static_cast<unsigned long long>(dropped));
  std::vector<double> wall, cpu;
  if (int rc = MeasureBridgeWork(s, runs, &wall, &cpu); rc != kExitOk) {
    return rc;
  }
  std::printf(
      "  %-7s work   wall p50 %7.1f p99 %7.1f us  cpu p50 %7.1f p99 %7.1f "
      "us  (in process, per datagram: decode, Frame, publish)\n",
      scheme.c_str(), Percentile(wall, 50), Percentile(wall, 99),
      Percentile(cpu, 50), Percentile(cpu, 99));
  Json row;
  row["workload"] = "bridge";
  row["scheme"] = scheme;
  row["datagrams"] = frames;
  row["rate"] = rate;
  row["runs"] = runs;
  row["floor_p50_us"] = JsonFixed(fp50, 1);
  row["floor_p99_us"] = JsonFixed(fp99, 1);
  row["bridge_p50_us"] = JsonFixed(bp50, 1);
  row["bridge_p99_us"] = JsonFixed(bp99, 1);
  row["added_p99_us"] = JsonFixed(added, 1);
  row["work_p50_us"] = JsonFixed(Percentile(wall, 50), 1);
  row["work_p99_us"] = JsonFixed(Percentile(wall, 99), 1);
  row["work_cpu_p50_us"] = JsonFixed(Percentile(cpu, 50), 1);
  row["work_cpu_p99_us"] = JsonFixed(Percentile(cpu, 99), 1);
  row["lost"] = static_cast<int64_t>(lost);
  WriteJsonLine(ctx, row);
  return kExitOk;
}

}  // namespace

int BenchBridge(BenchContext* ctx) {
  Flags flags("kinematch bench bridge [options]",
              "Datagram in -> Frame out through `kinematch bridge`, against "
              "a bare UDP ->\nZeroMQ relay interleaved in the same run.");
  std::string file =
      DefaultDataRoot() + "/hdm05/train/4/HDM_bd_hopBothLegs1hops_001_120.amc";
  std::string schemes = "vmc,rokoko,natnet,mvn";
  int frames = 3000;
  double rate = 500;
  int runs = 3;
  flags.AddString("file", &file, "the take to send (BVH or AMC)");
  flags.AddString("schemes", &schemes, "comma-separated vendor schemes");
  flags.AddInt("frames", &frames, "datagrams per relay, scheme and run");
  flags.AddDouble("rate", &rate, "datagrams per second to each relay");
  flags.AddInt("runs", &runs, "runs per scheme (the medians are reported)");
  if (int rc = flags.Parse(ctx->args); rc >= 0) return rc;
  if (frames < 10) return flags.UsageError("--frames must be >= 10");
  if (!(rate > 0) || rate > 20000) {
    return flags.UsageError("--rate must be in (0, 20000]");
  }
  if (runs < 1 || runs > 99) return flags.UsageError("--runs must be 1 to 99");
  StatusOr<LoadedBody> b = LoadBody(file, kDefaultAmcFps);
  if (!b.ok()) return BadInput(b.status());
  const Motion& m = b->motion;
  StatusOr<std::vector<int>> map = MapToBody(m.skeleton);
  if (!map.ok()) return BadInput(map.status());
  std::printf(
      "bridge: %s, %d datagrams per relay and run at %.0f/s each, floor and "
      "bridge interleaved, %d runs, loopback\n",
      file.c_str(), frames, rate, runs);
  std::string rest = schemes;
  while (!rest.empty()) {
    const size_t comma = rest.find(',');
    EncodedStream s;
    s.scheme = rest.substr(0, comma);
    s.fps = m.fps;
    rest = comma == std::string::npos ? "" : rest.substr(comma + 1);
    if (VendorDefaultPort(s.scheme) == 0) {
      return flags.UsageError("unknown scheme '" + s.scheme + "'");
    }
    if (Status st =
            EncodeStream(s.scheme, m, *map, frames, &s.prelude, &s.datagrams);
        !st.ok()) {
      return BadInput(st);
    }
    if (int rc = BenchScheme(ctx, s, frames, rate, runs); rc != kExitOk) {
      return rc;
    }
  }
  return kExitOk;
}

}  // namespace kinematch::tools
