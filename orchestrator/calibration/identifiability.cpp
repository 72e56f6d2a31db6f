// Gauss-Newton covariance and identifiability from the SVD of the weighted Jacobian.
#include "orchestrator/calibration/identifiability.hpp"

#include <cmath>
#include <limits>

namespace ss::calibration {

LocalAnalysis analyse_local(const Eigen::MatrixXd& j, const Eigen::VectorXd& r,
                            const Eigen::VectorXd& span, double threshold, double noise_floor) {
  const Eigen::Index m = j.rows(), d = j.cols();
  LocalAnalysis a;
  // Full V: with fewer targets than parameters, the missing directions have singular value 0.
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(j, Eigen::ComputeFullV);
  a.singular_values = Eigen::VectorXd::Zero(d);
  a.singular_values.head(svd.singularValues().size()) = svd.singularValues();
  a.directions = svd.matrixV();
  const double s_max = d > 0 ? a.singular_values.maxCoeff() : 0.0;
  a.cutoff = std::max(threshold * s_max, noise_floor);

  a.null_share = Eigen::VectorXd::Zero(d);
  Eigen::MatrixXd cov_u = Eigen::MatrixXd::Zero(d, d);
  for (Eigen::Index k = 0; k < d; ++k) {
    const double s = a.singular_values[k];
    const Eigen::VectorXd v = a.directions.col(k);
    // s_max == 0: nothing responds, every direction is undetermined.
    if (s_max > 0 && s > a.cutoff) {
      cov_u += v * v.transpose() / (s * s);
    } else {
      a.null_share += v.array().square().matrix();
    }
  }
  a.chi2 = r.squaredNorm();
  a.dof = static_cast<int>(m - d);
  a.variance_factor = a.dof > 0 ? a.chi2 / a.dof : 1.0;
  cov_u *= a.variance_factor;

  a.identifiable.resize(static_cast<std::size_t>(d));
  const Eigen::MatrixXd scale = span.asDiagonal();
  a.covariance = scale * cov_u * scale;
  a.std.resize(d);
  a.correlation.resize(d, d);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  for (Eigen::Index i = 0; i < d; ++i) {
    a.identifiable[static_cast<std::size_t>(i)] = a.null_share[i] <= kNullShareLimit;
    a.std[i] = a.identifiable[static_cast<std::size_t>(i)] ? std::sqrt(a.covariance(i, i)) : nan;
  }
  for (Eigen::Index i = 0; i < d; ++i) {
    for (Eigen::Index k = 0; k < d; ++k) {
      const double si = a.std[i], sk = a.std[k];
      a.correlation(i, k) = std::isfinite(si) && std::isfinite(sk) && si > 0 && sk > 0
                                ? a.covariance(i, k) / (si * sk)
                                : (i == k && std::isfinite(si) ? 1.0 : nan);
    }
  }
  return a;
}

}  // namespace ss::calibration
