#pragma once
// Integers from command-line text, one way for every flag: base 10, the whole text, in bounds.
#include <cerrno>
#include <cstdlib>
#include <optional>
#include <string>

namespace ss {

// A base-10 integer in [lo, hi] (leading blanks and a sign allowed, nothing after it), or
// nullopt.
inline std::optional<long long> parse_int(const std::string& s, long long lo, long long hi) {
  char* end = nullptr;
  errno = 0;
  const long long v = std::strtoll(s.c_str(), &end, 10);
  if (s.empty() || !end || *end || errno != 0 || v < lo || v > hi) return std::nullopt;
  return v;
}

}  // namespace ss
