/* Registers this project's styles in a LIGGGHTS instance at run time. */
#ifndef BGK_STYLE_REGISTRY_H
#define BGK_STYLE_REGISTRY_H

namespace LAMMPS_NS { class LAMMPS; }

namespace BGK {
// Adds every style of this project (fix bgk/collision, ...) to the fix map of
// `lmp`, so that input scripts can use them as if LIGGGHTS had been compiled
// with them.
void register_styles(LAMMPS_NS::LAMMPS *lmp);
}

#endif
