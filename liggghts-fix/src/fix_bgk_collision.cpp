/* ----------------------------------------------------------------------
   fix bgk/collision -- see fix_bgk_collision.h, liggghts-fix/doc/fix_bgk_collision.md
   and docs/model.md.
   Equation numbers are those of O'Rourke, Zhao & Snider (2009).
------------------------------------------------------------------------- */

#include "fix_bgk_collision.h"

#include "bgk_relaxation.h"
#include "checked_args.h"
#include "vtk_cell_writer.h"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_cfd_coupling.h"
#include "fix_property_atom.h"
#include "group.h"
#include "memory.h"
#include "modify.h"
#include "output.h"
#include "region.h"
#include "update.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <new>
#include <numeric>
#include <set>
#include <sstream>
#include <sys/stat.h>
#include <unistd.h>

using namespace LAMMPS_NS;
using namespace FixConst;

namespace {

constexpr double kPi = 3.14159265358979323846;
// restart record: version, nx, ny, nz, NS, thermal, every (version 1), then
// (version 2) the property totals: atoms, sum N_p, sum M_s, sum T_f, sum
// M_f,i (NS values), followed by the property fixes' IDs as C strings
constexpr double kRestartVersion = 2.0;
constexpr int kRestartLayout = 7;
constexpr int kRestartTotals = 4;

// per-slot totals (Eqs. 4-19); the film and thermal parts follow S_FILM
enum : int {
  S_COUNT,      // computational parcels
  S_NM,         // sum N M_p                     (M_tot)
  S_NMU,        // sum N M_p u (3)              (Eq. 4), from the sums about u_0 (F_*)
  S_NV = 5,     // sum N V_p                     (Eq. 15)
  S_NVS,        // sum N M_s / rho_s             (Eq. 18), from S_NMS or (dry) S_NM
  S_NR2,        // sum N r^2                     (Eq. 19)
  S_NR3,        // sum N r^3
  S_DRY_END,    // end of the part every scene needs
  S_NMS = S_DRY_END,  // sum N M_s over film-exchanging parcels (Eq. 8)
  S_NMF_ALL,    // sum N M_f over all parcels (Eq. 62 denominator)
  S_FILM        // sum N M_f,i over film-exchanging parcels, then the thermal pair
};
// per-slot fluctuation sums: F_NMDU2 and F_SPREAD are cell totals; the rest
// are this rank's parcels about a reference velocity u_0 (its first parcel in
// the cell), from which F_NMDU2 follows without a second pass over the parcels
enum : int {
  F_NMDU2,      // sum N M_p |u - u_eq|^2        (Eq. 14)
  F_SPREAD,     // sum N (M_f - phi M_s)^2       (Eq. 62, diagnostics only)
  F_TOTALS,     // end of the part completed across ranks
  F_U0 = F_TOTALS,  // u_0 (3)
  F_NMD = F_U0 + 3, // sum N M_p (u - u_0) (3)
  F_NMD2 = F_NMD + 3, // sum N M_p |u - u_0|^2
  F_NM,         // sum N M_p (set by local_sums)
  F_N
};
// per-slot cell state that the update of the parcels reads (relax_parcels),
// the values of a dry scene in its first 40 bytes
enum : int {
  Q_UEQ,        // u_eq (3)
  Q_BN = 3,     // beta_n (Eq. 53)
  Q_SKIP,       // 1: no collisions in the cell
  Q_BT,         // beta_t (Eq. 54)
  Q_FILM,       // 1: the films relax (solid mass in the cell)
  Q_TEQ,        // T_f,eq (Eq. 9)
  Q_PHI         // phi_i (Eq. 8), one per species
};
// per-slot values only outputs read, stored on the passes that write outputs
// (tau values as written to outputs: -1 = infinite)
enum : int { O_CELL, O_TAU, O_TAUU, O_TAUT, O_URMS, O_THP, O_THS, O_THCP, O_N };

constexpr double kNewParcel = -2.0;  // cell_info[i][0] of a parcel inserted during a run

// min(x, 1) as std::fmin(1.0, x) (NaN gives 1), which compilers call out of line
inline double at_most_one(double x) { return x < 1.0 ? x : 1.0; }

// tau as written to outputs: -1 stands for "no collisions" (tau = inf)
double tau_out(double tau) { return std::isinf(tau) ? -1.0 : tau; }

// "1.23 GB"
std::string gigabytes(double bytes)
{
  char buf[32];
  snprintf(buf, sizeof buf, "%.3g GB", bytes * 1e-9);
  return buf;
}

// Memory this process may still allocate [bytes]: MemAvailable, bounded by
// a cgroup v2 limit (containers, batch jobs); 0 if unknown.
double available_memory()
{
  double avail = 0.0;
  std::ifstream meminfo("/proc/meminfo");
  std::string key;
  double kb;
  while (meminfo >> key >> kb) {
    if (key == "MemAvailable:") {
      avail = kb * 1024.0;
      break;
    }
    meminfo.ignore(256, '\n');
  }
  if (!(avail > 0.0)) avail = double(sysconf(_SC_AVPHYS_PAGES)) * double(sysconf(_SC_PAGESIZE));
  double limit = 0.0, used = 0.0;
  std::ifstream max("/sys/fs/cgroup/memory.max"), current("/sys/fs/cgroup/memory.current");
  if (max >> limit && current >> used && limit > used) avail = std::min(avail, limit - used);
  return avail > 0.0 ? avail : 0.0;
}

// Modify keeps the records of a restart file protected; a pointer to member
// formed in a derived class reads them (used only to find this fix's record
// under another ID, which Modify does not match).
struct RestartRecords : LAMMPS_NS::Modify {
  static char **global_id(Modify *m) { return m->*(&RestartRecords::id_restart_global); }
  static char **global_style(Modify *m) { return m->*(&RestartRecords::style_restart_global); }
  static char **global_state(Modify *m) { return m->*(&RestartRecords::state_restart_global); }
  static char **peratom_id(Modify *m) { return m->*(&RestartRecords::id_restart_peratom); }
  static char **peratom_style(Modify *m) { return m->*(&RestartRecords::style_restart_peratom); }
  static int *peratom_index(Modify *m) { return m->*(&RestartRecords::index_restart_peratom); }
};

// Totals agree after a restart: sums in another order (other rank counts) differ by round-off.
bool same_total(double a, double b)
{
  if (std::isnan(a) || std::isnan(b)) return std::isnan(a) && std::isnan(b);
  return std::fabs(a - b) <= 1e-10 * std::max(std::fabs(a), std::fabs(b));
}

// a number of atoms etc. as text ("500", not "500.0")
std::string count_text(double n)
{
  std::ostringstream s;
  s.precision(15);
  s << n;
  return s.str();
}

}  // namespace

/* ---------------------------------------------------------------------- */

