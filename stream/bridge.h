// stream/bridge.h: a capture system's own UDP stream (VMC, Rokoko Studio
// Live, OptiTrack NatNet, Xsens MVN: adapters/vendor/vendor.h) in, wire
// Frames out, as `kinematch bridge` runs it.
//
// Each datagram goes to the scheme's VendorDecoder; each VendorFrame it
// completes is one subject at one instant and becomes a Frame of session
//   <--session>.<subject>   (--session given, the subject named)
//   <subject>               (no --session)
//   <--session> or <scheme> (an unnamed subject: VMC)
// (bytes outside printable ASCII, and spaces, become '_'; cut to
// kMaxSessionName). Frames are published as `replay` publishes them
// (WireEncoder::EncodeFrame on "frame.<session>" through a FramePublisher):
// seq counts 1, 2, ... per session, the skeleton (names and parents) goes on
// a session's first frame, whenever the subject's skeleton changes, and
// every skeleton_every_seconds; capture_time_us is the bridge's wall clock
// at the datagram's arrival.
//
// Rate: BridgeOptions::fps when set, else the vendor's (Rokoko's "fps"),
// else estimated from the subject's first kFpsFrames + 1 vendor timestamps
// (arrival times when it has none): 1 / the median interval, rounded to the
// nearest integer Hz when within 0.5 % of one, else to 0.01 Hz. Those first
// frames wait in the bridge until the rate is known, then go out in order.
//
// Bad input is counted by reason (kVendorDropReasons) and never stops the
// bridge; each reason is logged at most once per log_interval_seconds, with
// the number suppressed since. Where the problem belongs to one subject the
// session's client hears of it through serve's SessionStatus, as for any
// other source:
//   - a datagram the decoder refuses (truncated, malformed, unknown address,
//     too large) names no subject: counted and logged only;
//   - a frame with NaN positions (missing_bone, zero_quaternion, non_finite:
//     VendorFrame::problem) is counted and forwarded; serve drops it as
//     non_finite and tells the session's client;
//   - a frame number equal to (duplicate) or below (reordered) the subject's
//     last is counted and forwarded with the session's last seq again, which
//     serve drops as seq_backwards and reports. kRebaseAfter such frames in a
//     row that increase among themselves are a restarted sender: the
//     subject's frame numbers start over from them. Frames whose decoder
//     already keeps the order (VendorFrame::ordered: NatNet, MVN, whose
//     decoders drop those datagrams with a reason of their own) are taken
//     as in order, so the decoder's rule for restarts and corrupted numbers
//     is the only one;
//   - a subject not heard of for subject_timeout_seconds is counted
//     (subject_lost) and forgotten (serve expires its session after its own
//     idle timeout and reports "expired"); if it comes back it starts afresh
//     with its skeleton, its seq continuing where it stopped;
//   - a frame the publisher could not queue is counted as publish_dropped.
//
// Each new or changed skeleton is logged (rate-limited) with the rig
// FindBodyMap recognises it as, with options.joint_map, or as a warning
// listing the body joints serve will not find.
//
// Sockets: one UDP socket bound to HOST:PORT of the --from URL; a multicast
// group (224.0.0.0/4, NatNet's 239.255.42.99) is joined on
// BridgeOptions::interface (INADDR_ANY by default) with the socket bound to
// the port on all addresses.
//
// Thread safety: a Bridge is used from one thread (Run's); stats() may be
// read from others.

#ifndef KINEMATCH_STREAM_BRIDGE_H_
#define KINEMATCH_STREAM_BRIDGE_H_

#include <atomic>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <string>
#include <vector>

#include "adapters/joint_map.h"
#include "adapters/vendor/vendor.h"
#include "adapters/vendor/vendor_frame.h"
#include "adapters/wire/wire_codec.h"
#include "core/status.h"
#include "stream/match_publisher.h"
#include "stream/replayer.h"

namespace kinematch {

// scheme://HOST:PORT, split. The port defaults to the scheme's
// (VendorDefaultPort).
struct BridgeUrl {
  std::string scheme, host;
  int port = 0;
};
// InvalidArgument naming the problem: no "://", an unknown scheme (the
// message lists the known ones), no host, a port outside 0-65535 (0: any
// free port; Bridge::port() says which after Open).
StatusOr<BridgeUrl> ParseBridgeUrl(const std::string& url);

struct BridgeOptions {
  BridgeUrl from;
  std::string session;    // prefix (see the file comment)
  std::string interface;  // multicast: the local address to join on
  double fps = 0;         // 0: the vendor's or estimated
  double skeleton_every_seconds = 1.0;
  double subject_timeout_seconds = 2.0;
  double log_interval_seconds = 1.0;  // per drop reason
  double stats_every_seconds = 0;     // Run logs StatsLine() (0: never)
  bool log = true;
  int max_subjects = 1024;  // beyond: frames of new subjects are too_large
  int rcvbuf_bytes = 8 << 20;
  // --joint-map: only checked here (each new skeleton is logged with the rig
  // it maps as, or the body joints it lacks); serve needs the same map.
  std::shared_ptr<const JointMap> joint_map;

