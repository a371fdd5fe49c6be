// bgk-coupling-peer - a stand-in for either side of the coupling, for tests across
// languages and processes.  DEM role: sends bgkfake::dem_parcels and checks the answers;
// CFD role: answers with bgkfake::cfd_reply.  Run with --help for the options.
// The run's token comes from the environment variable BGK_COUPLING_TOKEN (PROTOCOL.md
// section 5); without it, a tcp endpoint is warned about.
#include <csignal>
#include <cstdlib>
#include <iostream>
#include <thread>

#include "bgkcoupling.hpp"
#include "fake_physics.hpp"

namespace bc = bgkcoupling;

namespace {

struct Options {
  bc::Role role = bc::Role::Dem;                 // side played
  std::string endpoint = "tcp://127.0.0.1:5600";  // base endpoint
  int channel = 0, dem_ranks = 1, cfd_ranks = 1, cfd_rank = 0, interval = 10, exchanges = 5;
  double timeout = 10.0, handshake_timeout = -1.0, dt = 1e-5;
  std::string record, replay, verify = "header", drop_field;
  bool all_interfaces = false;           // allow an endpoint that other machines can reach
  int wire_version = -1;                 // forge this schema version on outgoing messages
  long long corrupt_step = -1, die_step = -1, stall_step = -1;
};

const char* kUsage =
    "usage: bgk-coupling-peer --role dem|cfd [options]\n"
    "  --endpoint E            base endpoint (tcp://host:port -> port+channel, or '{channel}')\n"
    "  --channel C --dem-ranks N --cfd-ranks M --cfd-rank R\n"
    "  --interval K --exchanges X (DEM: number of exchanges) --dt S\n"
    "  --timeout S --handshake-timeout S   (0.1 to 86400 s)\n"
    "  --bind-all-interfaces   allow an endpoint other machines can reach (a wildcard or a network address)\n"
    "  --record DIR | --replay DIR [--verify none|header|exact]\n"
    "  test faults: --wire-version V --drop-field NAME --corrupt-step N --die-step N --stall-step N\n";

[[noreturn]] void usage_error(const std::string& msg) {
  std::cerr << "bgk-coupling-peer: " << msg << "\n" << kUsage;
  std::exit(2);
}

long long to_ll(const std::string& key, const std::string& v) {
  try {
    std::size_t pos = 0;
    const long long r = std::stoll(v, &pos);
    if (pos == v.size()) return r;
  } catch (const std::exception&) {
  }
  usage_error("option " + key + ": '" + v + "' is not an integer");
}
double to_d(const std::string& key, const std::string& v) {
  try {
    std::size_t pos = 0;
    const double r = std::stod(v, &pos);
    if (pos == v.size()) return r;
  } catch (const std::exception&) {
  }
  usage_error("option " + key + ": '" + v + "' is not a number");
}

Options parse(int argc, char** argv) {
  Options o;
  int iarg = 1;
  while (iarg < argc) {
    const std::string k = argv[iarg];
    if (k == "--help" || k == "-h") { std::cout << kUsage; std::exit(0); }
    if (k == "--bind-all-interfaces") { o.all_interfaces = true; ++iarg; continue; }
    if (iarg + 1 >= argc) usage_error("option " + k + " needs a value");
    const std::string v = argv[iarg + 1];
    if (k == "--role") {
      if (v == "dem") o.role = bc::Role::Dem;
      else if (v == "cfd") o.role = bc::Role::Cfd;
      else usage_error("--role: '" + v + "', expected dem or cfd");
    } else if (k == "--endpoint") o.endpoint = v;
    else if (k == "--channel") o.channel = static_cast<int>(to_ll(k, v));
    else if (k == "--dem-ranks") o.dem_ranks = static_cast<int>(to_ll(k, v));
    else if (k == "--cfd-ranks") o.cfd_ranks = static_cast<int>(to_ll(k, v));
    else if (k == "--cfd-rank") o.cfd_rank = static_cast<int>(to_ll(k, v));
    else if (k == "--interval") o.interval = static_cast<int>(to_ll(k, v));
    else if (k == "--exchanges") o.exchanges = static_cast<int>(to_ll(k, v));
    else if (k == "--dt") o.dt = to_d(k, v);
    else if (k == "--timeout") o.timeout = to_d(k, v);
    else if (k == "--handshake-timeout") o.handshake_timeout = to_d(k, v);
    else if (k == "--record") o.record = v;
    else if (k == "--replay") o.replay = v;
    else if (k == "--verify") {
      if (v != "none" && v != "header" && v != "exact") usage_error("--verify: '" + v + "', expected none|header|exact");
      o.verify = v;
    } else if (k == "--wire-version") o.wire_version = static_cast<int>(to_ll(k, v));
    else if (k == "--drop-field") o.drop_field = v;
    else if (k == "--corrupt-step") o.corrupt_step = to_ll(k, v);
    else if (k == "--die-step") o.die_step = to_ll(k, v);
    else if (k == "--stall-step") o.stall_step = to_ll(k, v);
    else usage_error("unknown option '" + k + "'");
    iarg += 2;
  }
  if (!o.record.empty() && !o.replay.empty()) usage_error("--record and --replay exclude each other");
  for (const auto& [key, value] : {std::pair<const char*, double>{"--timeout", o.timeout},
                                   std::pair<const char*, double>{"--handshake-timeout", o.handshake_timeout}}) {
    if (key == std::string("--handshake-timeout") && value < 0) continue;  // not given: the timeout
    if (!(value >= bc::kMinTimeout && value <= bc::kMaxTimeout))
      usage_error(std::string("option ") + key + ": '" + bc::format_g(value) + "': expected seconds in [" +
                  bc::format_g(bc::kMinTimeout) + ", " + bc::format_g(bc::kMaxTimeout) + "]");
  }
  return o;
}

// Wraps a transport to inject faults into outgoing messages (after recording, i.e. on the wire).
class FaultyTransport : public bc::Transport {
 public:
  FaultyTransport(std::unique_ptr<bc::Transport> inner, int wire_version, long long corrupt_step)
      : inner_(std::move(inner)), wire_version_(wire_version), corrupt_step_(corrupt_step) {}
  void send(bc::Buffer b, double timeout) override {
    const auto type = bc::detail::get<std::uint16_t>(b.data(), 6);
    const auto step = bc::detail::get<std::int64_t>(b.data(), 8);
    if (wire_version_ >= 0) {  // forge another version with a valid CRC
      bc::detail::put<std::uint16_t>(b.data(), 4, static_cast<std::uint16_t>(wire_version_));
      const auto crc = bc::crc32(b.data() + bc::kHeaderSize, b.size() - bc::kHeaderSize, bc::crc32(b.data(), bc::kCrcOffset));
      bc::detail::put<std::uint32_t>(b.data(), bc::kCrcOffset, crc);
    }
    if (step == corrupt_step_ && (type == 3 || type == 4) && b.size() > bc::kHeaderSize + 20)
      b.data()[bc::kHeaderSize + 20] ^= 0x40;  // one flipped bit in the payload, CRC left as is
    inner_->send(std::move(b), timeout);
  }
  std::optional<bc::Buffer> recv(double timeout) override { return inner_->recv(timeout); }
  void close() override { inner_->close(); }
  void set_gate(bc::Gate gate) override { inner_->set_gate(std::move(gate)); }

