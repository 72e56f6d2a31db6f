// The Gaussian process and the quadratic response surface (surrogate_gp.hpp).
#include "orchestrator/calibration/surrogate_gp.hpp"

#include <algorithm>
#include <cmath>
#include <limits>
#include <nlopt.hpp>
#include <numbers>
#include <stdexcept>
#include <vector>

#include "orchestrator/designs/problem.hpp"

namespace ss::calibration {

namespace {

// Search box of the log hyperparameters, for inputs in [0, 1] and a standardised output.
constexpr double kLogLengthLo = -4.6, kLogLengthHi = 4.6;  // 0.01 .. 100
constexpr double kLogSignalLo = -6.9, kLogSignalHi = 9.2;  // 1e-3 .. 1e4
constexpr double kLogNoiseLo = -23.0, kLogNoiseHi = 0.0;   // 1e-10 .. 1
// Added to the diagonal whatever the fitted noise, so K stays numerically positive definite.
constexpr double kJitter = 1e-10;

GaussianProcess::Hyper unpack(const std::vector<double>& t, std::size_t d) {
  GaussianProcess::Hyper h;
  h.length.resize(static_cast<Eigen::Index>(d));
  for (std::size_t i = 0; i < d; ++i) h.length[static_cast<Eigen::Index>(i)] = std::exp(t[i]);
  h.signal_var = std::exp(t[d]);
  h.noise_var = std::exp(t[d + 1]);
  return h;
}

std::vector<double> pack(const GaussianProcess::Hyper& h) {
  std::vector<double> t;
  for (Eigen::Index i = 0; i < h.length.size(); ++i)
    t.push_back(std::clamp(std::log(h.length[i]), kLogLengthLo, kLogLengthHi));
  t.push_back(std::clamp(std::log(h.signal_var), kLogSignalLo, kLogSignalHi));
  t.push_back(std::clamp(std::log(h.noise_var), kLogNoiseLo, kLogNoiseHi));
  return t;
}

}  // namespace

GaussianProcess::GaussianProcess(Eigen::MatrixXd x, const Eigen::VectorXd& y, Kernel kernel,
                                 std::uint64_t seed, const Hyper* warm)
    : x_(std::move(x)), kernel_(kernel) {
  if (x_.rows() < 2 || x_.rows() != y.size())
    throw std::invalid_argument("a Gaussian process needs at least two points, one value each");
  const auto n = static_cast<double>(y.size());
  y_mean_ = y.mean();
  const double var = (y.array() - y_mean_).square().sum() / n;
  y_scale_ = var > 0 ? std::sqrt(var) : 1.0;
  z_ = (y.array() - y_mean_) / y_scale_;

  const std::size_t d = static_cast<std::size_t>(x_.cols());
  std::vector<double> lo(d + 2, kLogLengthLo), hi(d + 2, kLogLengthHi);
  lo[d] = kLogSignalLo, hi[d] = kLogSignalHi;
  lo[d + 1] = kLogNoiseLo, hi[d + 1] = kLogNoiseHi;

  std::vector<std::vector<double>> starts;
  Hyper first;
  first.length = Eigen::VectorXd::Constant(static_cast<Eigen::Index>(d), 0.3);
  first.signal_var = 1;
  first.noise_var = 1e-6;
  starts.push_back(pack(first));
  if (warm && warm->length.size() == static_cast<Eigen::Index>(d)) starts.push_back(pack(*warm));
  Rng rng = Rng::for_design(mix64(seed) + 17);
  for (int k = 0; k < 3; ++k) {
    std::vector<double> t(d + 2);
    for (std::size_t i = 0; i < d + 2; ++i) t[i] = lo[i] + (hi[i] - lo[i]) * rng.uniform();
    t[d] = 2 * rng.uniform() - 1;  // near the data's variance
    starts.push_back(t);
  }

  struct Ctx {
    const GaussianProcess* gp;
    std::size_t d;
  } ctx{this, d};
  auto objective = [](const std::vector<double>& t, std::vector<double>&, void* data) {
    const auto* c = static_cast<const Ctx*>(data);
    const double v = c->gp->lml(unpack(t, c->d), nullptr, nullptr);
    return std::isfinite(v) ? -v : 1e300;
  };
  double best = std::numeric_limits<double>::infinity();
  std::vector<double> best_t = starts.front();
  for (auto t : starts) {
    nlopt::opt opt(nlopt::LN_BOBYQA, static_cast<unsigned>(d + 2));
    opt.set_lower_bounds(lo);
    opt.set_upper_bounds(hi);
    opt.set_min_objective(objective, &ctx);
    opt.set_maxeval(static_cast<int>(60 * (d + 2)));
    opt.set_xtol_abs(1e-4);
    opt.set_initial_step(0.5);
    double f = 0;
    try {
      opt.optimize(t, f);
    } catch (const std::exception&) {
      f = objective(t, t, &ctx);  // roundoff-limited: keep where it got to
    }
    if (f < best) best = f, best_t = t;
  }
  hyper_ = unpack(best_t, d);
  lml_ = lml(hyper_, &llt_, &alpha_);
  if (!std::isfinite(lml_)) {
    // Nothing factorised: fall back to a large nugget, which always does.
    hyper_.noise_var = 1.0;
    lml_ = lml(hyper_, &llt_, &alpha_);
  }
}

double GaussianProcess::kernel(const Eigen::VectorXd& a, const Eigen::VectorXd& b,
                               const Hyper& h) const {
  const double r2 = ((a - b).array() / h.length.array()).square().sum();
  if (kernel_ == Kernel::squared_exponential) return h.signal_var * std::exp(-0.5 * r2);
  const double s = std::sqrt(5.0 * r2);
  return h.signal_var * (1 + s + 5.0 * r2 / 3.0) * std::exp(-s);
}

double GaussianProcess::lml(const Hyper& h, Eigen::LLT<Eigen::MatrixXd>* factor,
                            Eigen::VectorXd* alpha) const {
  const Eigen::Index n = x_.rows();
  Eigen::MatrixXd k(n, n);
  for (Eigen::Index i = 0; i < n; ++i) {
    for (Eigen::Index j = 0; j <= i; ++j) {
      k(i, j) = k(j, i) = kernel(x_.row(i).transpose(), x_.row(j).transpose(), h);
    }
    k(i, i) += h.noise_var + kJitter * h.signal_var;
  }
  Eigen::LLT<Eigen::MatrixXd> llt(k);
  if (llt.info() != Eigen::Success) return -std::numeric_limits<double>::infinity();
  Eigen::VectorXd a = llt.solve(z_);
  const double log_det = 2 * llt.matrixL().toDenseMatrix().diagonal().array().log().sum();
  const double v = -0.5 * z_.dot(a) - 0.5 * log_det -
                   0.5 * static_cast<double>(n) * std::log(2 * std::numbers::pi);
  if (factor) *factor = std::move(llt);
  if (alpha) *alpha = std::move(a);
  return v;
}

Prediction GaussianProcess::predict(const Eigen::VectorXd& x) const {
  const Eigen::Index n = x_.rows();
  Eigen::VectorXd ks(n);
  for (Eigen::Index i = 0; i < n; ++i) ks[i] = kernel(x_.row(i).transpose(), x, hyper_);
  const Eigen::VectorXd v = llt_.matrixL().solve(ks);
  Prediction p;
  p.mean = y_mean_ + y_scale_ * ks.dot(alpha_);
  p.var = std::max(0.0, hyper_.signal_var - v.squaredNorm()) * y_scale_ * y_scale_;
  return p;
}

QuadraticSurface::QuadraticSurface(const Eigen::MatrixXd& x, const Eigen::VectorXd& y) {
  const auto p = static_cast<Eigen::Index>(terms(static_cast<std::size_t>(x.cols())));
  if (x.rows() < p || x.rows() != y.size())
    throw std::invalid_argument("a quadratic surface in " + std::to_string(x.cols()) +
                                " inputs needs at least " + std::to_string(p) + " points");
  Eigen::MatrixXd phi(x.rows(), p);
  for (Eigen::Index i = 0; i < x.rows(); ++i) phi.row(i) = features(x.row(i).transpose());
  const Eigen::CompleteOrthogonalDecomposition<Eigen::MatrixXd> cod(phi);
  coef_ = cod.solve(y);
  inv_normal_ = (phi.transpose() * phi).completeOrthogonalDecomposition().pseudoInverse();
  const Eigen::Index dof = x.rows() - cod.rank();
  residual_var_ = dof > 0 ? (phi * coef_ - y).squaredNorm() / static_cast<double>(dof) : 0.0;
}

Eigen::VectorXd QuadraticSurface::features(const Eigen::VectorXd& x) const {
  const Eigen::Index d = x.size();
  Eigen::VectorXd f(static_cast<Eigen::Index>(terms(static_cast<std::size_t>(d))));
  Eigen::Index k = 0;
  f[k++] = 1;
  for (Eigen::Index i = 0; i < d; ++i) f[k++] = x[i];
  for (Eigen::Index i = 0; i < d; ++i)
    for (Eigen::Index j = i; j < d; ++j) f[k++] = x[i] * x[j];
  return f;
}

Prediction QuadraticSurface::predict(const Eigen::VectorXd& x) const {
  const Eigen::VectorXd f = features(x);
  return {f.dot(coef_), residual_var_ * f.dot(inv_normal_ * f)};
}

}  // namespace ss::calibration