FixBGKCollision::FixBGKCollision(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), closepack_solids(0.58), k_solid(0.01), k_liquid(0.1), k_ratio(4.0),
    tau_fixed(false), tau_u_fixed(0.0), tau_t_fixed(0.0), solid_density(-1.0), nspecies(0), thermal(false),
    collide_every(1), output_every(0), fix_count(nullptr), fix_solid(nullptr), fix_film(nullptr),
    fix_temp(nullptr), cell_info(nullptr), diag_step(-1)
{
  BGK::ArgParser parse(error, "fix bgk/collision");
  // densities enter as 1/rho: a subnormal rho passes "> 0" but its inverse overflows
  auto density = [&parse](const char *what, const char *text) {
    const double rho = parse.real(what, text, BGK::kPositive);
    if (rho < std::numeric_limits<double>::min())
      parse.fail(std::string(what) + " = '" + text + "': expected a real number >= " +
                 BGK::format_real(std::numeric_limits<double>::min()) + " (1/rho must be finite)");
    return rho;
  };

  if (!atom->radius_flag || !atom->rmass_flag)
    parse.fail("needs per-atom radius and rmass (atom_style sphere or granular)");
  if (domain->dimension != 3) parse.fail("needs a 3d simulation (cells are volumes)");
  if (domain->triclinic) parse.fail("does not support triclinic boxes");

  // required: grid nx ny nz | cells coupled FIX-ID
  int iarg = 3;
  const std::string cells_kw = iarg < narg ? arg[iarg] : "";
  if (cells_kw == "grid") {
    parse.need(iarg, narg, 3, "grid", "nx ny nz");
    const int nx = parse.integer("grid nx", arg[iarg + 1], 1, 1 << 20);
    const int ny = parse.integer("grid ny", arg[iarg + 2], 1, 1 << 20);
    const int nz = parse.integer("grid nz", arg[iarg + 3], 1, 1 << 20);
    if (double(nx) * ny * nz > 2e9) parse.fail("grid: nx*ny*nz is larger than 2e9 cells");
    auto grid = std::make_unique<BGK::GridCellMap>(nx, ny, nz);
    grid_cells = grid.get();
    cells = std::move(grid);
    iarg += 4;
  } else if (cells_kw == "cells") {
    parse.need(iarg, narg, 2, "cells", "coupled FIX-ID");
    if (strcmp(arg[iarg + 1], "coupled") != 0)
      parse.fail(std::string("cells = '") + arg[iarg + 1] + "': expected 'coupled FIX-ID'");
    coupled_fix_id = arg[iarg + 2];
    // the fix is found in init(); the map reads its per-atom array at every pass
    cells = std::make_unique<BGK::CoupledCellMap>([this] { return coupled_fix->array_atom; },
                                                  FixCfdCoupling::CELL_ID, FixCfdCoupling::CELL_VOLUME, comm->me);
    iarg += 3;
  } else {
    parse.fail("expected 'grid nx ny nz' or 'cells coupled FIX-ID' after the style name, got '" + cells_kw + "'");
  }

  bool thermal_given = false;
  std::vector<std::string> thermal_args;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    if (key == "closepack") {
      parse.need(iarg, narg, 1, "closepack", "theta_cp,s");
      closepack_solids = parse.real("closepack theta_cp,s", arg[iarg + 1], {0.0, 1.0, true, false});
      iarg += 2;
    } else if (key == "rate") {
      parse.need(iarg, narg, 3, "rate", "K_S K_L R");
      k_solid = parse.real("rate K_S", arg[iarg + 1], BGK::kPositive);
      k_liquid = parse.real("rate K_L", arg[iarg + 2], BGK::kPositive);
      k_ratio = parse.real("rate R", arg[iarg + 3], {1.0, BGK::kInf, true, true});
      iarg += 4;
    } else if (key == "tau") {
      parse.need(iarg, narg, 1, "tau", "model | fixed tau_u tau_t");
      const std::string mode = arg[iarg + 1];
      if (mode == "model") {
        tau_fixed = false;
        iarg += 2;
      } else if (mode == "fixed") {
        parse.need(iarg, narg, 3, "tau", "fixed tau_u tau_t");
        tau_fixed = true;
        tau_u_fixed = parse.real("tau fixed tau_u", arg[iarg + 2], BGK::kPositive);
        tau_t_fixed = parse.real("tau fixed tau_t", arg[iarg + 3], BGK::kPositive);
        iarg += 4;
      } else {
        parse.fail("tau = '" + mode + "': expected 'model' or 'fixed'");
      }
    } else if (key == "solid_density") {
      parse.need(iarg, narg, 1, "solid_density", "rho_s");
      solid_density = density("solid_density rho_s", arg[iarg + 1]);
      iarg += 2;
    } else if (key == "species") {
      parse.need(iarg, narg, 1, "species", "NS name_1 rho_1 ... name_NS rho_NS");
      nspecies = parse.integer("species NS", arg[iarg + 1], 0, 64);
      parse.need(iarg, narg, 1 + 2 * nspecies, "species", "NS name_1 rho_1 ... name_NS rho_NS");
      species_names.clear();
      film_density.clear();
      std::set<std::string> seen;
      for (int s = 0; s < nspecies; s++) {
        const std::string name = arg[iarg + 2 + 2 * s];
        if (!seen.insert(name).second) parse.fail("species: name '" + name + "' is given twice");
        if (name.empty() || !(std::isalpha(static_cast<unsigned char>(name[0])) || name[0] == '_'))
          parse.fail("species: name '" + name + "' must start with a letter (it names output fields)");
        species_names.push_back(name);
        const std::string what = "species " + name + " density";
        film_density.push_back(density(what.c_str(), arg[iarg + 3 + 2 * s]));
      }
      iarg += 2 + 2 * nspecies;
    } else if (key == "thermal") {
      // values are read once NS is known: 'species' may come later
      parse.need(iarg, narg, 1, "thermal", "cp c_1 ... c_NS");
      if (strcmp(arg[iarg + 1], "cp") != 0)
        parse.fail(std::string("thermal: expected 'cp', got '") + arg[iarg + 1] + "'");
      thermal_args.clear();
      int j = iarg + 2;
      while (j < narg) {
        char *end = nullptr;
        std::strtod(arg[j], &end);
        if (end == arg[j]) break;  // next keyword
        thermal_args.push_back(arg[j++]);
      }
      thermal_given = true;
      iarg = j;
    } else if (key == "every") {
      parse.need(iarg, narg, 1, "every", "N");
      collide_every = parse.integer("every N", arg[iarg + 1], 1, std::numeric_limits<int>::max());
      iarg += 2;
    } else if (key == "output") {
      parse.need(iarg, narg, 2, "output", "FILE-PREFIX M");
      output_prefix = arg[iarg + 1];
      output_every = parse.integer("output M", arg[iarg + 2], 1, std::numeric_limits<int>::max());
      iarg += 3;
    } else if (key == "peratom") {
      parse.need(iarg, narg, 1, "peratom", "auto | yes | no");
      const std::string mode = arg[iarg + 1];
      if (mode == "auto") peratom_mode = PerAtom::Auto;
      else if (mode == "yes") peratom_mode = PerAtom::Yes;
      else if (mode == "no") peratom_mode = PerAtom::No;
      else parse.fail("peratom = '" + mode + "': expected 'auto', 'yes' or 'no'");
      iarg += 2;
    } else {
      parse.fail("unknown keyword '" + key + "'");
    }
  }

  if (solid_density < 0.0) parse.fail("keyword 'solid_density rho_s' is required");
  if (!cells->writes_cell_files() && !output_prefix.empty())
    parse.fail("output: per-cell VTK files need 'grid' cells; with 'cells coupled' write the CFD side's fields");
  if (thermal_given) {
    if (nspecies == 0) parse.fail("thermal needs at least one film species ('species NS ...')");
    if (int(thermal_args.size()) != nspecies) {
      std::ostringstream s;
      s << "thermal cp needs one specific heat per species (" << nspecies << "), got " << thermal_args.size();
      parse.fail(s.str());
    }
    for (int s = 0; s < nspecies; s++) {
      const std::string what = "thermal cp of " + species_names[s];
      film_cp.push_back(parse.real(what.c_str(), thermal_args[s].c_str(), BGK::kPositive));
    }
    thermal = true;
  }

  inv_solid_density = 1.0 / solid_density;
  // K_t and K_u (Eqs. 36, 61) of every cell of a dry scene (phi = 0)
  dry_k_t = BGK::efficiency_sum(k_solid, k_liquid, 0.0) / k_ratio;
  dry_k_u = BGK::efficiency_sum(k_solid, k_liquid, 0.0) - dry_k_t;
  for (double rho : film_density) inv_film_density.push_back(1.0 / rho);

  // layouts of the per-slot arrays: a dry scene stores and computes no film data
  nsums = S_DRY_END + (nspecies > 0 ? 2 + nspecies : 0) + (thermal ? 2 : 0);
  s_film = S_FILM;
  s_cap = S_FILM + nspecies;
  s_map = nsums;  // the cell map's values (CFD cells: the sum of the cell volume over the cell's parcels)
  nsums += cells->nvalues();
  nstate = Q_PHI + nspecies;
  q_phi = Q_PHI;

  // grid cells: owners by sub-domain; CFD cells: the lowest rank with parcels
  // in the cell, and sums only between the ranks that share cells
  if (cells->owner_follows_parcels())
    exchange = std::make_unique<BGK::SharedCellExchange>(world);
  else
    exchange = std::make_unique<BGK::OwnerCellExchange>(world);

  nevery = 1;  // end_of_step decides between collision and output steps
  restart_global = 1;
  time_depend = 1;
  vector_flag = 1;
  size_vector = nspecies + 12;
  global_freq = 1;
  extvector = -1;
  extlist = new int[size_vector];
  for (int k = 0; k < size_vector; k++) extlist[k] = 1;
  extlist[nspecies + 5] = 0;  // mean sigma-hat
  extlist[nspecies + 6] = 0;  // occupied cells
  extlist[nspecies + 8] = 0;  // exchange traffic (a count, not a per-atom sum)
  extlist[nspecies + 9] = 0;
  extlist[nspecies + 10] = 0;
  extlist[nspecies + 11] = 0;  // collision steps that wrote the per-atom array
  // peratom no: LIGGGHTS refuses f_ID[j] in dumps, computes and variables
  peratom_flag = peratom_mode == PerAtom::No ? 0 : 1;
  size_peratom_cols = kCellInfoCols;
  peratom_freq = collide_every;
  diag.assign(size_vector, 0.0);

  create_attribute = 1;  // set_arrays() marks parcels inserted during a run
  restart_peratom = 1;   // the marks of parcels not yet adopted
  grow_arrays(atom->nmax);
  atom->add_callback(0);
  atom->add_callback(1);
}

/* ---------------------------------------------------------------------- */

FixBGKCollision::~FixBGKCollision()
{
  atom->delete_callback(id, 0);
  atom->delete_callback(id, 1);
  memory->destroy(cell_info);
  delete[] extlist;
}

int FixBGKCollision::setmask()
{
  return END_OF_STEP;
}

/* ---------------------------------------------------------------------- */

void FixBGKCollision::fail(const std::string &msg, BGK::SourceLocation at)
{
  BGK::fail_all(error, "fix bgk/collision: " + msg, at);
}

// Per-parcel data are fix property/atom values the user defines, so that
// `set` and `set_property` work and restarts keep them.
void FixBGKCollision::find_properties()
{
  auto find = [this](const char *name, const char *kind, int len, const std::string &example) {
    Fix *f = modify->find_fix_property(name, "property/atom", kind, len, 0, "fix bgk/collision", false);
    if (!f)
      fail(std::string("needs per-atom property '") + name + "' (" + kind +
           (len ? " of " + std::to_string(len) + " values" : "") + "), define it with e.g. '" + example + "'");
    return static_cast<FixPropertyAtom *>(f);
  };
  fix_count = find("parcelCount", "scalar", 0, "fix pc all property/atom parcelCount scalar yes no no 1");
  fix_solid = find("solidMass", "scalar", 0, "fix ms all property/atom solidMass scalar yes no no 0");
  fix_film = nullptr;
  fix_temp = nullptr;
  if (nspecies > 0) {
    std::string zeros;
    for (int s = 0; s < nspecies; s++) zeros += " 0";
    if (nspecies == 1)
      fix_film = find("filmMass", "scalar", 0, "fix mf all property/atom filmMass scalar yes no no 0");
    else
      fix_film = find("filmMass", "vector", nspecies, "fix mf all property/atom filmMass vector yes no no" + zeros);
    // LIGGGHTS accepts a longer vector; its extra values would be film no species owns
    if (nspecies > 1 && fix_film->size_peratom_cols != nspecies)
      fail("per-atom property 'filmMass' (fix " + std::string(fix_film->id) + ") has " +
           std::to_string(fix_film->size_peratom_cols) + " values per atom, 'species' gives " +
           std::to_string(nspecies) + ": define it with one value per species");
  }
  if (thermal) fix_temp = find("filmTemp", "scalar", 0, "fix tf all property/atom filmTemp scalar yes no no 300");
}

// The film masses of all local atoms, nspecies per atom: the scalar
// property, or the first row of the vector's (fix property/atom allocates
// the rows contiguously), so that atom i's are at i * nspecies.
double *FixBGKCollision::film_values() const
{
  if (nspecies == 1) return fix_film->vector_atom;
  return atom->nlocal > 0 ? fix_film->array_atom[0] : nullptr;
}

BGK::FilmView FixBGKCollision::film_view() const
{
  if (!fix_film) return {nullptr, nullptr};
  if (nspecies == 1) return {fix_film->vector_atom, nullptr};
  return {nullptr, fix_film->array_atom};
}

