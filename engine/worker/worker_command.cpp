// `spreadsense worker --job FILE --out DIR [--threads N]`: runs one resolved scene for the
// orchestrator and speaks the worker protocol (engine/worker/protocol.hpp): events on stdout,
// DIR/result.json written atomically, the exit status of the outcome; SIGTERM stops the run at
// the next step boundary (with --checkpoint, after writing a checkpoint to resume from).
// SPREADSENSE_FAULT injects the reliability suite's faults.
#include <signal.h>
#include <unistd.h>

#include <cstdlib>
#include <iostream>
#include <memory>

#include "engine/cli.hpp"
#include "engine/fault_injection.hpp"
#include "engine/scene.hpp"
#include "engine/util/command_line.hpp"
#include "engine/util/file_io.hpp"
#include "engine/worker/protocol.hpp"

namespace ss {

namespace {

constexpr const char* kWorkerUsage =
    "usage: spreadsense worker --job FILE --out DIR [--threads N]\n"
    "         [--checkpoint DIR [--checkpoint-every-steps N] [--checkpoint-every-s S]]\n";

// std::endl: each event reaches the executor's pipe (or the Slurm task's log) at once.
void print_event(const worker::Event& e) { std::cout << worker::to_line(e) << std::endl; }

void print_progress(const RunProgress& p) {
  print_event(
      worker::Event::progress(p.phase, p.sim_time_s, p.fraction, p.particle_steps_per_s, p.eta_s));
}

// What the run leaves as result.json, spoilt on purpose under SPREADSENSE_FAULT.
std::string result_text(const Result& res, WorkerFault fault) {
  std::string text = res.to_json().dump(2) + "\n";
  if (fault == WorkerFault::corrupt_result) text = std::string(1, '\0') + "\xff not a result {";
  if (fault == WorkerFault::partial_result) text.resize(text.size() / 2);
  return text;
}

}  // namespace

int cmd_worker(const std::vector<std::string>& args) {
  std::string job, out_dir;
  int threads = 1;
  CheckpointOptions checkpoint;
  CommandLine app;
  add_value_flag(app, "--job", [&job](const std::string& v) { job = v; });
  add_value_flag(app, "--out", [&out_dir](const std::string& v) { out_dir = v; });
  add_threads_flag(app, threads);
  add_checkpoint_flags(app, checkpoint);
  const ArgsOutcome parsed = parse_args(app, args);
  if (parsed.kind == ArgsOutcome::Kind::bad_value) {
    std::cerr << "spreadsense worker: " << parsed.text << "\n";
    return kExitInvalid;
  }
  if (parsed.kind != ArgsOutcome::Kind::parsed || job.empty() || out_dir.empty()) {
    std::cerr << kWorkerUsage;
    return kExitInvalid;
  }
  const std::atomic<bool>* cancel = install_cancel_handler();
  std::unique_ptr<Scene> scene;
  WorkerFault fault = WorkerFault::none;
  try {
    const json scene_json = parse_json_text(read_text_file(job, "job"), job);
    scene = parse_scene(scene_json);
    finish_checkpoint_options(checkpoint, scene_json, *scene);
    fault = worker_fault_from_env(std::getenv("SPREADSENSE_FAULT"), out_dir);
  } catch (const InputError& e) {
    print_event(worker::Event::error(e.field(), e.what()));
    std::cerr << "spreadsense worker: invalid job: " << e.what() << "\n";
    return kExitInvalid;
  }
  try {
    make_directories(out_dir);
    RunOptions opts;
    opts.threads = threads;
    opts.out_dir = out_dir;
    opts.cancel = cancel;
    opts.progress = print_progress;
    opts.checkpoint = checkpoint;
    opts.resumed = [](int64_t step) { print_event(worker::Event::resumed(step)); };
    print_event(worker::Event::start(::getpid()));
    if (fault != WorkerFault::none)
      std::cerr << "spreadsense worker: SPREADSENSE_FAULT: injecting " << worker_fault_name(fault)
                << "\n";
    if (fault == WorkerFault::hang) {
      ::signal(SIGTERM, SIG_IGN);  // only SIGKILL ends it
      for (;;) ::pause();
    }
    Result res = scene->run(opts);
    if (cancel->load() && res.status == RunOutcome::Ok) {
      res.status = RunOutcome::Cancelled;
      res.reason = "cancelled by SIGTERM";
    }
    write_file_atomic(worker::attempt_file(out_dir, worker::kResultFile), result_text(res, fault));
    print_event(worker::Event::done(res.status, res.reason));
    return worker::exit_code_for(res.status);
  } catch (...) {
    return report_command_exception("worker");
  }
}

}  // namespace ss
