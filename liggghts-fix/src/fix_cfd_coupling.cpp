/* ----------------------------------------------------------------------
   fix cfd/coupling -- see fix_cfd_coupling.h and doc/fix_cfd_coupling.md.
------------------------------------------------------------------------- */

#include "fix_cfd_coupling.h"

#include "cfd_implicit_drag.h"
#include "checked_args.h"

#include "bgkcoupling.hpp"

#include "atom.h"
#include "comm.h"
#include "domain.h"
#include "error.h"
#include "fix_property_atom.h"
#include "memory.h"
#include "modify.h"
#include "update.h"

#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <limits>
#include <vector>

using namespace LAMMPS_NS;
using namespace FixConst;
namespace bc = bgkcoupling;

namespace {

constexpr double kPi = 3.14159265358979323846;
constexpr int kVectorSize = 10;
const char *const kCommand = "fix cfd/coupling";

// the runner's range of coupling.timeout (validation/bgkcfd/_config.py)
const BGK::RealRange kTimeoutRange{bc::kMinTimeout, bc::kMaxTimeout, false, false};

// "invalid" marker of the tag column: no data from an exchange
constexpr double kNoTag = -1.0;

// global restart record: version, simulated time, its step
constexpr double kRestartVersion = 1.0;
constexpr int kRestartValues = 3;

void clear_row(double *row)
{
  for (int c = 0; c < LAMMPS_NS::FixCfdCoupling::NCOLS; c++) row[c] = 0.0;
  row[LAMMPS_NS::FixCfdCoupling::CELL_ID] = -1.0;  // unknown cell, as outside the mesh
  row[LAMMPS_NS::FixCfdCoupling::NCOLS] = kNoTag;
}

}  // namespace

/* ---------------------------------------------------------------------- */

FixCfdCoupling::FixCfdCoupling(LAMMPS *lmp, int narg, char **arg) :
    Fix(lmp, narg, arg), interval(0), timeout_s(30.0), transport(Transport::Zmq), parcel_count_mode(-1),
    fix_count(nullptr), data(nullptr)
{
  BGK::ArgParser parse(error, kCommand);

  if (!atom->radius_flag || !atom->rmass_flag)
    parse.fail("needs per-atom radius and rmass (atom_style sphere or granular)");

  int iarg = 3;
  while (iarg < narg) {
    const std::string key = arg[iarg];
    if (key == "every") {
      parse.need(iarg, narg, 1, "every", "N");
      interval = parse.integer("every N", arg[iarg + 1], 1, std::numeric_limits<int>::max());
      iarg += 2;
    } else if (key == "endpoint") {
      parse.need(iarg, narg, 1, "endpoint", "ADDR");
      endpoint = arg[iarg + 1];
      iarg += 2;
    } else if (key == "timeout") {
      parse.need(iarg, narg, 1, "timeout", "SECONDS");
      timeout_s = parse.real("timeout SECONDS", arg[iarg + 1], kTimeoutRange);
      iarg += 2;
    } else if (key == "bind_all_interfaces") {
      parse.need(iarg, narg, 1, "bind_all_interfaces", "yes | no");
      const std::string v = arg[iarg + 1];
      if (v == "yes") all_interfaces = true;
      else if (v == "no") all_interfaces = false;
      else parse.fail("bind_all_interfaces = '" + v + "': expected 'yes' or 'no'");
      iarg += 2;
    } else if (key == "transport") {
      parse.need(iarg, narg, 1, "transport", "zmq | record DIR | replay DIR");
      const std::string mode = arg[iarg + 1];
      if (mode == "zmq") {
        transport = Transport::Zmq;
        iarg += 2;
      } else if (mode == "record" || mode == "replay") {
        parse.need(iarg, narg, 2, "transport", (mode + " DIR").c_str());
        transport = mode == "record" ? Transport::Record : Transport::Replay;
        transport_dir = arg[iarg + 2];
        if (transport_dir.empty()) parse.fail("transport " + mode + ": DIR is empty");
        iarg += 3;
      } else {
        parse.fail("transport = '" + mode + "': expected 'zmq', 'record DIR' or 'replay DIR'");
      }
    } else if (key == "lag") {
      parse.need(iarg, narg, 1, "lag", "0 | 1");
      lag = parse.integer("lag", arg[iarg + 1], 0, 1);
      iarg += 2;
    } else if (key == "parcel_count") {
      parse.need(iarg, narg, 1, "parcel_count", "yes | no");
      const std::string v = arg[iarg + 1];
      if (v == "yes") parcel_count_mode = 1;
      else if (v == "no") parcel_count_mode = 0;
      else parse.fail("parcel_count = '" + v + "': expected 'yes' or 'no'");
      iarg += 2;
    } else {
      parse.fail("unknown keyword '" + key + "'");
    }
  }
  if (interval == 0) parse.fail("keyword 'every N' is required (DEM steps between exchanges)");
  if (endpoint.empty() && transport != Transport::Replay)
    parse.fail("keyword 'endpoint ADDR' is required (e.g. tcp://127.0.0.1:5600 or ipc:///tmp/run/ch{channel})");

  open_channel();

  nevery = interval;  // end_of_step: exchange steps only
  time_depend = 1;
  create_attribute = 1;
  restart_global = 1;
  restart_peratom = 1;
  vector_flag = 1;
  size_vector = kVectorSize;
  global_freq = 1;
  extvector = -1;
  extlist = new int[kVectorSize]{0, 1, 1, 1, 1, 1, 1, 0, 1, 1};
  peratom_flag = 1;
  size_peratom_cols = NCOLS;
  peratom_freq = 1;

  grow_arrays(atom->nmax);
  atom->add_callback(0);
  atom->add_callback(1);
}

