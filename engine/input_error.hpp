#pragma once
// Strict reading of JSON input: every error names the field (as a JSON path) and the
// allowed range, and unknown keys are refused instead of silently ignored.
#include <cmath>
#include <limits>
#include <nlohmann/json.hpp>
#include <set>
#include <stdexcept>
#include <string>
#include <vector>

namespace ss {

using json = nlohmann::json;

// Bad user input. `field` is a JSON path such as "contact.po/po.restitution".
class InputError : public std::runtime_error {
 public:
  InputError(std::string field, const std::string& message)
      : std::runtime_error(field.empty() ? message : field + ": " + message),
        field_(std::move(field)) {}
  const std::string& field() const { return field_; }

 private:
  std::string field_;
};

std::string format_number(double v);

// A view of one JSON object that records which keys were read; `finish()` refuses the rest.
class ObjectReader {
 public:
  ObjectReader(const json& j, std::string path);

  bool has(const std::string& key) const;
  const json& raw(const std::string& key);  // marks the key used; must exist
  std::string path_of(const std::string& key) const;

  double number(const std::string& key, double lo, double hi);
  double number_or(const std::string& key, double fallback, double lo, double hi);
  // Open or closed bounds: lo_open=true means value > lo is required.
  double number_excl(const std::string& key, double lo, bool lo_open, double hi, bool hi_open,
                     const double* fallback = nullptr);
  long long integer(const std::string& key, long long lo, long long hi);
  long long integer_or(const std::string& key, long long fallback, long long lo, long long hi);
  bool boolean_or(const std::string& key, bool fallback);
  std::string string(const std::string& key, const std::vector<std::string>& allowed = {});
  std::string string_or(const std::string& key, const std::string& fallback,
                        const std::vector<std::string>& allowed = {});
  std::vector<double> numbers(const std::string& key, size_t min_n, size_t max_n, double lo,
                              double hi);
  ObjectReader object(const std::string& key);
  void finish() const;  // throws on keys that were never read

  const json& value() const { return j_; }
  const std::string& path() const { return path_; }

 private:
  const json& j_;
  std::string path_;
  std::set<std::string> used_;
};

double check_number(const json& v, const std::string& path, double lo, double hi);

}  // namespace ss
