/* ----------------------------------------------------------------------
   Exponential (implicit) update of the gas-particle drag for velocity-Verlet
   integrators (fix nve/sphere), used by fix cfd/coupling.

   Per physical particle of mass m:   m dv/dt = K (u_f - v) + F,
   K = Ksl, u_f the gas velocity, F all other forces (the explicit CFD force
   plus what other fixes and pairs added before), held constant over a step.
   With h = K dt / m the exact solution over a time dt is

     v(t+dt) = v + (1 - e^-h) (u_f - v) + dt (1 - e^-h)/h F/m.

   Velocity Verlet applies the force of a post_force call twice, as two half
   kicks of dt/2: at the end of this step and at the start of the next. Both
   together move the velocity seen by the next post_force by dt f/m, so the
   force that makes that move exact is

     f = m/dt (1 - e^-h) (u_f - v) + phi(h) F,     phi(h) = (1 - e^-h)/h,

   which stays bounded for any h: for m/K << dt the particle goes to
   u_f + F/K within one step and never overshoots; for h -> 0 it is
   K (u_f - v) + F. At setup the force is used for one half kick only, so
   there the same formula is taken with dt/2.
------------------------------------------------------------------------- */

#ifndef BGK_CFD_IMPLICIT_DRAG_H
#define BGK_CFD_IMPLICIT_DRAG_H

#include <cmath>

namespace BGK {

struct DragWeights {
  double relax;  // 1 - e^-h: share of (u_f - v) removed over the step
  double phi;    // (1 - e^-h)/h: weight of the forces held constant
};

// h = Ksl dt / m >= 0; h = 0 (no drag) gives the explicit update.
inline DragWeights drag_weights(double h)
{
  if (!(h > 0.0)) return {0.0, 1.0};
  const double relax = -std::expm1(-h);  // accurate for small h too
  return {relax, relax / h};
}

}  // namespace BGK

#endif