FixCfdCoupling::~FixCfdCoupling()
{
  channel.reset();  // sends BYE (best effort, at most 1 s) and closes the socket
  atom->delete_callback(id, 0);
  atom->delete_callback(id, 1);
  memory->destroy(data);
  delete[] extlist;
}

int FixCfdCoupling::setmask()
{
  return POST_FORCE | END_OF_STEP;
}

/* ----------------------------------------------------------------------
   Errors. The coupling runs rank by rank, so its failures are local:
   error->one, after printing the message on stderr (LIGGGHTS shows
   error->one only where a screen is open, i.e. on rank 0).
------------------------------------------------------------------------- */

void FixCfdCoupling::fail_local(const std::string &msg)
{
  const std::string full = std::string(kCommand) + " (channel " + std::to_string(comm->me) + "): " + msg;
  // tell the CFD side at once (the abort flushes before MPI_Abort ends us)
  if (channel) channel->abort(msg);
  if (!screen) {
    fprintf(stderr, "ERROR on proc %d: %s\n", comm->me, full.c_str());
    fflush(stderr);
  }
  BGK::fail_one(error, full);
}

void FixCfdCoupling::open_channel()
{
  bc::ChannelConfig cfg;
  cfg.role = bc::Role::Dem;
  cfg.channel = comm->me;
  cfg.dem_ranks = comm->nprocs;
  cfg.coupling_interval = interval;
  cfg.lag = lag;
  cfg.timeout_s = timeout_s;
  cfg.handshake_timeout_s = timeout_s;
  cfg.software = "LIGGGHTS 3.8 fix cfd/coupling";
  try {
    cfg.token = bc::token_from_environment();
  } catch (const std::invalid_argument &e) {
    BGK::ArgParser(error, kCommand).fail(std::string("environment: ") + e.what());
  }
  try {
    std::unique_ptr<bc::Transport> t;
    if (transport == Transport::Replay) {
      t = std::make_unique<bc::ReplayTransport>(transport_dir, comm->me, bc::Role::Dem, bc::Verify::Header);
    } else {
      std::string ep;
      try {
        ep = bc::channel_endpoint(endpoint, comm->me);
      } catch (const std::invalid_argument &e) {
        BGK::ArgParser(error, kCommand).fail(e.what());
      }
      // every rank's endpoint differs in its port only: rank 0 speaks for all
      const std::string reach = bc::exposure(ep);
      if (!reach.empty() && !all_interfaces)
        BGK::ArgParser(error, kCommand)
            .fail("endpoint = '" + endpoint + "': " + reach + ", so parcel data and the run's token would cross "
                  "the network: expected a loopback host (127.0.0.1, ::1, localhost) or an ipc:// address, or "
                  "the keyword 'bind_all_interfaces yes'");
      if (comm->me == 0 && !reach.empty()) {
        const std::string msg = std::string(kCommand) + ": endpoint " + endpoint + ": " + reach +
            " (bind_all_interfaces yes): parcel data cross the network unencrypted";
        error->warning(FLERR, msg.c_str());
      }
      if (comm->me == 0 && !cfg.token && ep.rfind("tcp://", 0) == 0) {
        const std::string msg = std::string(kCommand) + ": no " + bc::kTokenVariable + " in the environment: the "
            "CFD side admits whichever process connects to " + endpoint + " first (bgkcfd run-coupled sets it)";
        error->warning(FLERR, msg.c_str());
      }
      t = std::make_unique<bc::ZmqTransport>(ep, /*bind=*/false, nullptr, all_interfaces);
      if (transport == Transport::Record)
        t = std::make_unique<bc::RecordingTransport>(std::move(t), transport_dir, comm->me, bc::Role::Dem);
    }
    channel = std::make_unique<bc::Channel>(std::move(t), cfg);
  } catch (const bc::ReplayError &e) {
    fail_local(std::string("transport replay: ") + e.what());  // ranks may differ: error->one
  } catch (const std::exception &e) {
    fail_local(std::string("cannot open the channel: ") + e.what());
  }
}

