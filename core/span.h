// core/span.h: a borrowed, read-only run of elements (pointer + count).
//
// C++17 has no std::span. Database motions are views into columnar storage
// that is either owned by the Database or mapped from an index file; Span is
// how they hand out their arrays without copying. Does NOT own its data.
//
// Thread safety: a value; reading through it is as safe as the storage.

#ifndef KINEMATCH_CORE_SPAN_H_
#define KINEMATCH_CORE_SPAN_H_

#include <cassert>
#include <cstddef>
#include <vector>

namespace kinematch {

template <typename T>
class Span {
 public:
  Span() = default;
  Span(const T* data, size_t size) : data_(data), size_(size) {}
  Span(const std::vector<T>& v)  // NOLINT: implicit, like std::span
      : data_(v.data()), size_(v.size()) {}

  const T* data() const { return data_; }
  size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  const T& operator[](size_t i) const {
    assert(i < size_);
    return data_[i];
  }
  const T* begin() const { return data_; }
  const T* end() const { return data_ + size_; }
  // Elements [offset, offset + count). REQUIRES: within the span.
  Span subspan(size_t offset, size_t count) const {
    assert(offset <= size_ && count <= size_ - offset);
    return Span(data_ + offset, count);
  }

 private:
  const T* data_ = nullptr;
  size_t size_ = 0;
};

}  // namespace kinematch

#endif  // KINEMATCH_CORE_SPAN_H_
