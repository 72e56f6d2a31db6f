#pragma once
// SHA-256 (FIPS 180-4), written out here so a run's identity does not depend on which crypto
// library a machine has. Used for content hashes, not for security.
#include <string>
#include <string_view>

namespace ss {

// Lowercase hex digest of the bytes of `data`.
std::string sha256_hex(std::string_view data);

}  // namespace ss