/* ---------------------------------------------------------------------- */

void FixCfdCoupling::init()
{
  Fix *f = modify->find_fix_property("parcelCount", "property/atom", "scalar", 0, 0, kCommand, false);
  fix_count = static_cast<FixPropertyAtom *>(f);
  if (parcel_count_mode == 1 && !fix_count)
    BGK::ArgParser(error, kCommand)
        .fail("parcel_count yes needs per-atom property 'parcelCount' (scalar), define it with e.g. "
              "'fix pc all property/atom parcelCount scalar yes no no 1'");
  if (parcel_count_mode == 0) fix_count = nullptr;

  // forces added after this fix are explicit, outside the exponential update
  std::string later;
  bool after = false;
  for (int k = 0; k < modify->nfix; k++) {
    if (modify->fix[k] == this) after = true;
    else if (after && (modify->fmask[k] & POST_FORCE)) later += std::string(" ") + modify->fix[k]->id;
  }
  if (!later.empty() && comm->me == 0) {
    const std::string msg = std::string(kCommand) + ": fixes defined after it add forces in post_force (" +
        later.substr(1) + "); they are integrated explicitly, outside the implicit drag. Define " + id +
        " after them for a stiff drag";
    error->warning(FLERR, msg.c_str());
  }
}

void FixCfdCoupling::setup(int)
{
  if (!(update->dt > 0.0)) BGK::ArgParser(error, kCommand).fail("the time step must be > 0");
  // handshake and first exchange, or the exchange deferred from the last
  // step of the previous run (see end_of_step)
  if (last_exchange < 0 || deferred) exchange();
  deferred = false;
  apply_force(0.5 * update->dt);      // this force makes the first half kick only
}

void FixCfdCoupling::post_force(int)
{
  apply_force(update->dt);
}

// The exchange of a run's last step would answer for steps that may never
// come: it waits for the next run's setup. So a CFD run of W windows gets
// exactly W requests from a DEM run of W windows, and both end together.
void FixCfdCoupling::end_of_step()
{
  if (update->ntimestep == last_exchange) return;
  if (update->ntimestep == update->laststep) deferred = true;
  else exchange();
}

/* ----------------------------------------------------------------------
   F = Ksl (u_f - v) + F_explicit per physical particle, drag implicit.
   dt_kick: time over which this force acts on the velocity before the
   next post_force (dt between steps, dt/2 at setup); see
   cfd_implicit_drag.h. The forces already in f (pairs, fixes before this
   one) are taken into the exponential update with F_explicit.
------------------------------------------------------------------------- */

void FixCfdCoupling::apply_force(double dt_kick)
{
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const int *tag = atom->tag;
  const double *rmass = atom->rmass;
  double **v = atom->v;
  double **f = atom->f;
  const double *count = fix_count ? fix_count->vector_atom : nullptr;
  for (double &x : local_force) x = 0.0;

  for (int i = 0; i < nlocal; i++) {
    if (!(mask[i] & groupbit)) continue;
    double *row = data[i];
    if (row[NCOLS] != double(tag[i])) {  // created since the last exchange
      clear_row(row);
      continue;
    }
    const double m = rmass[i];
    const BGK::DragWeights w = BGK::drag_weights(row[KSL] * dt_kick / m);
    const double n_p = count ? count[i] : 1.0;
    for (int d = 0; d < 3; d++) {
      const double f_exp = row[FEXP + d];
      const double fc = m / dt_kick * w.relax * (row[UF + d] - v[i][d]) + w.phi * f_exp + (w.phi - 1.0) * f[i][d];
      f[i][d] += fc;
      local_force[d] += n_p * (fc - f_exp);
      local_force[3 + d] += n_p * f_exp;
    }
  }
}

