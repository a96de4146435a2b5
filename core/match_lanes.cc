// core/match_lanes.cc: see match_lanes.h.

#include "core/match_lanes.h"

#if defined(__linux__)
#include <pthread.h>
#include <sched.h>
#endif

#include <chrono>
#include <future>

namespace kinematch {
namespace {

// A spin-wait step: the x86 pause hint (a sibling hyperthread runs on),
// else nothing.
inline void CpuRelax() {
#if defined(__x86_64__) || defined(__i386__)
  __builtin_ia32_pause();
#endif
}

}  // namespace

void MoveOffCpu(std::thread* thread) {
#if defined(__linux__)
  const int cpu = sched_getcpu();
  cpu_set_t set;
  CPU_ZERO(&set);
  if (cpu < 0 || sched_getaffinity(0, sizeof set, &set) != 0) return;
  if (!CPU_ISSET(cpu, &set) || CPU_COUNT(&set) < 2) return;
  CPU_CLR(cpu, &set);
  pthread_setaffinity_np(thread->native_handle(), sizeof set, &set);
#else
  (void)thread;
#endif
}

std::thread StartOffCpu(std::function<void()> fn) {
  std::promise<void> moved;
  std::thread thread([fn = std::move(fn), go = moved.get_future()] {
    go.wait();
    fn();
  });
  MoveOffCpu(&thread);
  moved.set_value();
  return thread;
}

void MatchLanes::Start(int helpers) {
  if (stop_.load(std::memory_order_acquire)) return;
  // Counted once each is serving (Help), so a Run right after this may
  // find fewer: the search then uses the lanes there are.
  while (static_cast<int>(started_.size()) +
             lent_.load(std::memory_order_acquire) <
         helpers) {
    started_.push_back(StartOffCpu([this] { Help(); }));
  }
}

void MatchLanes::Serve() {
  lent_.fetch_add(1, std::memory_order_acq_rel);
  Help();
  lent_.fetch_sub(1, std::memory_order_acq_rel);
}

void MatchLanes::Help() {
  // The generation seen before counting in: a Run that counts this helper
  // is a later one, which it will take a lane of. A Share still open is
  // joined (it counts no helpers).
  const uint64_t first = claim_.load(std::memory_order_acquire);
  uint64_t seen = GenerationOf(first);
  if ((first & kShared) != 0 && NextOf(first) < LanesOf(first)) --seen;
  helpers_.fetch_add(1, std::memory_order_acq_rel);
  using Clock = std::chrono::steady_clock;
  while (true) {
    // Wait for the next Run: spinning, then asleep.
    const Clock::time_point until =
        Clock::now() + std::chrono::microseconds(spin_us_);
    uint64_t claim = claim_.load(std::memory_order_acquire);
    for (int spins = 0;
         GenerationOf(claim) == seen && !stop_.load(std::memory_order_acquire);
         ++spins) {
      CpuRelax();
      if ((spins & 255) == 255 && Clock::now() >= until) {
        std::unique_lock<std::mutex> lock(mutex_);
        wake_.wait(lock, [&] {
          return GenerationOf(claim_.load(std::memory_order_acquire)) != seen ||
                 stop_.load(std::memory_order_acquire);
        });
      }
      claim = claim_.load(std::memory_order_acquire);
    }
    if (stop_.load(std::memory_order_acquire)) break;
    seen = GenerationOf(claim);
    // Take lanes of this Run while it has some.
    while (GenerationOf(claim) == seen) {
      const int lane = NextOf(claim);
      if (lane >= LanesOf(claim)) break;
      // A Share's caller waits for sharing_ to fall to 0 once it has closed
      // its claim: counted before the exchange, so that a lane taken is
      // always waited for (sequentially consistent, with Share's close).
      const bool shared = (claim & kShared) != 0;
      if (shared) sharing_.fetch_add(1);
      if (claim_.compare_exchange_weak(claim, claim + 1)) {
        (*body_)(lane);
        if (shared) {
          sharing_.fetch_sub(1);
        } else {
          running_.fetch_sub(1, std::memory_order_acq_rel);
        }
        claim = claim_.load(std::memory_order_acquire);
      } else if (shared) {
        sharing_.fetch_sub(1);
      }
    }
  }
  helpers_.fetch_sub(1, std::memory_order_acq_rel);
}

void MatchLanes::Stop() {
  {
    std::lock_guard<std::mutex> lock(mutex_);
    stop_.store(true, std::memory_order_release);
  }
  wake_.notify_all();
  for (std::thread& t : started_) t.join();
  started_.clear();
  // Lent helpers return from Serve on their own threads.
  while (helpers_.load(std::memory_order_acquire) > 0 ||
         lent_.load(std::memory_order_acquire) > 0) {
    std::this_thread::yield();
  }
}

void MatchLanes::Run(int lanes, const std::function<void(int)>& body) {
  if (lanes > 1) {
    body_ = &body;
    running_.store(lanes - 1, std::memory_order_relaxed);
    const uint64_t generation =
        GenerationOf(claim_.load(std::memory_order_relaxed)) + 1;
    {
      std::lock_guard<std::mutex> lock(mutex_);
      claim_.store(Claim(generation, lanes, 1), std::memory_order_release);
    }
    wake_.notify_all();
  }
  body(0);
  while (running_.load(std::memory_order_acquire) > 0) CpuRelax();
}

void MatchLanes::Share(int count, const std::function<void(int)>& item) {
  if (count <= 0) return;
  if (stop_.load(std::memory_order_acquire)) {
    for (int i = 0; i < count; ++i) item(i);
    return;
  }
  next_item_.store(0, std::memory_order_relaxed);
  const std::function<void(int)> lane = [&](int) {
    for (int i; (i = next_item_.fetch_add(1)) < count;) item(i);
  };
  body_ = &lane;
  const uint64_t generation =
      GenerationOf(claim_.load(std::memory_order_relaxed)) + 1;
  // As many lanes as a claim can count: every helper that comes may take
  // one (a lane past the items returns at once).
  constexpr int kLanes = 0x7fff;
  {
    std::lock_guard<std::mutex> lock(mutex_);
    claim_.store(Claim(generation, kLanes, 1) | kShared);
  }
  wake_.notify_all();
  lane(0);
  // Closed: no helper takes a lane from here; then wait for those that did.
  claim_.store(Claim(generation, kLanes, kLanes) | kShared);
  while (sharing_.load() > 0) CpuRelax();
}

}  // namespace kinematch