 private:
  std::unique_ptr<bc::Transport> inner_;  ///< real transport
  int wire_version_;                      ///< forged version, -1: none
  long long corrupt_step_;                ///< step whose parcel message is corrupted, -1: none
};

void fault_point(const Options& o, long long step) {
  if (step == o.die_step) {
    std::cerr << "bgk-coupling-peer: --die-step " << step << ": killing myself" << std::endl;
    std::raise(SIGKILL);
  }
  if (step == o.stall_step) {
    std::cerr << "bgk-coupling-peer: --stall-step " << step << ": stalling" << std::endl;
    std::this_thread::sleep_for(std::chrono::hours(1));
  }
}

int run(const Options& o) {
  bc::ChannelConfig cfg;
  cfg.role = o.role;
  cfg.channel = o.channel;
  cfg.dem_ranks = o.dem_ranks;
  cfg.cfd_ranks = o.cfd_ranks;
  cfg.cfd_rank = o.cfd_rank;
  cfg.coupling_interval = o.interval;
  cfg.timeout_s = o.timeout;
  cfg.handshake_timeout_s = o.handshake_timeout;
  cfg.software = "bgk-coupling-peer (C++)";
  cfg.token = bc::token_from_environment();
  if (o.replay.empty()) {
    const std::string problem = bc::exposure(o.endpoint);
    if (!problem.empty() && !o.all_interfaces)
      usage_error("--endpoint " + o.endpoint + ": " + problem +
                  ": expected a loopback host (127.0.0.1, ::1, localhost) or an ipc:// address, or --bind-all-interfaces");
    if (!problem.empty())
      std::cerr << "bgk-coupling-peer: warning: --endpoint " << o.endpoint << ": " << problem
                << " (--bind-all-interfaces): other machines can reach the channel" << std::endl;
    if (!cfg.token && o.endpoint.rfind("tcp://", 0) == 0)
      std::cerr << "bgk-coupling-peer: warning: no " << bc::kTokenVariable
                << ": the CFD side admits whichever process connects to " << o.endpoint << " first" << std::endl;
  }
  const bc::Schema full = bc::default_schema();
  if (!o.drop_field.empty()) {
    auto& fl = cfg.schema.dem_to_cfd;
    const auto it = std::find_if(fl.begin(), fl.end(), [&](const bc::FieldSpec& f) { return f.name == o.drop_field; });
    if (it == fl.end() || it == fl.begin()) usage_error("--drop-field: no droppable field '" + o.drop_field + "'");
    fl.erase(it);
  }
  std::unique_ptr<bc::Transport> t;
  if (!o.replay.empty()) {
    const bc::Verify v = o.verify == "none" ? bc::Verify::None : o.verify == "exact" ? bc::Verify::Exact : bc::Verify::Header;
    t = std::make_unique<bc::ReplayTransport>(o.replay, o.channel, o.role, v);
  } else {
    t = std::make_unique<bc::ZmqTransport>(bc::channel_endpoint(o.endpoint, o.channel), o.role == bc::Role::Cfd,
                                           nullptr, o.all_interfaces);
    if (o.wire_version >= 0 || o.corrupt_step >= 0)
      t = std::make_unique<FaultyTransport>(std::move(t), o.wire_version, o.corrupt_step);
    if (!o.record.empty()) t = std::make_unique<bc::RecordingTransport>(std::move(t), o.record, o.channel, o.role);
  }
  bc::Channel ch(std::move(t), cfg);
  long long exchanges = 0, parcels = 0, inserted = 0, deleted = 0, mismatches = 0;
  try {
    ch.handshake();
    if (o.role == bc::Role::Dem) {
      std::vector<std::int64_t> prev;
      for (int k = 0; k < o.exchanges; ++k) {
        bc::Message m = bgkfake::dem_parcels(full, k, o.channel);
        if (!o.drop_field.empty()) {  // send what the (reduced) local schema says
          auto& cols = m.columns;
          cols.erase(std::remove_if(cols.begin(), cols.end(), [&](const bc::Column& c) { return c.spec.name == o.drop_field; }),
                     cols.end());
        }
        m.step = static_cast<std::int64_t>(k + 1) * o.interval;
        m.time = static_cast<double>(m.step) * o.dt;
        const auto tags = m.i64("tag");
        std::unordered_set<std::int64_t> a(prev.begin(), prev.end()), b(tags.begin(), tags.end());
        for (auto x : tags) inserted += !a.count(x);
        for (auto x : prev) deleted += !b.count(x);
        prev.assign(tags.begin(), tags.end());
        bc::Message req = m;  // keep for checking
        ch.send_parcels(std::move(m));
        fault_point(o, req.step);
        auto rep = ch.recv_parcels();
        if (!rep) { std::cerr << "bgk-coupling-peer: CFD side ended the run at step " << req.step << "\n"; break; }
        mismatches += static_cast<long long>(bgkfake::count_mismatches(full, req, *rep));
        ++exchanges;
        parcels += static_cast<long long>(req.parcel_count());
      }
    } else {
      while (auto req = ch.recv_parcels()) {
        fault_point(o, req->step);
        ch.send_parcels(bgkfake::cfd_reply(ch.schema(), *req));
        ++exchanges;
        parcels += static_cast<long long>(req->parcel_count());
      }
    }
    ch.close();
  } catch (const bc::CouplingError& e) {
    ch.abort(e.what());
    std::cerr << "bgk-coupling-peer: error: " << e.what() << std::endl;
    return 1;
  }
  std::cout << "{\"role\": \"" << bc::role_name(o.role) << "\", \"channel\": " << o.channel << ", \"exchanges\": " << exchanges
            << ", \"parcels\": " << parcels << ", \"inserted\": " << inserted << ", \"deleted\": " << deleted
            << ", \"mismatches\": " << mismatches << "}" << std::endl;
  if (mismatches) {
    std::cerr << "bgk-coupling-peer: error: " << mismatches << " values in the CFD answers differ from the fake physics\n";
    return 1;
  }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  try {
    return run(o);
  } catch (const std::exception& e) {  // configuration errors (bind failure, bad arguments)
    std::cerr << "bgk-coupling-peer: error: " << e.what() << std::endl;
    return 1;
  }
}
