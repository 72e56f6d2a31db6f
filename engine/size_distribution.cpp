// Particle size distributions from datasheet values to number-based draws (size_distribution.hpp).
#include "engine/size_distribution.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>

#include "engine/input_error.hpp"

namespace ss {

namespace {

constexpr double kInf = std::numeric_limits<double>::infinity();
// Truncation that keeps less than this share of the particles (or of their volume) is
// taken for a mistake in d_min / d_max rather than a powder.
constexpr double kMinKeptShare = 1e-12;

std::string field(const std::string& prefix, const std::string& name) {
  return prefix.empty() ? name : prefix + "." + name;
}

double upper_tail(double x) { return 0.5 * std::erfc(x / std::sqrt(2.0)); }

// P(a < Z < b), accurate in both tails (the complement is used above zero).
double normal_mass(double a, double b) {
  if (a >= 0) return upper_tail(a) - upper_tail(b);
  if (b <= 0) return normal_cdf(b) - normal_cdf(a);
  return 1.0 - normal_cdf(a) - upper_tail(b);
}

// Quantile q of Z truncated to [a, b], by inverting the CDF. Whichever tail the answer lies
// in is computed from small probabilities, so extreme truncations keep full precision.
double truncated_normal_quantile(double a, double b, double q) {
  if (a >= 0) return -truncated_normal_quantile(-b, -a, 1.0 - q);
  const double pa = normal_cdf(a), pb = normal_cdf(b);
  const double p = pa + q * (pb - pa);
  double z;
  if (p <= 0.5) {
    z = normal_quantile(p);
  } else {
    const double qa = upper_tail(a), qb = upper_tail(b);
    z = -normal_quantile(qb + (1.0 - q) * (qa - qb));
  }
  return std::clamp(z, a, b);
}

// Acklam's rational approximation of the lower half of the normal quantile (relative error
// about 1e-9), refined by one Halley step on erfc to double precision.
double lower_normal_quantile(double p) {
  static const double a[] = {-3.969683028665376e+01, 2.209460984245205e+02,  -2.759285104469687e+02,
                             1.383577518672690e+02,  -3.066479806614716e+01, 2.506628277459239e+00};
  static const double b[] = {-5.447609879822406e+01, 1.615858368580409e+02, -1.556989798598866e+02,
                             6.680131188771972e+01, -1.328068155288572e+01};
  static const double c[] = {-7.784894002430293e-03, -3.223964580411365e-01, -2.400758277161838e+00,
                             -2.549732539343734e+00, 4.374664141464968e+00,  2.938163982698783e+00};
  static const double d[] = {7.784695709041462e-03, 3.224671290700398e-01, 2.445134137142996e+00,
                             3.754408661907416e+00};
  double x;
  if (p < 0.02425) {
    const double r = std::sqrt(-2.0 * std::log(p));
    x = (((((c[0] * r + c[1]) * r + c[2]) * r + c[3]) * r + c[4]) * r + c[5]) /
        ((((d[0] * r + d[1]) * r + d[2]) * r + d[3]) * r + 1.0);
  } else {
    const double r = p - 0.5, s = r * r;
    x = (((((a[0] * s + a[1]) * s + a[2]) * s + a[3]) * s + a[4]) * s + a[5]) * r /
        (((((b[0] * s + b[1]) * s + b[2]) * s + b[3]) * s + b[4]) * s + 1.0);
  }
  const double e = normal_cdf(x) - p;
  const double u = e * std::sqrt(2.0 * std::numbers::pi) * std::exp(0.5 * x * x);
  const double refined = x - u / (1.0 + 0.5 * x * u);
  return std::isfinite(refined) ? refined : x;  // exp overflows only for subnormal p
}

// Uniform in the open interval (0, 1), symmetric about 1/2, so inverse CDFs stay finite.
double open_uniform(Rng& rng) {
  return static_cast<double>(2 * (rng.next() >> 12) + 1) * 0x1.0p-53;
}

void check_positive(double v, const std::string& name) {
  if (!std::isfinite(v) || !(v > 0))
    throw InputError(name, "must be a positive finite number, got " + format_number(v));
}

std::string um(double d_m) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.3g", d_m * 1e6);
  return buf;
}

}  // namespace

