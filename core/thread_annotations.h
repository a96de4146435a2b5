// core/thread_annotations.h: Clang's thread-safety attributes as macros, and
// a mutex the analysis can see.
//
// `-Wthread-safety` (clang; CMakeLists.txt turns it on, and
// tools/scripts/sanitize.sh makes it an error) checks at compile time that a
// member marked GUARDED_BY(mu_) is only touched while mu_ is held, and that a
// function marked REQUIRES(mu_) is only called with it held
// (https://clang.llvm.org/docs/ThreadSafetyAnalysis.html). On other compilers
// the macros expand to nothing, as in leveldb's port/thread_annotations.h and
// abseil's base/thread_annotations.h.
//
// The analysis needs a lock type that carries the `capability` attribute.
// libstdc++'s std::mutex and std::lock_guard carry none, so guarded state is
// locked with Mutex and MutexLock below (leveldb's port::Mutex and
// MutexLock): a std::mutex and a std::unique_lock with the attributes added.
//
//   Mutex mu_;
//   int count_ GUARDED_BY(mu_) = 0;
//   void Add() { MutexLock lock(&mu_); ++count_; }
//
// Thread safety: Mutex is a mutex; a MutexLock belongs to the thread that
// made it.

#ifndef KINEMATCH_CORE_THREAD_ANNOTATIONS_H_
#define KINEMATCH_CORE_THREAD_ANNOTATIONS_H_

#include <chrono>
#include <condition_variable>
#include <mutex>

#if defined(__clang__)
#define KINEMATCH_THREAD_ANNOTATION(x) __attribute__((x))
#else
#define KINEMATCH_THREAD_ANNOTATION(x)
#endif

// A type that is a lock ("mutex").
#define CAPABILITY(x) KINEMATCH_THREAD_ANNOTATION(capability(x))
// An RAII type that holds a lock from its constructor to its destructor.
#define SCOPED_CAPABILITY KINEMATCH_THREAD_ANNOTATION(scoped_lockable)
// The member may be read or written only with the lock held.
#define GUARDED_BY(x) KINEMATCH_THREAD_ANNOTATION(guarded_by(x))
// What the pointer member points to may be touched only with the lock held.
#define PT_GUARDED_BY(x) KINEMATCH_THREAD_ANNOTATION(pt_guarded_by(x))
// The caller must hold the lock(s).
#define REQUIRES(...) \
  KINEMATCH_THREAD_ANNOTATION(requires_capability(__VA_ARGS__))
// The caller must not hold the lock(s) (the function takes them).
#define EXCLUDES(...) KINEMATCH_THREAD_ANNOTATION(locks_excluded(__VA_ARGS__))
// The function takes the lock(s) and returns holding them.
#define ACQUIRE(...) \
  KINEMATCH_THREAD_ANNOTATION(acquire_capability(__VA_ARGS__))
// The function releases the lock(s), which the caller held.
#define RELEASE(...) \
  KINEMATCH_THREAD_ANNOTATION(release_capability(__VA_ARGS__))
// The function checks (at run time, or by construction) that the lock is held.
#define ASSERT_CAPABILITY(x) KINEMATCH_THREAD_ANNOTATION(assert_capability(x))
// Turns the analysis off for one function; say why beside it.
#define NO_THREAD_SAFETY_ANALYSIS \
  KINEMATCH_THREAD_ANNOTATION(no_thread_safety_analysis)

namespace kinematch {

// A std::mutex the analysis knows as a lock. Not copyable or movable.
class CAPABILITY("mutex") Mutex {
 public:
  Mutex() = default;
  Mutex(const Mutex&) = delete;
  Mutex& operator=(const Mutex&) = delete;

  void Lock() ACQUIRE() { mu_.lock(); }
  void Unlock() RELEASE() { mu_.unlock(); }

 private:
  friend class MutexLock;
  std::mutex mu_;
};

// Holds a Mutex for its scope (std::unique_lock underneath, so that a
// std::condition_variable can wait on it).
class SCOPED_CAPABILITY MutexLock {
 public:
  explicit MutexLock(Mutex* mu) ACQUIRE(mu) : lock_(mu->mu_) {}
  ~MutexLock() RELEASE() {}
  MutexLock(const MutexLock&) = delete;
  MutexLock& operator=(const MutexLock&) = delete;

  // Waits on *cv: releases the mutex while it waits and holds it again on
  // return (the analysis treats it as held throughout, which is what the
  // caller sees). Spurious wake-ups happen: call it in a loop on the
  // condition.
  void Wait(std::condition_variable* cv) { cv->wait(lock_); }
  // As Wait, for at most `timeout`.
  template <class Rep, class Period>
  void WaitFor(std::condition_variable* cv,
               std::chrono::duration<Rep, Period> timeout) {
    cv->wait_for(lock_, timeout);
  }
  // As Wait, until `deadline`; std::cv_status::timeout once it passed.
  template <class Clock, class Duration>
  std::cv_status WaitUntil(
      std::condition_variable* cv,
      const std::chrono::time_point<Clock, Duration>& deadline) {
    return cv->wait_until(lock_, deadline);
  }

 private:
  std::unique_lock<std::mutex> lock_;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_THREAD_ANNOTATIONS_H_
