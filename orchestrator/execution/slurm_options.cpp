// The Slurm executor's settings: what may reach sbatch is validated before anything is
// submitted, and where the Slurm commands are.
#include <unistd.h>

#include <cstdint>
#include <cstdlib>
#include <optional>
#include <regex>
#include <set>
#include <sstream>

#include "engine/input_error.hpp"
#include "orchestrator/execution/slurm_executor.hpp"

namespace ss::campaign {

namespace {

// A path that may travel as an argument and into sbatch's --output pattern: absolute, printable,
// no '%' (Slurm expands it in file names).
void check_path(const std::string& flag, const std::string& path) {
  if (path.empty() || path[0] != '/')
    throw InputError(flag, "must be an absolute path, got \"" + path + "\"");
  if (path.size() > 1024) throw InputError(flag, "must be at most 1024 characters");
  for (unsigned char c : path)
    if (c < 0x20 || c == 0x7f || c == '%')
      throw InputError(flag, "must not contain control characters or '%', got \"" + path + "\"");
}

const std::set<std::string>& reserved_sbatch_keys() {
  // Set by the executor itself, or would turn the submission into something it does not track.
  static const std::set<std::string> keys = {
      "array",           "parsable",   "wrap",      "output",  "error",  "input",
      "job-name",        "chdir",      "partition", "time",    "ntasks", "cpus-per-task",
      "ntasks-per-node", "dependency", "test-only", "wait",    "hold",   "export-file",
      "batch",           "help",       "usage",     "version", "signal"};
  return keys;
}

// The warning must come before the time limit: a limit of S seconds or less would signal the
// task as it starts (sbatch takes sig_time in [0, 65535]).
void check_signal(const SlurmExecutorOptions& o) {
  if (o.signal_before_s < 0 || o.signal_before_s > 65535)
    throw InputError("--slurm-signal-s",
                     "must be an integer in [0, 65535] (seconds before the time limit; 0: no "
                     "signal), got " +
                         std::to_string(o.signal_before_s));
  const auto limit = slurm_time_limit_seconds(o.time_limit);
  if (o.signal_before_s > 0 && limit && *limit > 0 && o.signal_before_s >= *limit)
    throw InputError("--slurm-signal-s", "must be less than the time limit (--slurm-time " +
                                             o.time_limit + " is " + std::to_string(*limit) +
                                             " s), got " + std::to_string(o.signal_before_s));
}

}  // namespace

std::optional<std::int64_t> slurm_time_limit_seconds(const std::string& t) {
  static const std::regex form(R"((?:(\d{1,3})-)?(\d{1,6})(?::(\d{1,2}))?(?::(\d{1,2}))?)");
  std::smatch m;
  if (t.empty() || !std::regex_match(t, m, form)) return std::nullopt;
  const auto part = [&](int i) -> std::int64_t { return m[i].matched ? std::stoll(m[i]) : 0; };
  const std::int64_t days = part(1), first = part(2), second = part(3), third = part(4);
  std::int64_t seconds = 0;
  if (m[1].matched) {  // D-H, D-H:M, D-H:M:S
    seconds = ((days * 24 + first) * 60 + second) * 60 + third;
  } else if (m[4].matched) {  // H:M:S
    seconds = (first * 60 + second) * 60 + third;
  } else {  // M, M:S
    seconds = first * 60 + second;
  }
  return (seconds + 59) / 60 * 60;  // Slurm keeps limits in whole minutes, rounded up
}

void validate(const SlurmExecutorOptions& o) {
  check_path("--slurm-dir", o.shared_dir);
  check_path("worker binary", o.worker_binary);
  if (::access(o.worker_binary.c_str(), X_OK) != 0)
    throw InputError("worker binary", "'" + o.worker_binary + "' is not executable");
  if (!o.bin_dir.empty()) check_path("--slurm-bin", o.bin_dir);
  static const std::regex partition(R"([A-Za-z0-9_.-]{1,64}(,[A-Za-z0-9_.-]{1,64}){0,15})");
  if (!o.partition.empty() && !std::regex_match(o.partition, partition))
    throw InputError("--slurm-partition",
                     "must be a partition name of letters, digits, '_', '.' and '-' (or a "
                     "comma-separated list of them), got \"" +
                         o.partition + "\"");
  static const std::regex time(
      R"(\d{1,6}|\d{1,6}:\d{1,2}|\d{1,4}:\d{1,2}:\d{1,2}|\d{1,3}-\d{1,2}(:\d{1,2}(:\d{1,2})?)?)");
  if (!o.time_limit.empty() && !std::regex_match(o.time_limit, time))
    throw InputError("--slurm-time",
                     "must be a Slurm time limit: MINUTES, MINUTES:SECONDS, HOURS:MINUTES:SECONDS, "
                     "DAYS-HOURS, DAYS-HOURS:MINUTES or DAYS-HOURS:MINUTES:SECONDS, got \"" +
                         o.time_limit + "\"");
  check_signal(o);
  if (o.cpus_per_run < 1 || o.cpus_per_run > 256)
    throw InputError("--slurm-cpus",
                     "must be an integer in [1, 256], got " + std::to_string(o.cpus_per_run));
  if (o.array_throttle < 0 || o.array_throttle > 100000)
    throw InputError("--slurm-throttle", "must be an integer in [0, 100000] (0: no limit), got " +
                                             std::to_string(o.array_throttle));
  if (o.max_jobs < 1 || o.max_jobs > 100000)
    throw InputError("--slurm-max-jobs",
                     "must be an integer in [1, 100000], got " + std::to_string(o.max_jobs));
  if (o.extra_sbatch.size() > 32)
    throw InputError("--slurm-option", "at most 32 extra sbatch options");
  static const std::regex option(
      R"(--([a-z][a-z0-9-]{0,39})=([A-Za-z0-9_.,:=@/+&|*!\[\]-]{1,200}))");
  for (const auto& token : o.extra_sbatch) {
    std::smatch m;
    if (!std::regex_match(token, m, option))
      throw InputError("--slurm-option",
                       "must be one --key=value token (key: lowercase letters, digits, '-'; value: "
                       "letters, digits and _ . , : = @ / + & | * ! [ ] -), got \"" +
                           token + "\"");
    if (reserved_sbatch_keys().count(m[1].str()))
      throw InputError("--slurm-option", "--" + m[1].str() +
                                             " is set by spreadsense itself (use the dedicated "
                                             "flag, if any), got \"" +
                                             token + "\"");
  }
  for (const char* name : {"sbatch", "squeue", "scontrol", "scancel"}) {
    const std::string path = slurm_tool_path(o.bin_dir, name);
    if (::access(path.c_str(), X_OK) != 0)
      throw InputError("--slurm-bin", "no executable " + std::string(name) + " at " + path +
                                          " (give the directory of the Slurm commands, or set "
                                          "SS_SLURM_BIN)");
  }
  if (!(o.poll_interval_s >= 0) || !(o.lost_after_s >= 0) || !(o.tool_timeout_s > 0))
    throw InputError("slurm timing", "intervals must be non-negative");
}

std::vector<std::string> slurm_task_arguments(const SlurmExecutorOptions& options,
                                              const CheckpointPolicy& checkpoints) {
  return {options.worker_binary,
          std::to_string(options.cpus_per_run),
          options.shared_dir,
          checkpoints.enabled ? "1" : "0",
          std::to_string(std::max<std::int64_t>(0, checkpoints.every_s)),
          std::to_string(std::max<std::int64_t>(0, checkpoints.every_steps))};
}

std::string slurm_tool_path(const std::string& bin_dir, const std::string& name) {
  if (!bin_dir.empty()) return bin_dir + "/" + name;
  if (const char* path = std::getenv("PATH")) {
    std::istringstream dirs(path);
    std::string dir;
    while (std::getline(dirs, dir, ':')) {
      if (dir.empty()) continue;
      const std::string candidate = dir + "/" + name;
      if (::access(candidate.c_str(), X_OK) == 0) return candidate;
    }
  }
  return "/usr/bin/" + name;
}

}  // namespace ss::campaign
