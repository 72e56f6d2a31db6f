#include "tests/orchestrator/closed_form_functions.hpp"

#include <cmath>
#include <numbers>
#include <stdexcept>

namespace ss::sa {

double ishigami(const std::vector<double>& x, double a, double b) {
  if (x.size() != 3) throw std::invalid_argument("ishigami: needs 3 inputs");
  const double s2 = std::sin(x[1]);
  return std::sin(x[0]) * (1.0 + b * std::pow(x[2], 4)) + a * s2 * s2;
}

ExactIndices ishigami_indices(double a, double b) {
  const double pi4 = std::pow(std::numbers::pi, 4);
  const double v1 = 0.5 * (1.0 + b * pi4 / 5.0) * (1.0 + b * pi4 / 5.0);
  const double v2 = a * a / 8.0;
  const double v13 = b * b * pi4 * pi4 * (1.0 / 18.0 - 1.0 / 50.0);
  const double v = v1 + v2 + v13;
  return {{v1 / v, v2 / v, 0.0}, {(v1 + v13) / v, v2 / v, v13 / v}};
}

double sobol_g(const std::vector<double>& x, const std::vector<double>& a) {
  if (x.size() != a.size()) throw std::invalid_argument("sobol_g: x and a differ in size");
  double f = 1.0;
  for (std::size_t i = 0; i < x.size(); ++i)
    f *= (std::abs(4.0 * x[i] - 2.0) + a[i]) / (1.0 + a[i]);
  return f;
}

ExactIndices sobol_g_indices(const std::vector<double>& a) {
  std::vector<double> vi;
  double prod = 1.0;
  for (double ai : a) {
    vi.push_back(1.0 / (3.0 * (1.0 + ai) * (1.0 + ai)));
    prod *= 1.0 + vi.back();
  }
  const double v = prod - 1.0;
  ExactIndices out;
  for (double x : vi) {
    out.S1.push_back(x / v);
    out.ST.push_back(x * (prod / (1.0 + x)) / v);
  }
  return out;
}

double linear(const std::vector<double>& x, const std::vector<double>& c, double c0) {
  if (x.size() != c.size()) throw std::invalid_argument("linear: x and c differ in size");
  double f = c0;
  for (std::size_t i = 0; i < x.size(); ++i) f += c[i] * x[i];
  return f;
}

ExactIndices linear_indices(const std::vector<double>& c, const std::vector<double>& lo,
                            const std::vector<double>& hi) {
  std::vector<double> vi;
  double v = 0.0;
  for (std::size_t i = 0; i < c.size(); ++i) {
    const double r = hi[i] - lo[i];
    vi.push_back(c[i] * c[i] * r * r / 12.0);
    v += vi.back();
  }
  ExactIndices out;
  for (double x : vi) {
    out.S1.push_back(x / v);
    out.ST.push_back(x / v);
  }
  return out;
}

}  // namespace ss::sa
