// The tools' command lines: every xins-* tool declares its flags, positionals and subcommands
// in a ToolApp (a CLI::App of CLI11, Debian's libcli11-dev) and parses them here, so that all
// of them share one usage layout and one way of failing:
//   - `--help` / `-h` (also after a subcommand) prints the usage on stdout and exits 0;
//   - a usage error (an unknown flag, a missing or malformed value, a missing positional, a
//     value out of range) prints `TOOL: MESSAGE` and `Run 'TOOL --help' for the usage.` on
//     stderr and exits 2, before anything is read or sent;
//   - flags take their value as `--flag VALUE` or `--flag=VALUE`; a value may be negative; the
//     last of a repeated flag wins (scripts pass their defaults before the caller's flags);
//   - an unknown command is named ("unknown command 'X'; the commands are a, b").
// A check that needs several flags together runs after ParseCommandLine and reports through
// UsageError, so it reads the same.
#ifndef XINS_CLIENT_CLI_H_
#define XINS_CLIENT_CLI_H_

#include <limits>
#include <optional>
#include <string>

#include <CLI/CLI.hpp>

namespace xins::client {

// A tool's CLI::App: `name` is the tool's ("xins-sim"), `description` one line of what it does.
class ToolApp : public CLI::App {
 public:
  ToolApp(std::string description, std::string name);
};

// Parses argv into `app`. Returns nullopt when the tool should go on, else the exit code it
// should return: 0 after the help, 2 after a usage error (both already printed).
std::optional<int> ParseCommandLine(CLI::App& app, int argc, char** argv);

// Prints a usage error found after parsing, the way ParseCommandLine prints its own, and
// returns 2. `app` names the tool (a subcommand's name is put after the tool's).
int UsageError(const CLI::App& app, const std::string& message);

// Validators with short messages ("--laps: must be at least 1, not 0"): a number >= `min`,
// or > `min`; a finite number within [min, max].
CLI::Validator AtLeast(double min);
CLI::Validator GreaterThan(double min);
CLI::Validator Finite(double min = -std::numeric_limits<double>::infinity(),
                      double max = std::numeric_limits<double>::infinity());

// A transform for whole-number flags: decimal only, as absl::SimpleAtoi reads it (CLI11 alone
// takes 010 as octal, 0x10 as hexadecimal, and wraps -1 round into an unsigned), negative only
// when `negative_ok`.
CLI::Validator WholeNumber(bool negative_ok = true);

}  // namespace xins::client

#endif  // XINS_CLIENT_CLI_H_