double normal_cdf(double x) { return 0.5 * std::erfc(-x / std::sqrt(2.0)); }

double normal_quantile(double p) {
  if (std::isnan(p)) return p;
  if (p <= 0) return -kInf;
  if (p >= 1) return kInf;
  return p <= 0.5 ? lower_normal_quantile(p) : -lower_normal_quantile(1.0 - p);
}

double LogNormal::median() const { return std::exp(mu); }

LogNormal fit_volume_lognormal(double d10, double d50, double d90, const std::string& prefix) {
  check_positive(d10, field(prefix, "D10"));
  check_positive(d50, field(prefix, "D50"));
  check_positive(d90, field(prefix, "D90"));
  if (!(d10 < d50))
    throw InputError(field(prefix, "D50"), "must be greater than D10 (" + format_number(d10) +
                                               "), got " + format_number(d50));
  if (!(d50 < d90))
    throw InputError(field(prefix, "D90"), "must be greater than D50 (" + format_number(d50) +
                                               "), got " + format_number(d90));
  // Ordinary least squares of y = ln D_q on z_q; written generally, not for symmetric z.
  const double z[3] = {kZ10, 0.0, kZ90};
  const double y[3] = {std::log(d10), std::log(d50), std::log(d90)};
  const double zm = (z[0] + z[1] + z[2]) / 3, ym = (y[0] + y[1] + y[2]) / 3;
  double szz = 0, szy = 0;
  for (int i = 0; i < 3; ++i) {
    szz += (z[i] - zm) * (z[i] - zm);
    szy += (z[i] - zm) * (y[i] - ym);
  }
  const double sigma = szy / szz;
  return {ym - sigma * zm, sigma};
}

LogNormal number_from_volume(const LogNormal& v) { return {v.mu - 3 * v.sigma * v.sigma, v.sigma}; }
LogNormal volume_from_number(const LogNormal& n) { return {n.mu + 3 * n.sigma * n.sigma, n.sigma}; }

SizeDistribution SizeDistribution::from_volume_quantiles(double d10, double d50, double d90,
                                                         double d_min, double d_max,
                                                         const std::string& prefix) {
  return from_volume_lognormal(fit_volume_lognormal(d10, d50, d90, prefix), d_min, d_max, prefix);
}

SizeDistribution SizeDistribution::from_volume_lognormal(const LogNormal& volume, double d_min,
                                                         double d_max, const std::string& prefix) {
  if (!std::isfinite(volume.mu))
    throw InputError(field(prefix, "mu"), "must be finite, got " + format_number(volume.mu));
  check_positive(volume.sigma, field(prefix, "sigma"));
  if (!std::isfinite(d_min) || d_min < 0)
    throw InputError(
        field(prefix, "d_min"),
        "must be a finite number >= 0 (0: no lower bound), got " + format_number(d_min));
  if (std::isnan(d_max) || !(d_max > d_min))
    throw InputError(field(prefix, "d_max"), "must be greater than d_min (" + format_number(d_min) +
                                                 "), got " + format_number(d_max));
  SizeDistribution s;
  s.kind_ = Kind::kLogNormal;
  s.number_ = number_from_volume(volume);
  s.d_min_ = d_min;
  s.d_max_ = d_max;
  const double sg = volume.sigma;
  s.alpha_ = d_min > 0 ? (std::log(d_min) - s.number_.mu) / sg : -kInf;
  s.beta_ = std::isinf(d_max) ? kInf : (std::log(d_max) - s.number_.mu) / sg;
  const double kept_number = normal_mass(s.alpha_, s.beta_);
  const double kept_volume = normal_mass(s.alpha_ - 3 * sg, s.beta_ - 3 * sg);
  if (!(kept_number >= kMinKeptShare) || !(kept_volume >= kMinKeptShare))
    throw InputError(field(prefix, "d_min"),
                     "[d_min, d_max] = [" + format_number(d_min) + ", " + format_number(d_max) +
                         "] keeps almost none of the distribution (number share " +
                         format_number(kept_number) + ", volume share " +
                         format_number(kept_volume) + ")");
  return s;
}

