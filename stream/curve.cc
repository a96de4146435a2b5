// stream/curve.cc
#include "stream/curve.h"

#include <dirent.h>
#include <fcntl.h>
#include <spdlog/spdlog.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <cctype>
#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <set>
#include <sstream>
#include <zmq.hpp>
#include <zmq_addon.hpp>

#include "adapters/mapped_file.h"

namespace kinematch {

namespace {

constexpr char kZapEndpoint[] = "inproc://zeromq.zap.01";

// 32 raw bytes of a Z85 key, or "" when it does not decode.
std::string DecodeKey(std::string_view z85) {
  if (z85.size() != kCurveKeyChars) return "";
  char text[kCurveKeyChars + 1];
  std::memcpy(text, z85.data(), kCurveKeyChars);
  text[kCurveKeyChars] = '\0';
  uint8_t raw[32];
  if (zmq_z85_decode(raw, text) == nullptr) return "";
  return std::string(reinterpret_cast<const char*>(raw), sizeof(raw));
}

std::string EncodeKey(const std::string& raw) {
  char text[kCurveKeyChars + 1] = {};
  zmq_z85_encode(text, reinterpret_cast<const uint8_t*>(raw.data()),
                 raw.size());
  return text;
}

// Writes `text` to a new file `path` with `mode` (O_EXCL: never replaces).
Status WriteNewFile(const std::string& path, const std::string& text,
                    mode_t mode) {
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL, mode);
  if (fd < 0) {
    if (errno == EEXIST) {
      return Status::InvalidArgument(path + ": exists (not replaced)");
    }
    return Status::IoError(path + ": " + std::strerror(errno));
  }
  // The mode given to open() is filtered by the umask; say it exactly.
  const bool ok = ::fchmod(fd, mode) == 0 &&
                  ::write(fd, text.data(), text.size()) ==
                      static_cast<ssize_t>(text.size()) &&
                  ::fsync(fd) == 0;
  const int err = errno;
  ::close(fd);
  if (!ok) {
    ::unlink(path.c_str());
    return Status::IoError(path + ": " + std::strerror(err));
  }
  return Status::Ok();
}

}  // namespace

bool IsCurveKey(std::string_view key) { return !DecodeKey(key).empty(); }

bool CurveOptions::IsValid(std::string* error) const {
  auto fail = [error](const std::string& m) { return InvalidOption(error, m); };
  if (is_server() && is_client()) {
    return fail("CURVE: a socket is a server or a client, not both");
  }
  if (is_server()) {
    if (!IsCurveKey(server_secret)) {
      return fail("CURVE: the server secret key is not 40 characters of Z85");
    }
    if (authorized.empty()) return fail("CURVE: no authorised client keys");
    for (const std::string& k : authorized) {
      if (!IsCurveKey(k)) {
        return fail("CURVE: an authorised key is not 40 characters of Z85");
      }
    }
  }
  if (!is_server() && !authorized.empty()) {
    return fail("CURVE: authorised keys without a server secret key");
  }
  if (is_client() || !client_secret.empty()) {
    if (!IsCurveKey(server_public)) {
      return fail("CURVE: the server public key is not 40 characters of Z85");
    }
    if (!IsCurveKey(client_secret)) {
      return fail("CURVE: the client secret key is not 40 characters of Z85");
    }
  }
  return true;
}

Status GenerateCurveKeyPair(std::string* public_key, std::string* secret_key) {
  char pub[kCurveKeyChars + 1], sec[kCurveKeyChars + 1];
  if (zmq_curve_keypair(pub, sec) != 0) {
    return Status::IoError(std::string("zmq_curve_keypair: ") +
                           zmq_strerror(zmq_errno()) +
                           " (is libzmq built with CURVE?)");
  }
  *public_key = pub;
  *secret_key = sec;
  return Status::Ok();
}

