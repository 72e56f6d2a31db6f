// The --executor flags shared by `campaign run` and `serve`, and the executor they make.
#include "orchestrator/execution/executor_factory.hpp"

#include <cstdlib>
#include <filesystem>

#include "engine/input_error.hpp"
#include "engine/util/command_line.hpp"
#include "engine/util/parse_int.hpp"
#include "orchestrator/execution/local_executor.hpp"

namespace ss::campaign {

const char* executor_usage() {
  return "  --executor local|slurm   where runs execute (default local: worker processes here)\n"
         "  --workers N              local: worker processes (default: the cores)\n"
         "  --slurm-dir DIR          slurm: job directory shared with the compute nodes, same\n"
         "                           path everywhere (default DB.work)\n"
         "  --slurm-partition P      slurm: partition (default: the cluster's default)\n"
         "  --slurm-time T           slurm: time limit per run, sbatch --time syntax (default:\n"
         "                           the campaign's run_timeout_s in whole minutes)\n"
         "  --slurm-cpus N           slurm: CPUs per run and worker threads, 1-256 (default 1)\n"
         "  --slurm-throttle N       slurm: tasks of one array running at once (%N), 0 = no\n"
         "                           limit (default 0)\n"
         "  --slurm-max-jobs N       slurm: runs queued or running at once (default 100)\n"
         "  --slurm-signal-s S       slurm: warn a task S seconds before its time limit, so its\n"
         "                           worker checkpoints and it continues in a new submission\n"
         "                           (sbatch --signal=B:USR1@S), 0-65535, 0 = no warning\n"
         "                           (default 120, at most half a limit from run_timeout_s)\n"
         "  --slurm-option --K=V     slurm: extra sbatch option, repeatable (e.g. --account=p)\n"
         "  --slurm-bin DIR          slurm: where sbatch, squeue, scontrol, scancel are\n"
         "                           (default $SS_SLURM_BIN, else PATH)\n";
}

namespace {

constexpr const char* kExecutorFlags[] = {"--executor",        "--workers",        "--slurm-dir",
                                          "--slurm-partition", "--slurm-time",     "--slurm-cpus",
                                          "--slurm-throttle",  "--slurm-max-jobs", "--slurm-option",
                                          "--slurm-bin",       "--slurm-signal-s"};

// One executor flag and its value into `s`; InputError naming the flag on a bad value.
void read_executor_flag(const std::string& flag, const std::string& value, ExecutorSettings& s) {
  const auto integer = [&](long long lo, long long hi) {
    const auto n = parse_int(value, lo, hi);
    if (!n)
      throw InputError(flag, "must be an integer in [" + std::to_string(lo) + ", " +
                                 std::to_string(hi) + "], got \"" + value + "\"");
    return *n;
  };
  if (flag.rfind("--slurm-", 0) == 0) {
    if (!s.slurm_flag_given) s.first_slurm_flag = flag;
    s.slurm_flag_given = true;
  }
  if (flag == "--executor") {
    if (value == "local") {
      s.kind = ExecutorSettings::Kind::local;
    } else if (value == "slurm") {
      s.kind = ExecutorSettings::Kind::slurm;
    } else {
      throw InputError(flag, "must be local or slurm, got \"" + value + "\"");
    }
  } else if (flag == "--workers") {
    s.workers = static_cast<std::size_t>(integer(1, 1024));
    s.workers_given = true;
  } else if (flag == "--slurm-dir") {
    if (value.empty()) throw InputError(flag, "must not be empty");
    s.slurm.shared_dir = value;
  } else if (flag == "--slurm-partition") {
    s.slurm.partition = value;
  } else if (flag == "--slurm-time") {
    s.slurm.time_limit = value;
  } else if (flag == "--slurm-cpus") {
    s.slurm.cpus_per_run = static_cast<int>(integer(1, 256));
  } else if (flag == "--slurm-throttle") {
    s.slurm.array_throttle = static_cast<int>(integer(0, 100000));
  } else if (flag == "--slurm-max-jobs") {
    s.slurm.max_jobs = static_cast<std::size_t>(integer(1, 100000));
  } else if (flag == "--slurm-signal-s") {
    s.slurm.signal_before_s = static_cast<int>(integer(0, 65535));
  } else if (flag == "--slurm-option") {
    s.slurm.extra_sbatch.push_back(value);
  } else if (flag == "--slurm-bin") {
    if (value.empty()) throw InputError(flag, "must not be empty");
    s.slurm.bin_dir = std::filesystem::absolute(value).lexically_normal().string();
  }
}

}  // namespace

bool is_executor_flag(const std::string& arg) {
  for (const char* f : kExecutorFlags)
    if (arg == f) return true;
  return false;
}

void add_executor_flags(CommandLine& app, ExecutorSettings& s) {
  for (const char* flag : kExecutorFlags)
    add_value_flag(app, flag, [flag, &s](const std::string& v) { read_executor_flag(flag, v, s); });
}

bool parse_executor_flag(const std::vector<std::string>& args, std::size_t& i,
                         ExecutorSettings& s) {
  const std::string& flag = args[i];
  if (!is_executor_flag(flag)) return false;
  if (i + 1 >= args.size()) throw InputError(flag, "needs a value");
  read_executor_flag(flag, args[++i], s);
  return true;
}

void finish_executor_settings(ExecutorSettings& s, const std::string& db_path,
                              const std::string& worker_binary) {
  if (s.kind == ExecutorSettings::Kind::local) {
    if (s.slurm_flag_given)
      throw InputError(s.first_slurm_flag, "needs --executor slurm (the executor is local)");
    return;
  }
  if (s.workers_given)
    throw InputError("--workers",
                     "is for --executor local; with slurm, --slurm-max-jobs N bounds the runs "
                     "in flight and --slurm-throttle N the tasks running at once");
  if (s.slurm.bin_dir.empty())
    if (const char* env = std::getenv("SS_SLURM_BIN"); env && *env) s.slurm.bin_dir = env;
  if (s.slurm.shared_dir.empty()) s.slurm.shared_dir = db_path + ".work";
  s.slurm.shared_dir = std::filesystem::absolute(s.slurm.shared_dir).lexically_normal().string();
  while (s.slurm.shared_dir.size() > 1 && s.slurm.shared_dir.back() == '/')
    s.slurm.shared_dir.pop_back();
  s.slurm.worker_binary = worker_binary;
  validate(s.slurm);
}

std::unique_ptr<Executor> make_executor(const ExecutorSettings& s, const std::string& db_path,
                                        const std::string& worker_binary) {
  if (s.kind == ExecutorSettings::Kind::slurm) {
    SlurmExecutorOptions o = s.slurm;
    o.worker_binary = worker_binary;
    return std::make_unique<SlurmExecutor>(std::move(o));
  }
  return std::make_unique<LocalExecutor>(
      LocalExecutorOptions{worker_binary, db_path + ".work", s.workers, 1, 5.0});
}

}  // namespace ss::campaign
