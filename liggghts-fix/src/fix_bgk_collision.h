/* -*- c++ -*- ----------------------------------------------------------
   fix bgk/collision: the collisional-exchange model of O'Rourke, Zhao &
   Snider, Chem. Eng. Sci. 64 (2009) 1784, for LIGGGHTS 3.8.

   Groups the parcels of each cell (of a global grid, or the CFD cells of
   fix cfd/coupling; cell_map.h) and relaxes parcel velocity, liquid-film
   species masses and film temperature toward the cell's equilibrium with
   the implicit update of Eqs. 53-57, conserving species mass, momentum and
   film enthalpy. Documentation:
   liggghts-fix/doc/fix_bgk_collision.md; the model: docs/model.md.
------------------------------------------------------------------------- */

#ifdef FIX_CLASS

FixStyle(bgk/collision,FixBGKCollision)

#else

#ifndef LMP_FIX_BGK_COLLISION_H
#define LMP_FIX_BGK_COLLISION_H

#include "cell_exchange.h"
#include "cell_map.h"
#include "checked_args.h"
#include "fix.h"

#include <memory>
#include <string>
#include <vector>

namespace BGK {
// Film masses of one parcel: filmMass is a scalar property for one species
// (fix property/atom allows no 1-vectors) and a vector for more.
struct FilmView {
  double *scalar;
  double **rows;
  double *operator[](int i) const { return scalar ? scalar + i : rows[i]; }
};
}  // namespace BGK

