// tests/tools/noncopyable_test.cc: every class of stream/ and tools/ whose
// header says "Not copyable or movable" is neither, checked at compile time
// (this file does not build otherwise). Most declare no deleted copy: what
// they own (a std::unique_ptr, a std::thread, an atomic, a Mutex, or another
// such class) makes them so, and the destructor each declares keeps the
// compiler from declaring a move (docs/design.md, Copying). A member change
// that would make one copyable or movable fails here.
#include <memory>
#include <string>
#include <type_traits>

#include "stream/bridge.h"
#include "stream/curve.h"
#include "stream/frame_subscriber.h"
#include "stream/http_server.h"
#include "stream/live_matcher.h"
#include "stream/match_publisher.h"
#include "stream/metrics.h"
#include "stream/osc_out.h"
#include "stream/proxy.h"
#include "stream/service.h"
#include "stream/session_manager.h"
#include "stream/shard_router.h"
#include "tools/cli/processes.h"
#include "tools/cli/systemd_notify.h"
#include "tools/cli/ws_gateway.h"
#include "tools/viewer/live_view.h"

namespace kinematch {
namespace {

template <typename T>
constexpr bool kNeitherCopiesNorMoves =
    !std::is_copy_constructible_v<T> && !std::is_copy_assignable_v<T> &&
    !std::is_move_constructible_v<T> && !std::is_move_assignable_v<T>;

// The check itself can fail: a copyable type, and a move-only one.
static_assert(!kNeitherCopiesNorMoves<std::string>);
static_assert(!kNeitherCopiesNorMoves<std::unique_ptr<int>>);

// What they own makes them so.
static_assert(kNeitherCopiesNorMoves<Bridge>);
static_assert(kNeitherCopiesNorMoves<ZapHandler>);
static_assert(kNeitherCopiesNorMoves<FrameSubscriber>);
static_assert(kNeitherCopiesNorMoves<http::Server>);
static_assert(kNeitherCopiesNorMoves<MatchPublisher>);
static_assert(kNeitherCopiesNorMoves<HttpServer>);
static_assert(kNeitherCopiesNorMoves<OscSender>);
static_assert(kNeitherCopiesNorMoves<OscRelay>);
static_assert(kNeitherCopiesNorMoves<Proxy>);
static_assert(kNeitherCopiesNorMoves<Service>);
static_assert(kNeitherCopiesNorMoves<ShardRouter>);
static_assert(kNeitherCopiesNorMoves<tools::ServeProcess>);
static_assert(kNeitherCopiesNorMoves<tools::SystemdNotifier>);
static_assert(kNeitherCopiesNorMoves<tools::WsGateway>);
static_assert(kNeitherCopiesNorMoves<tools::LiveView>);

// Nothing they hold forbids a copy: they delete it themselves.
static_assert(kNeitherCopiesNorMoves<LiveMatcher>);
static_assert(kNeitherCopiesNorMoves<SessionManager>);
static_assert(kNeitherCopiesNorMoves<tools::ChildProcess>);

}  // namespace
}  // namespace kinematch
