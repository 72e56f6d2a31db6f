#pragma once
// Test-only faults for the reliability suite (tests/reliability/run.sh). A worker started with
// SPREADSENSE_FAULT=MODE:P[,MODE:P...] in its environment misbehaves on a fraction P of its
// attempts: `hang` (ignores SIGTERM and never finishes: the timeout and SIGKILL path),
// `corrupt_result` (writes bytes that are not JSON as result.json and exits 0) or
// `partial_result` (writes the first half of its result.json and exits 0). Which attempts is
// decided by a hash of the attempt's output folder, so a retry (a new folder) draws again.
// Without the variable nothing changes.
#include <string>

namespace ss {

enum class WorkerFault { none, hang, corrupt_result, partial_result };

// The fault this attempt injects; throws InputError (field SPREADSENSE_FAULT) on a malformed
// value, so a typo in a test never passes silently as "no faults".
WorkerFault worker_fault_from_env(const char* env_value, const std::string& out_dir);
const char* worker_fault_name(WorkerFault f);

}  // namespace ss
