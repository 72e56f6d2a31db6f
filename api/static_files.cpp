// Serving the dashboard's files (api/static_files.hpp): the path checks, then the file with
// an ETag so that a revisit costs a 304 instead of the Plotly bundle.
#include "api/static_files.hpp"

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <system_error>

#include "api/request_checks.hpp"

namespace ss::api {

namespace fs = std::filesystem;

namespace {

std::string lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(),
                 [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
  return s;
}

StaticLookup refuse(StaticRefusal why, std::string reason) {
  StaticLookup out;
  out.refusal = why;
  out.reason = std::move(reason);
  return out;
}

// True if `inner` is `root` or lies below it (both canonical).
bool is_within(const fs::path& root, const fs::path& inner) {
  auto r = root.begin(), i = inner.begin();
  for (; r != root.end(); ++r, ++i) {
    if (i == inner.end() || *r != *i) return false;
  }
  return true;
}

}  // namespace

std::string content_type_for(const std::string& file_name) {
  const std::string ext = lower(fs::path(file_name).extension().string());
  if (ext == ".html") return "text/html; charset=utf-8";
  if (ext == ".js" || ext == ".mjs") return "text/javascript; charset=utf-8";
  if (ext == ".css") return "text/css; charset=utf-8";
  if (ext == ".json") return "application/json";
  if (ext == ".svg") return "image/svg+xml";
  if (ext == ".png") return "image/png";
  if (ext == ".ico") return "image/x-icon";
  if (ext == ".txt" || ext == ".md") return "text/plain; charset=utf-8";
  return "application/octet-stream";
}

StaticLookup resolve_static(const std::string& root, const std::string& raw_target,
                            const std::string& path) {
  // The raw target first: an encoded dot, slash or backslash has no business in a file name
  // here, and decoding them is how `..` usually slips past a check on the decoded path.
  const std::string raw = lower(raw_target.substr(0, raw_target.find('?')));
  for (const char* bad : {"%2e", "%2f", "%5c", "%00", "%25"}) {
    if (raw.find(bad) != std::string::npos)
      return refuse(StaticRefusal::bad_path, std::string("encoded '") + bad + "' in the path");
  }
  if (path.empty() || path[0] != '/')
    return refuse(StaticRefusal::bad_path, "not an absolute path");
  if (path.size() > 1 && path[1] == '/')
    return refuse(StaticRefusal::bad_path, "empty path segment");
  for (unsigned char c : path) {
    if (c < 0x20 || c == 0x7f || c == '\\')
      return refuse(StaticRefusal::bad_path, "control byte or backslash in the path");
  }
  std::string rel = path.substr(1);
  if (rel.empty() || rel.back() == '/') rel += "index.html";
  fs::path rel_path(rel);
  if (rel_path.is_absolute()) return refuse(StaticRefusal::bad_path, "absolute path");
  for (const auto& part : rel_path) {
    const std::string s = part.string();
    if (s == ".." || s == ".") return refuse(StaticRefusal::bad_path, "'.' or '..' in the path");
    // Hidden files (.git, .env) are never part of the dashboard.
    if (!s.empty() && s[0] == '.') return refuse(StaticRefusal::bad_path, "hidden file");
  }
  std::error_code ec;
  const fs::path root_c = fs::canonical(root, ec);
  if (ec) return refuse(StaticRefusal::not_found, "the static folder " + root + " is missing");
  const fs::path file_c = fs::canonical(root_c / rel_path, ec);
  if (ec) return refuse(StaticRefusal::not_found, "no such file");
  if (!is_within(root_c, file_c))
    return refuse(StaticRefusal::bad_path, "outside the static folder");
  if (!fs::is_regular_file(file_c, ec)) return refuse(StaticRefusal::not_found, "not a file");
  StaticLookup out;
  out.file.path = file_c.string();
  out.file.content_type = content_type_for(file_c.filename().string());
  return out;
}

Response serve_static(const std::string& root, const Request& req) {
  // A query string means nothing to a file: browsers add them, so it is ignored here.
  const auto found = resolve_static(root, req.raw_target, req.path);
  if (found.refusal == StaticRefusal::bad_path)
    fail(400, "bad_path", "refused path " + quote_for_message(req.path) + ": " + found.reason);
  if (found.refusal == StaticRefusal::not_found)
    fail(404, "not_found", "no file at " + quote_for_message(req.path));
  // Revalidation by size and modification time: the Plotly bundle is not sent on every visit.
  std::error_code ec;
  const auto size = fs::file_size(found.file.path, ec);
  const auto mtime = fs::last_write_time(found.file.path, ec).time_since_epoch().count();
  const std::string etag = "\"" + std::to_string(size) + "-" + std::to_string(mtime) + "\"";
  if (req.header("if-none-match") == etag) {
    Response r;
    r.status = 304;
    r.content_type.clear();
    r.headers.emplace_back("ETag", etag);
    return r;
  }
  std::ifstream f(found.file.path, std::ios::binary);
  if (!f) fail(404, "not_found", "no file at " + quote_for_message(req.path));
  std::ostringstream buf;
  buf << f.rdbuf();
  Response r;
  r.content_type = found.file.content_type;
  r.body = buf.str();
  r.headers.emplace_back("ETag", etag);
  return r;
}

}  // namespace ss::api
