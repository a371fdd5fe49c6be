/* ----------------------------------------------------------------------
   liggghts-bgk: Debian's LIGGGHTS 3.8 plus this project's styles.

   Used exactly like `liggghts` (-in, -var, -log, -echo, -screen, -h, under
   mpirun). stdout is line-buffered so that an error message printed right
   before MPI_Abort reaches a pipe instead of dying in the stdio buffer.
------------------------------------------------------------------------- */

#include "input.h"
#include "lammps.h"
#include "style_registry.h"

#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <mpi.h>

namespace {

bool wants_help(int argc, char **argv)
{
  for (int i = 1; i < argc; i++)
    if (std::strcmp(argv[i], "-h") == 0 || std::strcmp(argv[i], "-help") == 0) return true;
  return false;
}

void print_added_styles() { BGK::print_styles(stdout); }

}  // namespace

int main(int argc, char **argv)
{
  setvbuf(stdout, nullptr, _IOLBF, 0);
  MPI_Init(&argc, &argv);

  // With -h the LAMMPS constructor prints LIGGGHTS' help and styles and
  // exits; this project's styles follow them on the way out.
  int me = 0;
  MPI_Comm_rank(MPI_COMM_WORLD, &me);
  if (me == 0 && wants_help(argc, argv)) std::atexit(print_added_styles);

  auto *lmp = new LAMMPS_NS::LAMMPS(argc, argv, MPI_COMM_WORLD);
  BGK::register_styles(lmp);
  lmp->input->file();
  delete lmp;

  MPI_Finalize();
  return 0;
}
