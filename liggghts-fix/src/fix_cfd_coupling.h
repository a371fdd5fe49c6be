/* -*- c++ -*- ----------------------------------------------------------
   fix cfd/coupling: two-way CFD-DEM coupling of LIGGGHTS 3.8 parcels with a
   CFD solver over the bgkcoupling protocol (coupling/PROTOCOL.md), one
   channel per DEM rank. Documentation: liggghts-fix/doc/fix_cfd_coupling.md.

     fix ID group cfd/coupling every N endpoint ADDR [timeout SECONDS]
         [transport zmq|record DIR|replay DIR] [parcel_count yes|no] [lag 0|1]
         [bind_all_interfaces yes|no]

   The run's token, if any, comes from the environment (BGK_COUPLING_TOKEN)
   and goes into the HELLO (coupling/PROTOCOL.md, section 5).

   Every N steps (and at the first setup) each rank sends its parcels (tag,
   position, velocity, radius, N_p, density) and receives per parcel the
   columns of the per-atom array below. At every step the force
   F = Ksl (u_f - v) + F_explicit is applied per physical particle, the drag
   part with the exponential update of cfd_implicit_drag.h.

   Per-atom array (array_atom, f_ID[1..9] in dumps), values of the last exchange:
     column 0      Ksl          drag coefficient per physical particle [kg/s]
                                (the protocol's parcel total divided by N_p)
     columns 1-3   u_f          gas velocity at the parcel [m/s]
     columns 4-6   F_explicit   explicit force per physical particle [N]
     column 7      cell id      CFD cell of the parcel, -1 = outside the mesh
     column 8      cell volume  volume of that cell [m^3]
   Other fixes (bgk/collision `cells coupled ID`) read columns 7 and 8; keep
   this layout. Parcels created after the last exchange hold zeros (and cell
   id -1) until the next exchange; data are keyed by tag.

   Global vector (f_ID[1..10]):
     1      exchanges done
     2-4    sum N_p (f - F_explicit): drag on all particles at this step [N]
     5-7    sum N_p F_explicit [N]
     8      wall time spent in exchanges so far, max over ranks [s]
     9      parcels sent at the last exchange, all ranks
     10     of those, outside the CFD mesh (cell id -1)
------------------------------------------------------------------------- */

#ifdef FIX_CLASS

FixStyle(cfd/coupling,FixCfdCoupling)

#else

#ifndef LMP_FIX_CFD_COUPLING_H
#define LMP_FIX_CFD_COUPLING_H

#include "fix.h"

#include <cstdint>
#include <deque>
#include <memory>
#include <vector>
#include <string>

namespace bgkcoupling { class Channel; struct Message; }

namespace LAMMPS_NS {

class FixCfdCoupling : public Fix {
 public:
  FixCfdCoupling(class LAMMPS *, int, char **);
  ~FixCfdCoupling() override;
  int setmask() override;
  void init() override;
  void setup(int) override;
  void post_force(int) override;
  void end_of_step() override;
  double compute_vector(int) override;
  void grow_arrays(int) override;
  void copy_arrays(int, int, int) override;
  void set_arrays(int) override;
  int pack_exchange(int, double *) override;
  int unpack_exchange(int, double *) override;
  void write_restart(FILE *) override;
  void restart(char *) override;
  int pack_restart(int, double *) override;
  void unpack_restart(int, int) override;
  int size_restart(int) override;
  int maxsize_restart() override;
  double memory_usage() override;

  // columns of the per-atom array (public: the layout other fixes read)
  enum Column : int { KSL = 0, UF = 1, FEXP = 4, CELL_ID = 7, CELL_VOLUME = 8, NCOLS = 9 };

 private:
  enum class Transport { Zmq, Record, Replay };

  // ---- parameters
  int interval;                        // DEM steps between exchanges (every N)
  std::string endpoint;                // base endpoint ADDR, {channel} or tcp port + rank
  double timeout_s;                    // wait for the peer at most this long
  bool all_interfaces = false;         // an endpoint beyond loopback is allowed (bind_all_interfaces yes)
  Transport transport;                 // zmq, record or replay
  std::string transport_dir;           // DIR of record / replay
  int parcel_count_mode;               // 1 yes, 0 no, -1 if fix parcelCount exists
  int lag = 0;                         // 0: lock step; 1: forces of the previous window's answer

  // ---- coupling state
  std::unique_ptr<bgkcoupling::Channel> channel;  // this rank's channel
  bool handshaken = false;             // handshake done
  bigint last_exchange = -1;           // step of the last exchange, -1 = none
  bool deferred = false;               // the exchange of the last run's final step is due
  class FixPropertyAtom *fix_count;    // parcelCount (N_p), or nullptr
  std::deque<std::vector<double>> np_sent;  // N_p of each parcel of the requests not answered yet
  bool first_answer = true;            // no answer received yet in this process (lag: wait for it)
  std::vector<int> local_of_tag;       // lag: local index of each tag (-1: not on this rank)
  std::vector<int> sent_local;         // local index of each parcel of the last request (kept: no allocation)

  // ---- per-atom data: NCOLS columns, then the tag they belong to
  double **data;
  int nmax_rows = 0;                   // rows allocated
  static constexpr int kStored = NCOLS + 1;

  // ---- diagnostics
  bigint exchanges = 0;                // exchanges done
  double exchange_seconds = 0.0;       // wall time in handshake and exchanges, this rank
  double local_force[6] = {};          // drag (3) and explicit (3) of this rank, last post_force
  double local_counts[2] = {};         // parcels sent / outside the mesh, last exchange
  bigint diag_step = -1;               // step of the reduced values in diag
  double diag[10] = {};                // reduced global vector

  void apply_force(double dt_kick);
  void exchange();
  // n_p: N_p per row as sent (lag), or nullptr: the atoms' own (lock step, with sent_local)
  void store_answer(const bgkcoupling::Message &reply, const double *n_p, const int *sent_local);
  double wrapped(double x, int d) const;  // coordinate d wrapped into a periodic box
  // one parcel about to be sent, one answer received: finite and in range, else fail_local
  void check_sent(std::size_t k, int atom_tag, const double *x, const double *v, double r, double n_p, double rho);
  void check_received(int atom_tag, bigint step, double ksl, const double *uf, const double *fe, std::int64_t cell,
                      double volume);
  void open_channel();
  [[noreturn]] void fail_local(const std::string &msg);
};

}  // namespace LAMMPS_NS

#endif
#endif
