#pragma once
// Shared by the JSON fuzz targets: bytes -> JSON -> parser. A parser may refuse its input only
// with ss::InputError (bad input gets a message, never a crash); any other exception escapes
// and libFuzzer reports it as a crash, as it does sanitizer errors.
#include <cstddef>
#include <cstdint>
#include <string>
#include <string_view>

#include "engine/util/file_io.hpp"
#include "engine/input_error.hpp"

namespace ss::fuzz {

// The text goes through ss::parse_json_text, as `spreadsense sim`/`worker` files do, so what
// the JSON library itself throws (a number too large for a double, bad UTF-8) is covered too.
template <class Parse>
int run_json(const std::uint8_t* data, std::size_t size, Parse parse) {
  const std::string text(reinterpret_cast<const char*>(data), size);
  try {
    parse(parse_json_text(text, "fuzz.json"));
  } catch (const InputError& e) {
    // A refusal must say what is wrong.
    if (std::string_view(e.what()).empty()) __builtin_trap();
  }
  return 0;
}

}  // namespace ss::fuzz
