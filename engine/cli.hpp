#pragma once
// The engine's subcommands of the `spreadsense` binary (scene, sim, worker, analyze) and the
// pieces they share. Their exit statuses: engine/worker/exit_code.hpp.
#include <atomic>
#include <nlohmann/json_fwd.hpp>
#include <string>
#include <vector>

#include "engine/worker/exit_code.hpp"


namespace ss {

class CommandLine;

struct CheckpointOptions;
class Scene;

int cmd_scene(const std::vector<std::string>& args);
int cmd_sim(const std::vector<std::string>& args);
// `worker --job FILE --out DIR`: one resolved scene for the orchestrator, speaking the worker
// protocol (engine/worker/protocol.hpp); in engine/worker/worker_command.cpp.
int cmd_worker(const std::vector<std::string>& args);
// `analyze STATE --scene SCENE.json --out DIR`: bed metrics of a LAMMPS data file (from this
// engine or any other DEM code) for a spreading scene's geometry; DIR/result.json.
int cmd_analyze(const std::vector<std::string>& args);

// --- shared by the subcommands
// `--threads N` on the subcommand's command line (engine/util/command_line.hpp): an integer in
// [1, 256], else the refusal "--threads must be an integer in [1, 256], got "V"".
void add_threads_flag(CommandLine& app, int& threads);
// `--checkpoint DIR`, `--checkpoint-every-steps N`, `--checkpoint-every-s S` (wall clock);
// with a directory and no interval, see finish_checkpoint_options.
void add_checkpoint_flags(CommandLine& app, CheckpointOptions& options);
// With a directory and no interval: every kDefaultCheckpointEveryS seconds, unless the scene's
// estimate says the run takes at most kShortRunS (then only when it is stopped: SIGTERM).
inline constexpr double kDefaultCheckpointEveryS = 300;
inline constexpr double kShortRunS = 600;
// The defaults and the scene's identity, once the command line and the scene are read.
void finish_checkpoint_options(CheckpointOptions& options, const nlohmann::json& scene_json,
                               const Scene& scene);
// From now on SIGTERM and SIGINT set the returned flag, which a run polls at step boundaries.
const std::atomic<bool>* install_cancel_handler();

}  // namespace ss
