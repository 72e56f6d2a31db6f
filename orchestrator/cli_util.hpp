#pragma once
// Pieces the orchestrating subcommands share (campaign, calibrate, serve).
#include <optional>
#include <string>

namespace ss::cli {

// The running binary, which local workers re-execute as `spreadsense worker`.
std::string self_binary();

bool file_exists(const std::string& path);

// One orchestrator per database at a time: resume requeues the runs a dead one left running,
// which must not be those of a live one. flock dies with the process, so a kill frees it.
// Taken by `campaign run`, `calibrate` and `serve`; when another holds it, std::runtime_error
// "another spreadsense orchestrator (HOLDERS) is using DB (lock DB.lock)ADVICE", where HOLDERS
// names the commands the caller expects there (e.g. "serve or campaign run").
class DatabaseLock {
 public:
  DatabaseLock(const std::string& db_path, const std::string& holders,
               const std::string& advice = "");
  ~DatabaseLock();
  DatabaseLock(const DatabaseLock&) = delete;
  DatabaseLock& operator=(const DatabaseLock&) = delete;

 private:
  int fd_ = -1;
};

}  // namespace ss::cli