void FixBGKCollision::init()
{
  find_properties();
  if (domain->triclinic)
    fail("does not support triclinic boxes (the box was made triclinic after the fix was defined, "
         "e.g. by change_box ... triclinic)");
  if (!coupled_fix_id.empty()) {
    coupled_fix = modify->find_fix_id(coupled_fix_id.c_str());
    if (!coupled_fix) fail("cells coupled: no fix with ID '" + coupled_fix_id + "'");
    if (strcmp(coupled_fix->style, "cfd/coupling") != 0)
      fail("cells coupled: fix '" + coupled_fix_id + "' is a " + coupled_fix->style +
           " fix, expected a cfd/coupling fix");
  }
  check_fix_order();
  if (cells->grid()) {
    // Grid cells are laid on the box; a box that moves or resizes during a
    // run would move the cells with it (cell volumes, hence theta_p and
    // tau, following the outermost parcels or the deformation). Refused
    // rather than warned: the results would silently depend on it.
    if (domain->nonperiodic == 2) {
      const char kind[] = "pfsm";
      std::string b;
      for (int d = 0; d < 3; d++) {
        b += ' ';
        b += kind[domain->boundary[d][0]];
        if (domain->boundary[d][1] != domain->boundary[d][0]) b += kind[domain->boundary[d][1]];
      }
      fail("grid: shrink-wrapped boundaries ('boundary" + b + "') re-fit the box to the atoms at every "
           "re-neighboring, which would move and resize the grid cells; grid cells need a fixed box: "
           "use boundaries 'p' or 'f' (with walls), or 'cells coupled'");
    }
    for (int k = 0; k < modify->nfix; k++) {
      const Fix *f = modify->fix[k];
      if (f->box_change_size || f->box_change_shape)
        fail(std::string("grid: fix ") + f->id + " (" + f->style + ") changes the box during the run, which "
             "would move and resize the grid cells; grid cells need a fixed box");
    }
  }
  if (output_every > 0) {
    if (comm->me == 0 && output_every % collide_every != 0)
      error->warning(FLERR, "fix bgk/collision: output M is not a multiple of every N; cell files then show "
                            "states between collision steps");
    // the folder of PREFIX_STEP.vtk must exist now, not at the first output step
    const size_t slash = output_prefix.rfind('/');
    const std::string dir = slash == std::string::npos ? "." : (slash == 0 ? "/" : output_prefix.substr(0, slash));
    int ok = 1;
    if (comm->me == 0) {
      struct stat st;
      ok = (stat(dir.c_str(), &st) == 0 && S_ISDIR(st.st_mode) && access(dir.c_str(), W_OK | X_OK) == 0) ? 1 : 0;
    }
    MPI_Bcast(&ok, 1, MPI_INT, 0, world);
    if (!ok)
      fail("output: folder '" + dir + "' of FILE-PREFIX '" + output_prefix +
           "' does not exist or is not writable");
    // MPI counts are int: rank 0 gathers ncells rows of the cell file
    const BGK::RegularCellGrid &grid = *cells->grid();  // 'output' needs grid cells (see the constructor)
    const double values = double(grid.ncells()) * (1 + cell_file_values());
    if (values > double(std::numeric_limits<int>::max()))
      fail("output: per-cell files of " + count_text(double(grid.ncells())) + " cells need " + count_text(values) +
           " values gathered on one rank, more than MPI's int counts (2147483647) allow: use a coarser grid or "
           "no 'output'");
  }
  if (check_restart) {
    check_restart = false;  // once, at the first run after read_restart
    check_restart_totals();
  }
  peratom_every_step = peratom_mode == PerAtom::Auto && input_may_read_between_outputs();
}

// peratom auto: outside output steps, LIGGGHTS reads a fix's per-atom array
// only through fixes (fix ave/atom, ave/spatial, store/state, print, fix
// addforce or move with an atom-style variable, ...) and variables that
// regions evaluate when they move or change shape with them. A fix that
// acts during steps (mask not 0) of a style not listed here (styles that
// evaluate no variables and read no other fix's per-atom data), or such a
// region, makes auto write the array on every collision step.
bool FixBGKCollision::input_may_read_between_outputs() const
{
  static const std::set<std::string> kNonReaders = {
      "bgk/collision", "cfd/coupling", "wall/reflect", "nve", "nve/sphere", "property/atom", "property/global",
      "property/atomtype", "property/atomtypepair", "particletemplate/sphere", "particledistribution/discrete",
      "particledistribution/discrete/numberbased", "particledistribution/discrete/massbased", "insert/pack",
      "insert/rate/region", "insert/stream", "wall/gran", "wall/region", "check/timestep/gran", "contacthistory",
      "contacthistory/mesh", "neighlist/mesh"};
  for (int k = 0; k < modify->nfix; k++) {
    Fix *f = modify->fix[k];
    if (f->setmask() != 0 && !kNonReaders.count(f->style)) return true;
  }
  for (int r = 0; r < domain->nregion; r++)
    if (domain->regions[r]->dynamic_check()) return true;
  return false;
}

// Whether this collision step writes the per-atom array. auto: on the steps
// of LIGGGHTS' output (dumps, thermo and what they evaluate, restart files:
// Output::next), on the last collision step of a run (commands between
// runs, the next run's first output), and on every step if the input may
// read it at others. Readers see the values of 'peratom yes' on every step
// LIGGGHTS lets them read it (multiples of peratom_freq = every N).
bool FixBGKCollision::peratom_wanted() const
{
  if (peratom_mode != PerAtom::Auto) return peratom_mode == PerAtom::Yes;
  const bigint step = update->ntimestep;
  return peratom_every_step || step == output->next || step + collide_every > update->laststep;
}

// Fixes whose order relative to this one changes results. All act in order
// of definition within a stage; fix nve/sphere (initial/final_integrate) and
// the property fixes (read at init) are order-free. fix cfd/coupling sends
// the parcels and receives their CFD cells at end_of_step, as this fix
// collides: with 'cells coupled' it must come first, else the collisions use
// the cells of the exchange before.
void FixBGKCollision::check_fix_order()
{
  if (!coupled_fix) return;
  int mine = -1, theirs = -1;
  for (int k = 0; k < modify->nfix; k++) {
    if (modify->fix[k] == this) mine = k;
    if (modify->fix[k] == coupled_fix) theirs = k;
  }
  if (theirs > mine)
    fail("cells coupled: fix " + coupled_fix_id + " (cfd/coupling) is defined after this fix " + id +
         "; both act at the end of each step in the order they are defined, so the collisions would use the "
         "CFD cells of the exchange before: define fix " + coupled_fix_id + " before fix " + id);
}

// Grid cells stay on the box of the fix's first run: a box changed since
// (change_box between runs, or anything during a run) is refused. CFD cells
// do not depend on the box.
void FixBGKCollision::check_box()
{
  if (!cells->grid()) return;
  const double *lo = domain->boxlo, *hi = domain->boxhi;
  if (!have_box) {
    for (int d = 0; d < 3; d++) {
      fixed_box[d] = lo[d];
      fixed_box[3 + d] = hi[d];
    }
    have_box = true;
    return;
  }
  bool same = true;
  for (int d = 0; d < 3; d++) same = same && lo[d] == fixed_box[d] && hi[d] == fixed_box[3 + d];
  if (same) return;
  auto box = [](const double *l, const double *h) {
    std::string b;
    for (int d = 0; d < 3; d++)
      b += std::string(d ? " x " : "") + "[" + BGK::format_real(l[d]) + ", " + BGK::format_real(h[d]) + "]";
    return b;
  };
  std::ostringstream s;
  s << "grid: the box changed from " << box(fixed_box, fixed_box + 3) << " (the fix's first run) to "
    << box(lo, hi) << " at step " << update->ntimestep
    << "; grid cells are fixed to the box (a change_box or a box-changing fix would move and resize them): "
       "define the fix again (unfix, fix) to lay a grid over the new box";
  fail(s.str());
}

// Values of one cell row in the per-cell files (write_cells' layout).
int FixBGKCollision::cell_file_values() const
{
  return 10 + nspecies + (thermal ? 1 : 0) + (nspecies > 0 ? 1 : 0) + 1;
}

// Bytes of one cell slot: sums, fluct, state, outputs and the map's bookkeeping.
double FixBGKCollision::slot_bytes() const
{
  return double((nsums + F_N + nstate + O_N) * sizeof(double)) + cells->slot_bytes();
}

// A grid whose cells do not fit: refused before the first step, with the
// memory it needs. Each rank stores at least its owned cells densely (plus
// a margin), rank 0 the whole grid for per-cell files; the ranks of one
// node share its memory. (CFD cells are stored as parcels bring them.)
void FixBGKCollision::check_memory()
{
  if (!cells->grid()) return;
  const BGK::RegularCellGrid &grid = *cells->grid();
  const double stored = cells->min_slots();
  double bytes = stored * slot_bytes();
  if (comm->me == 0 && output_every > 0)
    bytes += double(grid.ncells()) * (2 * cell_file_values() + 1) * sizeof(double);

  // the window of an earlier run is held already: it counts as available
  const double held = double(cells->nslots()) * slot_bytes();

  MPI_Comm node;
  MPI_Comm_split_type(world, MPI_COMM_TYPE_SHARED, comm->me, MPI_INFO_NULL, &node);
  double node_bytes = 0.0, node_held = 0.0;
  int node_ranks = 0;
  const int one = 1;
  MPI_Allreduce(&bytes, &node_bytes, 1, MPI_DOUBLE, MPI_SUM, node);
  MPI_Allreduce(&held, &node_held, 1, MPI_DOUBLE, MPI_SUM, node);
  MPI_Allreduce(&one, &node_ranks, 1, MPI_INT, MPI_SUM, node);
  MPI_Comm_free(&node);
  const double free_memory = available_memory();
  const double avail = free_memory > 0.0 ? free_memory + node_held : 0.0;

  struct {
    double excess;
    int rank;
  } mine{avail > 0.0 ? node_bytes / avail : 0.0, comm->me}, worst;
  MPI_Allreduce(&mine, &worst, 1, MPI_DOUBLE_INT, MPI_MAXLOC, world);
  if (!(worst.excess > 1.0)) return;
  double info[5] = {stored, bytes, node_bytes, double(node_ranks), avail};
  MPI_Bcast(info, 5, MPI_DOUBLE, worst.rank, world);
  std::ostringstream s;
  s << "grid " << grid.n(0) << " " << grid.n(1) << " " << grid.n(2) << " (" << count_text(double(grid.ncells()))
    << " cells) does not fit in memory: rank " << worst.rank << " stores " << count_text(info[0]) << " cells of "
    << slot_bytes() << " bytes, " << gigabytes(info[1]) << ", and the " << count_text(info[3])
    << " rank(s) on its node need " << gigabytes(info[2]) << " of the " << gigabytes(info[4])
    << " available there: use a coarser grid or more nodes";
  fail(s.str());
}

/* ----------------------------------------------------------------------
   Before any step: every parcel's data must be finite and physical;
   rmass, radius and density are then made consistent with them (Eq. 16).
------------------------------------------------------------------------- */

