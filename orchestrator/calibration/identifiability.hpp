#pragma once
// What the targets say about the parameters near the optimum, from the weighted Jacobian J of
// the residuals (d r_k / d u_i, r_k = (y_k - target_k) / sigma_k, u in normalised units):
// Gauss-Newton covariance and correlation, and an identifiability verdict per parameter from
// the SVD of J.
#include <Eigen/Dense>
#include <vector>

namespace ss::calibration {

// A parameter is not identifiable when more than this share (squared length) of its unit
// vector lies in directions the targets do not determine.
inline constexpr double kNullShareLimit = 0.1;

struct LocalAnalysis {
  Eigen::VectorXd singular_values;  // of J, descending, padded with zeros to d
  Eigen::MatrixXd directions;       // d x d: the right singular vectors, as columns
  // Singular values below this are undetermined directions: max(threshold * s_max,
  // noise_floor), and 0 only if every singular value is 0.
  double cutoff = 0;
  Eigen::VectorXd null_share;  // per parameter, in [0, 1]
  std::vector<bool> identifiable;
  double chi2 = 0;             // sum of squared residuals
  int dof = 0;                 // targets - parameters
  double variance_factor = 1;  // chi2 / dof when dof > 0, else 1
  // Physical units; over the determined directions only. std is NaN (and the correlation row
  // NaN) for a parameter that is not identifiable.
  Eigen::MatrixXd covariance;
  Eigen::VectorXd std;
  Eigen::MatrixXd correlation;
};

// j: m x d weighted Jacobian in normalised units; r: m weighted residuals at the optimum;
// span: d physical widths (hi - lo) to convert back; threshold: relative singular value cut;
// noise_floor: the singular value that finite-difference noise alone would give.
LocalAnalysis analyse_local(const Eigen::MatrixXd& j, const Eigen::VectorXd& r,
                            const Eigen::VectorXd& span, double threshold, double noise_floor = 0);

}  // namespace ss::calibration