StatusOr<std::string> CurvePublicKey(const std::string& secret_key) {
  if (!IsCurveKey(secret_key)) {
    return Status::InvalidArgument(
        "CURVE secret key is not 40 characters of Z85");
  }
  char pub[kCurveKeyChars + 1];
  if (zmq_curve_public(pub, secret_key.c_str()) != 0) {
    return Status::IoError(std::string("zmq_curve_public: ") +
                           zmq_strerror(zmq_errno()));
  }
  return std::string(pub);
}

StatusOr<std::string> ReadCurveKeyFile(const std::string& path,
                                       CurveKeyKind kind) {
  // Opened non-blocking and type-checked (a FIFO would block).
  StatusOr<RegularFile> file = OpenRegularFile(path);
  if (!file.ok()) {
    return Status::IoError("cannot read key file: " + file.status().message());
  }
  if (kind == CurveKeyKind::kSecret && (file->mode() & 077) != 0) {
    char mode[8];
    std::snprintf(mode, sizeof(mode), "%04o", file->mode() & 07777);
    return Status::InvalidArgument(path +
                                   ": a secret key readable by others (mode " +
                                   mode + "): refused; chmod 600 " + path);
  }
  // A key file is tiny: a little more than the longest is enough to see
  // excess.
  constexpr size_t kMaxRead = sizeof(kCurveSecretHeader) + kCurveKeyChars + 8;
  std::string text(kMaxRead, '\0');
  size_t got = 0;
  while (got < text.size()) {
    const ssize_t n = ::read(file->fd(), &text[got], text.size() - got);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) {
      return Status::IoError(path +
                             ": cannot read key file: " + std::strerror(errno));
    }
    if (n == 0) break;
    got += static_cast<size_t>(n);
  }
  text.resize(got);
  // keygen's secret key files start with kCurveSecretHeader: a secret is
  // never taken for a public key (an authorised client's, the server's).
  const std::string header = std::string(kCurveSecretHeader) + "\n";
  if (text.compare(0, header.size(), header) == 0) {
    if (kind == CurveKeyKind::kPublic) {
      return Status::InvalidArgument(
          path +
          " is a secret key (kinematch keygen's NAME.secret), not a public "
          "key: use NAME.public, and keep the secret private");
    }
    text.erase(0, header.size());
  }
  if (!text.empty() && text.back() == '\n') text.pop_back();
  if (!text.empty() && text.back() == '\r') text.pop_back();
  if (text.size() != kCurveKeyChars) {
    return Status::InvalidArgument(
        path + ": not a CURVE key file (expected one line of " +
        std::to_string(kCurveKeyChars) + " Z85 characters, found " +
        (text.size() > kCurveKeyChars ? "more" : std::to_string(text.size())) +
        ")");
  }
  if (!IsCurveKey(text)) {
    return Status::InvalidArgument(
        path + ": not a CURVE key file (characters outside Z85)");
  }
  return text;
}

Status WriteCurveKeyPair(const std::string& name, std::string* public_key) {
  std::string pub, sec;
  if (Status st = GenerateCurveKeyPair(&pub, &sec); !st.ok()) return st;
  const std::string pub_path = name + ".public", sec_path = name + ".secret";
  struct stat s;
  for (const std::string& p : {pub_path, sec_path}) {
    if (::stat(p.c_str(), &s) == 0) {
      return Status::InvalidArgument(p + ": exists (not replaced)");
    }
  }
  if (Status st = WriteNewFile(
          sec_path, std::string(kCurveSecretHeader) + "\n" + sec + "\n", 0600);
      !st.ok()) {
    return st;
  }
  if (Status st = WriteNewFile(pub_path, pub + "\n", 0644); !st.ok()) {
    ::unlink(sec_path.c_str());
    return st;
  }
  if (public_key) *public_key = pub;
  return Status::Ok();
}

