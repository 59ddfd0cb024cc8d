// Subcommand registry shared by the executables. Each command file registers itself at static-init time:
//
//   static const sure::cli::Command kCmd{"eval ate", "ATE of a trajectory against a reference",
//   run_eval_ate};
//
// main() then dispatches on the longest registered name that prefixes argv. A command returns the process
// exit code; it prints one clear line on stderr for a user error (exit 2) or a failure (exit 1).
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace sure::cli {

using CommandFn = int (*)(int argc, char** argv);  // argv[0] is the first argument after the command name

struct Command {
  Command(std::string_view name, std::string_view summary, CommandFn fn);
  std::string name, summary;
  CommandFn fn;
};

// Runs the command named by argv[1..] (multi-word names allowed); prints the list for --help or no arguments.
int dispatch(const char* program, int argc, char** argv);

// Small argument helpers: parse "--flag value" pairs and bare flags; unknown flags are errors, and so are
// words that are not options unless the command takes positional arguments (positional()).
class Args {
 public:
  Args(int argc, char** argv);
  bool flag(std::string_view name);                                        // bare --name
  std::string get(std::string_view name, std::string_view fallback = "");  // --name value
  bool has(std::string_view name) const;
  // The words that are not options or their values; calling it says the command takes them.
  std::vector<std::string> positional();
  // Call after all flags were read: an error message naming the first unknown, repeated or value-less option
  // or stray word, or "".
  std::string leftover() const;

 private:
  std::vector<std::string> tokens_;
  std::vector<bool> used_;
  std::vector<std::string> positional_;
  std::vector<std::string> flags_, values_;  // the names asked for
  bool takes_positional_ = false;
};

}  // namespace sure::cli
