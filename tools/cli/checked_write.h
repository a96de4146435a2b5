// tools/cli/checked_write.h: writing an index file so that the path never
// holds a file that cannot be loaded, as `kinematch build` (and the Python
// module's Index.build) write it.
//
// Thread safety: one write at a time per process (the staged paths are
// process-wide, so that a signal handler can remove them).

#ifndef KINEMATCH_TOOLS_CLI_CHECKED_WRITE_H_
#define KINEMATCH_TOOLS_CLI_CHECKED_WRITE_H_

#include <string>

#include "core/database.h"
#include "core/status.h"

namespace kinematch::tools {

// Writes `db` to `out`: the index goes to OUT.tmp.PID, is loaded back (every
// check LoadIndex makes: CRCs, sizes, finite centroids), and only then
// renamed over `out`. On any failure the temporaries are removed and `out`
// is left as it was; the error says why (no space, quota, permission...).
Status WriteCheckedIndex(const Database& db, const std::string& out);

// Installs SIGINT, SIGTERM and SIGHUP handlers that remove a write's
// temporaries (async-signal-safe) before the signal ends the process.
void RemoveStagedIndexOnSignals();

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_CHECKED_WRITE_H_
