#pragma once
// Reading and writing the files every module shares: JSON input files (errors name the file),
// results and job files written atomically (readers never see a partial file), directories
// created like `mkdir -p`.
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

namespace ss {

// The whole file; InputError(field, "cannot open ...") when it cannot be read.
std::string read_text_file(const std::string& path, const std::string& field);
// The whole file, or nullopt when it cannot be read.
std::optional<std::string> read_file_if_readable(const std::string& path);
// Parses JSON text; InputError naming `source` on anything the parser refuses, including a
// number too large for a double (nlohmann reports that as out_of_range, not parse_error).
nlohmann::json parse_json_text(const std::string& text, const std::string& source);
// The file's JSON object, or nullopt when it is missing, unreadable, not JSON or not an object.
std::optional<nlohmann::json> read_json_object_file(const std::string& path);

// Writes a temporary file beside `path`, fsyncs it and renames it over `path`, so a reader (or
// a restart after a crash) sees the old file or the whole new one. std::runtime_error naming
// the file on failure.
void write_file_atomic(const std::string& path, const std::string& text);
// `mkdir -p` (std::filesystem::create_directories): std::runtime_error
// `cannot create directory "PATH": REASON` on failure; an empty path is left alone.
void make_directories(const std::string& path);

// The end of a text for a message: trailing newlines dropped, then at most the last
// `max_bytes` bytes, after "..." when cut.
std::string text_tail(std::string text, std::size_t max_bytes);

}  // namespace ss