void FixBGKCollision::check_parcel_data()
{
  if (group->count(igroup) == 0) {
    bool inserting = false;
    for (int f = 0; f < modify->nfix; f++)
      if (strncmp(modify->fix[f]->style, "insert", 6) == 0) inserting = true;
    const std::string msg = std::string("group '") + group->names[igroup] + "' has no atoms";
    if (!inserting) fail(msg + ": no parcels to collide (define the parcels before the run)");
    if (comm->me == 0) error->warning(FLERR, ("fix bgk/collision: " + msg + " yet; parcels are inserted").c_str());
  }

  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const double *count = fix_count->vector_atom;
  const double *solid = fix_solid->vector_atom;
  const BGK::FilmView film = film_view();
  const double *temp = fix_temp ? fix_temp->vector_atom : nullptr;
  double **v = atom->v;

  // parcels inserted during an earlier run after its last pass (or read
  // with their mark from a restart file) get their core now, then the checks
  for (int i = 0; i < nlocal; i++)
    if ((mask[i] & groupbit) && cell_info[i][0] == kNewParcel) adopt_core(i);

  // the first offending atom of this rank (lowest tag), reported collectively
  tagint bad_tag = std::numeric_limits<tagint>::max();
  std::string bad_msg;
  auto complain = [&](int i, const std::string &what) {
    if (atom->tag[i] >= bad_tag) return;
    bad_tag = atom->tag[i];
    bad_msg = "atom " + std::to_string(atom->tag[i]) + ": " + what;
  };
  const auto value = BGK::format_real;

  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    if (!(std::isfinite(count[i]) && count[i] > 0.0))
      complain(i, "parcelCount = " + value(count[i]) + ": expected a finite number > 0");
    if (!(std::isfinite(solid[i]) && solid[i] >= 0.0))
      complain(i, "solidMass = " + value(solid[i]) + ": expected a finite number >= 0");
    double mass = solid[i];
    for (int s = 0; s < nspecies; s++) {
      if (!(std::isfinite(film[i][s]) && film[i][s] >= 0.0))
        complain(i, "filmMass[" + std::to_string(s + 1) + "] (" + species_names[s] + ") = " + value(film[i][s]) +
                        ": expected a finite number >= 0");
      mass += film[i][s];
    }
    if (!(mass > 0.0) && std::isfinite(mass))
      complain(i, "solidMass + filmMass = 0: a parcel needs mass (give droplets a film, solids a core)");
    if (temp && !std::isfinite(temp[i])) complain(i, "filmTemp = " + value(temp[i]) + ": expected a finite number");
    for (int d = 0; d < 3; d++)
      if (!std::isfinite(v[i][d])) complain(i, "velocity component " + std::to_string(d) + " = " + value(v[i][d]));
    if (!cells->holds(atom->x[i])) complain(i, position_problem(i));
  }

  // collective error: the rank holding the lowest bad tag reports it
  struct {
    double tag;
    int rank;
  } mine{double(bad_tag), comm->me}, first;
  MPI_Allreduce(&mine, &first, 1, MPI_DOUBLE_INT, MPI_MINLOC, world);
  if (first.tag < double(std::numeric_limits<tagint>::max())) {
    int len = int(bad_msg.size());
    MPI_Bcast(&len, 1, MPI_INT, first.rank, world);
    bad_msg.resize(len);
    MPI_Bcast(&bad_msg[0], len, MPI_CHAR, first.rank, world);
    fail(bad_msg);
  }

  for (int i = 0; i < nlocal; i++) {
    cell_info[i][0] = -1.0;  // parcels present now are adopted or explicit
    if (!(mask[i] & groupbit)) continue;
    double mass = solid[i], volume = solid[i] / solid_density;
    for (int s = 0; s < nspecies; s++) {
      mass += film[i][s];
      volume += film[i][s] / film_density[s];
    }
    sync_parcel(i, mass, volume);
  }
}

// An inserted parcel with solidMass 0 takes its template particle's mass as
// its core (LIGGGHTS inserts one set_property only, so N_p and films usually
// come from the property defaults and the core from the template). rmass is
// still the template's: no pass has synced the parcel yet.
void FixBGKCollision::adopt_core(int i)
{
  double *solid = fix_solid->vector_atom;
  if (solid[i] == 0.0) solid[i] = atom->rmass[i];
  cell_info[i][0] = -1.0;
}

// adopt_core during a run, with the checks of the start of a run.
void FixBGKCollision::adopt_new_parcel(int i)
{
  adopt_core(i);
  const double *solid = fix_solid->vector_atom;
  const double n = fix_count->vector_atom[i];
  std::string bad;
  if (!(std::isfinite(n) && n > 0.0)) bad = "parcelCount = " + BGK::format_real(n);
  if (!(std::isfinite(solid[i]) && solid[i] > 0.0)) bad = "solidMass = " + BGK::format_real(solid[i]);
  if (!bad.empty()) {
    const std::string msg = "fix bgk/collision: inserted atom " + std::to_string(atom->tag[i]) + ": " + bad +
        ": expected a finite number > 0 (set it with the property/atom default or set_property)";
    BGK::fail_one(error, msg);
  }
}

// Why no cell holds atom i ("" if one does): a position that is not finite,
// or (grid cells) more than one box length outside the box. LIGGGHTS moves
// or loses atoms outside the box at its next re-neighboring, so only a
// broken integration (a non-finite or huge force or velocity) gets there.
std::string FixBGKCollision::position_problem(int i) const
{
  const double *x = atom->x[i];
  const bool finite = std::isfinite(x[0]) && std::isfinite(x[1]) && std::isfinite(x[2]);
  if (finite && cells->holds(x)) return "";
  std::string box;
  for (int d = 0; d < 3; d++)
    box += std::string(d ? " x " : "") + "[" + BGK::format_real(domain->boxlo[d]) + ", " +
        BGK::format_real(domain->boxhi[d]) + "]";
  const double *v = atom->v[i];
  return "position (" + BGK::format_real(x[0]) + ", " + BGK::format_real(x[1]) + ", " + BGK::format_real(x[2]) +
      (finite ? ") lies more than one box length outside the box " + box : ") is not finite (box " + box + ")") +
      "; velocity (" + BGK::format_real(v[0]) + ", " + BGK::format_real(v[1]) + ", " + BGK::format_real(v[2]) +
      "): a non-finite or runaway force or velocity?";
}

[[noreturn]] void FixBGKCollision::bad_position(int i)
{
  const std::string problem = position_problem(i);
  std::ostringstream s;
  s << "fix bgk/collision: atom " << atom->tag[i] << " at step " << update->ntimestep << ": "
    << (problem.empty() ? "internal error: a cell holds its position, but the cell map gave it no slot" : problem);
  BGK::fail_one(error, s.str());
}

// A cell whose velocity sums are not finite: name its first parcel with a
// non-finite velocity (or, if all are finite, the fastest: its |u|^2 overflowed).
[[noreturn]] void FixBGKCollision::bad_velocity(int slot)
{
  double **v = atom->v;
  int worst = -1;
  double worst_speed = -1.0;
  for (int i = 0; i < atom->nlocal; i++) {
    if (atom_slot[i] != slot) continue;
    const double speed = std::fabs(v[i][0]) + std::fabs(v[i][1]) + std::fabs(v[i][2]);
    if (!std::isfinite(speed)) {
      worst = i;
      break;
    }
    if (speed > worst_speed) {
      worst = i;
      worst_speed = speed;
    }
  }
  std::ostringstream s;
  s << "fix bgk/collision: ";
  if (worst >= 0) {
    const double *vi = v[worst];
    const bool finite = std::isfinite(vi[0]) && std::isfinite(vi[1]) && std::isfinite(vi[2]);
    s << "atom " << atom->tag[worst] << " at step " << update->ntimestep << ": velocity ("
      << BGK::format_real(vi[0]) << ", " << BGK::format_real(vi[1]) << ", " << BGK::format_real(vi[2]) << ") "
      << (finite ? "is too large for the cell sums (their squares overflow)" : "is not finite")
      << ": a non-finite or runaway force?";
  } else {
    s << "internal error: the velocity sums of a cell are not finite at step " << update->ntimestep;
  }
  BGK::fail_one(error, s.str());
}

// rmass, radius and density of one particle of the parcel (Eqs. 5, 16)
inline void FixBGKCollision::sync_parcel(int i, double mass, double volume)
{
  atom->rmass[i] = mass;
  atom->radius[i] = BGK::cbrt_near(volume * (3.0 / (4.0 * kPi)), atom->radius[i]);
  if (atom->density_flag) atom->density[i] = mass / volume;
}

void FixBGKCollision::setup(int)
{
  if (!(update->dt > 0.0)) fail("the time step must be > 0");
  check_box();
  cells->update(decomposition());
  check_memory();
  check_parcel_data();
  diag_step = -1;
  new_parcels = 0;  // check_parcel_data adopted the marked parcels, the others are explicit
  set_up = true;
  exchange_seconds = 0.0;  // per run
  peratom_writes = 0;
}

/* ---------------------------------------------------------------------- */

void FixBGKCollision::end_of_step()
{
  const bigint step = update->ntimestep;
  if (step % collide_every == 0) {
    run_pass(Pass::Collide, collide_every * update->dt);
    diag_step = -1;  // diagnostics now describe the state before the step
  }
  if (output_every > 0 && step % output_every == 0) {
    std::ostringstream path;
    path << output_prefix << "_" << step << ".vtk";
    const std::string file = path.str();
    run_pass(Pass::Measure, collide_every * update->dt, &file);
  }
}

double FixBGKCollision::compute_vector(int n)
{
  if (diag_step != update->ntimestep) {
    run_pass(Pass::Measure, collide_every * update->dt);
  }
  return diag[n];
}

// The box and processor grid of LIGGGHTS, for the cell map.
BGK::Decomposition FixBGKCollision::decomposition() const
{
  BGK::Decomposition dec;
  const int periodic[3] = {domain->xperiodic, domain->yperiodic, domain->zperiodic};
  double *const split[3] = {comm->xsplit, comm->ysplit, comm->zsplit};
  for (int d = 0; d < 3; d++) {
    dec.boxlo[d] = domain->boxlo[d];
    dec.prd[d] = domain->prd[d];
    dec.periodic[d] = periodic[d] != 0;
    dec.procgrid[d] = comm->procgrid[d];
    dec.myloc[d] = comm->myloc[d];
    dec.split[d] = split[d];
  }
  dec.grid2proc = comm->grid2proc;
  return dec;
}

/* ----------------------------------------------------------------------
   One pass over the cells. Collide: the update of Eqs. 53-57 with the cell
   state before the step. Measure: the same cell state, for diagnostics.
------------------------------------------------------------------------- */

void FixBGKCollision::run_pass(Pass pass, double dt, const std::string *cell_file)
{
  // the traffic diagnostic counts this collision step only, not the
  // measure passes (thermo, output) since the last one
  if (pass == Pass::Collide) exchange->reset_traffic();
  check_box();
  cells->update(decomposition());
  bin_and_accumulate();
  // the per-atom array and the diagnostics read more of the cell state than
  // the update of the parcels
  const bool peratom = pass == Pass::Collide && peratom_wanted();
  const bool outputs = pass == Pass::Measure || peratom;
  const double exchange_wall = cell_states(pass, dt, outputs);  // a collision pass with local stages clears the sums
  if (pass == Pass::Collide) {
    relax_parcels();
    if (peratom) {
      write_cell_info();
      peratom_writes++;
    }
    exchange_traffic = exchange->traffic();
    exchange_cells = comm->nprocs > 1 ? exchange->shared_cells() : 0;
    exchange_seconds += exchange_wall;
  } else {
    measure_globals();
    if (cell_file) write_cells(*cell_file);
  }
  reset_cells(pass == Pass::Collide && local_stages(pass));
}

// Whether the stages of cell_states follow one another with nothing between
// them: on one rank (no exchange), unless film_spread (a pass over the atoms)
// comes between them.
bool FixBGKCollision::local_stages(Pass pass) const
{
  return comm->nprocs == 1 && !(pass == Pass::Measure && nspecies > 0);
}

