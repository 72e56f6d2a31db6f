#pragma once
// The protocol between the orchestrator and a `spreadsense worker` process, in one place for
// both sides: the worker's command line, the job folder it works in, the JSON-line events it
// prints on stdout, its exit statuses and the result file it leaves.
//
// Job folder: <root>/<hash>/job.json is the resolved scene; each attempt works in
// <root>/<hash>/attempt-N/ and leaves result.json there (written by rename, so it is whole or
// absent), with the worker's stdout.log and stderr.log where the executor keeps them. The
// run's checkpoints are in <root>/<hash>/checkpoints/, shared by its attempts: an attempt
// resumes from the newest valid one that an earlier attempt (or an earlier try of the same
// attempt, after a Slurm time limit) left.
//
// Events, one JSON object per line (keys in this order when printed):
//   {"event":"start","pid":P}
//   {"eta_s":E,"event":"progress","fraction":F,"particle_steps_per_s":R,"phase":"...","sim_time_s":T}
//   {"event":"resumed","step":N}   (continuing from a checkpoint of step N)
//   {"event":"done","reason":"...","status":"ok|unstable|failed|cancelled"}
//   {"event":"error","field":"...","message":"..."}   (the job was refused; exit kExitInvalid)
#include <cstdint>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "engine/run_outcome.hpp"
#include "engine/worker/exit_code.hpp"

namespace ss::worker {

// --- job folder layout
inline constexpr std::string_view kJobFile = "job.json";
inline constexpr std::string_view kResultFile = "result.json";
inline constexpr std::string_view kStdoutLog = "stdout.log";
inline constexpr std::string_view kStderrLog = "stderr.log";
inline constexpr std::string_view kAttemptPrefix = "attempt-";
inline constexpr std::string_view kCheckpointDir = "checkpoints";
inline constexpr std::size_t kMaxHashLength = 128;  // lowercase hex
inline constexpr int kMaxAttempt = 999999999;       // 9 digits

// Whether a run hash and attempt may name a job folder: hex of at most kMaxHashLength
// characters (nothing else may reach a path or an argument vector), attempt in [1, kMaxAttempt].
bool is_valid_hash(std::string_view hash);
bool is_valid_attempt(int attempt);

// The parts are joined as given, so shell variables work too: attempt_dir("$root", "$hash",
// "$attempt") is the layout as the Slurm task script spells it.
std::string job_dir(std::string_view root, std::string_view hash);
std::string job_file(std::string_view root, std::string_view hash);
std::string attempt_dir(std::string_view root, std::string_view hash, std::string_view attempt);
std::string attempt_dir(std::string_view root, std::string_view hash, int attempt);
// A file of an attempt folder: `dir`/`name`.
std::string attempt_file(std::string_view dir, std::string_view name);
// The run's checkpoint folder, <root>/<hash>/checkpoints.
std::string checkpoint_dir(std::string_view root, std::string_view hash);

// --- the command line: `BINARY worker --job FILE --out DIR --threads N` and, with a
// checkpoint folder, `--checkpoint DIR` and the intervals that are not "0" (values as text, so
// the Slurm task script can pass shell variables; "0": the worker's default).
struct WorkerCheckpointArgs {
  std::string dir;  // empty: no checkpoints
  std::string every_s = "0";
  std::string every_steps = "0";
};
std::vector<std::string> worker_command(const std::string& binary, const std::string& job_file,
                                        const std::string& out_dir, std::string_view threads,
                                        const WorkerCheckpointArgs& checkpoint = {});
std::vector<std::string> worker_command(const std::string& binary, const std::string& job_file,
                                        const std::string& out_dir, int threads,
                                        const WorkerCheckpointArgs& checkpoint = {});

// --- events
struct Event {
  enum class Kind { start, progress, resumed, done, error };
  Kind kind = Kind::progress;
  std::int64_t pid = 0;   // start
  std::int64_t step = 0;  // resumed
  std::string phase;     // progress
  double sim_time_s = 0, fraction = 0, particle_steps_per_s = 0, eta_s = -1;
  std::string status, reason;  // done: run_outcome_name and why
  std::string field, message;  // error: the refused field (a JSON path) and why

  static Event start(std::int64_t pid);
  static Event progress(std::string phase, double sim_time_s, double fraction,
                        double particle_steps_per_s, double eta_s);
  static Event resumed(std::int64_t step);
  static Event done(RunOutcome outcome, std::string reason);
  static Event error(std::string field, std::string message);
};
// One line of JSON, without the newline.
std::string to_line(const Event& event);
// nullopt for a line that is not an event (not JSON, not an object, an unknown or missing
// "event", or a field of the wrong type): such lines are not ours to judge; the result is.
std::optional<Event> parse_event_line(std::string_view line);

// --- exit statuses and results
ExitCode exit_code_for(RunOutcome outcome);
// Exit statuses with which the worker stands by the result.json it wrote (ok, unstable).
bool exit_code_has_result(int exit_code);

// The attempt's result: result.json exists and holds a JSON object (it was written by rename,
// so a readable one is whole); nullopt otherwise.
std::optional<nlohmann::json> read_result(const std::string& result_path);
// The outcome a result states in "status"; Failed for a missing or unknown status.
RunOutcome result_outcome(const nlohmann::json& result);

}  // namespace ss::worker
