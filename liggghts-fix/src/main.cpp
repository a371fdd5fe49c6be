/* ----------------------------------------------------------------------
   liggghts-bgk: Debian's LIGGGHTS 3.8 plus this project's styles.

   Used exactly like `liggghts` (-in, -var, -log, -echo, -screen, under
   mpirun). stdout is line-buffered so that an error message printed right
   before MPI_Abort reaches a pipe instead of dying in the stdio buffer.
------------------------------------------------------------------------- */

#include "input.h"
#include "lammps.h"
#include "style_registry.h"

#include <cstdio>
#include <mpi.h>

int main(int argc, char **argv)
{
  setvbuf(stdout, nullptr, _IOLBF, 0);
  MPI_Init(&argc, &argv);

  auto *lmp = new LAMMPS_NS::LAMMPS(argc, argv, MPI_COMM_WORLD);
  BGK::register_styles(lmp);
  lmp->input->file();
  delete lmp;

  MPI_Finalize();
  return 0;
}
