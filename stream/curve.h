// stream/curve.h: ZeroMQ CURVE keys and the ZAP handler that admits only
// authorised clients (docs/wire.md, "Security: CURVE").
//
// Keys are Z85 text of 40 characters (32 bytes), as zmq_curve_keypair makes
// them. A public key file holds one key on one line (a trailing newline, or
// CRLF, is allowed). A secret key file is the line kCurveSecretHeader, then
// the key on one line (the bare key alone, as written before the header, is
// still read). `kinematch keygen NAME` writes NAME.public and NAME.secret,
// the secret with mode 0600. Reading a secret refuses a file that others can
// read (mode & 077, as ssh does: chmod 600), and reading a public key
// refuses a secret key file (a NAME.secret copied as x.public into the
// authorised folder); a bare-form secret is told from a public key only when
// it is the server's own secret.
//
// Server side (`serve`): a socket whose CurveOptions has server_secret is a
// CURVE server with that secret key (its public key, zmq_curve_public of the
// secret, is what clients name as the server's). Before it binds, a
// ZapHandler is started in the socket's ZeroMQ context: a thread answering
// RFC 27 ZAP requests on inproc://zeromq.zap.01 with 200 for a client whose
// CURVE public key is in `authorized` and 400 for any other. A client
// without CURVE (the NULL mechanism) fails the handshake before ZAP is
// asked. ZeroMQ hands the socket no message of a peer it refused.
// Client side (`replay`, `watch`): server_public plus client_secret make a
// socket a CURVE client (its own public key derived from the secret).
//
// Thread safety: the key functions are reentrant. A ZapHandler is started
// and stopped from one thread; its counters may be read from any.

#ifndef KINEMATCH_STREAM_CURVE_H_
#define KINEMATCH_STREAM_CURVE_H_

#include <atomic>
#include <cstdint>
#include <memory>
#include <string>
#include <string_view>
#include <thread>
#include <vector>

#include "core/status.h"

namespace zmq {
class context_t;
class socket_t;
}  // namespace zmq

namespace kinematch {

inline constexpr size_t kCurveKeyChars = 40;  // Z85 of 32 bytes
// The first line of a secret key file.
inline constexpr char kCurveSecretHeader[] =
    "# kinematch CURVE secret key: keep it private (mode 0600)";
enum class CurveKeyKind { kPublic, kSecret };
// The ZAP domain the server sockets announce (logged by ZAP, not a secret).
inline constexpr const char* kZapDomain = "kinematch";

struct CurveOptions {
  // Server role: this socket's Z85 secret key ("" = no CURVE server) and
  // the Z85 public keys of the clients it admits.
  std::string server_secret;
  std::vector<std::string> authorized;
  // Client role: the server's Z85 public key and this client's Z85 secret
  // key ("" = no CURVE client).
  std::string server_public;
  std::string client_secret;

  bool is_server() const { return !server_secret.empty(); }
  bool is_client() const { return !server_public.empty(); }
  // Every key set is valid Z85; not both roles; a client has both keys; a
  // server admits at least one key.
  bool IsValid(std::string* error) const;
};

// True when `key` is 40 characters of Z85 that decode.
bool IsCurveKey(std::string_view key);
// A fresh key pair (zmq_curve_keypair). IoError when ZeroMQ was built
// without CURVE.
Status GenerateCurveKeyPair(std::string* public_key, std::string* secret_key);
// The public key of a Z85 secret key (zmq_curve_public).
StatusOr<std::string> CurvePublicKey(const std::string& secret_key);

// Reads a key file (one line of 40 Z85 characters; a secret's after its
// header); errors name the path and what is wrong (never echo the file's
// bytes: it may be a secret). kPublic refuses a secret key file, kSecret one
// that others may read.
StatusOr<std::string> ReadCurveKeyFile(
    const std::string& path, CurveKeyKind kind = CurveKeyKind::kPublic);
// Writes NAME.public (0644: the key and a newline) and NAME.secret (0600:
// kCurveSecretHeader, a newline, the key and a newline) of a fresh key pair.
// Refuses (InvalidArgument) to replace an existing file; *public_key gets the
// public key when not null.
Status WriteCurveKeyPair(const std::string& name, std::string* public_key);
// Every "*.public" file in `dir` (not recursive), each a key file. An
// unreadable directory, a bad key file, or none at all is an error.
StatusOr<std::vector<std::string>> ReadAuthorizedKeys(const std::string& dir);

// The server role from files (`serve --curve-secret FILE --curve-authorized
// DIR`): the secret key file and every *.public key file in DIR.
StatusOr<CurveOptions> CurveServerFromFiles(const std::string& secret_path,
                                            const std::string& authorized_dir);
// The client role from files (`--curve-server FILE --curve-secret FILE`).
StatusOr<CurveOptions> CurveClientFromFiles(const std::string& server_public,
                                            const std::string& client_secret);

// The ZAP handler of one ZeroMQ context (see the file comment).
// Not copyable or movable: it owns the handler's socket and thread
// (docs/design.md, Copying).
class ZapHandler {
 public:
  ZapHandler();
  ~ZapHandler();  // Stop()

  // Binds inproc://zeromq.zap.01 in *context (which must outlive Stop())
  // and starts answering. `authorized`: Z85 public keys.
  Status Start(zmq::context_t* context,
               const std::vector<std::string>& authorized);
  void Stop();

  uint64_t accepted() const { return accepted_.load(); }
  uint64_t refused() const { return refused_.load(); }

 private:
  struct Impl;
  void Loop();
  std::unique_ptr<Impl> impl_;
  std::thread thread_;
  std::atomic<bool> stop_{false};
  std::atomic<uint64_t> accepted_{0};
  std::atomic<uint64_t> refused_{0};
};

// What a socket's Open() does before its socket options: checks `options`
// (an error names the socket as `what`, e.g. "frames endpoint tcp://...")
// and, for the server role, starts *zap in *context (which must outlive
// zap->Stop()).
Status StartCurve(const CurveOptions& options, const std::string& what,
                  zmq::context_t* context, ZapHandler* zap);

// Sets the CURVE socket options of `options` on `socket` (nothing when it
// has neither role). Call before bind/connect, after the context's
// ZapHandler started (server role). Throws zmq::error_t as socket calls do.
// REQUIRES: options.IsValid().
void ApplyCurve(const CurveOptions& options, zmq::socket_t* socket);

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_CURVE_H_