// The state of every active cell from its sums (local_sums, cell_equilibrium,
// velocity_fluctuation, cell_weights), with the sums completed across ranks
// between the stages; returns the wall time in the exchange. With
// local_stages(pass) the stages run in two loops over the cells rather than
// one per stage, and a collision pass clears the sums in the second
// (nothing reads them after cell_weights). Two, not one: the divisions of a
// cell's weights wait for those of its equilibrium, and a loop holding both
// stages leaves fewer cells in flight to fill that wait.
double FixBGKCollision::cell_states(Pass pass, double dt, bool outputs)
{
  const std::vector<int> &active = cells->active();
  if (local_stages(pass)) {
    for (int slot : active) {
      local_sums(slot);
      cell_equilibrium(slot);
      velocity_fluctuation(slot);
    }
    const bool clear = pass == Pass::Collide;
    for (int slot : active) {
      cell_weights(slot, dt, outputs);
      if (clear) clear_slot(slot);
    }
    return 0.0;
  }
  for (int slot : active) local_sums(slot);
  const double t_exchange = MPI_Wtime();
  if (comm->nprocs > 1) {
    exchange->plan(*cells);
    size_slot_arrays();  // owned cells other ranks have parcels in may be new here
    exchange->complete(sums.data(), nsums, nsums);
  }
  double exchange_wall = MPI_Wtime() - t_exchange;
  for (int slot : active) {  // the plan may have activated owned slots
    cell_equilibrium(slot);
    velocity_fluctuation(slot);
  }
  if (pass == Pass::Measure && nspecies > 0) film_spread();
  if (comm->nprocs > 1) {
    const double t0 = MPI_Wtime();
    exchange->complete(fluct.data(), F_N, F_TOTALS);
    exchange_wall += MPI_Wtime() - t0;
  }
  for (int slot : active) cell_weights(slot, dt, outputs);
  return exchange_wall;
}

// The cell slot of every local parcel (cells->bin), then the cell totals.
void FixBGKCollision::bin_and_accumulate()
{
  const int nlocal = atom->nlocal;
  atom_slot.resize(nlocal);
  if (nspecies > 0) atom_mass.resize(nlocal);  // dry: M_p = M_s, read from solidMass where needed
  int outside;
  try {
    outside = cells->bin(local_parcels(), atom_slot.data());
  } catch (const std::bad_alloc &) {
    no_memory_for_cells();
  }
  if (outside >= 0) bad_position(outside);
  size_slot_arrays();
  cells->add_values(sums.data(), nsums, s_map);
  reference_velocities();
  accumulate_totals();
}

// u_0 of each cell this rank has parcels in: the velocity of its first
// parcel (lowest index), as the map found it, so that the loop over the
// parcels needs no test for a cell's first parcel (a branch mispredicted
// once per cell). Cells without parcels here keep u_0 = 0.
void FixBGKCollision::reference_velocities()
{
  const std::vector<int> &active = cells->active(), &first = cells->first_parcels();
  if (active.empty()) return;
  const double *v = atom->v[0];  // contiguous rows
  double *fl = fluct.data();
  for (std::size_t k = 0; k < active.size(); k++) {
    if (first[k] < 0) continue;
    double *u0 = fl + size_t(active[k]) * F_N + F_U0;
    const double *vi = v + 3 * size_t(first[k]);
    for (int d = 0; d < 3; d++) u0[d] = vi[d];
  }
}

// The atoms of the group for the cell map: all of them, without reading the
// mask, for group all.
BGK::LocalParcels FixBGKCollision::local_parcels() const
{
  const int nlocal = atom->nlocal;
  return {nlocal, igroup == 0 ? nullptr : atom->mask, groupbit, nlocal > 0 ? atom->x[0] : nullptr};
}

// Per-slot arrays for the map's slots: new and zero when the map laid its
// slots out anew (released first, so that a smaller window returns the
// memory), else extended with zeros for the slots it added.
void FixBGKCollision::size_slot_arrays()
{
  const size_t n = cells->nslots();
  try {
    if (cells->layout() != slot_layout) {
      std::vector<double>().swap(sums);
      std::vector<double>().swap(fluct);
      std::vector<double>().swap(state);
      std::vector<double>().swap(cell_outputs);
      sums.assign(n * nsums, 0.0);
      fluct.assign(n * F_N, 0.0);
      state.assign(n * nstate, 0.0);
      cell_outputs.assign(n * O_N, 0.0);
      slot_layout = cells->layout();
    } else if (n * F_N > fluct.size()) {
      sums.resize(n * nsums, 0.0);
      fluct.resize(n * F_N, 0.0);
      state.resize(n * nstate, 0.0);
      cell_outputs.resize(n * O_N, 0.0);
    }
  } catch (const std::bad_alloc &) {
    no_memory_for_cells();
  }
}

[[noreturn]] void FixBGKCollision::no_memory_for_cells()
{
  const double n = double(cells->nslots());
  std::ostringstream s;
  s << "fix bgk/collision: rank " << comm->me << " cannot allocate its cell window of " << count_text(n)
    << " cells (" << gigabytes(n * slot_bytes()) << ") at step " << update->ntimestep
    << ": use a coarser grid or more ranks";
  BGK::fail_one(error, s.str());
}

/* ----------------------------------------------------------------------
   Cell totals at old time: M_tot and momentum (Eq. 4), volumes (Eqs. 15,
   18), r^2 and r^3 (Eq. 19), film masses (Eq. 8), heat capacity and
   enthalpy (Eq. 9).
------------------------------------------------------------------------- */

// Dispatches to the loop specialised for the scene: a dry scene runs no film
// code at all, one species reads a scalar property, isothermal skips heat.
void FixBGKCollision::accumulate_totals()
{
  if (nspecies == 0) return accumulate_totals_for<0, false>();
  if (nspecies == 1) return thermal ? accumulate_totals_for<1, true>() : accumulate_totals_for<1, false>();
  if (nspecies == 2) return thermal ? accumulate_totals_for<2, true>() : accumulate_totals_for<2, false>();
  return thermal ? accumulate_totals_for<-1, true>() : accumulate_totals_for<-1, false>();
}

// NS = number of species, or -1 for "nspecies (>= 3)". The parcels' slots
// and their cells' u_0 are those of bin_and_accumulate.
template <int NS, bool THERMAL> void FixBGKCollision::accumulate_totals_for()
{
  const int nlocal = atom->nlocal;
  const int ns = NS >= 0 ? NS : nspecies;
  const int *mask = atom->mask;
  const int bit = groupbit;
  // the rows of LIGGGHTS' per-atom arrays are contiguous: indexing the first
  // row saves loading a row pointer per atom
  const double *v = nlocal > 0 ? atom->v[0] : nullptr;
  const double *radius = atom->radius;
  const double *rmass = atom->rmass;
  const double *count = fix_count->vector_atom;
  const double *solid = fix_solid->vector_atom;
  const double *films = NS != 0 ? film_values() : nullptr;
  const double *temp = THERMAL ? fix_temp->vector_atom : nullptr;
  const double inv_rho_s = 1.0 / solid_density;
  const double *inv_rho_f = inv_film_density.data();
  const double *cp = film_cp.data();
  const int stride = nsums, film0 = s_film, cap0 = s_cap;
  double *sum = sums.data();
  double *fl = fluct.data();
  const int *slots = atom_slot.data();
  double *masses = atom_mass.data();

  auto add = [&](int i, int slot) {
    double *s = sum + size_t(slot) * stride;
    const double n = count[i], ms = solid[i];
    double mass = ms, volume = ms * inv_rho_s;
    if (NS != 0) {
      const double *f = films + size_t(i) * ns;
      // mass summed in the order of sync_parcel's callers, so that an
      // unchanged parcel is recognised by rmass == mass below
      double film_mass = 0.0;
      for (int k = 0; k < ns; k++) {
        film_mass += f[k];
        mass += f[k];
        volume += f[k] * inv_rho_f[k];
      }
      s[S_NMF_ALL] += n * film_mass;
      if (ms > 0.0) {  // parcels without a core keep their film (docs/model.md, section 6)
        s[S_NMS] += n * ms;
        double capacity = 0.0;
        for (int k = 0; k < ns; k++) {
          s[film0 + k] += n * f[k];
          if (THERMAL) capacity += cp[k] * f[k];
        }
        if (THERMAL) {
          s[cap0] += n * capacity;
          s[cap0 + 1] += n * capacity * temp[i];
        }
      }
    }
    // parcels inserted or changed since the last step get consistent rmass/radius
    if (rmass[i] != mass) sync_parcel(i, mass, volume);
    if (NS != 0) masses[i] = mass;  // for the film update (dry: M_p = M_s)
    const double r = radius[i], nm = n * mass, nr2 = n * r * r;
    const double *vi = v + 3 * size_t(i);
    double *f = fl + size_t(slot) * F_N;
    const double dx = vi[0] - f[F_U0], dy = vi[1] - f[F_U0 + 1], dz = vi[2] - f[F_U0 + 2];
    f[F_NMD] += nm * dx;
    f[F_NMD + 1] += nm * dy;
    f[F_NMD + 2] += nm * dz;
    f[F_NMD2] += nm * (dx * dx + dy * dy + dz * dz);
    s[S_COUNT] += 1.0;
    s[S_NM] += nm;
    if (NS != 0) s[S_NV] += n * volume;  // dry: from S_NM in local_sums
    s[S_NR2] += nr2;
    s[S_NR3] += nr2 * r;
  };

  // Only parcels inserted since the last pass can need adopting: a loop of
  // their own rather than a test per atom, which would slow the common one.
  if (new_parcels == 0) {
    for (int i = 0; i < nlocal; i++)
      if (slots[i] >= 0) add(i, slots[i]);
    return;
  }
  for (int i = 0; i < nlocal; i++) {
    // before any skip: a parcel not yet in a cell must still get its core
    if (cell_info[i][0] == kNewParcel) {
      if (mask[i] & bit) adopt_new_parcel(i);
      else cell_info[i][0] = -1.0;  // no parcel of this fix
    }
    const int slot = slots[i];
    if (slot >= 0) add(i, slot);
  }
  new_parcels = 0;
}

// Totals of this rank's parcels in a cell that follow from others, per cell
// rather than per parcel: momentum (Eq. 4) from the sums about u_0,
// sum N M u = S_1 + M u_0; solid volume from solid mass (all solids have
// density rho_s; S_NMS leaves out only parcels without a core); and, for dry
// parcels (M_p = M_s), the parcel volume. The mass is kept for
// velocity_fluctuation (the exchange replaces S_NM by the cell total).
inline void FixBGKCollision::local_sums(int slot)
{
  double *s = &sums[size_t(slot) * nsums];
  double *f = &fluct[size_t(slot) * F_N];
  // a non-finite velocity (or one whose square overflows) makes its cell's sums so
  if (!std::isfinite(f[F_NMD2])) bad_velocity(slot);
  for (int d = 0; d < 3; d++) s[S_NMU + d] = f[F_NMD + d] + s[S_NM] * f[F_U0 + d];
  s[S_NVS] = (nspecies > 0 ? s[S_NMS] : s[S_NM]) * inv_solid_density;
  if (nspecies == 0) s[S_NV] = s[S_NVS];
  f[F_NM] = s[S_NM];
}

