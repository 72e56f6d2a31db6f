#pragma once
// Engine subcommands of the `spreadsense` binary.
#include <string>
#include <vector>

namespace ss {

// Exit codes shared by every subcommand.
// A cancelled run (SIGTERM) exits with kExitCancelled.
enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,
  kExitInvalid = 2,
  kExitUnstable = 3,
  kExitCancelled = 4
};

int cmd_scene(const std::vector<std::string>& args);
int cmd_sim(const std::vector<std::string>& args);
// `worker --job FILE --out DIR`: one resolved scene, progress as JSON lines on stdout,
// DIR/result.json written atomically, SIGTERM stops at the next step boundary.
int cmd_worker(const std::vector<std::string>& args);
// `analyze STATE --scene SCENE.json --out DIR`: bed metrics of a LAMMPS data file (from this
// engine or any other DEM code) for a spreading scene's geometry; DIR/result.json.
int cmd_analyze(const std::vector<std::string>& args);

}  // namespace ss