// Atoms may sit outside a periodic box until LIGGGHTS re-neighbors; the CFD
// mesh covers the box only, so positions are sent wrapped into it.
double FixCfdCoupling::wrapped(double x, int d) const
{
  const int periodic[3] = {domain->xperiodic, domain->yperiodic, domain->zperiodic};
  if (!periodic[d]) return x;
  if (x < domain->boxlo[d]) return x + domain->prd[d];
  if (x >= domain->boxhi[d]) return x - domain->prd[d];
  return x;
}

/* ----------------------------------------------------------------------
   Values crossing the coupling are checked on both sides before any
   arithmetic uses them: a bad one ends the run with ABORT (which names it
   to the peer too) instead of NaN parcels or a trap in the drag law.
------------------------------------------------------------------------- */

namespace {

// faster than light is not a parcel or gas velocity: a corrupt or runaway value
constexpr double kSpeedOfLight = 299792458.0;

bool finite3(const double *v)
{
  return std::isfinite(v[0]) && std::isfinite(v[1]) && std::isfinite(v[2]);
}

// finite and slower than light, with no arithmetic on a NaN or on a value whose square overflows
bool below_light(const double *v)
{
  for (int d = 0; d < 3; d++)
    if (!std::isfinite(v[d]) || std::fabs(v[d]) >= kSpeedOfLight) return false;
  return v[0] * v[0] + v[1] * v[1] + v[2] * v[2] < kSpeedOfLight * kSpeedOfLight;
}

// what the CFD side accepts as a parcel (zmqParcelSource::checkRequest): outside these the drag
// law or the gas solve would overflow
constexpr double kMinRadius = 1e-9, kMaxRadius = 1.0, kMaxParticles = 1e20, kMaxDensity = 1e5;

// what check_sent accepts, without a word of the message it would build (the common case)
inline bool sent_ok(const double *x, const double *v, double r, double n_p, double rho)
{
  return finite3(x) && below_light(v) && std::isfinite(r) && r >= kMinRadius && r <= kMaxRadius &&
         std::isfinite(n_p) && n_p > 0.0 && n_p <= kMaxParticles && std::isfinite(rho) && rho > 0.0 &&
         rho <= kMaxDensity;
}

// what check_received accepts
inline bool received_ok(double ksl, const double *uf, const double *fe, std::int64_t cell, double volume)
{
  return std::isfinite(ksl) && ksl >= 0.0 && finite3(uf) && below_light(uf) && finite3(fe) && cell >= -1 &&
         (cell < 0 || (std::isfinite(volume) && volume > 0.0));
}

std::string text3(const double *v)
{
  return BGK::format_real(v[0]) + " " + BGK::format_real(v[1]) + " " + BGK::format_real(v[2]);
}

}  // namespace

void FixCfdCoupling::check_sent(std::size_t, int atom_tag, const double *x, const double *v, double r,
                                double n_p, double rho)
{
  std::string what;
  if (!finite3(x)) what = "position = " + text3(x) + ", expected finite numbers";
  else if (!below_light(v)) what = "velocity = " + text3(v) + ", expected finite numbers, slower than light";
  else if (!(std::isfinite(r) && r >= kMinRadius && r <= kMaxRadius))
    what = "radius = " + BGK::format_real(r) + ", expected a radius from 1e-09 to 1 m";
  else if (!(std::isfinite(n_p) && n_p > 0.0 && n_p <= kMaxParticles))
    what = "parcelCount = " + BGK::format_real(n_p) + ", expected a number > 0 and <= 1e+20";
  else if (!(std::isfinite(rho) && rho > 0.0 && rho <= kMaxDensity))
    what = "density = " + BGK::format_real(rho) + ", expected a density > 0 and <= 1e+05 kg/m^3";
  else return;
  fail_local("atom " + std::to_string(atom_tag) + " at step " + std::to_string(update->ntimestep) + ": " + what +
             " (not sent to the CFD side)");
}

