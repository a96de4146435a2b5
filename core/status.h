// core/status.h: the outcome of an operation on outside input.
//
// A Status is either OK or carries a code and a message that names the problem
// (the file, the line or byte offset, what was expected), in the manner of
// leveldb's Status. StatusOr<T> carries a value or a non-OK Status. No
// exception crosses a module boundary: readers, the index loader and the wire
// decoder return these.
//
// Thread safety: values; distinct objects may be used from distinct threads.

#ifndef KINEMATCH_CORE_STATUS_H_
#define KINEMATCH_CORE_STATUS_H_

#include <cassert>
#include <optional>
#include <string>
#include <utility>

#include "core/enum_names.h"

namespace kinematch {

class [[nodiscard]] Status {
 public:
  enum class Code {
    kOk = 0,
    kInvalidArgument,  // bad options or usage
    kCorruption,       // malformed input: a file, an index, a wire message
    kNotFound,         // a missing file or joint
    kIoError,          // the operating system said no
    kNotSupported,     // well-formed but outside what we handle
  };

  Status() = default;
  static Status Ok() { return Status(); }
  static Status InvalidArgument(std::string msg) {
    return Status(Code::kInvalidArgument, std::move(msg));
  }
  static Status Corruption(std::string msg) {
    return Status(Code::kCorruption, std::move(msg));
  }
  static Status NotFound(std::string msg) {
    return Status(Code::kNotFound, std::move(msg));
  }
  static Status IoError(std::string msg) {
    return Status(Code::kIoError, std::move(msg));
  }
  static Status NotSupported(std::string msg) {
    return Status(Code::kNotSupported, std::move(msg));
  }

  bool ok() const { return code_ == Code::kOk; }
  Code code() const { return code_; }
  const std::string& message() const { return message_; }

  // "Corruption: walk.bvh:12: expected 6 channels, got 5".
  std::string ToString() const;

  // Returns a copy whose message is "prefix: message" (used to add a file
  // name to an error raised deeper down).
  Status WithPrefix(const std::string& prefix) const {
    if (ok()) return *this;
    return Status(code_, prefix + ": " + message_);
  }

 private:
  Status(Code code, std::string msg) : code_(code), message_(std::move(msg)) {}
  Code code_ = Code::kOk;
  std::string message_;
};

// A value or the Status saying why there is none.
template <typename T>
class [[nodiscard]] StatusOr {
 public:
  StatusOr(T value) : value_(std::move(value)) {}  // NOLINT: implicit by design
  StatusOr(Status status) : status_(std::move(status)) {  // NOLINT
    // A StatusOr built from a Status must carry an error: an OK status with
    // no value would leave callers reading an empty optional.
    assert(!status_.ok());
  }

  bool ok() const { return status_.ok(); }
  const Status& status() const { return status_; }
  // REQUIRES: ok()
  T& value() & { return *value_; }
  const T& value() const& { return *value_; }
  T&& value() && { return std::move(*value_); }
  T* operator->() { return &*value_; }
  const T* operator->() const { return &*value_; }
  T& operator*() { return *value_; }
  const T& operator*() const { return *value_; }

 private:
  Status status_;
  std::optional<T> value_;
};

// What an option struct's IsValid(std::string* error) returns for a bad
// field: sets *error to `message` (when error is not null), then false.
//   if (k < 1) return InvalidOption(error, "k must be >= 1");
inline bool InvalidOption(std::string* error, const std::string& message) {
  if (error) *error = message;
  return false;
}

// Each code's name (core/enum_names.h).
template <>
struct EnumNames<Status::Code> : EnumNamesBase<Status::Code> {
  static constexpr const char* kNames[] = {"OK",         "Invalid argument",
                                           "Corruption", "Not found",
                                           "IO error",   "Not supported"};
  static constexpr Status::Code kLast = Status::Code::kNotSupported;
  static constexpr const char* kUnknown = "OK";
};

inline std::string Status::ToString() const {
  if (ok()) return "OK";
  return std::string(EnumName(code_)) + ": " + message_;
}

}  // namespace kinematch

#endif  // KINEMATCH_CORE_STATUS_H_
