// tests/osc_spec_decoder.h: an OSC 1.0 decoder written from the
// specification (opensoundcontrol.org, "The Open Sound Control 1.0
// Specification"), not from liblo, so that the tests of OSC out check what
// liblo wrote against an independent reading of the format:
//   - OSC-string: bytes, a NUL terminator, then NULs to a multiple of 4;
//   - int32: big-endian two's complement; float32: big-endian IEEE 754;
//   - message: address pattern (a string beginning with '/'), type tag string
//     (beginning with ','), then the arguments in tag order;
//   - bundle: "#bundle" as an OSC-string, an 8-byte time tag (NTP format,
//     big-endian), then elements, each an int32 size (a multiple of 4) and
//     that many bytes of message or bundle.
// Only the tags i, f, s (the ones OSC out sends) and b are read; any other
// tag, a size that is not a multiple of 4, non-zero padding or a short
// buffer is an error. Also a loopback UDP receiver that reads datagrams raw.
//
// Thread safety: pure functions; a UdpReceiver is used by one thread.

#ifndef KINEMATCH_TESTS_OSC_SPEC_DECODER_H_
#define KINEMATCH_TESTS_OSC_SPEC_DECODER_H_

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cstdint>
#include <cstring>
#include <string>
#include <vector>

namespace kinematch::testing {

struct OscArg {
  char tag = 0;
  int32_t i = 0;
  float f = 0;
  std::string s;  // 's' and 'b'
};

struct OscMessage {
  std::string address;
  std::string tags;  // without the leading ','
  std::vector<OscArg> args;
};

struct OscPacket {
  bool bundle = false;
  uint64_t timetag = 0;              // bundles only
  std::vector<OscMessage> messages;  // in order, nested bundles flattened
};

class OscReader {
 public:
  OscReader(const uint8_t* data, size_t size) : p_(data), n_(size) {}
  bool ok() const { return error_.empty(); }
  const std::string& error() const { return error_; }
  size_t left() const { return n_ - at_; }

  uint32_t U32() {
    if (!Need(4)) return 0;
    const uint32_t v = (uint32_t{p_[at_]} << 24) |
                       (uint32_t{p_[at_ + 1]} << 16) |
                       (uint32_t{p_[at_ + 2]} << 8) | uint32_t{p_[at_ + 3]};
    at_ += 4;
    return v;
  }
  int32_t I32() { return static_cast<int32_t>(U32()); }
  float F32() {
    const uint32_t bits = U32();
    float f;
    std::memcpy(&f, &bits, 4);
    return f;
  }
  std::string String() {
    size_t end = at_;
    while (end < n_ && p_[end] != 0) ++end;
    if (end >= n_) {
      Fail("an OSC-string without its NUL terminator");
      return "";
    }
    std::string s(reinterpret_cast<const char*>(p_ + at_), end - at_);
    const size_t padded = (end - at_) / 4 * 4 + 4;  // at least one NUL
    if (!Need(padded)) return "";
    for (size_t k = end; k < at_ + padded; ++k) {
      if (p_[k] != 0) Fail("non-zero padding after an OSC-string");
    }
    at_ += padded;
    return s;
  }
  std::string Blob() {
    const int32_t size = I32();
    if (size < 0 || !Need((static_cast<size_t>(size) + 3) / 4 * 4)) return "";
    std::string s(reinterpret_cast<const char*>(p_ + at_), size);
    at_ += (static_cast<size_t>(size) + 3) / 4 * 4;
    return s;
  }
  OscReader Sub(size_t size) {
    if (!Need(size)) return OscReader(p_, 0);
    OscReader r(p_ + at_, size);
    at_ += size;
    return r;
  }
  void Fail(const std::string& why) {
    if (error_.empty()) error_ = why + " at byte " + std::to_string(at_);
  }

