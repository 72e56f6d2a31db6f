#pragma once
// Engine subcommands of the `spreadsense` binary.
#include <nlohmann/json.hpp>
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

// Reads a JSON file; InputError naming the file on failure.
std::string read_text_file(const std::string& path, const std::string& field);
// Parses JSON text; InputError naming `source` on anything the parser refuses, including a
// number too large for a double (nlohmann reports that as out_of_range, not parse_error).
nlohmann::json parse_json_text(const std::string& text, const std::string& source);
// Writes via a temporary file and rename, so readers never see a partial file.
void write_file_atomic(const std::string& path, const std::string& text);
// mkdir -p
void make_dirs(const std::string& path);

}  // namespace ss
