#pragma once
// The clocks: monotonic seconds for elapsed wall time, deadlines and throttles (never jumps
// when the system's time is set), and Unix time for timestamps that outlive the process.
// Header-only, so db/ (which does not link the engine) can use it too.
#include <chrono>
#include <cstdint>

namespace ss {

// Seconds on std::chrono::steady_clock; only differences mean anything.
inline double monotonic_seconds() {
  using namespace std::chrono;
  return duration<double>(steady_clock::now().time_since_epoch()).count();
}

// Seconds since the Unix epoch (std::chrono::system_clock).
inline double unix_seconds() {
  using namespace std::chrono;
  return duration<double>(system_clock::now().time_since_epoch()).count();
}

// Microseconds since the Unix epoch.
inline std::int64_t unix_microseconds() {
  using namespace std::chrono;
  return duration_cast<microseconds>(system_clock::now().time_since_epoch()).count();
}

}  // namespace ss