StatusOr<std::vector<std::string>> ReadAuthorizedKeys(const std::string& dir) {
  DIR* d = ::opendir(dir.c_str());
  if (d == nullptr) {
    return Status::IoError(dir + ": cannot read the authorised key folder: " +
                           std::strerror(errno));
  }
  std::vector<std::string> files;
  while (const dirent* e = ::readdir(d)) {
    const std::string n = e->d_name;
    constexpr std::string_view kExt = ".public";
    if (n.size() > kExt.size() &&
        n.compare(n.size() - kExt.size(), kExt.size(), kExt) == 0) {
      files.push_back(dir + "/" + n);
    }
  }
  ::closedir(d);
  std::sort(files.begin(), files.end());
  std::vector<std::string> keys;
  for (const std::string& f : files) {
    StatusOr<std::string> k = ReadCurveKeyFile(f);
    if (!k.ok()) return k.status();
    keys.push_back(std::move(*k));
  }
  if (keys.empty()) {
    return Status::InvalidArgument(dir +
                                   ": no *.public key files (nobody could "
                                   "connect; `kinematch keygen NAME` makes "
                                   "one)");
  }
  return keys;
}

StatusOr<CurveOptions> CurveServerFromFiles(const std::string& secret_path,
                                            const std::string& authorized_dir) {
  CurveOptions o;
  StatusOr<std::string> secret =
      ReadCurveKeyFile(secret_path, CurveKeyKind::kSecret);
  if (!secret.ok()) return secret.status();
  StatusOr<std::vector<std::string>> keys = ReadAuthorizedKeys(authorized_dir);
  if (!keys.ok()) return keys.status();
  // A secret of the bare one-line form (written before the header) can
  // still be told when it is the server's own.
  for (const std::string& k : *keys) {
    if (k == *secret) {
      return Status::InvalidArgument(
          authorized_dir +
          ": a *.public file there is a secret key (the server's own secret "
          "key), not a public key");
    }
  }
  o.server_secret = std::move(*secret);
  o.authorized = std::move(*keys);
  return o;
}

StatusOr<CurveOptions> CurveClientFromFiles(const std::string& server_public,
                                            const std::string& client_secret) {
  CurveOptions o;
  StatusOr<std::string> pub = ReadCurveKeyFile(server_public);
  if (!pub.ok()) return pub.status();
  StatusOr<std::string> secret =
      ReadCurveKeyFile(client_secret, CurveKeyKind::kSecret);
  if (!secret.ok()) return secret.status();
  o.server_public = std::move(*pub);
  o.client_secret = std::move(*secret);
  return o;
}

// --- ZAP --------------------------------------------------------------------

struct ZapHandler::Impl {
  explicit Impl(zmq::context_t* context)
      : socket(*context, zmq::socket_type::rep) {}
  zmq::socket_t socket;
  std::set<std::string> keys;  // raw 32-byte public keys
  int64_t last_log_us = -1;
  uint64_t log_suppressed = 0;
};

ZapHandler::ZapHandler() = default;
ZapHandler::~ZapHandler() { Stop(); }

Status ZapHandler::Start(zmq::context_t* context,
                         const std::vector<std::string>& authorized) {
  if (impl_) return Status::InvalidArgument("ZAP handler already started");
  std::set<std::string> keys;
  for (const std::string& k : authorized) {
    std::string raw = DecodeKey(k);
    if (raw.empty()) {
      return Status::InvalidArgument(
          "CURVE: an authorised key is not 40 characters of Z85");
    }
    keys.insert(std::move(raw));
  }
  try {
    impl_ = std::make_unique<Impl>(context);
    impl_->keys = std::move(keys);
    impl_->socket.set(zmq::sockopt::linger, 0);
    impl_->socket.bind(kZapEndpoint);
  } catch (const zmq::error_t& e) {
    impl_.reset();
    return Status::IoError(std::string("ZAP handler: ") + e.what());
  }
  stop_.store(false);
  thread_ = std::thread([this] { Loop(); });
  return Status::Ok();
}

void ZapHandler::Stop() {
  stop_.store(true);
  if (thread_.joinable()) thread_.join();
  impl_.reset();  // closes the socket (the context's term waits for it)
}

