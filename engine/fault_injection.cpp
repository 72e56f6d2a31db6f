// SPREADSENSE_FAULT parsing and the per-attempt draw of which fault a worker injects.
#include "engine/fault_injection.hpp"

#include <cerrno>
#include <cstdint>
#include <cstdlib>
#include <utility>
#include <vector>

#include "engine/input_error.hpp"

namespace ss {

namespace {

// FNV-1a: a stable draw in [0, 1) from the attempt's folder and the mode.
double draw(const std::string& key) {
  std::uint64_t h = 1469598103934665603ULL;
  for (unsigned char c : key) {
    h ^= c;
    h *= 1099511628211ULL;
  }
  h ^= h >> 33;
  h *= 0xff51afd7ed558ccdULL;
  h ^= h >> 33;
  return static_cast<double>(h >> 11) / 9007199254740992.0;  // 2^53
}

}  // namespace

const char* worker_fault_name(WorkerFault f) {
  switch (f) {
    case WorkerFault::hang:
      return "hang";
    case WorkerFault::corrupt_result:
      return "corrupt_result";
    case WorkerFault::partial_result:
      return "partial_result";
    case WorkerFault::none:
      break;
  }
  return "none";
}

WorkerFault worker_fault_from_env(const char* env_value, const std::string& out_dir) {
  if (!env_value || !*env_value) return WorkerFault::none;
  const std::string field = "SPREADSENSE_FAULT", text = env_value;
  // Every item is checked before any is drawn, so a typo fails even when an earlier item fires.
  std::vector<std::pair<WorkerFault, double>> items;
  std::size_t start = 0;
  for (;;) {
    const std::size_t comma = text.find(',', start);
    const std::string item =
        text.substr(start, comma == std::string::npos ? std::string::npos : comma - start);
    const auto colon = item.find(':');
    if (colon == std::string::npos)
      throw InputError(field,
                       "each item must be MODE:P (hang, corrupt_result or partial_result, "
                       "P in [0, 1]), got \"" +
                           item + "\"");
    const std::string mode = item.substr(0, colon), p_text = item.substr(colon + 1);
    WorkerFault f = WorkerFault::none;
    for (WorkerFault k :
         {WorkerFault::hang, WorkerFault::corrupt_result, WorkerFault::partial_result})
      if (mode == worker_fault_name(k)) f = k;
    if (f == WorkerFault::none)
      throw InputError(
          field, "unknown mode \"" + mode + "\"; known: hang, corrupt_result, partial_result");
    char* end = nullptr;
    errno = 0;
    const double p = std::strtod(p_text.c_str(), &end);
    if (p_text.empty() || *end || errno != 0 || !(p >= 0 && p <= 1))
      throw InputError(
          field, "probability of " + mode + " must be a number in [0, 1], got \"" + p_text + "\"");
    items.emplace_back(f, p);
    if (comma == std::string::npos) break;
    start = comma + 1;
  }
  for (const auto& [f, p] : items)
    if (draw(out_dir + "|" + worker_fault_name(f)) < p) return f;
  return WorkerFault::none;
}

}  // namespace ss
