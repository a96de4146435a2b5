// stream/osc_out.h: OSC out. The service's MatchSets, SessionStatus and
// recognition events, as Open Sound Control 1.0 over UDP, for the tools that
// speak OSC (TouchDesigner, Max/MSP, Unity and Godot OSC plugins). docs/wire.md
// "OSC out" is the prose spec; docs/clients.md has receiving sketches.
//
// OscSender turns one wire message (a verified kinematch Envelope) into OSC
// packets, written and sent with liblo, to every target:
//
//   MatchSet      one bundle (timetag "immediately"), so that a receiver that
//                 handles bundles gets a set as one unit:
//     /kinematch/matchset ,siiisi    session seq window_first_seq
//                                    window_frames reason count
//     /kinematch/match    ,sisfsiifi session rank label confidence motion
//                                    start end distance seq
//                 one /kinematch/match per match carried, best first, rank
//                 1, 2, ...; count = the /kinematch/match messages that
//                 follow (0: nothing close, or an empty MatchSet).
//   SessionStatus one message:
//     /kinematch/status   ,ssssiiii  session state reason detail seq
//                                    frames_accepted frames_dropped suppressed
//   Recognition   one message (wire v1.4, once the schema has it; a build
//                 whose schema lacks it skips such payloads as unknown):
//     /kinematch/event    ,sssfiis   session label motion confidence
//                                    first_seq last_seq state
//
// Only the types every OSC 1.0 receiver must read (i, f, s) are used: no
// int64. Integers are int32: seqs carry their low 31 bits (seq mod 2^31,
// never negative), counts and frames saturate at 2^31 - 1. confidence is -1
// when unknown. state is "accepted", "dropped", "reset", "expired" or
// "unknown" (status), "started" or "ended" (event); reason is "Periodic" or
// "IntervalClosed" (matchset).
//
// Size: every packet stays within max_packet_bytes (4096 by default: the
// receive buffer of oscpack and OscJack, the smallest among common OSC
// receivers). Strings are cut at a UTF-8 boundary: session to 128 bytes,
// label, state and reason to 64, detail to 256, motion to 128 keeping its
// tail (the file name) behind "..."; NUL bytes become '?'. A MatchSet whose
// bundle would pass the bound carries its best matches only (count says
// how many; the rest are counted in matches_cut).
//
// Send failures (an unreachable host, a full socket buffer) are counted and
// logged at most once per 10 s per sender with the number since, never
// fatal: the next message is tried again.
//
// OscRelay runs an OscSender on its own thread, fed by a ZeroMQ SUB
// connected to the service's own match PUB (topics "match.", "status.",
// "event."), so the service itself is unchanged and one slow OSC target
// cannot delay a match. `serve --osc-out udp://HOST:PORT` starts one.
//
// Thread safety: an OscSender is used by one thread at a time. OscRelay:
// Prepare/Start/Stop from one thread; stats() once Stop() returned.

#ifndef KINEMATCH_STREAM_OSC_OUT_H_
#define KINEMATCH_STREAM_OSC_OUT_H_

#include <atomic>
#include <cstddef>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "core/status.h"
#include "stream/frame_subscriber.h"
#include "stream/match_publisher.h"

namespace kinematch {

inline constexpr size_t kOscMaxPacketBytes = 4096;
inline constexpr size_t kOscMaxTargets = 16;

// The OSC addresses (docs/wire.md "OSC out").
inline constexpr const char* kOscMatchSetAddress = "/kinematch/matchset";
inline constexpr const char* kOscMatchAddress = "/kinematch/match";
inline constexpr const char* kOscStatusAddress = "/kinematch/status";
inline constexpr const char* kOscEventAddress = "/kinematch/event";

// One OSC destination, from "udp://HOST:PORT" (HOST a name, an IPv4
// address or a bracketed IPv6 one, which parses but OscSender refuses).
struct OscTarget {
  std::string url;  // as given
  std::string host;
  int port = 0;
};
// Parses `url`; on failure false and *error names what is wrong ("udp://
// only", "no host", "the port must be 1-65535", ...).
bool ParseOscUrl(std::string_view url, OscTarget* out, std::string* error);

struct OscSenderStats {
  uint64_t messages = 0;       // wire messages handed to Send()
  uint64_t match_sets = 0;     // MatchSets sent as bundles
  uint64_t statuses = 0;       // SessionStatus sent
  uint64_t events = 0;         // Recognition events sent
  uint64_t skipped = 0;        // payload types this build does not relay
  uint64_t undecodable = 0;    // failed verification
  uint64_t packets_sent = 0;   // UDP datagrams sent (per target)
  uint64_t send_failures = 0;  // datagrams liblo could not send
  uint64_t matches_cut = 0;    // matches left out of a bundle for its size
  uint64_t strings_cut = 0;    // strings shortened to their bound
};

// Not copyable or movable: it owns the liblo addresses (docs/design.md,
// Copying).
class OscSender {
 public:
  OscSender();
  ~OscSender();

