// CLI11 outcomes turned into the subcommands' own: see command_line.hpp.
#include "engine/util/command_line.hpp"

#include <CLI/CLI.hpp>
#include <iostream>
#include <optional>

#include "engine/input_error.hpp"
#include "engine/worker/exit_code.hpp"
#include "engine/util/parse_int.hpp"

namespace ss {

namespace {

void make_strict(CLI::App& app) {
  app.set_help_flag();
  app.allow_extras();
  app.validate_positionals();
}

}  // namespace

CommandLine::CommandLine() : owned_(std::make_unique<CLI::App>()), app_(owned_.get()) {
  make_strict(*app_);
}

CommandLine::CommandLine(CLI::App* nested) : app_(nested) { make_strict(*app_); }

CommandLine::~CommandLine() = default;

CommandLine& CommandLine::add_subcommand(const std::string& name) {
  nested_.push_back(std::unique_ptr<CommandLine>(new CommandLine(app_->add_subcommand(name))));
  return *nested_.back();
}

void CommandLine::require_subcommand() { app_->require_subcommand(1); }

const std::string& CommandLine::name() const { return app_->get_name(); }

void add_value_flag(CommandLine& command_line, const std::string& name,
                    std::function<void(const std::string&)> read) {
  // trigger_on_parse: the reader runs at each occurrence, in command-line order.
  command_line.app().add_option_function<std::string>(name, std::move(read))->trigger_on_parse();
}

void add_switch(CommandLine& command_line, const std::string& name, bool& given) {
  command_line.app().add_flag(name, given)->disable_flag_override();
}

void add_positional(CommandLine& command_line, const std::string& name, std::string& into) {
  // A refused candidate is not taken as this positional; it stays unexpected.
  const CLI::Validator not_a_flag(
      [](std::string& s) { return s.empty() || s[0] == '-' ? std::string("a flag") : ""; }, "");
  command_line.app().add_option(name, into)->check(not_a_flag);
}

void add_help_flag(CommandLine& command_line) {
  command_line.app()
      .add_flag_callback("-h,--help", [] { throw CLI::CallForHelp(); })
      ->disable_flag_override()
      ->trigger_on_parse();
}

long long integer_flag_value(const std::string& flag, const std::string& value, long long lo,
                             long long hi) {
  const auto n = parse_int(value, lo, hi);
  if (!n)
    throw InputError("", flag + " must be an integer in [" + std::to_string(lo) + ", " +
                             std::to_string(hi) + "], got \"" + value + "\"");
  return *n;
}

ArgsOutcome parse_args(CommandLine& command_line, const std::vector<std::string>& args) {
  CLI::App& app = command_line.app();
  std::vector<std::string> rest(args.rbegin(), args.rend());  // CLI11 eats from the back
  // An argument CLI11 set aside before the point of an error came first on the line.
  const auto first_set_aside = [&app]() -> std::optional<std::string> {
    const auto extras = app.remaining(true);
    if (extras.empty()) return std::nullopt;
    return extras.front();
  };
  try {
    app.parse(rest);
  } catch (const CLI::CallForHelp&) {
    if (const auto extra = first_set_aside()) return {ArgsOutcome::Kind::unexpected, *extra};
    return {ArgsOutcome::Kind::help, ""};
  } catch (const InputError& e) {
    if (const auto extra = first_set_aside()) return {ArgsOutcome::Kind::unexpected, *extra};
    return {ArgsOutcome::Kind::bad_value, e.what()};
  } catch (const CLI::ParseError&) {
    if (const auto extra = first_set_aside()) return {ArgsOutcome::Kind::unexpected, *extra};
    // Otherwise the argument being read when CLI11 gave up: a flag without its value at the
    // end of the line, or a switch given a value (--json=x).
    const std::size_t consumed = args.size() - rest.size();
    return {ArgsOutcome::Kind::unexpected, consumed > 0 ? args[consumed - 1] : ""};
  }
  if (const auto extra = first_set_aside()) return {ArgsOutcome::Kind::unexpected, *extra};
  return {};
}

int report_command_exception(const std::string& command) {
  try {
    throw;
  } catch (const InputError& e) {
    std::cerr << "spreadsense " << command << ": invalid input: " << e.what() << "\n";
    return kExitInvalid;
  } catch (const std::exception& e) {
    std::cerr << "spreadsense " << command << ": failed: " << e.what() << "\n";
    return kExitFailure;
  }
}

}  // namespace ss
