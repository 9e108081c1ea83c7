// CLI11 checks of option values whose errors say what was expected and what was given, as every
// other error of the project does: "--workers: must be an integer in [0, 256], got 'x'" (CLI11
// puts the option's name before the message). Header-only; for the command lines
// (server/cli/main.cc and the client module), which link CLI11.
//
// Thread safety: the validators are values; CLI11 runs them while parsing.
#ifndef NEEDLERL_BASE_CLI_CHECKS_H_
#define NEEDLERL_BASE_CLI_CHECKS_H_

#include <cstdint>
#include <initializer_list>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

namespace needlerl::cli {

// An integer in [lo, hi].
inline CLI::Validator IntIn(int64_t lo, int64_t hi) {
  const std::string want =
      "must be an integer in [" + std::to_string(lo) + ", " + std::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, want](std::string& value) -> std::string {
        size_t used = 0;
        int64_t v = 0;
        try {
          v = std::stoll(value, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != value.size() || v < lo || v > hi) {
          return want + ", got '" + value + "'";
        }
        return "";
      },
      "[" + std::to_string(lo) + ", " + std::to_string(hi) + "]", "IntIn");
}

// A number in [lo, hi].
inline CLI::Validator NumberIn(double lo, double hi) {
  const std::string want = "must be a number in [" + CLI::detail::to_string(lo) + ", " +
                           CLI::detail::to_string(hi) + "]";
  return CLI::Validator(
      [lo, hi, want](std::string& value) -> std::string {
        size_t used = 0;
        double v = 0;
        try {
          v = std::stod(value, &used);
        } catch (const std::exception&) {
          used = 0;
        }
        if (used == 0 || used != value.size() || !(v >= lo && v <= hi)) {
          return want + ", got '" + value + "'";
        }
        return "";
      },
      "[" + CLI::detail::to_string(lo) + ", " + CLI::detail::to_string(hi) + "]", "NumberIn");
}

// One of `names`.
inline CLI::Validator OneOf(std::vector<std::string> names) {
  std::string listed;
  for (size_t i = 0; i < names.size(); ++i) {
    listed += (i == 0 ? "" : i + 1 == names.size() ? " or " : ", ") + names[i];
  }
  return CLI::Validator(
      [names, listed](std::string& value) -> std::string {
        for (const std::string& name : names) {
          if (value == name) return "";
        }
        return "must be " + listed + ", got '" + value + "'";
      },
      "{" + CLI::detail::join(names, ",") + "}", "OneOf");
}

}  // namespace needlerl::cli

#endif  // NEEDLERL_BASE_CLI_CHECKS_H_
