#pragma once
// The check a run hash passes before it names a directory or reaches an argument vector.
// Header-only, so db/ (which does not link the engine) can use it too.
#include <cstddef>
#include <string_view>

namespace ss {

// 1 to max_length characters, each of 0-9 a-f.
inline bool is_lowercase_hex(std::string_view s, std::size_t max_length = 128) {
  if (s.empty() || s.size() > max_length) return false;
  for (char c : s)
    if (!((c >= '0' && c <= '9') || (c >= 'a' && c <= 'f'))) return false;
  return true;
}

}  // namespace ss