// u_eq (Eq. 4), phi_i (Eq. 8), T_f,eq (Eq. 9) of a cell.
inline void FixBGKCollision::cell_equilibrium(int slot)
{
  const double *s = &sums[size_t(slot) * nsums];
  double *q = &state[size_t(slot) * nstate];
  const double inv_m = 1.0 / s[S_NM];
  for (int d = 0; d < 3; d++) q[Q_UEQ + d] = s[S_NMU + d] * inv_m;
  if (nspecies == 0) return;  // dry: no film, no heat (relax_parcels_for<0> reads neither)
  q[Q_FILM] = s[S_NMS] > 0.0 ? 1.0 : 0.0;
  for (int k = 0; k < nspecies; k++) q[q_phi + k] = q[Q_FILM] > 0.0 ? s[s_film + k] / s[S_NMS] : 0.0;
  q[Q_TEQ] = (thermal && s[s_cap] > 0.0) ? s[s_cap + 1] / s[s_cap] : 0.0;
}

// sum N M |u - u_eq|^2 (Eq. 14) of this rank's parcels in a cell, from their
// sums about u_0: with e = u_0 - u_eq, sum N M |(u - u_0) + e|^2 = S_2 +
// 2 e.S_1 + M |e|^2. u_0 is the velocity of one of the cell's parcels, so the
// terms are of the size of the spread, not of |u|^2 (no cancellation when the
// cell moves fast).
inline void FixBGKCollision::velocity_fluctuation(int slot)
{
  const double *q = &state[size_t(slot) * nstate];
  double *f = &fluct[size_t(slot) * F_N];
  double cross = 0.0, e2 = 0.0;
  for (int d = 0; d < 3; d++) {
    const double e = f[F_U0 + d] - q[Q_UEQ + d];
    cross += e * f[F_NMD + d];
    e2 += e * e;
  }
  // >= 0 also after round-off: std::fmax(0, m) without its library call (NaN gives 0)
  const double m = f[F_NMD2] + 2.0 * cross + f[F_NM] * e2;
  f[F_NMDU2] = m >= 0.0 ? m : 0.0;
}

// Film spread of Eq. 62 for the diagnostics: a second pass, as it needs phi_i.
void FixBGKCollision::film_spread()
{
  const int nlocal = atom->nlocal;
  const double *count = fix_count->vector_atom;
  const double *solid = fix_solid->vector_atom;
  const BGK::FilmView film = film_view();

  for (int i = 0; i < nlocal; i++) {
    const int slot = atom_slot[i];
    if (slot < 0) continue;
    const double *q = &state[size_t(slot) * nstate];
    double film_mass = 0.0, phi = 0.0;
    for (int k = 0; k < nspecies; k++) {
      film_mass += film[i][k];
      phi += q[q_phi + k];
    }
    const double dev = film_mass - phi * solid[i];
    fluct[size_t(slot) * F_N + F_SPREAD] += count[i] * dev * dev;
  }
}

// u_rms (Eq. 14), volume fractions (Eqs. 15, 17, 18), r_32 (Eq. 19),
// collision times (Eqs. 11-13, 36, 61) and the weights of Eqs. 53-54 of a
// cell. The values only outputs read (cell id, tau, u_rms, volume fractions)
// are stored if `outputs`.
inline void FixBGKCollision::cell_weights(int slot, double dt, bool outputs)
{
  const double *s = &sums[size_t(slot) * nsums];
  double *q = &state[size_t(slot) * nstate];
  double *o = &cell_outputs[size_t(slot) * O_N];
  // grid cells: one volume, without a virtual call per cell
  const double inv_volume =
      grid_cells ? grid_cells->inv_volume(0.0, nullptr) : cells->inv_volume(s[S_COUNT], s + s_map);
  const double u_rms = std::sqrt(fluct[size_t(slot) * F_N + F_NMDU2] / s[S_NM]);
  const double theta_p = s[S_NV] * inv_volume, theta_s = s[S_NVS] * inv_volume;
  const double theta_cp = BGK::close_pack(closepack_solids, theta_p, theta_s);
  const double r32 = s[S_NR3] / s[S_NR2];
  const double frequency = BGK::collision_frequency(u_rms, r32, theta_p, theta_cp);

  double k_t = dry_k_t, k_u = dry_k_u;  // dry: phi = 0 in every cell
  if (nspecies > 0) {
    double phi = std::numeric_limits<double>::infinity();  // no solid mass: pure liquid
    if (s[S_NMS] > 0.0) phi = s[S_NMF_ALL] / s[S_NMS];
    const double k_sum = BGK::efficiency_sum(k_solid, k_liquid, phi);
    k_t = k_sum / k_ratio;  // Eq. 36
    k_u = k_sum - k_t;
  }

  if (outputs) {
    o[O_URMS] = u_rms;
    o[O_THP] = theta_p;
    o[O_THS] = theta_s;
    o[O_THCP] = theta_cp;
    o[O_TAU] = tau_out(1.0 / frequency);
    o[O_CELL] = double(cells->cell(slot));
  }
  double x, y;  // dt / tau_u, dt / tau_t
  if (tau_fixed) {
    if (outputs) {
      o[O_TAUU] = tau_u_fixed;
      o[O_TAUT] = tau_t_fixed;
    }
    x = dt / tau_u_fixed;
    y = dt / tau_t_fixed;
  } else {
    if (outputs) {
      o[O_TAUU] = tau_out(1.0 / (frequency * k_u));
      o[O_TAUT] = tau_out(1.0 / (frequency * k_t));
    }
    const double z = dt * frequency;  // may be +inf; then x = y = +inf
    x = z * k_u;
    y = z * k_t;
  }
  // a lone parcel has nothing to collide with; without relative motion
  // the model has no collisions (tau fixed: collisions regardless)
  const bool skip = s[S_COUNT] < 2.0 || !(x > 0.0 || y > 0.0);
  q[Q_SKIP] = skip ? 1.0 : 0.0;
  const BGK::RelaxationWeights w = skip ? BGK::RelaxationWeights{1.0, 0.0, 0.0} : BGK::relaxation_weights(x, y);
  q[Q_BN] = w.unchanged;
  q[Q_BT] = w.full_eq;
}

/* ----------------------------------------------------------------------
   Eqs. 55-57 for every parcel, as convex combinations of old and
   equilibrium values (Eqs. 59-60), so nothing overshoots.
------------------------------------------------------------------------- */

void FixBGKCollision::relax_parcels()
{
  if (nspecies == 0) return relax_parcels_for<0, false>();
  if (nspecies == 1) return thermal ? relax_parcels_for<1, true>() : relax_parcels_for<1, false>();
  if (nspecies == 2) return thermal ? relax_parcels_for<2, true>() : relax_parcels_for<2, false>();
  return thermal ? relax_parcels_for<-1, true>() : relax_parcels_for<-1, false>();
}

template <int NS, bool THERMAL> void FixBGKCollision::relax_parcels_for()
{
  const int nlocal = atom->nlocal;
  const int ns = NS >= 0 ? NS : nspecies;
  double *v = nlocal > 0 ? atom->v[0] : nullptr;  // contiguous rows, as in accumulate_totals_for
  const double *solid = fix_solid->vector_atom;
  double *films = NS != 0 ? film_values() : nullptr;
  double *temp = THERMAL ? fix_temp->vector_atom : nullptr;
  const double inv_rho_s = 1.0 / solid_density;
  const double *inv_rho_f = inv_film_density.data();
  const double *cp = film_cp.data();
  const int stride = nstate, phi0 = q_phi;
  const double *cell_state = state.data();
  const int *slots = atom_slot.data();
  const double *masses = atom_mass.data();

  for (int i = 0; i < nlocal; i++) {
    const int slot = slots[i];
    if (slot < 0) continue;
    const double *q = cell_state + size_t(slot) * stride;
    if (q[Q_SKIP] > 0.0) continue;

    double a = q[Q_BN];  // Eq. 59-60
    if (NS != 0 && q[Q_FILM] > 0.0 && solid[i] > 0.0) {
      const double beta_t = q[Q_BT], old_mass = masses[i], ms = solid[i];
      double *f = films + size_t(i) * ns;
      double mass = ms, volume = ms * inv_rho_s, cap_old = 0.0, cap_new = 0.0;
      bool film_changed = false;
      for (int k = 0; k < ns; k++) {
        const double m_old = f[k];
        const double m_new = m_old + beta_t * (q[phi0 + k] * ms - m_old);  // Eq. 55
        film_changed |= (m_new != m_old);
        f[k] = m_new;
        mass += m_new;
        volume += m_new * inv_rho_f[k];
        if (THERMAL) {
          cap_old += cp[k] * m_old;
          cap_new += cp[k] * m_new;
        }
      }
      // A film already at its equilibrium share keeps its masses: then M_p,
      // rmass and radius stay and a needs no mass ratio, which saves a
      // division and a cube root per parcel (T_f still relaxes below).
      if (film_changed) {
        a = at_most_one(a * old_mass / mass);  // Eq. 56 / 60
        sync_parcel(i, mass, volume);
      }
      if (THERMAL && cap_new > 0.0) {  // Eq. 57 with h_i = c_i T
        const double w = at_most_one((1.0 - beta_t) * cap_old / cap_new);
        temp[i] = q[Q_TEQ] + w * (temp[i] - q[Q_TEQ]);
      }
    }
    const double ux = q[Q_UEQ], uy = q[Q_UEQ + 1], uz = q[Q_UEQ + 2];  // loaded before the stores to v
    double *vi = v + 3 * size_t(i);
    vi[0] = ux + a * (vi[0] - ux);
    vi[1] = uy + a * (vi[1] - uy);
    vi[2] = uz + a * (vi[2] - uz);
  }
}

// The per-atom array of this collision step: the cell's id, tau_coll and
// u_eq; -1, -1, 0 for atoms in no cell.
void FixBGKCollision::write_cell_info()
{
  const int nlocal = atom->nlocal;
  const int *slots = atom_slot.data();
  const double *cell_state = state.data(), *outputs = cell_outputs.data();
  for (int i = 0; i < nlocal; i++) {
    double *info = cell_info[0] + size_t(i) * kCellInfoCols;  // contiguous rows
    const int slot = slots[i];
    if (slot < 0) {
      info[0] = info[1] = -1.0;
      info[2] = info[3] = info[4] = 0.0;
      continue;
    }
    const double *q = cell_state + size_t(slot) * nstate, *o = outputs + size_t(slot) * O_N;
    info[0] = o[O_CELL];
    info[1] = o[O_TAU];
    for (int d = 0; d < 3; d++) info[2 + d] = q[Q_UEQ + d];
  }
}

