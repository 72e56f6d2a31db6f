// `spreadsense`: one binary, one subcommand per job.
#include <iostream>
#include <string>
#include <vector>

#include "api/cli_serve.hpp"
#include "engine/cli.hpp"
#include "orchestrator/calibration/cli_calibrate.hpp"
#include "orchestrator/campaign/cli_campaign.hpp"

namespace {
void usage() {
  std::cerr << "usage: spreadsense <command> [options]\n"
               "  scene --preset NAME              print a complete scene\n"
               "  sim SCENE.json --out DIR [--threads N]\n"
               "                                   run one scene, write DIR/result.json\n"
               "  worker --job FILE --out DIR [--threads N]\n"
               "                                   run one resolved scene for the orchestrator:\n"
               "                                   JSON-lines progress, SIGTERM cancels\n"
               "  analyze STATE.data --scene SCENE.json --out DIR\n"
               "                                   bed metrics of a LAMMPS data file for a spreading scene\n"
               "  campaign run|status|report|cancel --db PATH ...\n"
               "                                   sensitivity campaigns (campaign --help)\n"
               "  calibrate FILE --db PATH [--workers N] [--json]\n"
               "                                   fit free parameters to targets (calibrate --help)\n"
               "  serve [--db PATH] [--port 8080] [--bind 127.0.0.1] [--workers N] [--token T]\n"
               "                                   REST API, dashboard and scheduler (serve --help)\n"
               "exit codes: 0 ok, 1 failure, 2 invalid input, 3 unstable, 4 cancelled\n";
}
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    usage();
    return ss::kExitInvalid;
  }
  const std::string cmd = argv[1];
  std::vector<std::string> args(argv + 2, argv + argc);
  if (cmd == "scene") return ss::cmd_scene(args);
  if (cmd == "sim") return ss::cmd_sim(args);
  if (cmd == "worker") return ss::cmd_worker(args);
  if (cmd == "analyze") return ss::cmd_analyze(args);
  if (cmd == "campaign") return ss::cmd_campaign(args);
  if (cmd == "calibrate") return ss::cmd_calibrate(args);
  if (cmd == "serve") return ss::cmd_serve(args);
  if (cmd == "--help" || cmd == "-h" || cmd == "help") {
    usage();
    return ss::kExitOk;
  }
  std::cerr << "spreadsense: unknown command \"" << cmd << "\"\n";
  usage();
  return ss::kExitInvalid;
}
