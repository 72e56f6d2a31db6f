#pragma once
// A small, fast, non-cryptographic checksum: 64-bit FNV-1a. It guards checkpoint files
// against truncation and flipped bytes and names a binary or a scene text compactly; it is
// not a defence against anyone forging a file.
#include <cstdint>
#include <cstdio>
#include <string>
#include <string_view>

namespace ss {

inline constexpr std::uint64_t kFnv1a64Offset = 0xcbf29ce484222325ULL;

// FNV-1a over `data`, continuing from `state` (chain calls to hash pieces as one text).
inline std::uint64_t fnv1a64(std::string_view data, std::uint64_t state = kFnv1a64Offset) {
  for (const char c : data) {
    state ^= static_cast<unsigned char>(c);
    state *= 0x100000001b3ULL;
  }
  return state;
}

// 16 lowercase hex digits.
inline std::string hex64(std::uint64_t v) {
  char buf[17];
  std::snprintf(buf, sizeof buf, "%016llx", static_cast<unsigned long long>(v));
  return buf;
}

}  // namespace ss
