/* ----------------------------------------------------------------------
   Per-cell formulas of the BGK-like collision model of O'Rourke, Zhao &
   Snider (2009), restated in docs/model.md. Pure
   functions of cell totals, safe for every finite input and for the IEEE
   infinities that Delta t / tau produces when it overflows.
------------------------------------------------------------------------- */

#ifndef BGK_RELAXATION_H
#define BGK_RELAXATION_H

#include <cmath>
#include <limits>

namespace BGK {

// Implicit relaxation weights of one collision step.
struct RelaxationWeights {
  double unchanged;     // beta_n (Eq. 53): share of particles left as they were
  double velocity_eq;   // 1 - beta_n - beta_t: share moved to velocity equilibrium
  double full_eq;       // beta_t (Eq. 54): share moved to full equilibrium
};

// Eqs. 53-54 with x = dt/tau_u, y = dt/tau_t (both >= 0, possibly +inf).
// Written so that no 0/0 or inf/inf occurs: beta_t = 1/(1 + 1/y) and
// 1 - beta_n - beta_t = x / ((1+x+y)(1+y)) = 1 / ((1+y)(1 + (1+y)/x)), which
// is also never negative by round-off.
inline RelaxationWeights relaxation_weights(double x, double y)
{
  constexpr double inf = std::numeric_limits<double>::infinity();
  RelaxationWeights w;
  if (y == inf) return {0.0, 0.0, 1.0};  // instant full equilibrium
  w.full_eq = (y > 0.0) ? 1.0 / (1.0 + 1.0 / y) : 0.0;
  if (x == inf) {
    w.unchanged = 0.0;
    w.velocity_eq = 1.0 / (1.0 + y);
    return w;
  }
  w.unchanged = 1.0 / (1.0 + x + y);
  w.velocity_eq = (x > 0.0) ? 1.0 / ((1.0 + y) * (1.0 + (1.0 + y) / x)) : 0.0;
  return w;
}

// Close-pack fraction of the cell's mixture (Eq. 17). A cell without solid
// volume (droplets only) packs like a pure liquid: theta_cp = 1, the limit
// of Eq. 17 as theta_s -> 0.
inline double close_pack(double closepack_solids, double theta_p, double theta_s)
{
  if (!(theta_s > 0.0)) return 1.0;
  // std::fmin(c, 1) without its library call: NaN gives 1, as with fmin
  const double c = closepack_solids * theta_p / theta_s;
  return c < 1.0 ? c : 1.0;
}

// Collision frequency 1/tau_coll of Eq. 13. No relative motion means no
// collisions (u_rms = 0 -> 0, also when packed); at or beyond close pack the
// particles move as one body (+inf: instant equilibrium).
inline double collision_frequency(double u_rms, double r32, double theta_p, double theta_cp)
{
  if (!(u_rms > 0.0)) return 0.0;
  if (theta_p >= theta_cp) return std::numeric_limits<double>::infinity();
  return (u_rms / r32) * theta_p * (theta_cp / (theta_cp - theta_p));
}

// K_u + K_t as a function of the cell's liquid/solid mass ratio phi (Eq. 61);
// phi = +inf (no solid mass) gives the pure-liquid value K_L.
inline double efficiency_sum(double k_solid, double k_liquid, double phi)
{
  // (K_S + phi K_L)/(1 + phi), as a convex combination that cannot overflow
  const double liquid_share = (phi > 0.0) ? 1.0 / (1.0 + 1.0 / phi) : 0.0;
  return (1.0 - liquid_share) * k_solid + liquid_share * k_liquid;
}

// Cube root of x > 0 by Halley's iteration from a nearby guess (the parcel's
// old radius): cubic convergence takes 1-3 iterations where libm's cbrt costs
// several times more; a guess within 1e-6 needs one. Falls back to std::cbrt
// for a poor or invalid guess.
inline double cbrt_near(double x, double guess)
{
  if (guess > 0.0) {
    double y = guess;
    for (int it = 0; it < 4; it++) {
      const double y3 = y * y * y;
      const double next = y * (y3 + 2.0 * x) / (2.0 * y3 + x);
      // A step turns a relative error e of y into (2/3) e^3: from |e| < 1e-6
      // (|y^3 - x| < 3e-6 x) one step reaches round-off, with no second step to confirm.
      if (std::fabs(y3 - x) < 3e-6 * x || std::fabs(next - y) <= 1e-15 * next) return next;
      y = next;
    }
  }
  return std::cbrt(x);
}

}  // namespace BGK

#endif
