// The engine's subcommands scene, sim and analyze, and what the subcommands share (the
// --threads flag, the cancel handler). Their command lines are read with CLI11
// (engine/util/command_line.hpp). `worker` lives in engine/worker/worker_command.cpp.
#include "engine/cli.hpp"

#include <signal.h>
#include <unistd.h>

#include <atomic>
#include <cstdio>
#include <cstdlib>
#include <iostream>

#include "engine/io/lammps_data.hpp"
#include "engine/scene.hpp"
#include "engine/scenes/run_checkpoints.hpp"
#include "engine/scenes/spreading/spreading_scene.hpp"
#include "engine/util/command_line.hpp"
#include "engine/util/file_io.hpp"
#include "engine/worker/protocol.hpp"

namespace ss {

namespace {

std::atomic<bool> g_cancel{false};
extern "C" void on_terminate(int) { g_cancel.store(true); }

void progress_bar(const RunProgress& p) {
  const int width = 30;
  const int filled = static_cast<int>(p.fraction * width);
  std::fprintf(stderr, "\r[%.*s%*s] %5.1f%%  %-10s t=%.4g s  %.3g particle-steps/s  ETA %s   ",
               filled, "##############################", width - filled, "", 100.0 * p.fraction,
               p.phase.c_str(), p.sim_time_s, p.particle_steps_per_s,
               p.eta_s < 0 ? "?" : (std::to_string(static_cast<int>(p.eta_s)) + " s").c_str());
  std::fflush(stderr);
}

}  // namespace

const std::atomic<bool>* install_cancel_handler() {
  struct sigaction sa {};
  sa.sa_handler = on_terminate;
  sigemptyset(&sa.sa_mask);
  sigaction(SIGTERM, &sa, nullptr);
  sigaction(SIGINT, &sa, nullptr);
  return &g_cancel;
}

void add_checkpoint_flags(CommandLine& app, CheckpointOptions& options) {
  add_value_flag(app, "--checkpoint", [&options](const std::string& v) {
    if (v.empty()) throw InputError("", "--checkpoint needs a directory");
    options.dir = v;
  });
  add_value_flag(app, "--checkpoint-every-steps", [&options](const std::string& v) {
    options.every_steps = integer_flag_value("--checkpoint-every-steps", v, 1, 1000000000000LL);
  });
  add_value_flag(app, "--checkpoint-every-s", [&options](const std::string& v) {
    options.every_s =
        static_cast<double>(integer_flag_value("--checkpoint-every-s", v, 1, 100000000));
  });
}

void finish_checkpoint_options(CheckpointOptions& options, const json& scene_json,
                               const Scene& scene) {
  if (options.dir.empty()) return;
  if (options.every_steps == 0 && options.every_s == 0) {
    // A run estimated to finish within kShortRunS is only checkpointed when it is stopped; a
    // kind without an estimate is treated as long.
    const json e = scene.estimate();
    const bool is_short = e.is_object() && e.contains("wall_time_s") &&
                          e["wall_time_s"].is_number() &&
                          e["wall_time_s"].get<double>() <= kShortRunS;
    options.every_s = is_short ? 0 : kDefaultCheckpointEveryS;
  }
  options.scene_hash = checkpoint_scene_hash(scene_json);
}

void add_threads_flag(CommandLine& app, int& threads) {
  add_value_flag(app, "--threads", [&threads](const std::string& v) {
    threads = static_cast<int>(integer_flag_value("--threads", v, 1, 256));
  });
}

int cmd_scene(const std::vector<std::string>& args) {
  const char* usage =
      "usage: spreadsense scene --preset NAME [--estimate]\n"
      "       spreadsense scene --file SCENE.json --estimate   (particles, steps, time of a "
      "file)\n";
  std::string preset, file;
  bool estimate = false;
  CommandLine app;
  add_value_flag(app, "--preset", [&preset](const std::string& v) { preset = v; });
  add_value_flag(app, "--file", [&file](const std::string& v) { file = v; });
  add_switch(app, "--estimate", estimate);
  if (parse_args(app, args).kind != ArgsOutcome::Kind::parsed) {
    std::cerr << usage;
    return kExitInvalid;
  }
  if (preset.empty() == file.empty() || (!file.empty() && !estimate)) {
    std::cerr << usage << "presets:";
    for (const auto& n : preset_names()) std::cerr << " " << n;
    std::cerr << "\n";
    return kExitInvalid;
  }
  try {
    json j =
        file.empty() ? preset_scene(preset) : parse_json_text(read_text_file(file, "scene"), file);
    auto scene = parse_scene(j);  // a preset must always be a valid scene
    if (!estimate) {
      std::cout << j.dump(2) << "\n";
      return kExitOk;
    }
    json e = scene->estimate();
    const std::string what = file.empty() ? "preset \"" + preset + "\"" : file;
    if (e.is_null()) {
      std::cerr << "spreadsense scene: no estimate for " << what << "\n";
      return kExitInvalid;
    }
    if (file.empty())
      e["preset"] = preset;
    else
      e["file"] = file;
    std::cout << e.dump(2) << "\n";
    return kExitOk;
  } catch (const InputError& e) {
    std::cerr << "spreadsense scene: " << e.what() << "\n";
    return kExitInvalid;
  }
}

int cmd_sim(const std::vector<std::string>& args) {
  const char* usage =
      "usage: spreadsense sim SCENE.json --out DIR [--threads N] [--quiet]\n"
      "         [--checkpoint DIR [--checkpoint-every-steps N] [--checkpoint-every-s S]]\n";
  std::string scene_path, out_dir;
  int threads = 1;
  bool quiet = false;
  CheckpointOptions checkpoint;
  CommandLine app;
  add_positional(app, "SCENE", scene_path);
  add_value_flag(app, "--out", [&out_dir](const std::string& v) { out_dir = v; });
  add_threads_flag(app, threads);
  add_checkpoint_flags(app, checkpoint);
  add_switch(app, "--quiet", quiet);
  const ArgsOutcome parsed = parse_args(app, args);
  if (parsed.kind == ArgsOutcome::Kind::bad_value) {
    std::cerr << "spreadsense sim: " << parsed.text << "\n";
    return kExitInvalid;
  }
  if (parsed.kind != ArgsOutcome::Kind::parsed || scene_path.empty() || out_dir.empty()) {
    std::cerr << usage;
    return kExitInvalid;
  }
  std::unique_ptr<Scene> scene;
  try {
    const json scene_json = parse_json_text(read_text_file(scene_path, "scene"), scene_path);
    scene = parse_scene(scene_json);
    finish_checkpoint_options(checkpoint, scene_json, *scene);
  } catch (const InputError& e) {
    std::cerr << "spreadsense sim: invalid scene: " << e.what() << "\n";
    return kExitInvalid;
  }
  try {
    make_directories(out_dir);
    RunOptions opts;
    opts.threads = threads;
    opts.out_dir = out_dir;
    opts.cancel = install_cancel_handler();
    opts.checkpoint = checkpoint;
    const bool tty = !quiet && ::isatty(STDERR_FILENO);
    if (tty) opts.progress = progress_bar;
    Result res = scene->run(opts);
    if (tty) std::fprintf(stderr, "\n");
    write_file_atomic(worker::attempt_file(out_dir, worker::kResultFile),
                      res.to_json().dump(2) + "\n");
    std::cout << json{{"status", run_outcome_name(res.status)},
                      {"reason", res.reason},
                      {"metrics", res.metrics},
                      {"timings", res.timings}}
                     .dump(2)
              << "\n";
    return worker::exit_code_for(res.status);
  } catch (...) {
    return report_command_exception("sim");
  }
}

int cmd_analyze(const std::vector<std::string>& args) {
  std::string state, scene_path, out_dir;
  CommandLine app;
  add_positional(app, "STATE", state);
  add_value_flag(app, "--scene", [&scene_path](const std::string& v) { scene_path = v; });
  add_value_flag(app, "--out", [&out_dir](const std::string& v) { out_dir = v; });
  if (parse_args(app, args).kind != ArgsOutcome::Kind::parsed || state.empty() ||
      scene_path.empty() || out_dir.empty()) {
    std::cerr << "usage: spreadsense analyze STATE.data --scene SCENE.json --out DIR\n";
    return kExitInvalid;
  }
  try {
    auto scene = parse_scene(parse_json_text(read_text_file(scene_path, "scene"), scene_path));
    const auto* sp = dynamic_cast<const SpreadingScene*>(scene.get());
    if (!sp)
      throw InputError("scene.kind",
                       "analyze needs a \"spreading\" scene (its geometry defines the bed)");
    const LammpsSphereData d = read_lammps_data(state);
    std::vector<double> r(d.size());
    for (size_t i = 0; i < d.size(); ++i) r[i] = 0.5 * d.diameter[i];
    json result = {{"status", "ok"},
                   {"reason", ""},
                   {"metrics", sp->analyze_state(d.x, d.y, d.z, r)},
                   {"series", json::object()},
                   {"state", state}};
    make_directories(out_dir);
    write_file_atomic(worker::attempt_file(out_dir, worker::kResultFile), result.dump(2) + "\n");
    json summary = result["metrics"];
    summary.erase("H_map_um"), summary.erase("phi_map");
    std::cout << summary.dump(2) << "\n";
    return kExitOk;
  } catch (...) {
    return report_command_exception("analyze");
  }
}

}  // namespace ss