void FixCfdCoupling::check_received(int atom_tag, bigint step, double ksl, const double *uf, const double *fe,
                                    std::int64_t cell, double volume)
{
  std::string what;
  if (!(std::isfinite(ksl) && ksl >= 0.0)) what = "Ksl = " + BGK::format_real(ksl) + ": expected a finite number >= 0";
  else if (!(finite3(uf) && below_light(uf)))
    what = "gas_velocity = " + text3(uf) + ": expected finite numbers, slower than light";
  else if (!finite3(fe)) what = "explicit_force = " + text3(fe) + ": expected finite numbers";
  else if (cell < -1) what = "cell_id = " + std::to_string(cell) + ": expected -1 (outside) or a cell index >= 0";
  else if (cell >= 0 && !(std::isfinite(volume) && volume > 0.0))
    what = "cell_volume = " + BGK::format_real(volume) + " for cell " + std::to_string(cell) +
           ": expected a finite number > 0";
  else return;
  fail_local("the CFD peer sent " + what + " for atom " + std::to_string(atom_tag) + " at step " +
             std::to_string(step));
}

/* ----------------------------------------------------------------------
   One exchange on this rank's channel: the handshake first time, then the
   parcels of the group out and their CFD data back, matched by tag.
------------------------------------------------------------------------- */

void FixCfdCoupling::exchange()
{
  const auto start = std::chrono::steady_clock::now();
  const bigint step = update->ntimestep;
  const int nlocal = atom->nlocal;
  const int *mask = atom->mask;
  const int *tag = atom->tag;
  double **x = atom->x;
  double **v = atom->v;
  const double *radius = atom->radius;
  const double *rmass = atom->rmass;
  const double *density = atom->density_flag ? atom->density : nullptr;
  const double *count = fix_count ? fix_count->vector_atom : nullptr;

  std::vector<int> &local = sent_local;
  local.clear();
  for (int i = 0; i < nlocal; i++) {
    if (mask[i] & groupbit) local.push_back(i);
    else clear_row(data[i]);
  }
  const std::size_t n = local.size();
  const bool periodic[3] = {domain->xperiodic != 0, domain->yperiodic != 0, domain->zperiodic != 0};

  std::string stage = "handshake";
  try {
    if (!handshaken) {
      channel->handshake();
      handshaken = true;
    }
    stage = "exchange";
    // every value of the request is written below: no zero-fill
    bc::Message m = channel->make_parcels(n, bc::Fill::None);
    m.step = step;
    m.time = update->get_cur_time();
    const auto c_tag = m.i64("tag");
    const auto c_x = m.f64("position");
    const auto c_v = m.f64("velocity");
    const auto c_r = m.f64("radius");
    const auto c_np = m.f64("n_p");
    const auto c_rho = m.f64("density");
    for (std::size_t k = 0; k < n; k++) {
      const int i = local[k];
      c_tag[k] = tag[i];
      for (int d = 0; d < 3; d++) {
        c_x[3 * k + d] = periodic[d] ? wrapped(x[i][d], d) : x[i][d];
        c_v[3 * k + d] = v[i][d];
      }
      c_r[k] = radius[i];
      c_np[k] = count ? count[i] : 1.0;
      c_rho[k] = density ? density[i] : rmass[i] / (4.0 / 3.0 * kPi * radius[i] * radius[i] * radius[i]);
      if (!sent_ok(&c_x[3 * k], &c_v[3 * k], c_r[k], c_np[k], c_rho[k]))
        check_sent(k, tag[i], &c_x[3 * k], &c_v[3 * k], c_r[k], c_np[k], c_rho[k]);
    }
    // lag: N_p as sent, for the answer that comes a window later; lock
    // step: the atoms' own, unchanged until the answer
    if (lag) np_sent.emplace_back(c_np.begin(), c_np.end());
    channel->send_parcels(std::move(m));
    // lock step: the answer to this request; lag 1: the answer to the
    // previous one (the CFD solves this window meanwhile), except at the
    // first exchange of a run, which has nothing older to use
    const std::size_t ahead = first_answer ? 0 : std::size_t(lag);
    while (channel->outstanding() > ahead) {
      std::optional<bc::Message> reply = channel->recv_parcels();
      if (!reply)
        fail_local("the CFD peer ended the coupling (BYE) at step " + std::to_string(step) +
                   " while the DEM run goes on");
      if (lag) {
        store_answer(*reply, np_sent.front().data(), nullptr);
        np_sent.pop_front();
      } else {
        store_answer(*reply, nullptr, local.data());
      }
      first_answer = false;
    }
    local_counts[0] = double(n);
  } catch (const bc::PeerTimeoutError &e) {
    if (!handshaken)
      fail_local("handshake failed, no CFD peer answered (not started, dead, or listening elsewhere than '" +
                 endpoint + "'): " + e.what());
    fail_local(std::string("exchange failed, the CFD peer is dead or stalled: ") + e.what());
  } catch (const bc::ChecksumError &e) {
    fail_local(stage + " failed, corrupt message from the CFD peer: " + e.what());
  } catch (const bc::SchemaVersionError &e) {
    fail_local(stage + " failed, the CFD peer speaks another protocol version: " + e.what());
  } catch (const bc::FieldMismatchError &e) {
    fail_local(stage + " failed, the CFD peer exchanges other fields: " + e.what());
  } catch (const bc::HandshakeError &e) {
    fail_local(stage + " failed, this run and the CFD peer disagree: " + e.what());
  } catch (const bc::PeerAbortError &e) {
    fail_local(stage + " failed, the CFD peer aborted (its message; 'here' is the CFD side): " + e.reason());
  } catch (const bc::ReplayError &e) {
    fail_local(stage + " failed, the replay of '" + transport_dir + "' does not match this run: " + e.what());
  } catch (const bc::CouplingError &e) {
    fail_local(stage + " failed: " + e.what());
  } catch (const std::exception &e) {
    fail_local(stage + " failed: " + e.what());
  }

  exchanges++;
  last_exchange = step;
  exchange_seconds += std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  diag_step = -1;
}

