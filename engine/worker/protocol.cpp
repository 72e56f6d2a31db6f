// The worker protocol's one implementation: layout paths, event lines, exit statuses, results.
#include "engine/worker/protocol.hpp"

#include "engine/util/file_io.hpp"
#include "engine/util/hex.hpp"

namespace ss::worker {

using json = nlohmann::json;

bool is_valid_hash(std::string_view hash) { return is_lowercase_hex(hash, kMaxHashLength); }

bool is_valid_attempt(int attempt) { return attempt >= 1 && attempt <= kMaxAttempt; }

std::string job_dir(std::string_view root, std::string_view hash) {
  std::string dir(root);
  dir += '/';
  dir += hash;
  return dir;
}

std::string job_file(std::string_view root, std::string_view hash) {
  return attempt_file(job_dir(root, hash), kJobFile);
}

std::string attempt_dir(std::string_view root, std::string_view hash, std::string_view attempt) {
  std::string dir = job_dir(root, hash);
  dir += '/';
  dir += kAttemptPrefix;
  dir += attempt;
  return dir;
}

std::string attempt_dir(std::string_view root, std::string_view hash, int attempt) {
  return attempt_dir(root, hash, std::to_string(attempt));
}

std::string attempt_file(std::string_view dir, std::string_view name) {
  std::string path(dir);
  path += '/';
  path += name;
  return path;
}

std::string checkpoint_dir(std::string_view root, std::string_view hash) {
  return attempt_file(job_dir(root, hash), kCheckpointDir);
}

std::vector<std::string> worker_command(const std::string& binary, const std::string& job_file,
                                        const std::string& out_dir, std::string_view threads,
                                        const WorkerCheckpointArgs& checkpoint) {
  std::vector<std::string> argv = {binary,  "worker",  "--job",     job_file,
                                   "--out", out_dir,   "--threads", std::string(threads)};
  if (checkpoint.dir.empty()) return argv;
  argv.insert(argv.end(), {"--checkpoint", checkpoint.dir});
  if (checkpoint.every_s != "0") argv.insert(argv.end(), {"--checkpoint-every-s", checkpoint.every_s});
  if (checkpoint.every_steps != "0")
    argv.insert(argv.end(), {"--checkpoint-every-steps", checkpoint.every_steps});
  return argv;
}

std::vector<std::string> worker_command(const std::string& binary, const std::string& job_file,
                                        const std::string& out_dir, int threads,
                                        const WorkerCheckpointArgs& checkpoint) {
  return worker_command(binary, job_file, out_dir, std::string_view(std::to_string(threads)),
                        checkpoint);
}

Event Event::start(std::int64_t pid) {
  Event e;
  e.kind = Kind::start;
  e.pid = pid;
  return e;
}

Event Event::progress(std::string phase, double sim_time_s, double fraction,
                      double particle_steps_per_s, double eta_s) {
  Event e;
  e.kind = Kind::progress;
  e.phase = std::move(phase);
  e.sim_time_s = sim_time_s;
  e.fraction = fraction;
  e.particle_steps_per_s = particle_steps_per_s;
  e.eta_s = eta_s;
  return e;
}

Event Event::resumed(std::int64_t step) {
  Event e;
  e.kind = Kind::resumed;
  e.step = step;
  return e;
}

Event Event::done(RunOutcome outcome, std::string reason) {
  Event e;
  e.kind = Kind::done;
  e.status = run_outcome_name(outcome);
  e.reason = std::move(reason);
  return e;
}

Event Event::error(std::string field, std::string message) {
  Event e;
  e.kind = Kind::error;
  e.field = std::move(field);
  e.message = std::move(message);
  return e;
}

std::string to_line(const Event& e) {
  switch (e.kind) {
    case Event::Kind::start:
      return json{{"event", "start"}, {"pid", e.pid}}.dump();
    case Event::Kind::progress:
      return json{{"event", "progress"},
                  {"phase", e.phase},
                  {"sim_time_s", e.sim_time_s},
                  {"fraction", e.fraction},
                  {"particle_steps_per_s", e.particle_steps_per_s},
                  {"eta_s", e.eta_s}}
          .dump();
    case Event::Kind::resumed:
      return json{{"event", "resumed"}, {"step", e.step}}.dump();
    case Event::Kind::done:
      return json{{"event", "done"}, {"status", e.status}, {"reason", e.reason}}.dump();
    case Event::Kind::error:
      return json{{"event", "error"}, {"field", e.field}, {"message", e.message}}.dump();
  }
  return "{}";
}

std::optional<Event> parse_event_line(std::string_view line) {
  const auto j = json::parse(line, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  try {
    const std::string kind = j.value("event", "");
    Event e;
    if (kind == "start") {
      e = Event::start(j.value("pid", std::int64_t{0}));
    } else if (kind == "progress") {
      e = Event::progress(j.value("phase", ""), j.value("sim_time_s", 0.0),
                          j.value("fraction", 0.0), j.value("particle_steps_per_s", 0.0),
                          j.value("eta_s", -1.0));
    } else if (kind == "resumed") {
      e = Event::resumed(j.value("step", std::int64_t{0}));
    } else if (kind == "done") {
      e.kind = Event::Kind::done;
      e.status = j.value("status", "");
      e.reason = j.value("reason", "");
    } else if (kind == "error") {
      e = Event::error(j.value("field", ""), j.value("message", ""));
    } else {
      return std::nullopt;
    }
    return e;
  } catch (const json::exception&) {  // a field of the wrong type
    return std::nullopt;
  }
}

ExitCode exit_code_for(RunOutcome outcome) {
  switch (outcome) {
    case RunOutcome::Ok:
      return kExitOk;
    case RunOutcome::Unstable:
      return kExitUnstable;
    case RunOutcome::Cancelled:
      return kExitCancelled;
    case RunOutcome::Failed:
      return kExitFailure;
  }
  return kExitFailure;
}

bool exit_code_has_result(int exit_code) {
  return exit_code == kExitOk || exit_code == kExitUnstable;
}

std::optional<json> read_result(const std::string& result_path) {
  return read_json_object_file(result_path);
}

RunOutcome result_outcome(const json& result) {
  const auto status = result.find("status");
  if (status == result.end() || !status->is_string()) return RunOutcome::Failed;
  return parse_run_outcome(status->get<std::string>()).value_or(RunOutcome::Failed);
}

}  // namespace ss::worker
