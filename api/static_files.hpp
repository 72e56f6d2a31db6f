#pragma once
// Files of the dashboard, served only from one folder: a request path is refused if it holds
// `..`, percent-encoded dots or separators, backslashes, NUL or control bytes, or if the file it
// resolves to (symbolic links followed) lies outside the folder.
#include <optional>
#include <string>

#include "api/http_message.hpp"

namespace ss::api {

struct StaticFile {
  std::string path;          // resolved, inside the root
  std::string content_type;  // from the extension
};

enum class StaticRefusal { none, bad_path, not_found };

struct StaticLookup {
  StaticRefusal refusal = StaticRefusal::none;
  std::string reason;  // for bad_path and not_found
  StaticFile file;
};

// `raw_target` is the request target as sent (checked for encoded tricks before decoding);
// `path` is its decoded path. "/" serves index.html.
StaticLookup resolve_static(const std::string& root, const std::string& raw_target,
                            const std::string& path);

std::string content_type_for(const std::string& file_name);

// GET/HEAD of a file below `root`: 200 with an ETag, 304 when If-None-Match holds it; throws
// HttpError 400 bad_path or 404 not_found.
Response serve_static(const std::string& root, const Request& req);

}  // namespace ss::api