/* ----------------------------------------------------------------------
   The answer to one request into the per-atom rows. Row k answers the
   k-th parcel of that request: its local index is sent_local[k] when the
   atoms have not moved since (lock step), else found by tag (lag: atoms
   deleted since are skipped, atoms that left this rank get their answer
   on the other rank's channel next time and keep their row until then).
------------------------------------------------------------------------- */

void FixCfdCoupling::store_answer(const bgkcoupling::Message &reply, const double *n_p, const int *sent_local)
{
  const int *tag = atom->tag;
  const auto r_tag = reply.i64("tag");
  const auto r_ksl = reply.f64("ksl");
  const auto r_uf = reply.f64("gas_velocity");
  const auto r_fe = reply.f64("explicit_force");
  const auto r_cell = reply.i64("cell_id");
  const auto r_vol = reply.f64("cell_volume");
  const std::size_t n = r_tag.size();
  if (!sent_local) {
    // local index of every tag of this rank, in a table indexed by tag
    const int nlocal = atom->nlocal;
    int tag_max = 0;
    for (int i = 0; i < nlocal; i++) tag_max = std::max(tag_max, tag[i]);
    for (std::size_t k = 0; k < n; k++) tag_max = std::max<std::int64_t>(tag_max, r_tag[k]);
    local_of_tag.assign(std::size_t(tag_max) + 1, -1);
    for (int i = 0; i < nlocal; i++)
      if (atom->mask[i] & groupbit) local_of_tag[tag[i]] = i;
  }
  const double *count = fix_count ? fix_count->vector_atom : nullptr;
  double outside = 0.0;
  for (std::size_t k = 0; k < n; k++) {
    const int i = sent_local ? sent_local[k] : local_of_tag[std::size_t(r_tag[k])];
    if (!received_ok(r_ksl[k], &r_uf[3 * k], &r_fe[3 * k], r_cell[k], r_vol[k]))
      check_received(int(r_tag[k]), reply.step, r_ksl[k], &r_uf[3 * k], &r_fe[3 * k], r_cell[k], r_vol[k]);
    if (r_cell[k] < 0) outside += 1.0;
    if (i < 0) continue;  // deleted or moved to another rank since the request
    double *row = data[i];
    // the protocol carries parcel totals (PROTOCOL.md); an atom is one particle
    // (N_p as sent: n_p[k], or, in lock step, the atom's, unchanged since)
    const double per_particle = 1.0 / (n_p ? n_p[k] : count ? count[i] : 1.0);
    row[KSL] = r_ksl[k] * per_particle;
    for (int d = 0; d < 3; d++) {
      row[UF + d] = r_uf[3 * k + d];
      row[FEXP + d] = r_fe[3 * k + d] * per_particle;
    }
    row[CELL_ID] = double(r_cell[k]);
    row[CELL_VOLUME] = r_vol[k];
    row[NCOLS] = double(tag[i]);
  }
  local_counts[1] = outside;
}

