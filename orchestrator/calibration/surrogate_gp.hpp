#pragma once
// Surrogate models of one output over the normalised box [0, 1]^d, fitted to evaluated points:
// a Gaussian process (kriging) with an ARD Matern 5/2 or squared-exponential kernel whose
// hyperparameters maximise the log marginal likelihood, and a quadratic response surface.
#include <Eigen/Dense>
#include <cstdint>
#include <memory>
#include <string>

namespace ss::calibration {

struct Prediction {
  double mean = 0;
  double var = 0;  // of the mean (the latent function), not of a new noisy observation
};

class Surrogate {
 public:
  virtual ~Surrogate() = default;
  virtual Prediction predict(const Eigen::VectorXd& x) const = 0;
};

enum class Kernel { matern52, squared_exponential };

class GaussianProcess : public Surrogate {
 public:
  struct Hyper {
    Eigen::VectorXd length;  // per input, in normalised units
    double signal_var = 1;   // of the standardised output
    double noise_var = 1e-6;
  };

  // x: n x d points, y: n values (n >= 2). Maximises the log marginal likelihood over the log
  // hyperparameters with NLopt (BOBYQA, a few seeded starts; `warm` adds one).
  GaussianProcess(Eigen::MatrixXd x, const Eigen::VectorXd& y, Kernel kernel,
                  std::uint64_t seed = 0, const Hyper* warm = nullptr);

  Prediction predict(const Eigen::VectorXd& x) const override;
  const Hyper& hyper() const { return hyper_; }
  double log_marginal_likelihood() const { return lml_; }

 private:
  double kernel(const Eigen::VectorXd& a, const Eigen::VectorXd& b, const Hyper& h) const;
  // Log marginal likelihood of the standardised data; -inf where K is not positive definite.
  double lml(const Hyper& h, Eigen::LLT<Eigen::MatrixXd>* factor, Eigen::VectorXd* alpha) const;

  Eigen::MatrixXd x_;
  Eigen::VectorXd z_;  // standardised outputs
  double y_mean_ = 0, y_scale_ = 1;
  Kernel kernel_;
  Hyper hyper_;
  Eigen::LLT<Eigen::MatrixXd> llt_;
  Eigen::VectorXd alpha_;
  double lml_ = 0;
};

// Full quadratic in the inputs (1, x_i, x_i x_j), least squares; needs (d + 1)(d + 2) / 2
// points. The variance is the regression's (residual variance times the leverage).
class QuadraticSurface : public Surrogate {
 public:
  QuadraticSurface(const Eigen::MatrixXd& x, const Eigen::VectorXd& y);
  Prediction predict(const Eigen::VectorXd& x) const override;
  static std::size_t terms(std::size_t dim) { return (dim + 1) * (dim + 2) / 2; }

 private:
  Eigen::VectorXd features(const Eigen::VectorXd& x) const;
  Eigen::VectorXd coef_;
  Eigen::MatrixXd inv_normal_;  // (Phi^T Phi)^-1
  double residual_var_ = 0;
};

}  // namespace ss::calibration
