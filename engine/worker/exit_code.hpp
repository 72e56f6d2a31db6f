#pragma once
// Exit statuses of the `spreadsense` binary. Every subcommand uses them; for `worker` they are
// part of the protocol with the orchestrator (engine/worker/protocol.hpp), which reads them
// back by these names.
namespace ss {

enum ExitCode : int {
  kExitOk = 0,
  kExitFailure = 1,
  kExitInvalid = 2,    // bad input: retrying cannot help
  kExitUnstable = 3,   // the run stopped as unstable; its result.json says why
  kExitCancelled = 4,  // stopped by SIGTERM (or, for an orchestrator, a stop that can resume)
};

}  // namespace ss
