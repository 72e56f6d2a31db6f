// The command-line layer over CLI11 (engine/util/command_line.hpp): which refusal a command
// line gets, in the order the arguments come, and values that start with '-'.
#include <gtest/gtest.h>

#include "engine/input_error.hpp"
#include "engine/util/command_line.hpp"

namespace ss {
namespace {

struct Flags {
  std::string out, file;
  int threads = 1;
  bool quiet = false;
  std::vector<std::string> options;
};

ArgsOutcome parse(const std::vector<std::string>& args, Flags& f, bool with_help = false) {
  CommandLine app;
  if (with_help) add_help_flag(app);
  add_positional(app, "FILE", f.file);
  add_value_flag(app, "--out", [&f](const std::string& v) { f.out = v; });
  add_value_flag(app, "--option", [&f](const std::string& v) { f.options.push_back(v); });
  add_value_flag(app, "--threads", [&f](const std::string& v) {
    f.threads = static_cast<int>(integer_flag_value("--threads", v, 1, 256));
  });
  add_switch(app, "--quiet", f.quiet);
  return parse_args(app, args);
}

TEST(CommandLine, ReadsFlagsPositionalsAndValuesThatLookLikeFlags) {
  Flags f;
  const auto r = parse({"--out", "-d", "a.json", "--option", "--mem=2G", "--quiet", "--option",
                        "--qos=low", "--threads", "3"},
                       f);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::parsed);
  EXPECT_EQ(f.out, "-d");
  EXPECT_EQ(f.file, "a.json");
  EXPECT_EQ(f.threads, 3);
  EXPECT_TRUE(f.quiet);
  EXPECT_EQ(f.options, (std::vector<std::string>{"--mem=2G", "--qos=low"}));
}

TEST(CommandLine, NamesTheFirstArgumentNotAccepted) {
  Flags f;
  auto r = parse({"a.json", "--bogus", "b.json"}, f);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--bogus");
  Flags e;
  r = parse({"a.json", "b.json"}, e);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "b.json");
  Flags g;
  r = parse({"-5"}, g);  // a positional never starts with '-'
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "-5");
  Flags h;
  r = parse({"a.json", "--out"}, h);  // a flag without its value
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--out");
  Flags k;
  r = parse({"--quiet=yes"}, k);  // a switch takes no value
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--quiet=yes");
}

TEST(CommandLine, TheFirstErrorOnTheLineWins) {
  Flags f;
  auto r = parse({"--threads", "0", "--bogus"}, f);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::bad_value);
  EXPECT_EQ(r.text, "--threads must be an integer in [1, 256], got \"0\"");
  Flags g;
  r = parse({"--bogus", "--threads", "0"}, g);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--bogus");
  Flags h;
  r = parse({"--help", "--bogus"}, h, true);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::help);
  Flags k;
  r = parse({"--bogus", "-h"}, k, true);
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--bogus");
  Flags m;
  r = parse({"--help"}, m);  // no help flag declared: an unknown argument like any other
  EXPECT_EQ(r.kind, ArgsOutcome::Kind::unexpected);
  EXPECT_EQ(r.text, "--help");
}

TEST(CommandLine, IntegerFlagValues) {
  EXPECT_EQ(integer_flag_value("--port", "8080", 0, 65535), 8080);
  EXPECT_THROW(integer_flag_value("--port", "80x", 0, 65535), InputError);
  EXPECT_THROW(integer_flag_value("--port", "", 0, 65535), InputError);
  EXPECT_THROW(integer_flag_value("--port", "65536", 0, 65535), InputError);
}

}  // namespace
}  // namespace ss
