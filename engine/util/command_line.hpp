#pragma once
// Command-line parsing for every subcommand, on CLI11: the subcommand declares its flags and
// positionals on a CLI::App, and parse_args turns CLI11's outcome into the three refusals the
// subcommands report in their own words (the first argument not accepted, a flag's own
// refusal of its value, a call for help). Flags are read in command-line order, so the first
// error on the line is the one reported, as the hand-written parsers did.
#include <functional>
#include <memory>
#include <string>
#include <vector>

namespace CLI {
class App;
}

namespace ss {

// One subcommand's command line: a CLI::App that declares no flag of its own (not even
// --help), keeps arguments it does not know for parse_args to report, and refuses
// positionals that start with '-' or are empty. CLI11's header costs about 10 s of compile
// time per file at -O3, so only command_line.cpp includes it.
class CommandLine {
 public:
  CommandLine();
  ~CommandLine();
  CommandLine(const CommandLine&) = delete;
  CommandLine& operator=(const CommandLine&) = delete;

  // A nested subcommand `name`, strict like this one; it lives as long as this command line.
  CommandLine& add_subcommand(const std::string& name);
  // Exactly one subcommand must be given.
  void require_subcommand();
  const std::string& name() const;
  CLI::App& app() { return *app_; }

 private:
  explicit CommandLine(CLI::App* nested);
  std::unique_ptr<CLI::App> owned_;
  CLI::App* app_;
  std::vector<std::unique_ptr<CommandLine>> nested_;
};

struct ArgsOutcome {
  enum class Kind {
    parsed,      // every argument accepted
    help,        // a --help flag (add_help_flag) came before any error
    unexpected,  // `text`: the first argument not accepted (unknown, surplus, or a flag
                 // missing its value)
    bad_value,   // `text`: the refusal a flag's reader threw as InputError
  } kind = Kind::parsed;
  std::string text;
};

// `--name VALUE` (also `--name=VALUE`), repeatable; `read` runs as the flag is parsed and
// refuses a bad value by throwing InputError. The value is taken as it is, even when it
// starts with '-' (`--slurm-option --account=p`).
void add_value_flag(CommandLine& app, const std::string& name,
                    std::function<void(const std::string&)> read);
// `--name`, without a value; repeatable.
void add_switch(CommandLine& app, const std::string& name, bool& given);
// A positional argument filled in order of declaration, in `into`.
void add_positional(CommandLine& app, const std::string& name, std::string& into);
// `-h` and `--help`: parse_args reports Kind::help when they come before any error.
void add_help_flag(CommandLine& app);

// `value` as an integer in [lo, hi], else InputError "FLAG must be an integer in [lo, hi],
// got "VALUE"" (no field: the text is the whole message).
long long integer_flag_value(const std::string& flag, const std::string& value, long long lo,
                             long long hi);

// Parses `args` (the subcommand's arguments, without the binary and command names).
ArgsOutcome parse_args(CommandLine& command_line, const std::vector<std::string>& args);

// For a catch (...) around a subcommand's work: prints "spreadsense COMMAND: invalid input:
// MESSAGE" for an InputError (exit code 2) or "spreadsense COMMAND: failed: MESSAGE" for any
// other exception (exit code 1), and returns the exit code.
int report_command_exception(const std::string& command);

}  // namespace ss