  bool IsValid(std::string* error) const;
};

struct BridgeStats {
  uint64_t datagrams = 0;
  uint64_t frames_decoded = 0;
  uint64_t frames_sent = 0;
  uint64_t subjects = 0;                  // sessions started
  std::map<std::string, uint64_t> drops;  // reason -> count
  uint64_t dropped_total() const;
};

// Not copyable or movable: it owns the UDP socket (docs/design.md, Copying).
class Bridge {
 public:
  static constexpr int kFpsFrames = 8;
  static constexpr int kRebaseAfter = 3;

  // publisher must be open and outlive the bridge.
  Bridge(BridgeOptions options, std::unique_ptr<VendorDecoder> decoder,
         FramePublisher* publisher);
  ~Bridge();

  // Binds the UDP socket (and joins the multicast group).
  Status Open();
  int port() const { return port_; }  // the bound port (after Open)
  // Receives and handles datagrams until *stop (checked every 100 ms).
  Status Run(const std::atomic<bool>* stop);
  // One datagram that arrived at now_us (wall clock, us): what Run does
  // with each. Returns the number of Frames published.
  int HandleDatagram(const uint8_t* data, size_t size, uint64_t now_us);
  // Forgets subjects not heard of for subject_timeout_seconds.
  void ExpireSubjects(uint64_t now_us);

  BridgeStats stats() const;
  // One line: datagrams, frames, sessions and the drops by reason.
  std::string StatsLine() const;

 private:
  struct Subject;
  int HandleFrame(VendorFrame* frame, uint64_t now_us);
  // HandleFrame's steps. The subject's state, added (and counted) on its
  // first frame; nullptr (counted too_large) beyond max_subjects.
  Subject* FindOrAddSubject(const std::string& subject, uint64_t now_us);
  // Follows the vendor's frame numbers; true (counted duplicate or
  // reordered) when `frame` goes backwards and is not a restarted sender.
  bool TrackFrameNumber(Subject* s, const VendorFrame& frame, uint64_t now_us);
  // A backwards frame: sent again with the last seq, which serve drops and
  // reports to its client (nothing before the first Frame).
  void PublishBackwards(const Subject& s, const VendorFrame& frame,
                        uint64_t now_us);
  // Takes frame's skeleton when it differs from the subject's (a new rig).
  void TakeSkeleton(Subject* s, const VendorFrame& frame, uint64_t now_us);
  // Holds *frame until kFpsFrames + 1 frame times give the rate, then
  // publishes the frames held; the Frames sent.
  int EstimateRate(Subject* s, VendorFrame* frame, uint64_t now_us);
  int Publish(Subject* s, const VendorFrame& frame, uint64_t now_us);
  void Count(const std::string& reason, const std::string& detail,
             uint64_t now_us);
  std::string SessionName(const std::string& subject) const;
  void LogRig(const Subject& s, uint64_t now_us);

  BridgeOptions options_;
  std::unique_ptr<VendorDecoder> decoder_;
  FramePublisher* publisher_;
  WireEncoder encoder_;
  int fd_ = -1;
  int port_ = 0;
  std::map<std::string, std::unique_ptr<Subject>> subjects_;
  // The last seq of every session name (also after its subject is
  // forgotten, so that a returning subject's frames are not seq_backwards at
  // serve); cleared beyond 16 x max_subjects names.
  std::map<std::string, uint64_t> last_seq_;
  struct LogLimit {
    uint64_t last_us = 0;
    bool logged = false;
    uint64_t suppressed = 0;
  };
  std::map<std::string, LogLimit> log_limits_;
  std::vector<VendorFrame> frames_;  // scratch
  mutable std::mutex stats_mu_;
  BridgeStats stats_;
};

// `replay FILE --as SCHEME --to udp://HOST:PORT`: sends the motions as the
// vendor's stream (MakeVendorEncoder; mappings[i] is motions[i]'s body map)
// from one UDP socket, paced as Replay() paces (options.rate,
// start_delay_seconds, loop, max_frames; rate 0 sends as fast as the socket
// takes them, which a receiver may not keep up with); each file and loop
// continues the stream's clock (VendorEncoder::SetTimeOffset). stats counts
// frames
// (a frame may be several datagrams); a datagram the kernel refuses counts
// the frame as dropped.
Status ReplayVendor(const std::vector<Motion>& motions,
                    const std::vector<std::vector<int>>& mappings,
                    const std::string& scheme, const VendorOptions& vendor,
                    const std::string& host, int port,
                    const ReplayOptions& options, const std::atomic<bool>* stop,
                    ReplayStats* stats);

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_BRIDGE_H_
