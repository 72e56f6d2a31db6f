// File reading and atomic writing shared by the engine's commands, the executors and the CLI.
#include "engine/util/file_io.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <system_error>

#include "engine/input_error.hpp"

namespace ss {

std::optional<std::string> read_file_if_readable(const std::string& path) {
  std::ifstream f(path, std::ios::binary);
  if (!f) return std::nullopt;
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

std::string read_text_file(const std::string& path, const std::string& field) {
  std::ifstream f(path, std::ios::binary);
  if (!f) throw InputError(field, "cannot open \"" + path + "\": " + std::strerror(errno));
  std::ostringstream ss;
  ss << f.rdbuf();
  return ss.str();
}

json parse_json_text(const std::string& text, const std::string& source) {
  try {
    return json::parse(text);
  } catch (const json::exception& e) {  // parse_error, and out_of_range for 1e400
    throw InputError(source, std::string("not valid JSON: ") + e.what());
  }
}

std::optional<json> read_json_object_file(const std::string& path) {
  const auto text = read_file_if_readable(path);
  if (!text) return std::nullopt;
  auto j = json::parse(*text, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return std::nullopt;
  return j;
}

namespace {

// write(2) until every byte is out.
bool write_all(int fd, const std::string& text) {
  std::size_t done = 0;
  while (done < text.size()) {
    const ssize_t n = ::write(fd, text.data() + done, text.size() - done);
    if (n < 0 && errno == EINTR) continue;
    if (n <= 0) return false;
    done += static_cast<std::size_t>(n);
  }
  return true;
}

}  // namespace

void write_file_atomic(const std::string& path, const std::string& text) {
  const std::string tmp = path + ".tmp." + std::to_string(::getpid());
  const int fd = ::open(tmp.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0666);
  if (fd < 0) throw std::runtime_error("cannot write \"" + tmp + "\": " + std::strerror(errno));
  // fsync before rename: after a crash the name holds the old file or the whole new one.
  const bool written = write_all(fd, text) && ::fsync(fd) == 0;
  if (::close(fd) != 0 || !written) {
    std::remove(tmp.c_str());
    throw std::runtime_error("write failed for \"" + tmp + "\"");
  }
  if (std::rename(tmp.c_str(), path.c_str()) != 0) {
    const int e = errno;
    std::remove(tmp.c_str());
    throw std::runtime_error("cannot rename to \"" + path + "\": " + std::strerror(e));
  }
}

void make_directories(const std::string& path) {
  if (path.empty()) return;
  std::error_code ec;
  std::filesystem::create_directories(path, ec);
  if (ec) throw std::runtime_error("cannot create directory \"" + path + "\": " + ec.message());
}

std::string text_tail(std::string text, std::size_t max_bytes) {
  while (!text.empty() && (text.back() == '\n' || text.back() == '\r')) text.pop_back();
  if (text.size() > max_bytes) text = "..." + text.substr(text.size() - max_bytes);
  return text;
}

}  // namespace ss
