#include "tools/commands.h"
namespace kinematch::tools { int RunReconstruct(const std::vector<std::string>&) { return 2; } }  // Placeholder: being written.
