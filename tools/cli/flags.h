// tools/cli/flags.h: a small command-line parser shared by the kinematch
// commands.
//
// Each command declares its flags, then Parse() fills them from argv and
// collects positional arguments. "--name value" and "--name=value" both work;
// boolean flags take no value. Unknown flags, missing values and malformed
// numbers are usage errors (exit code 2); --help prints the generated usage.
//
// Thread safety: none needed (used once per process).

#ifndef KINEMATCH_TOOLS_CLI_FLAGS_H_
#define KINEMATCH_TOOLS_CLI_FLAGS_H_

#include <cstddef>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <utility>
#include <vector>

namespace kinematch::tools {

// Exit codes shared by every command.
constexpr int kExitOk = 0;
constexpr int kExitBadInput = 1;
constexpr int kExitUsage = 2;

class Flags {
 public:
  // `usage` is the synopsis line, e.g. "kinematch match A B [options]".
  Flags(std::string usage, std::string description)
      : usage_(std::move(usage)), description_(std::move(description)) {}

  void AddString(const std::string& name, std::string* value,
                 const std::string& help) {
    specs_.push_back({name, Kind::kString, value, help});
  }
  void AddDouble(const std::string& name, double* value,
                 const std::string& help) {
    specs_.push_back({name, Kind::kDouble, value, help});
  }
  // A float option: the value is read as a double, then rounded to float
  // (as assigning a double flag to a float field would).
  void AddFloat(const std::string& name, float* value,
                const std::string& help) {
    specs_.push_back({name, Kind::kFloat, value, help});
  }
  void AddInt(const std::string& name, int* value, const std::string& help) {
    specs_.push_back({name, Kind::kInt, value, help});
  }
  void AddBool(const std::string& name, bool* value, const std::string& help) {
    specs_.push_back({name, Kind::kBool, value, help});
  }
  // Repeatable string flag: each occurrence appends.
  void AddList(const std::string& name, std::vector<std::string>* value,
               const std::string& help) {
    specs_.push_back({name, Kind::kList, value, help});
  }

  // --alias is accepted as another spelling of --name (an old spelling
  // kept for scripts; not listed by --help except as "(also --alias)").
  void AddAlias(const std::string& alias, const std::string& name) {
    aliases_.emplace_back(alias, name);
  }

  // Parses args (without the program and command names). Returns -1 when the
  // command should go on, or the exit code to return now (0 after --help,
  // kExitUsage after a usage error, which is printed to stderr).
  int Parse(const std::vector<std::string>& args);

  const std::vector<std::string>& positional() const { return positional_; }
  // Prints the usage and the flag list to `out`.
  void PrintHelp(std::FILE* out) const;
  // Prints "error: <message>" and a hint to stderr; returns kExitUsage.
  int UsageError(const std::string& message) const;

 private:
  enum class Kind { kString, kDouble, kFloat, kInt, kBool, kList };
  struct Spec {
    std::string name;
    Kind kind;
    void* target;
    std::string help;
  };
  std::string DefaultText(const Spec& spec) const;

  std::string usage_;
  std::string description_;
  std::vector<Spec> specs_;
  std::vector<std::pair<std::string, std::string>> aliases_;
  std::vector<std::string> positional_;
};

// A table of subcommands, rows {name, summary, ...} with distinct names
// (kinematch's commands, bench's workloads).
//
// PrintSummaries: one "  NAME SUMMARY" line per row, in order, each name
// padded to `width`.
template <typename Row, size_t N>
void PrintSummaries(std::FILE* out, const Row (&rows)[N], int width) {
  for (const Row& row : rows) {
    std::fprintf(out, "  %-*s %s\n", width, row.name, row.summary);
  }
}
// FindByName: the row named `name`, or null.
template <typename Row, size_t N>
const Row* FindByName(const Row (&rows)[N], const std::string& name) {
  for (const Row& row : rows) {
    if (name == row.name) return &row;
  }
  return nullptr;
}

}  // namespace kinematch::tools

#endif  // KINEMATCH_TOOLS_CLI_FLAGS_H_
