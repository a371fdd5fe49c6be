/* ----------------------------------------------------------------------
   Style registration without rebuilding LIGGGHTS.

   LIGGGHTS fills Modify::fix_map (a private member) from style_fix.h at
   compile time. We add our creators to the same map at run time. The private
   member is reached through an explicit template instantiation: access
   checking does not apply to names used in an explicit instantiation
   ([temp.explicit]/12 in C++17), and a friend function defined in the
   instantiated class hands the member pointer out. This is the only place in
   the project that relies on it.
------------------------------------------------------------------------- */

#include "style_registry.h"

#include "fix_bgk_collision.h"
#include "fix_cfd_coupling.h"
#include "fix_wall_reflect.h"
#include "lammps.h"
#include "modify.h"

#include <map>
#include <string>

using namespace LAMMPS_NS;

namespace {

using FixCreator = Fix *(*)(LAMMPS *, int, char **);
using FixMap = std::map<std::string, FixCreator>;

struct ModifyFixMapTag {
  using type = FixMap *Modify::*;
  friend type member_pointer(ModifyFixMapTag);
};

template <typename Tag, typename Tag::type Member> struct ExposeMember {
  friend typename Tag::type member_pointer(Tag) { return Member; }
};

template struct ExposeMember<ModifyFixMapTag, &Modify::fix_map>;

template <typename T> Fix *create_fix(LAMMPS *lmp, int narg, char **arg)
{
  return new T(lmp, narg, arg);
}

struct FixStyle {
  const char *name;
  FixCreator create;
};

// every style of this project: registered, and listed by liggghts-bgk -h
const FixStyle kFixStyles[] = {
    {"bgk/collision", &create_fix<FixBGKCollision>},
    {"cfd/coupling", &create_fix<FixCfdCoupling>},
    // LAMMPS has it, LIGGGHTS 3.8 does not: same name and syntax
    {"wall/reflect", &create_fix<FixWallReflect>},
};

}  // namespace

void BGK::register_styles(LAMMPS *lmp)
{
  FixMap &fix_map = *(lmp->modify->*member_pointer(ModifyFixMapTag()));
  for (const FixStyle &style : kFixStyles) fix_map[style.name] = style.create;
}

void BGK::print_styles(std::FILE *out)
{
  std::fprintf(out, "\n* Fix styles added by liggghts-bgk\n\n");
  int column = 0;
  for (const FixStyle &style : kFixStyles) {
    std::fprintf(out, "%-32s", style.name);
    if (++column == 5) {
      std::fprintf(out, "\n");
      column = 0;
    }
  }
  if (column) std::fprintf(out, "\n");
}
