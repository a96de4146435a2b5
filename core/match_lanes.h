// core/match_lanes.h: the threads that match one search's candidates
// together (SearchOptions::match_threads).
//
// A fork-join group: Run(lanes, body) calls body(0) on the calling thread
// and body(1), ..., body(lanes - 1) on helper threads, and returns once
// every call has returned. A helper is a thread the group starts
// (Start) or one a caller lends it (Serve: a thread whose own work is done,
// such as a one-shot query's index loader).
//
// Between stages a helper waits spinning for up to spin_us, then sleeps on
// a condition variable, as OpenMP runtimes do by default (libgomp's
// GOMP_SPINCOUNT): a search's stages are a few milliseconds apart, and on
// the shared VMs this is measured on, a thread woken on an idle vCPU
// started 2-4 ms late in about half the searches (docs/design.md, "Matching
// on both cores"), longer than the stage it was woken for.
//
// Thread safety: Run, Start and Stop are called by one thread at a time
// (the search's); Serve by any thread, once per helper.

#ifndef KINEMATCH_CORE_MATCH_LANES_H_
#define KINEMATCH_CORE_MATCH_LANES_H_

#include <atomic>
#include <condition_variable>
#include <cstdint>
#include <functional>
#include <mutex>
#include <thread>
#include <vector>

namespace kinematch {

class MatchLanes {
 public:
  // spin_us: how long an idle helper spins before it sleeps.
  explicit MatchLanes(int spin_us = 10000) : spin_us_(spin_us) {}
  MatchLanes(const MatchLanes&) = delete;
  MatchLanes& operator=(const MatchLanes&) = delete;
  ~MatchLanes() { Stop(); }

  // Starts threads of the group's own until it has `helpers`, those lent
  // included. A started thread runs off the caller's CPU (StartOffCpu)
  // and serves (helpers() counts it) once it runs.
  void Start(int helpers);
  // Lends the calling thread as a helper until Stop (returns then).
  void Serve();
  // Helpers leave: the lent ones return from Serve, the started ones are
  // joined; a thread lent later returns at once, and Start starts none.
  void Stop();
  // The helpers serving now (started or lent).
  int helpers() const { return helpers_.load(std::memory_order_acquire); }

  // body(l) for l in [0, lanes): 0 here, the rest on helpers; returns when
  // all have returned. REQUIRES: 1 <= lanes <= 1 + helpers().
  void Run(int lanes, const std::function<void(int)>& body);

  // item(i) for each i in [0, count), once each, in claim order: on this
  // thread and on every helper serving now or starting to serve before the
  // items run out (a query's index loader, still loading when its query's
  // parse begins, takes the parse's last items once it has loaded). Returns
  // when every item taken has returned. With no helper it is a loop here.
  void Share(int count, const std::function<void(int)>& item);

 private:
  void Help();  // a helper's loop, until Stop

  // The Run a helper may take a lane of: bits 32-63 its generation (one
  // more per Run or Share), 16-30 its lanes, 0-15 the next lane to take,
  // bit 31 set for a Share. A helper takes lane l by a compare-exchange of
  // this word, so it never takes a lane of a Run other than the one it
  // read, and body_ is that Run's.
  static constexpr uint64_t kShared = uint64_t{1} << 31;
  static uint64_t Claim(uint64_t generation, int lanes, int next) {
    return generation << 32 | static_cast<uint64_t>(lanes) << 16 |
           static_cast<uint64_t>(next);
  }
  static uint64_t GenerationOf(uint64_t claim) { return claim >> 32; }
  static int LanesOf(uint64_t claim) {
    return static_cast<int>((claim >> 16) & 0x7fff);
  }
  static int NextOf(uint64_t claim) { return static_cast<int>(claim & 0xffff); }

  const int spin_us_;
  std::mutex mutex_;
  std::condition_variable wake_;
  std::atomic<uint64_t> claim_{0};
  std::atomic<bool> stop_{false};
  std::atomic<int> helpers_{0};    // serving now
  std::atomic<int> lent_{0};       // threads in Serve
  std::atomic<int> running_{0};    // helper lanes of this Run not yet returned
  std::atomic<int> sharing_{0};    // helpers in (or entering) a Share's lane
  std::atomic<int> next_item_{0};  // this Share's next item
  const std::function<void(int)>* body_ = nullptr;  // this Run's
  std::vector<std::thread> started_;
};

// Moves `thread` off the calling thread's CPU, onto the others the process
// may run on, from the caller, right after creating it: on the VMs this is
// measured on, a new thread waited on its creator's vCPU for 2-4 ms while
// the other stayed idle (a query's index loader started that late beside
// the parse; moving itself once it ran was too late). MatchLanes::Start's
// helpers do this; so does `kinematch query`'s loader. A no-op off Linux,
// on one CPU, or where the affinity cannot be read.
void MoveOffCpu(std::thread* thread);

// A new thread running `fn` once it has been moved off the calling
// thread's CPU (MoveOffCpu): it waits, asleep, until then. A thread that
// the kernel ran first on its creator's vCPU would otherwise hold that
// vCPU, spinning or loading, until its time slice ended (a query's main
// thread stalled 4.5 ms after starting its loader, once in 16 processes;
// not once in 60 since).
std::thread StartOffCpu(std::function<void()> fn);

}  // namespace kinematch

#endif  // KINEMATCH_CORE_MATCH_LANES_H_
