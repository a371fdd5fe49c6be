/* -*- c++ -*- ----------------------------------------------------------
   fix wall/reflect: flat walls that reflect the atoms crossing them, as
   LAMMPS' fix wall/reflect (which LIGGGHTS 3.8 lacks). For parcels without
   contacts (MP-PIC), where a soft wall potential cannot serve parcels whose
   mass changes by orders of magnitude (a droplet that gives its film away).
   Documentation: liggghts-fix/doc/fix_wall_reflect.md.

     fix ID group wall/reflect face coord ... [units box]
         face = xlo | xhi | ylo | yhi | zlo | zhi, coord = EDGE or a position

   After the position update of each step (post_integrate), an atom of the
   group beyond a wall is mirrored back across it and its normal velocity
   reversed (elastic, at the atom's centre).

   Global vector (f_ID[1..3]): momentum the walls gave the group's physical
   particles since the fix was defined (kept in restart files: a restarted
   run continues the sum when it defines the fix with the same ID),
   N_p-weighted when the per-atom property parcelCount exists [kg m/s]; its
   change over a time span divided by that span is the mean wall force.
------------------------------------------------------------------------- */

#ifdef FIX_CLASS

FixStyle(wall/reflect,FixWallReflect)

#else

#ifndef LMP_FIX_WALL_REFLECT_H
#define LMP_FIX_WALL_REFLECT_H

#include "fix.h"

#include <vector>

namespace LAMMPS_NS {

class FixWallReflect : public Fix {
 public:
  FixWallReflect(class LAMMPS *, int, char **);
  int setmask() override;
  void init() override;
  void post_integrate() override;
  double compute_vector(int) override;
  void write_restart(FILE *) override;
  void restart(char *) override;

 private:
  struct Wall {
    int dim;       // 0, 1, 2
    int side;      // -1: lower wall (keeps atoms above), +1: upper wall
    double coord;  // position [length]
  };
  std::vector<Wall> walls;
  class FixPropertyAtom *fix_count;
  double momentum_local[3];  // this rank's atoms, since the fix was defined
  double momentum_all[3];
  bool reduced;
};

}  // namespace LAMMPS_NS

#endif
#endif
