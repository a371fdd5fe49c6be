/* Registers this project's styles in a LIGGGHTS instance at run time. */
#ifndef BGK_STYLE_REGISTRY_H
#define BGK_STYLE_REGISTRY_H

#include <cstdio>

namespace LAMMPS_NS { class LAMMPS; }

namespace BGK {
// Adds every style of this project (fix bgk/collision, ...) to the fix map of
// `lmp`, so that input scripts can use them as if LIGGGHTS had been compiled
// with them.
void register_styles(LAMMPS_NS::LAMMPS *lmp);

// Prints the styles register_styles adds, as LIGGGHTS' -h prints its own
// ("* Fix styles added by liggghts-bgk", names in columns of 32).
void print_styles(std::FILE *out);
}

#endif
