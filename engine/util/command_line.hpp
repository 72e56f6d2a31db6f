#pragma once
// Command-line parsing for every subcommand, on CLI11: the subcommand declares its flags and
// positionals on a CLI::App, and parse_args turns CLI11's outcome into the three refusals the
// subcommands report in their own words (the first argument not accepted, a flag's own
// refusal of its value, a call for help). Flags are read in command-line order, so the first
// error on the line is the one reported, as the hand-written parsers did.
#include <CLI/CLI.hpp>
#include <functional>
#include <string>
#include <vector>

namespace ss {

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

// An app for one subcommand: no flag of its own (not even --help), arguments it does not
// know kept for parse_args to report, positionals that start with '-' or are empty refused.
void make_strict(CLI::App& app);

// `--name VALUE` (also `--name=VALUE`), repeatable; `read` runs as the flag is parsed and
// refuses a bad value by throwing InputError. The value is taken as it is, even when it
// starts with '-' (`--slurm-option --account=p`).
CLI::Option* add_value_flag(CLI::App& app, const std::string& name,
                            std::function<void(const std::string&)> read);
// `--name`, without a value; repeatable.
CLI::Option* add_switch(CLI::App& app, const std::string& name, bool& given);
// A positional argument filled in order of declaration, in `into`.
CLI::Option* add_positional(CLI::App& app, const std::string& name, std::string& into);
// `-h` and `--help`: parse_args reports Kind::help when they come before any error.
CLI::Option* add_help_flag(CLI::App& app);

// `value` as an integer in [lo, hi], else InputError "FLAG must be an integer in [lo, hi],
// got "VALUE"" (no field: the text is the whole message).
long long integer_flag_value(const std::string& flag, const std::string& value, long long lo,
                             long long hi);

// Parses `args` (the subcommand's arguments, without the binary and command names).
ArgsOutcome parse_args(CLI::App& app, const std::vector<std::string>& args);

// For a catch (...) around a subcommand's work: prints "spreadsense COMMAND: invalid input:
// MESSAGE" for an InputError (exit code 2) or "spreadsense COMMAND: failed: MESSAGE" for any
// other exception (exit code 1), and returns the exit code.
int report_command_exception(const std::string& command);

}  // namespace ss
