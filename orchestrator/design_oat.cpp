// One-at-a-time design: the reference point, then each factor's levels alone.
#include "orchestrator/design_oat.hpp"

#include <stdexcept>

namespace ss::doe {

OatDesign oat(const Problem& problem) {
  problem.validate_levels();
  std::vector<double> ref;
  for (const auto& f : problem.factors) {
    if (!f.reference || !std::isfinite(*f.reference))
      throw std::invalid_argument("factor '" + f.name + "': oat needs a finite reference value");
    ref.push_back(*f.reference);
  }
  OatDesign d;
  d.points.push_back(ref);
  d.varied.push_back(OatDesign::kReference);
  for (std::size_t i = 0; i < problem.dim(); ++i) {
    for (double level : problem.factors[i].levels) {
      if (level == ref[i]) continue;
      auto x = ref;
      x[i] = level;
      d.points.push_back(std::move(x));
      d.varied.push_back(static_cast<int>(i));
    }
  }
  return d;
}

}  // namespace ss::doe
