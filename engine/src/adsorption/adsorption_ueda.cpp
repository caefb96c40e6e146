// Adsorption (van der Waals, ∝ distance⁻⁷), eq. (3) in [UOF] (Ueda, Ohno, Fujishiro):
// f_i = −ρ (k/(d_i − d_adsorb)⁷ + a_adsorb) n, acting within a cut-off of the skin.
#include "sph/stages.h"

#include "core/parallel.h"

#include <cmath>

namespace bleedsim::detail {

double AdsorptionUeda::Acceleration(const AdsorptionParams& p, double d) {
  if (d >= p.cutoff) return 0.0;
  // d ≥ 0 (particles are kept outside the skin) and d_adsorb ≤ 0, so the base stays ≥ −d_adsorb;
  // with d_adsorb = 0 a floor of 1e-6 m keeps the value finite (documented in docs/scene.md).
  const double base = std::max(d - p.d_adsorb, 1e-6);
  const double b2 = base * base;
  return p.k / (b2 * b2 * b2 * base) + p.a_adsorb;
}

void AdsorptionUeda::Run(SimState& s) {
  auto& ps = s.ps;
  ParallelFor("adsorption", s.MovingCount(), [&](std::size_t k) {
    const std::size_t i = s.MovingAt(k);
    if (ps.side[i] == 0) return;
    const double a = Acceleration(p_, ps.skin_d[i]);
    if (a > 0) ps.a[i] -= static_cast<float>(a) * ps.skin_n[i];
  });
}

}  // namespace bleedsim::detail