 private:
  bool Need(size_t k) {
    if (!ok()) return false;
    if (n_ - at_ < k) {
      Fail("short buffer (" + std::to_string(k) + " bytes wanted, " +
           std::to_string(n_ - at_) + " left)");
      return false;
    }
    return true;
  }
  const uint8_t* p_;
  size_t n_;
  size_t at_ = 0;
  std::string error_;
};

// A message or bundle filling all of `r`; appends to out->messages.
inline bool DecodeOscElement(OscReader* r, OscPacket* out, int depth,
                             std::string* error) {
  if (depth > 8) {
    *error = "bundles nested too deep";
    return false;
  }
  const std::string first = r->String();
  if (!r->ok()) {
    *error = r->error();
    return false;
  }
  if (first == "#bundle") {
    const uint64_t hi = r->U32();
    const uint64_t tt = (hi << 32) | r->U32();
    if (depth == 0) {
      out->bundle = true;
      out->timetag = tt;
    }
    while (r->ok() && r->left() > 0) {
      const int32_t size = r->I32();
      if (size <= 0 || size % 4 != 0) {
        *error = "bundle element size " + std::to_string(size) +
                 " is not a positive multiple of 4";
        return false;
      }
      OscReader sub = r->Sub(static_cast<size_t>(size));
      if (!r->ok()) break;
      if (!DecodeOscElement(&sub, out, depth + 1, error)) return false;
    }
    if (!r->ok()) {
      *error = r->error();
      return false;
    }
    return true;
  }
  if (first.empty() || first[0] != '/') {
    *error = "an address pattern must begin with '/': \"" + first + "\"";
    return false;
  }
  OscMessage m;
  m.address = first;
  const std::string tags = r->String();
  if (!r->ok() || tags.empty() || tags[0] != ',') {
    *error = r->ok() ? "a type tag string must begin with ','" : r->error();
    return false;
  }
  m.tags = tags.substr(1);
  for (char t : m.tags) {
    OscArg a;
    a.tag = t;
    switch (t) {
      case 'i':
        a.i = r->I32();
        break;
      case 'f':
        a.f = r->F32();
        break;
      case 's':
        a.s = r->String();
        break;
      case 'b':
        a.s = r->Blob();
        break;
      default:
        *error = std::string("type tag '") + t + "' is not read here";
        return false;
    }
    m.args.push_back(a);
  }
  if (!r->ok()) {
    *error = r->error();
    return false;
  }
  if (r->left() != 0) {
    *error = std::to_string(r->left()) + " bytes after the last argument";
    return false;
  }
  out->messages.push_back(std::move(m));
  return true;
}

// One UDP datagram as an OSC packet (message or bundle).
inline bool DecodeOscPacket(const std::string& datagram, OscPacket* out,
                            std::string* error) {
  *out = OscPacket();
  if (datagram.empty() || datagram.size() % 4 != 0) {
    *error = "an OSC packet's size must be a positive multiple of 4, not " +
             std::to_string(datagram.size());
    return false;
  }
  OscReader r(reinterpret_cast<const uint8_t*>(datagram.data()),
              datagram.size());
  return DecodeOscElement(&r, out, 0, error);
}

// A UDP socket on 127.0.0.1, an ephemeral port, read raw.
class UdpReceiver {
 public:
  UdpReceiver() {
    fd_ = ::socket(AF_INET, SOCK_DGRAM, 0);
    int big = 8 << 20;  // every packet of a run waits here until read
    ::setsockopt(fd_, SOL_SOCKET, SO_RCVBUF, &big, sizeof(big));
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    a.sin_port = 0;
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof(a)) == 0) {
      socklen_t len = sizeof(a);
      ::getsockname(fd_, reinterpret_cast<sockaddr*>(&a), &len);
      port_ = ntohs(a.sin_port);
    }
  }
  ~UdpReceiver() {
    if (fd_ >= 0) ::close(fd_);
  }
  UdpReceiver(const UdpReceiver&) = delete;
  UdpReceiver& operator=(const UdpReceiver&) = delete;

  int port() const { return port_; }  // 0 when the socket could not bind
  // The next datagram, waiting up to timeout_ms; false when none came.
  bool Receive(std::string* datagram, int timeout_ms) {
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, timeout_ms) != 1) return false;
    char buf[65536];
    const ssize_t n = ::recv(fd_, buf, sizeof(buf), 0);
    if (n < 0) return false;
    datagram->assign(buf, static_cast<size_t>(n));
    return true;
  }

 private:
  int fd_ = -1;
  int port_ = 0;
};

}  // namespace kinematch::testing

#endif  // KINEMATCH_TESTS_OSC_SPEC_DECODER_H_
