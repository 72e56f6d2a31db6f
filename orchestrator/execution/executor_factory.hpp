#pragma once
// The executor settings `campaign run` and `serve` share: one parser for the flags, one place
// that builds the executor they pick.
#include <memory>
#include <string>
#include <vector>

#include "orchestrator/execution/executor.hpp"
#include "orchestrator/execution/slurm_executor.hpp"

namespace ss {
class CommandLine;
}

namespace ss::campaign {

struct ExecutorSettings {
  enum class Kind { local, slurm } kind = Kind::local;
  std::size_t workers = 0;  // local: worker processes (0: the cores)
  bool workers_given = false;
  SlurmExecutorOptions slurm;  // worker_binary is filled in by make_executor
  bool slurm_flag_given = false;
  std::string first_slurm_flag;
};

// The flags' help text, for a usage message.
const char* executor_usage();

// Declares the executor flags on a subcommand's command line (engine/util/command_line.hpp):
// each is read into `s` as it is parsed, and a bad value is refused with InputError naming
// the flag and what it accepts.
void add_executor_flags(CommandLine& app, ExecutorSettings& s);
// Whether `arg` is one of those flags (each takes a value: a command line that ends with one
// is refused with InputError(flag, "needs a value")).
bool is_executor_flag(const std::string& arg);

// The same reading outside a command-line parser: if args[i] is an executor flag, reads it (and
// its value, advancing i) into `s` and returns true. Throws InputError as above.
bool parse_executor_flag(const std::vector<std::string>& args, std::size_t& i, ExecutorSettings& s);

// After all flags: refuses contradictions (Slurm flags without --executor slurm, --workers with
// it), fills the defaults that depend on the database (the shared directory: DB.work, made
// absolute) and validates the Slurm settings. Throws InputError.
void finish_executor_settings(ExecutorSettings& s, const std::string& db_path,
                              const std::string& worker_binary);

// Local: a pool in DB.work/; Slurm: job arrays through the shared directory.
std::unique_ptr<Executor> make_executor(const ExecutorSettings& s, const std::string& db_path,
                                        const std::string& worker_binary);

}  // namespace ss::campaign
