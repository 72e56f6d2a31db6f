// Standardised and rank regression coefficients of a Latin hypercube design.
#include "orchestrator/sensitivity/analyze_regression.hpp"

#include <Eigen/Dense>
#include <algorithm>
#include <cmath>
#include <numeric>
#include <stdexcept>

namespace ss::sa {

namespace {

// Ranks 1..n, ties given their mean rank.
std::vector<double> ranks(const std::vector<double>& v) {
  std::vector<std::size_t> idx(v.size());
  std::iota(idx.begin(), idx.end(), 0);
  std::sort(idx.begin(), idx.end(), [&](std::size_t a, std::size_t b) { return v[a] < v[b]; });
  std::vector<double> r(v.size());
  for (std::size_t i = 0; i < idx.size();) {
    std::size_t j = i;
    while (j + 1 < idx.size() && v[idx[j + 1]] == v[idx[i]]) ++j;
    const double mean_rank = 0.5 * static_cast<double>(i + j) + 1.0;
    for (std::size_t k = i; k <= j; ++k) r[idx[k]] = mean_rank;
    i = j + 1;
  }
  return r;
}

double pearson(const std::vector<double>& a, const std::vector<double>& b) {
  const double n = static_cast<double>(a.size());
  const double ma = std::accumulate(a.begin(), a.end(), 0.0) / n;
  const double mb = std::accumulate(b.begin(), b.end(), 0.0) / n;
  double sab = 0, saa = 0, sbb = 0;
  for (std::size_t k = 0; k < a.size(); ++k) {
    sab += (a[k] - ma) * (b[k] - mb);
    saa += (a[k] - ma) * (a[k] - ma);
    sbb += (b[k] - mb) * (b[k] - mb);
  }
  return saa > 0 && sbb > 0 ? sab / std::sqrt(saa * sbb) : 0.0;
}

}  // namespace

RegressionResult analyze_regression(const doe::Problem& problem, const doe::Points& points,
                                    const std::vector<double>& y) {
  const std::size_t d = problem.dim(), n = points.size();
  if (y.size() != n)
    throw std::invalid_argument("regression: need one output per point, got " +
                                std::to_string(y.size()) + " for " + std::to_string(n));
  if (n < d + 2)
    throw std::invalid_argument("regression: needs at least factors + 2 = " +
                                std::to_string(d + 2) + " points, got " + std::to_string(n));
  // Standardise every column, then solve the least-squares problem by QR (stable where
  // factors are nearly collinear; exactly collinear columns get a zero coefficient).
  Eigen::MatrixXd X(n, d);
  Eigen::VectorXd Y(n);
  for (std::size_t k = 0; k < n; ++k) {
    if (points[k].size() != d)
      throw std::invalid_argument("regression: point " + std::to_string(k) + " has " +
                                  std::to_string(points[k].size()) + " coordinates, not " +
                                  std::to_string(d));
    for (std::size_t i = 0; i < d; ++i) X(static_cast<Eigen::Index>(k), static_cast<Eigen::Index>(i)) = points[k][i];
    Y(static_cast<Eigen::Index>(k)) = y[k];
  }
  auto standardise = [&](auto&& col, const std::string& what) {
    const double m = col.mean();
    col.array() -= m;
    const double s = std::sqrt(col.squaredNorm() / static_cast<double>(n - 1));
    if (!(s > 0)) throw std::invalid_argument("regression: " + what + " is constant");
    col /= s;
  };
  for (std::size_t i = 0; i < d; ++i)
    standardise(X.col(static_cast<Eigen::Index>(i)), "factor " + problem.factors[i].name);
  standardise(Y, "the output");
  const Eigen::VectorXd b = X.colPivHouseholderQr().solve(Y);
  const double ss_res = (Y - X * b).squaredNorm(), ss_tot = Y.squaredNorm();
  RegressionResult res;
  res.n = n;
  res.r2 = std::clamp(1.0 - ss_res / ss_tot, 0.0, 1.0);
  const std::vector<double> ry = ranks(y);
  for (std::size_t i = 0; i < d; ++i) {
    res.names.push_back(problem.factors[i].name);
    res.src.push_back(b(static_cast<Eigen::Index>(i)));
    std::vector<double> xi(n);
    for (std::size_t k = 0; k < n; ++k) xi[k] = points[k][i];
    res.spearman.push_back(pearson(ranks(xi), ry));
  }
  return res;
}

nlohmann::json RegressionResult::to_json() const {
  nlohmann::json fs = nlohmann::json::object();
  for (std::size_t i = 0; i < names.size(); ++i)
    fs[names[i]] = {{"SRC", src[i]}, {"spearman", spearman[i]}};
  return {{"R2", r2}, {"n", n}, {"factors", fs}};
}

}  // namespace ss::sa