namespace LAMMPS_NS {

class FixBGKCollision : public Fix {
 public:
  FixBGKCollision(class LAMMPS *, int, char **);
  ~FixBGKCollision() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void end_of_step() override;
  double compute_vector(int) override;
  void post_create() override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  void grow_arrays(int) override;
  void set_arrays(int) override;
  void copy_arrays(int, int, int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  double memory_usage() override;

 private:
  // what a pass over the cells is for
  enum class Pass { Collide, Measure };

  // Totals of the per-parcel properties over all atoms: stored in the
  // restart record and compared after read_restart, so that a property fix
  // that LIGGGHTS did not restore (another ID) is not taken for real data.
  struct PropertyTotals {
    double natoms = 0.0, count = 0.0, solid = 0.0, temp = 0.0;
    std::vector<double> film;                 // per species
    std::string id_count, id_solid, id_film, id_temp;  // the property fixes' IDs
  };

  // ---- parameters
  std::unique_ptr<BGK::CellMap> cells;  // collision cells: a grid, or the CFD cells of coupled_fix
  BGK::GridCellMap *grid_cells = nullptr;  // cells if a grid, else null
  std::string coupled_fix_id;         // cells coupled: ID of the cfd/coupling fix, else empty
  Fix *coupled_fix = nullptr;         // that fix (found in init)
  double closepack_solids;            // theta_cp,s of Eq. 17
  double k_solid, k_liquid, k_ratio;  // K_S, K_L (Eq. 61) and R (Eq. 36)
  double dry_k_t, dry_k_u;            // K_t, K_u of Eq. 36 for phi = 0 (species 0)
  bool tau_fixed;                     // constant tau_u, tau_t instead of Eq. 13
  double tau_u_fixed, tau_t_fixed;    // their values
  double solid_density;               // rho_s
  double inv_solid_density;           // 1 / rho_s
  int nspecies;                       // NS; 0 = dry parcels, velocity only
  std::vector<std::string> species_names;
  std::vector<double> film_density;   // rho_f,i
  std::vector<double> inv_film_density;  // 1 / rho_f,i
  bool thermal;                       // film temperature by Eq. 57
  std::vector<double> film_cp;        // c_i, h_i = c_i T
  int collide_every;                  // collision step every N time steps
  std::string output_prefix;          // per-cell VTK files, empty = off
  int output_every;

  // ---- per-parcel data, owned by fix property/atom
  class FixPropertyAtom *fix_count, *fix_solid, *fix_film, *fix_temp;

  // ---- per-atom output: cell id, tau_coll, u_eq (values of the last collision step)
  enum class PerAtom { Auto, Yes, No };  // when the collision step writes the array (keyword peratom)
  PerAtom peratom_mode = PerAtom::Auto;
  bool peratom_every_step = false;    // auto: the input may read the array between outputs (set by init)
  double **cell_info;                 // the array; column 0 also marks parcels not yet adopted
  int nmax_old = 0;                   // rows of cell_info
  static constexpr int kCellInfoCols = 5;
  int new_parcels = 0;                // parcels marked by set_arrays/unpack_exchange since the last pass
  bool set_up = false;                // setup() has run once (set_arrays marks new parcels from then on)

  // ---- consistency over runs and restarts
  bool have_box = false;              // grid cells: box of the fix's first run taken
  double fixed_box[6] = {0, 0, 0, 0, 0, 0};  // that box (lo, hi), the grid's frame
  bool check_restart = false;         // compare restart_totals at the next init()
  PropertyTotals restart_totals;      // as recorded in the restart file read

  // ---- work data of one pass, sized once and reused
  std::unique_ptr<BGK::CellExchange> exchange;
  std::vector<int> atom_slot;         // cell slot per local atom (cells->bin), -1 = in no cell
  std::vector<double> atom_mass;      // M_p per local atom (with films; dry parcels: M_s)
  std::vector<double> sums;           // per slot: totals of Eqs. 4-19 (layout S_*), then the map's values
  std::vector<double> fluct;          // per slot: sum N M |u-u_eq|^2, film spread (layout F_*)
  std::vector<double> state;          // per slot: equilibrium and weights (layout Q_*)
  std::vector<double> cell_outputs;   // per slot: values only outputs read (layout O_*)
  unsigned slot_layout = 0;           // cells->layout() the per-slot arrays follow
  int nsums, nstate;                  // values per slot
  int s_film, s_cap, s_map, q_phi;    // offsets of the variable-length parts

  // ---- diagnostics (compute_vector), measured on demand
  bigint diag_step;
  std::vector<double> diag;
  double exchange_traffic = 0.0;      // doubles moved by the cell exchange, last collision step
  double exchange_cells = 0.0;        // cells sent to their owners, last collision step
  double exchange_seconds = 0.0;      // wall time in the cell exchange, all collision steps
  bigint peratom_writes = 0;          // collision steps of this run that wrote the per-atom array

  BGK::FilmView film_view() const;
  double *film_values() const;
  void find_properties();
  void check_fix_order();
  void check_box();
  void check_memory();
  PropertyTotals property_totals();
  void grid_size(int n[3]) const;
  void check_restart_totals();
  void restart_from_other_id();
  void check_parcel_data();
  void sync_parcel(int i, double mass, double volume);
  void adopt_core(int i);
  void adopt_new_parcel(int i);
  [[noreturn]] void bad_position(int i);
  [[noreturn]] void bad_velocity(int slot);
  BGK::Decomposition decomposition() const;
  void run_pass(Pass pass, double dt, const std::string *cell_file = nullptr);
  double cell_states(Pass pass, double dt, bool outputs);
  bool local_stages(Pass pass) const;
  void bin_and_accumulate();
  BGK::LocalParcels local_parcels() const;
  void size_slot_arrays();
  [[noreturn]] void no_memory_for_cells();
  double slot_bytes() const;
  int cell_file_values() const;
  std::string position_problem(int i) const;
  void reference_velocities();
  void accumulate_totals();
  template <int NS, bool THERMAL> void accumulate_totals_for();
  void local_sums(int slot);
  void cell_equilibrium(int slot);
  void velocity_fluctuation(int slot);
  void film_spread();
  void cell_weights(int slot, double dt, bool outputs);
  void relax_parcels();
  template <int NS, bool THERMAL> void relax_parcels_for();
  bool input_may_read_between_outputs() const;
  bool peratom_wanted() const;
  void write_cell_info();
  void measure_globals();
  void write_cells(const std::string &path);
  void reset_cells(bool cleared);
  void clear_sums();
  void clear_slot(int slot);
  // error->all with "fix bgk/collision: " before msg, at the caller's line
  [[noreturn]] void fail(const std::string &msg, BGK::SourceLocation at = BGK::SourceLocation::here());
};

}  // namespace LAMMPS_NS

#endif
#endif