// The end of a pass: the active slots' sums back to zero, then the map
// releases the slots (a grid may refit its window to the cells in use).
// cleared: cell_states has cleared them already.
void FixBGKCollision::reset_cells(bool cleared)
{
  if (!cleared) clear_sums();
  cells->end_pass();
  size_slot_arrays();
}

// The active slots' sums back to zero.
void FixBGKCollision::clear_sums()
{
  for (int slot : cells->active()) clear_slot(slot);
}

inline void FixBGKCollision::clear_slot(int slot)
{
  // stores in pairs: GCC makes a loop of single stores of a run-time length
  // a call to memset, which costs a slot more than its few stores
  double *s = &sums[size_t(slot) * nsums];
  int k = 0;
  for (; k + 2 <= nsums; k += 2) {
    s[k] = 0.0;
    s[k + 1] = 0.0;
  }
  if (k < nsums) s[k] = 0.0;
  std::fill_n(&fluct[size_t(slot) * F_N], F_N, 0.0);
}

/* ----------------------------------------------------------------------
   Global diagnostics (compute_vector):
   [0, NS)    film mass of each species          sum N M_f,i
   NS+0..2    particle momentum                  sum N M_p u
   NS+3       film enthalpy                      sum N sum_i c_i M_f,i T_f
   NS+4       fluctuation energy                 sum N M_p |u - u_eq|^2 / 2
   NS+5       mean sigma-hat (Eq. 62), weighted by cell film mass
   NS+6       occupied cells
   NS+7       particle mass                      sum N M_p
   NS+8       doubles the cell exchange moved in the last collision step (all ranks)
   NS+9       cells shared across ranks in the last collision step (sent to owners)
   NS+10      wall time in the cell exchange during this run, mean over ranks [s]
   NS+11      collision steps of this run that wrote the per-atom array (keyword peratom)
------------------------------------------------------------------------- */

void FixBGKCollision::measure_globals()
{
  const int nlocal = atom->nlocal;
  double **v = atom->v;
  const double *count = fix_count->vector_atom;
  const BGK::FilmView film = film_view();
  const double *temp = fix_temp ? fix_temp->vector_atom : nullptr;
  // M_p: as the pass's accumulate_totals found it (dry: M_s, synced with rmass)
  const double *mass = nspecies > 0 ? atom_mass.data() : fix_solid->vector_atom;

  std::vector<double> local(size_vector, 0.0);
  double *momentum = &local[nspecies];
  for (int i = 0; i < nlocal; i++) {
    const int slot = atom_slot[i];
    if (slot < 0) continue;
    const double n = count[i], nm = n * mass[i];
    double enthalpy = 0.0;
    for (int k = 0; k < nspecies; k++) {
      local[k] += n * film[i][k];
      if (thermal) enthalpy += film_cp[k] * film[i][k];
    }
    for (int d = 0; d < 3; d++) momentum[d] += nm * v[i][d];
    if (thermal) local[nspecies + 3] += n * enthalpy * temp[i];
    local[nspecies + 7] += nm;
  }
  local[nspecies + 8] = exchange_traffic;
  local[nspecies + 9] = exchange_cells;
  local[nspecies + 10] = exchange_seconds / comm->nprocs;  // mean over ranks
  // cell sums once per cell: by its owner
  double spread_sum = 0.0, film_sum = 0.0;
  for (int slot : cells->active()) {
    if (cells->owner(slot) != comm->me) continue;
    const double *f = &fluct[size_t(slot) * F_N];
    local[nspecies + 4] += 0.5 * f[F_NMDU2];
    local[nspecies + 6] += 1.0;
    if (nspecies > 0) {
      spread_sum += std::sqrt(f[F_SPREAD]);
      film_sum += sums[size_t(slot) * nsums + S_NMF_ALL];
    }
  }
  local[nspecies + 5] = spread_sum;
  std::vector<double> total(size_vector + 1);
  local.push_back(film_sum);
  MPI_Allreduce(local.data(), total.data(), size_vector + 1, MPI_DOUBLE, MPI_SUM, world);
  const double film_total = total[size_vector];
  total[nspecies + 5] = film_total > 0.0 ? total[nspecies + 5] / film_total : 0.0;
  total.resize(size_vector);
  total[nspecies + 11] = double(peratom_writes);  // the same on every rank
  diag = total;
  diag_step = update->ntimestep;
}

/* ----------------------------------------------------------------------
   Per-cell VTK file of the current state (written by rank 0).
------------------------------------------------------------------------- */

void FixBGKCollision::write_cells(const std::string &path)
{
  // field names and the number of values each cell contributes
  std::vector<std::pair<std::string, int>> layout = {
      {"theta_p", 1}, {"theta_s", 1}, {"theta_cp", 1}, {"u_rms", 1}, {"tau_coll", 1},
      {"tau_u", 1},   {"tau_t", 1},   {"u_eq", 3}};
  for (int k = 0; k < nspecies; k++) layout.push_back({"phi_" + species_names[k], 1});
  if (thermal) layout.push_back({"T_f_eq", 1});
  if (nspecies > 0) layout.push_back({"sigma_hat", 1});
  layout.push_back({"parcels", 1});
  int nvalues = 0;
  for (const auto &f : layout) nvalues += f.second;

  // owned cells of this rank: id, then the values in layout order
  std::vector<double> mine;
  for (int slot : cells->active()) {
    if (cells->owner(slot) != comm->me) continue;
    const double *s = &sums[size_t(slot) * nsums];
    const double *q = &state[size_t(slot) * nstate], *o = &cell_outputs[size_t(slot) * O_N];
    mine.push_back(double(cells->cell(slot)));
    const double values[] = {o[O_THP], o[O_THS], o[O_THCP], o[O_URMS], o[O_TAU], o[O_TAUU],
                             o[O_TAUT], q[Q_UEQ], q[Q_UEQ + 1], q[Q_UEQ + 2]};
    mine.insert(mine.end(), std::begin(values), std::end(values));
    for (int k = 0; k < nspecies; k++) mine.push_back(q[q_phi + k]);
    if (thermal) mine.push_back(q[Q_TEQ]);
    if (nspecies > 0) {
      const double film_mass = s[S_NMF_ALL];
      mine.push_back(film_mass > 0.0 ? std::sqrt(fluct[size_t(slot) * F_N + F_SPREAD]) / film_mass : 0.0);
    }
    mine.push_back(s[S_COUNT]);
  }

  int nmine = int(mine.size());
  std::vector<int> counts(comm->nprocs), displs(comm->nprocs);
  MPI_Gather(&nmine, 1, MPI_INT, counts.data(), 1, MPI_INT, 0, world);
  std::vector<double> all;
  if (comm->me == 0) {
    std::exclusive_scan(counts.begin(), counts.end(), displs.begin(), 0);
    all.resize(size_t(displs.back()) + counts.back());
  }
  MPI_Gatherv(mine.data(), nmine, MPI_DOUBLE, all.data(), counts.data(), displs.data(), MPI_DOUBLE, 0, world);

  int ok = 1;
  std::string why;
  if (comm->me == 0) {
    const BGK::RegularCellGrid &grid = *cells->grid();  // 'output' needs grid cells (see the constructor)
    const size_t ncells = size_t(grid.ncells());
    std::vector<BGK::VtkCellField> fields;
    for (const auto &f : layout) fields.push_back({f.first, f.second, std::vector<double>(ncells * f.second, 0.0)});
    for (const std::string tau : {"tau_coll", "tau_u", "tau_t"})
      for (auto &f : fields)
        if (f.name == tau) std::fill(f.values.begin(), f.values.end(), -1.0);  // empty cells: no collisions
    for (size_t r = 0; r < all.size(); r += 1 + nvalues) {
      const size_t cell = size_t(all[r]);
      const double *values = &all[r + 1];
      for (auto &f : fields) {
        for (int c = 0; c < f.components; c++) f.values[cell * f.components + c] = values[c];
        values += f.components;
      }
    }
    const int n[3] = {grid.n(0), grid.n(1), grid.n(2)};
    const double origin[3] = {grid.origin(0), grid.origin(1), grid.origin(2)};
    const double spacing[3] = {grid.spacing(0), grid.spacing(1), grid.spacing(2)};
    std::ostringstream title;
    title << "fix bgk/collision " << id << " cell state at step " << update->ntimestep;
    ok = BGK::write_vtk_cells(path, title.str(), n, origin, spacing, fields, why) ? 1 : 0;
  }
  MPI_Bcast(&ok, 1, MPI_INT, 0, world);
  if (!ok) fail("output: cannot write '" + path + "': " + why);
}

/* ----------------------------------------------------------------------
   Restart: the per-parcel data live in the fix property/atom instances;
   this fix stores its layout, so that a mismatching input is reported, and
   the totals of those properties, so that a property fix LIGGGHTS did not
   restore (it matches fixes by ID) is not taken for the restarted data.
   Per atom it stores the mark of parcels inserted but not yet adopted.
------------------------------------------------------------------------- */

// nx, ny, nz of the restart record: the grid's, 1 1 1 for CFD cells.
void FixBGKCollision::grid_size(int n[3]) const
{
  for (int d = 0; d < 3; d++) n[d] = cells->grid() ? cells->grid()->n(d) : 1;
}

// Totals of the per-parcel properties over all atoms (collective).
FixBGKCollision::PropertyTotals FixBGKCollision::property_totals()
{
  const int nlocal = atom->nlocal;
  const double *count = fix_count->vector_atom;
  const double *solid = fix_solid->vector_atom;
  const BGK::FilmView film = film_view();
  const double *temp = fix_temp ? fix_temp->vector_atom : nullptr;
  std::vector<double> local(kRestartTotals + nspecies, 0.0), total(local.size());
  for (int i = 0; i < nlocal; i++) {
    local[0] += 1.0;
    local[1] += count[i];
    local[2] += solid[i];
    if (temp) local[3] += temp[i];
    for (int k = 0; k < nspecies; k++) local[kRestartTotals + k] += film[i][k];
  }
  MPI_Allreduce(local.data(), total.data(), int(local.size()), MPI_DOUBLE, MPI_SUM, world);
  PropertyTotals t;
  t.natoms = total[0];
  t.count = total[1];
  t.solid = total[2];
  t.temp = total[3];
  t.film.assign(total.begin() + kRestartTotals, total.end());
  t.id_count = fix_count->id;
  t.id_solid = fix_solid->id;
  t.id_film = fix_film ? fix_film->id : "";
  t.id_temp = fix_temp ? fix_temp->id : "";
  return t;
}