SizeDistribution SizeDistribution::from_volume_table(const std::vector<SizeClass>& classes,
                                                     const std::string& prefix) {
  if (classes.empty()) throw InputError(field(prefix, "classes"), "needs at least one size class");
  double total = 0;
  for (size_t i = 0; i < classes.size(); ++i) {
    const std::string at = field(prefix, "classes[" + std::to_string(i) + "]");
    check_positive(classes[i].diameter, at + ".diameter");
    const double f = classes[i].fraction;
    if (!std::isfinite(f) || f < 0)
      throw InputError(at + ".fraction", "must be a finite number >= 0, got " + format_number(f));
    total += f;
  }
  if (!(total > 0) || !std::isfinite(total))
    throw InputError(field(prefix, "classes"), "volume fractions must sum to a positive number");
  std::vector<size_t> order(classes.size());
  for (size_t i = 0; i < order.size(); ++i) order[i] = i;
  std::stable_sort(order.begin(), order.end(),
                   [&](size_t a, size_t b) { return classes[a].diameter < classes[b].diameter; });
  for (size_t k = 1; k < order.size(); ++k)
    if (classes[order[k]].diameter == classes[order[k - 1]].diameter)
      throw InputError(field(prefix, "classes[" + std::to_string(order[k]) + "].diameter"),
                       "repeats the diameter of classes[" + std::to_string(order[k - 1]) + "] (" +
                           format_number(classes[order[k]].diameter) + ")");

  SizeDistribution s;
  s.kind_ = Kind::kTable;
  // Number fraction ~ volume fraction / d^3, scaled by the largest d to stay in range.
  const double d_ref = classes[order.back()].diameter;
  double n_total = 0;
  for (size_t k : order) {
    const double d = classes[k].diameter, r = d_ref / d;
    s.volume_classes_.push_back({d, classes[k].fraction / total});
    s.number_classes_.push_back({d, classes[k].fraction * r * r * r});
    n_total += s.number_classes_.back().fraction;
  }
  double cn = 0, cv = 0;
  for (size_t k = 0; k < order.size(); ++k) {
    s.number_classes_[k].fraction /= n_total;
    cn += s.number_classes_[k].fraction;
    cv += s.volume_classes_[k].fraction;
    s.number_cdf_.push_back(cn);
    s.volume_cdf_.push_back(cv);
  }
  s.number_cdf_.back() = 1.0;  // rounding must not leave a gap at the top
  s.volume_cdf_.back() = 1.0;
  s.d_min_ = s.d_max_ = 0;
  for (const auto& c : s.number_classes_)
    if (c.fraction > 0) {
      if (s.d_min_ == 0) s.d_min_ = c.diameter;
      s.d_max_ = c.diameter;
    }
  return s;
}

double SizeDistribution::lognormal_quantile(const LogNormal& ln, double q) const {
  // The d^3-weighted truncated log-normal is the volume log-normal on the same diameters.
  const double shift = (ln.mu - number_.mu) / ln.sigma;
  const double z = truncated_normal_quantile(alpha_ - shift, beta_ - shift, q);
  return std::clamp(std::exp(ln.mu + ln.sigma * z), d_min_, d_max_);
}

namespace {
double table_quantile(const std::vector<SizeClass>& classes, const std::vector<double>& cdf,
                      double q) {
  for (size_t k = 0; k < cdf.size(); ++k)
    if (classes[k].fraction > 0 && cdf[k] >= q) return classes[k].diameter;
  return classes.back().diameter;
}
}  // namespace