  // Parses and resolves every target (InvalidArgument naming the URL when
  // one does not parse, its host does not resolve to IPv4 or is an IPv6
  // address: liblo as built by Debian sends over IPv4 only), at most
  // kOscMaxTargets. max_packet_bytes: at least 1024; past what liblo sends
  // over UDP (about 64 KiB) a large MatchSet's sends fail, and are counted.
  Status Open(const std::vector<std::string>& urls,
              size_t max_packet_bytes = kOscMaxPacketBytes);
  // Relays one wire message: `payload` is a KMW1 Envelope, verified here;
  // its payload type decides (the topic is not read). Unknown payload types
  // and undecodable buffers are counted and skipped; send failures counted.
  // Never throws. Allocates (liblo builds each message on the heap): it
  // runs on the relay's thread, off the service's path.
  void Send(std::string_view topic, std::string_view payload);

  const OscSenderStats& stats() const { return stats_; }
  const std::vector<OscTarget>& targets() const { return targets_; }

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
  std::vector<OscTarget> targets_;
  OscSenderStats stats_;
};

// Splits repeated and comma-separated --osc-out values into URLs (empty
// pieces dropped).
std::vector<std::string> SplitOscUrls(const std::vector<std::string>& values);
// What is wrong with serve's --osc-out values, "" when nothing: a URL that
// does not parse, too many, or --matches-connect (the relay subscribes to
// the service's bound match endpoint).
std::string OscOutFlagError(const std::vector<std::string>& values,
                            bool matches_connect);

// The endpoint a SUB connects to for a PUB bound on `bound` (the resolved
// endpoint, e.g. tcp://0.0.0.0:5556 -> tcp://127.0.0.1:5556; ipc:// as is).
// InvalidArgument for inproc:// (another ZeroMQ context cannot reach it).
StatusOr<std::string> ConnectableEndpoint(const std::string& bound);

// Not copyable or movable: it owns the subscriber and the relay thread
// (docs/design.md, Copying).
class OscRelay {
 public:
  OscRelay();
  ~OscRelay();  // Stop(0) if running

  // Before the service opens its match PUB: opens the sender on the
  // --osc-out values (SplitOscUrls);
  // when `matches` is a CURVE server, makes a fresh key pair for the
  // relay's SUB and admits its public key there (matches->curve.authorized).
  Status Prepare(const std::vector<std::string>& values,
                 PublisherOptions* matches);
  // Connects to the service's bound match endpoint (Service::
  // matches_endpoint()) and starts the thread. A MatchSet published before
  // the subscription reached the PUB (ZeroMQ's slow joiner, a few ms after
  // Start) is not relayed.
  Status Start(const std::string& matches_endpoint);
  // Relays what is already queued (until the socket is quiet for 100 ms,
  // at most drain_seconds), then closes. Call after the service's Stop()
  // so that its last MatchSets go out too.
  void Stop(double drain_seconds = 1.0);

  bool running() const { return thread_.joinable(); }
  const OscSenderStats& stats() const { return sender_.stats(); }
  const std::vector<OscTarget>& targets() const { return sender_.targets(); }

 private:
  void Loop();

  OscSender sender_;
  SubscriberOptions source_;  // curve: the client role set by Prepare
  FrameSubscriber subscriber_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<int64_t> drain_until_us_{0};
};

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_OSC_OUT_H_
