// tools/cli/live_flags.h: the flags that decide how a live session is
// matched, declared once for `serve` and for the in-process performance
// replay that stands in for it (tools/eval/performance.cc), with serve's
// names, order, help and defaults.
//
// Thread safety: none needed (used once per process).

#ifndef KINEMATCH_TOOLS_CLI_LIVE_FLAGS_H_
#define KINEMATCH_TOOLS_CLI_LIVE_FLAGS_H_

#include <string>

#include "core/enum_names.h"
#include "stream/live_matcher.h"
#include "stream/service.h"
#include "tools/cli/flags.h"

namespace kinematch::tools {

struct LiveFlags {
  // --window-mode's text, parsed by ToOptions.
  std::string window_mode = EnumName(LiveWindowOptions().mode);

  // --window, --anchored-max, --rate, --min-window, --window-mode,
  // --max-suffixes, the switch test's --switch-rise ... --switch-distance-
  // spread, the clip answer's --clip-answer ... --anchored-run and the
  // recognition events' --event-confidence, --event-confirm,
  // --event-release, each bound to its field of *o (which must outlive the
  // parse), so its default is the field's; first sets the analyser's
  // history to serve's (kServeAnchoredHistorySeconds).
  void Register(Flags* flags, ServiceOptions* o);

  // Sets o->window.mode from --window-mode. Returns the usage error, or ""
  // when fine.
  std::string ToOptions(ServiceOptions* o) const;
};

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_LIVE_FLAGS_H_