/* ---------------------------------------------------------------------- */

double FixCfdCoupling::compute_vector(int k)
{
  if (diag_step != update->ntimestep) {
    double local[8], total[8];
    for (int j = 0; j < 6; j++) local[j] = local_force[j];
    local[6] = local_counts[0];
    local[7] = local_counts[1];
    MPI_Allreduce(local, total, 8, MPI_DOUBLE, MPI_SUM, world);
    double seconds = 0.0;
    MPI_Allreduce(&exchange_seconds, &seconds, 1, MPI_DOUBLE, MPI_MAX, world);
    diag[0] = double(exchanges);
    for (int j = 0; j < 6; j++) diag[1 + j] = total[j];
    diag[7] = seconds;
    diag[8] = total[6];
    diag[9] = total[7];
    diag_step = update->ntimestep;
  }
  return diag[k];
}

/* ----------------------------------------------------------------------
   Per-atom data: grown, copied, migrated and restarted with the atoms.
------------------------------------------------------------------------- */

void FixCfdCoupling::grow_arrays(int nmax)
{
  const int old = data ? nmax_rows : 0;
  memory->grow(data, nmax, kStored, "cfd/coupling:data");
  for (int i = old; i < nmax; i++) clear_row(data[i]);
  nmax_rows = nmax;
  array_atom = data;
}

void FixCfdCoupling::copy_arrays(int i, int j, int)
{
  for (int c = 0; c < kStored; c++) data[j][c] = data[i][c];
}

void FixCfdCoupling::set_arrays(int i)
{
  clear_row(data[i]);
}

int FixCfdCoupling::pack_exchange(int i, double *buf)
{
  for (int c = 0; c < kStored; c++) buf[c] = data[i][c];
  return kStored;
}

int FixCfdCoupling::unpack_exchange(int nlocal, double *buf)
{
  for (int c = 0; c < kStored; c++) data[nlocal][c] = buf[c];
  return kStored;
}

/* ----------------------------------------------------------------------
   Global restart: the simulated time. LIGGGHTS 3.8's restart files keep
   the step but not the time (update->atime), so a restarted run would send
   time 0 at step N and the CFD side, restarted at N dt, would refuse it.
------------------------------------------------------------------------- */

void FixCfdCoupling::write_restart(FILE *fp)
{
  if (comm->me != 0) return;
  const double list[kRestartValues] = {kRestartVersion, update->get_cur_time(), double(update->ntimestep)};
  int size = kRestartValues * sizeof(double);
  fwrite(&size, sizeof(int), 1, fp);
  fwrite(list, sizeof(double), kRestartValues, fp);
}

void FixCfdCoupling::restart(char *buf)
{
  const double *list = reinterpret_cast<const double *>(buf);
  if (list[0] != kRestartVersion)
    BGK::ArgParser(error, kCommand).fail("restart file written by an incompatible version of this fix");
  // the time at the restart step (the same step unless the restart file was
  // read after other runs), and LIGGGHTS' clock set to it
  update->atime = list[1] + double(update->ntimestep - bigint(list[2])) * update->dt;
  update->atimestep = update->ntimestep;
}

int FixCfdCoupling::pack_restart(int i, double *buf)
{
  buf[0] = kStored + 1;
  for (int c = 0; c < kStored; c++) buf[c + 1] = data[i][c];
  return kStored + 1;
}

void FixCfdCoupling::unpack_restart(int nlocal, int nth)
{
  double **extra = atom->extra;
  int m = 0;
  for (int k = 0; k < nth; k++) m += static_cast<int>(extra[nlocal][m]);
  m++;
  for (int c = 0; c < kStored; c++) data[nlocal][c] = extra[nlocal][m++];
}

int FixCfdCoupling::size_restart(int)
{
  return kStored + 1;
}

int FixCfdCoupling::maxsize_restart()
{
  return kStored + 1;
}

double FixCfdCoupling::memory_usage()
{
  return double(nmax_rows) * kStored * sizeof(double) +
         double(sent_local.capacity() + local_of_tag.capacity()) * sizeof(int);
}