// Called on every rank (LIGGGHTS' Modify::write_restart), so the totals are
// summed here; rank 0 writes.
void FixBGKCollision::write_restart(FILE *fp)
{
  find_properties();
  const PropertyTotals t = property_totals();
  if (comm->me != 0) return;
  int n[3];
  grid_size(n);
  std::vector<double> list = {kRestartVersion,   double(n[0]),      double(n[1]),          double(n[2]),
                              double(nspecies),  thermal ? 1.0 : 0.0, double(collide_every), t.natoms,
                              t.count,           t.solid,           t.temp};
  list.insert(list.end(), t.film.begin(), t.film.end());
  std::string ids;
  for (const std::string *fid : {&t.id_count, &t.id_solid, &t.id_film, &t.id_temp}) ids += *fid + '\0';
  const int size = int(list.size() * sizeof(double) + ids.size());
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(list.data(), sizeof(double), list.size(), fp);
  fwrite(ids.data(), 1, ids.size(), fp);
}

void FixBGKCollision::restart(char *buf)
{
  double layout[kRestartLayout];
  memcpy(layout, buf, sizeof layout);
  const double version = layout[0];
  if (version != 1.0 && version != kRestartVersion)
    fail("restart file written by an incompatible version of this fix (record version " +
         BGK::format_real(version) + ")");
  const int ns = int(layout[4]);
  const bool th = layout[5] > 0.0;
  if (ns != nspecies || th != thermal) {
    std::ostringstream s;
    s << "restart file has species " << ns << (th ? " with" : " without") << " thermal, this input has species "
      << nspecies << (thermal ? " with" : " without") << " thermal";
    fail(s.str());
  }
  int n[3];
  grid_size(n);
  if ((int(layout[1]) != n[0] || int(layout[2]) != n[1] || int(layout[3]) != n[2]) && comm->me == 0) {
    std::ostringstream s;
    s << "fix bgk/collision: restart file used grid " << int(layout[1]) << " " << int(layout[2]) << " "
      << int(layout[3]) << ", continuing with the grid of this input";
    error->warning(FLERR, s.str().c_str());
  }
  if (int(layout[6]) != collide_every && comm->me == 0) {
    std::ostringstream s;
    s << "fix bgk/collision: restart file used every " << int(layout[6]) << ", this input every " << collide_every
      << ": the collision step changes from " << int(layout[6]) << " to " << collide_every << " time steps";
    error->warning(FLERR, s.str().c_str());
  }
  if (version == 1.0) return;  // no totals recorded

  std::vector<double> totals(kRestartTotals + nspecies);
  memcpy(totals.data(), buf + sizeof layout, totals.size() * sizeof(double));
  restart_totals.natoms = totals[0];
  restart_totals.count = totals[1];
  restart_totals.solid = totals[2];
  restart_totals.temp = totals[3];
  restart_totals.film.assign(totals.begin() + kRestartTotals, totals.end());
  const char *ids = buf + sizeof layout + totals.size() * sizeof(double);
  for (std::string *fid : {&restart_totals.id_count, &restart_totals.id_solid, &restart_totals.id_film,
                           &restart_totals.id_temp}) {
    *fid = ids;
    ids += fid->size() + 1;
  }
  check_restart = true;
}

// After read_restart the property fixes must hold the restarted values: a
// fix property/atom defined under another ID than in the run that wrote the
// file holds its defaults (LIGGGHTS restores per-atom data by fix ID).
void FixBGKCollision::check_restart_totals()
{
  const PropertyTotals now = property_totals();
  const PropertyTotals &then = restart_totals;
  if (now.natoms != then.natoms) {
    if (comm->me == 0) {
      const std::string msg = "fix bgk/collision: " + count_text(now.natoms) + " atoms at the first run after "
          "read_restart, the restart file had " + count_text(then.natoms) +
          ": the per-parcel properties are not compared with it";
      error->warning(FLERR, msg.c_str());
    }
    return;
  }
  auto compare = [&](const std::string &what, double value, double recorded, const std::string &id,
                     const std::string &recorded_id) {
    if (same_total(value, recorded)) return;
    std::string msg = "after read_restart: per-atom property '" + what + "' (fix " + id + ") sums to " +
        BGK::format_real(value) + " over the " + count_text(now.natoms) + " atoms, the restart file recorded " +
        BGK::format_real(recorded) + " (fix " + recorded_id + "). ";
    const Fix *fix = modify->find_fix_id(id.c_str());
    if (id != recorded_id)
      msg += "LIGGGHTS restores per-atom values only into a fix with the ID that wrote them, so fix " + id +
          " holds its default values: define it as 'fix " + recorded_id + " ...'";
    else if (fix && !fix->restart_peratom)
      msg += "Fix " + id + " keeps no values in restart files (its restart flag, the first yes/no of fix "
          "property/atom, is 'no'): define it with 'yes' in both runs";
    else
      msg += "The file holds no values of it (restart flag 'no' in the run that wrote it), or they were changed "
          "between read_restart and this run (change them after a 'run 0' if intended)";
    fail(msg);
  };
  compare("parcelCount", now.count, then.count, now.id_count, then.id_count);
  compare("solidMass", now.solid, then.solid, now.id_solid, then.id_solid);
  for (int k = 0; k < nspecies; k++) {
    const std::string what = nspecies == 1 ? "filmMass" : "filmMass[" + std::to_string(k + 1) + "]";
    compare(what + " (" + species_names[k] + ")", now.film[k], then.film[k], now.id_film, then.id_film);
  }
  if (thermal) compare("filmTemp", now.temp, then.temp, now.id_temp, then.id_temp);
}

// LIGGGHTS gives a fix the restart records of its ID only. Defined under
// another ID, this fix takes the record of the bgk/collision fix of the
// restart file if there is exactly one that no fix of this input claims, so
// that its layout is still checked and its per-atom marks kept.
void FixBGKCollision::post_create()
{
  if (recent_restart || modify->nfix_restart_global == 0) return;
  restart_from_other_id();
}

void FixBGKCollision::restart_from_other_id()
{
  char **ids = RestartRecords::global_id(modify), **styles = RestartRecords::global_style(modify);
  std::vector<int> candidates;
  for (int r = 0; r < modify->nfix_restart_global; r++)
    if (strcmp(styles[r], style) == 0 && modify->find_fix(ids[r]) < 0) candidates.push_back(r);
  if (candidates.empty()) return;
  if (candidates.size() > 1) {
    if (comm->me == 0) {
      std::string names;
      for (int r : candidates) names += std::string(names.empty() ? "" : ", ") + ids[r];
      const std::string msg = std::string("fix bgk/collision ") + id + ": the restart file has records of fix "
          "bgk/collision " + names + ", none with this ID: its layout is not checked (use the ID of the run that "
          "wrote the file)";
      error->warning(FLERR, msg.c_str());
    }
    return;
  }
  const int r = candidates[0];
  if (comm->me == 0) {
    const std::string msg = std::string("fix bgk/collision ") + id + ": taking the restart record of fix " + ids[r] +
        " (same style, another ID)";
    error->warning(FLERR, msg.c_str());
  }
  restart(RestartRecords::global_state(modify)[r]);
  recent_restart = 1;  // as for a record of its own ID: Modify::setup then leaves the marks alone
  char **pids = RestartRecords::peratom_id(modify), **pstyles = RestartRecords::peratom_style(modify);
  for (int q = 0; q < modify->nfix_restart_peratom; q++)
    if (strcmp(pids[q], ids[r]) == 0 && strcmp(pstyles[q], style) == 0)
      for (int j = 0; j < atom->nlocal; j++) unpack_restart(j, RestartRecords::peratom_index(modify)[q]);
}

/* ----------------------------------------------------------------------
   Per-atom output array, migrated with its atoms.
------------------------------------------------------------------------- */

void FixBGKCollision::grow_arrays(int nmax)
{
  const int old = cell_info ? nmax_old : 0;
  memory->grow(cell_info, nmax, kCellInfoCols, "bgk/collision:cell_info");
  for (int i = old; i < nmax; i++) {
    cell_info[i][0] = -1.0;  // not yet in a collision step
    cell_info[i][1] = -1.0;
    cell_info[i][2] = cell_info[i][3] = cell_info[i][4] = 0.0;
  }
  nmax_old = nmax;
  array_atom = cell_info;
}

// A parcel created during a run (fix insert/*): its solid mass is taken from
// its particle template unless set (see adopt_new_parcel). Atoms created
// between runs (create_atoms) are explicit: their data are set by the input.
// So are all atoms before the fix's first setup: LIGGGHTS' Modify::setup
// then calls set_arrays for every atom of a new fix.
void FixBGKCollision::set_arrays(int i)
{
  if (set_up && update->whichflag != 0) {
    cell_info[i][0] = kNewParcel;
    new_parcels++;
  } else {
    cell_info[i][0] = -1.0;
  }
  cell_info[i][1] = -1.0;
  cell_info[i][2] = cell_info[i][3] = cell_info[i][4] = 0.0;
}

// Called per atom when LIGGGHTS sorts or migrates atoms, in the order of the
// sort's permutation: the rows are addressed from the first (the array is
// contiguous), as loading two row pointers from their random places would
// double the cache misses of a copy.
void FixBGKCollision::copy_arrays(int i, int j, int)
{
  const double *from = cell_info[0] + size_t(i) * kCellInfoCols;
  double *to = cell_info[0] + size_t(j) * kCellInfoCols;
  for (int c = 0; c < kCellInfoCols; c++) to[c] = from[c];
}

int FixBGKCollision::pack_exchange(int i, double *buf)
{
  for (int c = 0; c < kCellInfoCols; c++) buf[c] = cell_info[i][c];
  return kCellInfoCols;
}

int FixBGKCollision::unpack_exchange(int nlocal, double *buf)
{
  for (int c = 0; c < kCellInfoCols; c++) cell_info[nlocal][c] = buf[c];
  if (buf[0] == kNewParcel) new_parcels++;  // inserted on another rank, not yet adopted
  return kCellInfoCols;
}

// per atom in restart files: the count of values (LIGGGHTS' layout), then 1 if marked new
int FixBGKCollision::pack_restart(int i, double *buf)
{
  buf[0] = 2.0;
  buf[1] = cell_info[i][0] == kNewParcel ? 1.0 : 0.0;
  return 2;
}

void FixBGKCollision::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
  if (extra[nlocal][m + 1] > 0.0) {
    cell_info[nlocal][0] = kNewParcel;
    new_parcels++;
  }
}

int FixBGKCollision::size_restart(int)
{
  return 2;
}

int FixBGKCollision::maxsize_restart()
{
  return 2;
}

double FixBGKCollision::memory_usage()
{
  double bytes = double(nmax_old) * kCellInfoCols * sizeof(double);
  bytes += atom_slot.capacity() * sizeof(int);
  bytes += (atom_mass.capacity() + sums.capacity() + fluct.capacity() + state.capacity() + cell_outputs.capacity()) *
      sizeof(double);
  bytes += cells->memory_usage();
  if (exchange) bytes += exchange->memory_usage();
  return bytes;
}