double SizeDistribution::sample(Rng& rng) const {
  if (kind_ == Kind::kLogNormal) return lognormal_quantile(number_, open_uniform(rng));
  const double u = rng.uniform();
  size_t k = static_cast<size_t>(std::upper_bound(number_cdf_.begin(), number_cdf_.end(), u) -
                                 number_cdf_.begin());
  return number_classes_[std::min(k, number_classes_.size() - 1)].diameter;
}

std::vector<double> SizeDistribution::sample(Rng& rng, size_t n) const {
  std::vector<double> out(n);
  for (auto& d : out) d = sample(rng);
  return out;
}

double SizeDistribution::number_quantile(double q) const {
  if (!(q >= 0 && q <= 1)) throw InputError("q", "must be in [0, 1], got " + format_number(q));
  if (kind_ == Kind::kLogNormal) return lognormal_quantile(number_, q);
  return table_quantile(number_classes_, number_cdf_, q);
}

double SizeDistribution::volume_quantile(double q) const {
  if (!(q >= 0 && q <= 1)) throw InputError("q", "must be in [0, 1], got " + format_number(q));
  if (kind_ == Kind::kLogNormal) return lognormal_quantile(volume_lognormal(), q);
  return table_quantile(volume_classes_, volume_cdf_, q);
}

double SizeDistribution::mean_particle_volume() const {
  if (kind_ == Kind::kLogNormal) {
    // E[d^3] of a truncated log-normal: the untruncated moment times the volume share kept
    // over the number share kept.
    const double s = number_.sigma;
    const double moment = std::exp(3 * number_.mu + 4.5 * s * s);
    return std::numbers::pi / 6 * moment * normal_mass(alpha_ - 3 * s, beta_ - 3 * s) /
           normal_mass(alpha_, beta_);
  }
  double v = 0;
  for (const auto& c : number_classes_) v += c.fraction * c.diameter * c.diameter * c.diameter;
  return std::numbers::pi / 6 * v;
}

double SizeDistribution::min_diameter() const { return d_min_; }
double SizeDistribution::max_diameter() const { return d_max_; }

std::string SizeDistribution::describe() const {
  auto q3 = [&](bool by_volume) {
    auto f = [&](double q) { return um(by_volume ? volume_quantile(q) : number_quantile(q)); };
    return f(0.1) + " / " + f(0.5) + " / " + f(0.9) + " um";
  };
  std::string s;
  if (kind_ == Kind::kLogNormal) {
    char buf[64];
    std::snprintf(buf, sizeof buf, "%.3g", number_.sigma);
    s = "log-normal (sigma of ln d " + std::string(buf) + ")";
    if (d_min_ > 0 || std::isfinite(d_max_))
      s += " truncated to [" + um(d_min_) + ", " + (std::isfinite(d_max_) ? um(d_max_) : "inf") +
           "] um";
  } else {
    s = "table of " + std::to_string(number_classes_.size()) + " size classes";
  }
  return s + "; D10/D50/D90 by volume " + q3(true) + ", by number " + q3(false);
}

double volume_quantile_of_sample(const std::vector<double>& diameters, double q) {
  if (diameters.empty()) throw InputError("diameters", "sample is empty");
  if (!(q >= 0 && q <= 1)) throw InputError("q", "must be in [0, 1], got " + format_number(q));
  std::vector<double> d(diameters);
  for (size_t i = 0; i < d.size(); ++i)
    check_positive(d[i], "diameters[" + std::to_string(i) + "]");
  std::sort(d.begin(), d.end());
  const double d_ref = d.back();
  std::vector<double> cum(d.size());
  double total = 0;
  for (size_t i = 0; i < d.size(); ++i) {
    const double r = d[i] / d_ref;
    total += r * r * r;
    cum[i] = total;
  }
  const double target = q * total;
  const size_t k =
      static_cast<size_t>(std::lower_bound(cum.begin(), cum.end(), target) - cum.begin());
  return d[std::min(k, d.size() - 1)];
}

}  // namespace ss