// RFC 27: request [version, request id, domain, address, identity,
// mechanism, credentials...], reply [version, request id, status code,
// status text, user id, metadata].
void ZapHandler::Loop() {
  zmq::socket_t& s = impl_->socket;
  std::vector<zmq::message_t> request;
  while (!stop_.load()) {
    zmq::pollitem_t item{s.handle(), 0, ZMQ_POLLIN, 0};
    try {
      if (zmq::poll(&item, 1, std::chrono::milliseconds(100)) <= 0) continue;
      request.clear();
      if (!zmq::recv_multipart(s, std::back_inserter(request),
                               zmq::recv_flags::dontwait)) {
        continue;
      }
    } catch (const zmq::error_t&) {
      return;  // context terminated
    }
    auto part = [&](size_t i) {
      return i < request.size() ? request[i].to_string() : std::string();
    };
    const bool well_formed = request.size() >= 6 && part(0) == "1.0";
    const std::string mechanism = part(5);
    const std::string key = request.size() >= 7 ? part(6) : std::string();
    const bool ok = well_formed && mechanism == "CURVE" && key.size() == 32 &&
                    impl_->keys.count(key) > 0;
    (ok ? accepted_ : refused_).fetch_add(1);
    if (!ok) {
      // Rate-limited: a refused client retries every reconnect interval.
      const int64_t now_us =
          std::chrono::duration_cast<std::chrono::microseconds>(
              std::chrono::steady_clock::now().time_since_epoch())
              .count();
      if (impl_->last_log_us < 0 || now_us - impl_->last_log_us >= 1000000) {
        const std::string address = part(3).substr(0, 64);
        spdlog::warn(
            "CURVE: refused {} client{}{} from {}{}",
            mechanism == "CURVE" ? "an unauthorised" : "a non-CURVE",
            key.size() == 32 ? " key " : "",
            key.size() == 32 ? EncodeKey(key) : std::string(),
            std::all_of(address.begin(), address.end(),
                        [](char c) {
                          return std::isalnum(static_cast<unsigned char>(c)) ||
                                 c == '.' || c == ':' || c == '[' || c == ']';
                        })
                ? address
                : std::string("?"),
            impl_->log_suppressed ? fmt::format(" [+{} more since last report]",
                                                impl_->log_suppressed)
                                  : std::string());
        impl_->last_log_us = now_us;
        impl_->log_suppressed = 0;
      } else {
        ++impl_->log_suppressed;
      }
    }
    try {
      s.send(zmq::buffer(std::string_view("1.0")), zmq::send_flags::sndmore);
      s.send(request.size() > 1
                 ? zmq::buffer(request[1].data(), request[1].size())
                 : zmq::buffer(std::string_view()),
             zmq::send_flags::sndmore);
      s.send(zmq::buffer(std::string_view(ok ? "200" : "400")),
             zmq::send_flags::sndmore);
      s.send(zmq::buffer(std::string_view(ok ? "OK" : "not authorised")),
             zmq::send_flags::sndmore);
      s.send(zmq::buffer(std::string_view(ok ? EncodeKey(key) : "")),
             zmq::send_flags::sndmore);
      s.send(zmq::buffer(std::string_view()), zmq::send_flags::none);
    } catch (const zmq::error_t&) {
      return;
    }
  }
}

Status StartCurve(const CurveOptions& options, const std::string& what,
                  zmq::context_t* context, ZapHandler* zap) {
  if (std::string e; !options.IsValid(&e)) {
    return Status::InvalidArgument(what + ": " + e);
  }
  if (options.is_server()) return zap->Start(context, options.authorized);
  return Status::Ok();
}

void ApplyCurve(const CurveOptions& options, zmq::socket_t* socket) {
  if (options.is_server()) {
    socket->set(zmq::sockopt::zap_domain, kZapDomain);
    socket->set(zmq::sockopt::curve_server, true);
    socket->set(zmq::sockopt::curve_secretkey, options.server_secret);
  } else if (options.is_client()) {
    StatusOr<std::string> pub = CurvePublicKey(options.client_secret);
    socket->set(zmq::sockopt::curve_serverkey, options.server_public);
    socket->set(zmq::sockopt::curve_publickey, pub.ok() ? *pub : "");
    socket->set(zmq::sockopt::curve_secretkey, options.client_secret);
  }
}

}  // namespace kinematch
