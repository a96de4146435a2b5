#include "tools/cli/flags.h"

#include <cerrno>
#include <cmath>
#include <cstring>

namespace kinematch::tools {

namespace {
bool ParseDoubleStrict(const std::string& s, double* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s.c_str(), &end);
  if (errno != 0 || end != s.c_str() + s.size() || !std::isfinite(v)) {
    return false;
  }
  *out = v;
  return true;
}
bool ParseIntStrict(const std::string& s, int* out) {
  if (s.empty()) return false;
  char* end = nullptr;
  errno = 0;
  const long v = std::strtol(s.c_str(), &end, 10);
  if (errno != 0 || end != s.c_str() + s.size() || v < -2147483647L ||
      v > 2147483647L) {
    return false;
  }
  *out = static_cast<int>(v);
  return true;
}
}  // namespace

int Flags::Parse(const std::vector<std::string>& args) {
  bool only_positional = false;
  for (size_t i = 0; i < args.size(); ++i) {
    const std::string& arg = args[i];
    if (only_positional || arg.size() < 2 || arg[0] != '-' ||
        (arg[1] != '-' && !(arg == "-h"))) {
      positional_.push_back(arg);
      continue;
    }
    if (arg == "--") {
      only_positional = true;
      continue;
    }
    if (arg == "--help" || arg == "-h") {
      PrintHelp(stdout);
      return kExitOk;
    }
    std::string name = arg.substr(2);
    std::string value;
    bool has_value = false;
    const size_t eq = name.find('=');
    if (eq != std::string::npos) {
      value = name.substr(eq + 1);
      name = name.substr(0, eq);
      has_value = true;
    }
    for (const auto& [alias, real] : aliases_) {
      if (name == alias) name = real;
    }
    const Spec* spec = nullptr;
    for (const Spec& s : specs_) {
      if (s.name == name) spec = &s;
    }
    if (spec == nullptr) return UsageError("unknown flag --" + name);
    if (spec->kind == Kind::kBool) {
      if (has_value) {
        if (value == "true" || value == "1") {
          *static_cast<bool*>(spec->target) = true;
        } else if (value == "false" || value == "0") {
          *static_cast<bool*>(spec->target) = false;
        } else {
          return UsageError("--" + name + " takes true or false, got '" +
                            value + "'");
        }
      } else {
        *static_cast<bool*>(spec->target) = true;
      }
      continue;
    }
    if (!has_value) {
      if (i + 1 >= args.size()) {
        return UsageError("--" + name + " needs a value");
      }
      value = args[++i];
    }
    switch (spec->kind) {
      case Kind::kString:
        *static_cast<std::string*>(spec->target) = value;
        break;
      case Kind::kList:
        static_cast<std::vector<std::string>*>(spec->target)->push_back(value);
        break;
      case Kind::kDouble:
      case Kind::kFloat: {
        double v = 0;
        if (!ParseDoubleStrict(value, &v)) {
          return UsageError("--" + name + " needs a number, got '" + value +
                            "'");
        }
        if (spec->kind == Kind::kDouble) {
          *static_cast<double*>(spec->target) = v;
        } else {
          *static_cast<float*>(spec->target) = static_cast<float>(v);
        }
        break;
      }
      case Kind::kInt:
        if (!ParseIntStrict(value, static_cast<int*>(spec->target))) {
          return UsageError("--" + name + " needs an integer, got '" + value +
                            "'");
        }
        break;
      case Kind::kBool:
        break;
    }
  }
  return -1;
}

std::string Flags::DefaultText(const Spec& spec) const {
  switch (spec.kind) {
    case Kind::kString: {
      const auto& s = *static_cast<const std::string*>(spec.target);
      return s.empty() ? "" : " (default " + s + ")";
    }
    case Kind::kDouble: {
      char buf[64];
      std::snprintf(buf, sizeof(buf), " (default %g)",
                    *static_cast<const double*>(spec.target));
      return buf;
    }
    case Kind::kFloat: {
      char buf[64];
      std::snprintf(buf, sizeof(buf), " (default %g)",
                    *static_cast<const float*>(spec.target));
      return buf;
    }
    case Kind::kInt:
      return " (default " +
             std::to_string(*static_cast<const int*>(spec.target)) + ")";
    case Kind::kBool:
    case Kind::kList:
      return "";
  }
  return "";
}

void Flags::PrintHelp(std::FILE* out) const {
  std::fprintf(out, "usage: %s\n\n%s\n", usage_.c_str(), description_.c_str());
  if (specs_.empty()) return;
  std::fprintf(out, "\noptions:\n");
  for (const Spec& s : specs_) {
    std::string left = "  --" + s.name;
    if (s.kind != Kind::kBool) left += " V";
    if (left.size() < 24) left.resize(24, ' ');
    std::string also;
    for (const auto& [alias, real] : aliases_) {
      if (real == s.name) also += " (also --" + alias + ")";
    }
    std::fprintf(out, "%s %s%s%s\n", left.c_str(), s.help.c_str(),
                 DefaultText(s).c_str(), also.c_str());
  }
  std::fprintf(out, "  --help                 this text\n");
}

int Flags::UsageError(const std::string& message) const {
  std::fprintf(stderr, "error: %s\nusage: %s\n(try --help)\n", message.c_str(),
               usage_.c_str());
  return kExitUsage;
}

}  // namespace kinematch::tools
