// stream/glog_to_spdlog.h: Ceres' logging (glog) through spdlog.
//
// Ceres reports through glog, which writes straight to stderr, unthrottled
// and unescaped. RouteGlogToSpdlog() installs a glog LogSink that forwards
// each message to spdlog (INFO -> info, WARNING -> warn, ERROR and FATAL ->
// error), escaped and cut to 256 bytes (core/escape.h), at most one line
// per second per severity with the number suppressed since, and turns
// glog's own stderr output off. core/ keeps glog below ERROR silent (the
// fit reads its outcome from the Summary), so what remains are errors.
//
// Thread safety: RouteGlogToSpdlog() may be called from any thread, any
// number of times (it installs once); the sink is thread-safe.

#ifndef KINEMATCH_STREAM_GLOG_TO_SPDLOG_H_
#define KINEMATCH_STREAM_GLOG_TO_SPDLOG_H_

namespace kinematch {

void RouteGlogToSpdlog();

}  // namespace kinematch

#endif  // KINEMATCH_STREAM_GLOG_TO_SPDLOG_H_
