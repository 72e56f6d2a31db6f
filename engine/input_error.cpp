// Strict JSON input reading: range checks and messages that name the field's JSON path.
#include "engine/input_error.hpp"

#include <cstdio>

namespace ss {

std::string format_number(double v) {
  if (std::isinf(v)) return v > 0 ? "inf" : "-inf";
  char buf[64];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

namespace {
std::string range_text(double lo, bool lo_open, double hi, bool hi_open) {
  return std::string(lo_open ? "(" : "[") + format_number(lo) + ", " + format_number(hi) +
         (hi_open ? ")" : "]");
}
}  // namespace

ObjectReader::ObjectReader(const json& j, std::string path) : j_(j), path_(std::move(path)) {
  if (!j_.is_object()) throw InputError(path_, "must be a JSON object");
}

bool ObjectReader::has(const std::string& key) const { return j_.contains(key); }

std::string ObjectReader::path_of(const std::string& key) const {
  return path_.empty() ? key : path_ + "." + key;
}

const json& ObjectReader::raw(const std::string& key) {
  if (!j_.contains(key)) throw InputError(path_of(key), "is required");
  used_.insert(key);
  return j_.at(key);
}

double check_number(const json& v, const std::string& path, double lo, double hi) {
  if (!v.is_number()) throw InputError(path, "must be a number");
  double x = v.get<double>();
  if (!std::isfinite(x) || x < lo || x > hi)
    throw InputError(path, "must be in " + range_text(lo, false, hi, false) + ", got " +
                               format_number(x));
  return x;
}

double ObjectReader::number(const std::string& key, double lo, double hi) {
  return check_number(raw(key), path_of(key), lo, hi);
}

double ObjectReader::number_or(const std::string& key, double fallback, double lo, double hi) {
  if (!has(key)) return fallback;
  return number(key, lo, hi);
}

double ObjectReader::number_excl(const std::string& key, double lo, bool lo_open, double hi,
                                 bool hi_open, const double* fallback) {
  if (!has(key) && fallback) return *fallback;
  const json& v = raw(key);
  if (!v.is_number()) throw InputError(path_of(key), "must be a number");
  double x = v.get<double>();
  bool ok = std::isfinite(x) && (lo_open ? x > lo : x >= lo) && (hi_open ? x < hi : x <= hi);
  if (!ok)
    throw InputError(path_of(key), "must be in " + range_text(lo, lo_open, hi, hi_open) +
                                       ", got " + format_number(x));
  return x;
}

long long ObjectReader::integer(const std::string& key, long long lo, long long hi) {
  const json& v = raw(key);
  if (!v.is_number_integer() && !(v.is_number_float() && std::floor(v.get<double>()) == v.get<double>()))
    throw InputError(path_of(key), "must be an integer");
  double x = v.get<double>();
  if (x < static_cast<double>(lo) || x > static_cast<double>(hi))
    throw InputError(path_of(key), "must be an integer in [" + std::to_string(lo) + ", " +
                                       std::to_string(hi) + "], got " + format_number(x));
  return static_cast<long long>(x);
}

long long ObjectReader::integer_or(const std::string& key, long long fallback, long long lo,
                                   long long hi) {
  if (!has(key)) return fallback;
  return integer(key, lo, hi);
}

bool ObjectReader::boolean_or(const std::string& key, bool fallback) {
  if (!has(key)) return fallback;
  const json& v = raw(key);
  if (!v.is_boolean()) throw InputError(path_of(key), "must be true or false");
  return v.get<bool>();
}

std::string ObjectReader::string(const std::string& key, const std::vector<std::string>& allowed) {
  const json& v = raw(key);
  if (!v.is_string()) throw InputError(path_of(key), "must be a string");
  std::string s = v.get<std::string>();
  if (!allowed.empty()) {
    bool found = false;
    std::string list;
    for (const auto& a : allowed) {
      found = found || a == s;
      list += (list.empty() ? "" : ", ") + ("\"" + a + "\"");
    }
    if (!found) throw InputError(path_of(key), "must be one of " + list + ", got \"" + s + "\"");
  }
  return s;
}

std::string ObjectReader::string_or(const std::string& key, const std::string& fallback,
                                    const std::vector<std::string>& allowed) {
  if (!has(key)) return fallback;
  return string(key, allowed);
}

std::vector<double> ObjectReader::numbers(const std::string& key, size_t min_n, size_t max_n,
                                          double lo, double hi) {
  const json& v = raw(key);
  if (!v.is_array() || v.size() < min_n || v.size() > max_n)
    throw InputError(path_of(key), "must be an array of " +
                                       (min_n == max_n ? std::to_string(min_n)
                                                       : std::to_string(min_n) + " to " +
                                                             std::to_string(max_n)) +
                                       " numbers");
  std::vector<double> out;
  for (size_t i = 0; i < v.size(); ++i)
    out.push_back(check_number(v[i], path_of(key) + "[" + std::to_string(i) + "]", lo, hi));
  return out;
}

ObjectReader ObjectReader::object(const std::string& key) {
  return ObjectReader(raw(key), path_of(key));
}

void ObjectReader::finish() const {
  for (auto it = j_.begin(); it != j_.end(); ++it)
    if (!used_.count(it.key())) throw InputError(path_of(it.key()), "unknown key");
}

}  // namespace ss
