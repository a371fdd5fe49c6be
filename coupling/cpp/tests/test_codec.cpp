// Unit tests of the C++ codec, tag matching, file transports, admission and endpoint checks.
#include <gtest/gtest.h>

#include <condition_variable>
#include <deque>
#include <mutex>
#include <thread>
#include <unistd.h>
#include <filesystem>

#include "bgkcoupling.hpp"
#include "fake_physics.hpp"

namespace bc = bgkcoupling;

namespace {

// Two in-memory transports connected back to back, blocking with timeout (for two threads).
struct Pipe {
  std::mutex mu;
  std::condition_variable cv;
  std::deque<bc::Buffer> q[2];  // q[0]: a -> b, q[1]: b -> a
};
class MemTransport : public bc::Transport {
 public:
  MemTransport(std::shared_ptr<Pipe> p, int end) : p_(std::move(p)), end_(end) {}
  void send(bc::Buffer d, double) override {
    std::lock_guard<std::mutex> lk(p_->mu);
    p_->q[end_].push_back(std::move(d));
    p_->cv.notify_all();
  }
  std::optional<bc::Buffer> recv(double timeout) override {
    std::unique_lock<std::mutex> lk(p_->mu);
    auto& q = p_->q[1 - end_];
    if (!p_->cv.wait_for(lk, std::chrono::duration<double>(timeout), [&] { return !q.empty(); })) return std::nullopt;
    auto d = std::move(q.front());
    q.pop_front();
    return d;
  }
  void close() override {}

 private:
  std::shared_ptr<Pipe> p_;  ///< shared queues
  int end_;                  ///< 0 = DEM end, 1 = CFD end
};

bc::ChannelConfig config(bc::Role r) {
  bc::ChannelConfig c;
  c.role = r;
  c.timeout_s = 2.0;
  return c;
}

// CFD side: answer until BYE; `drop_last` removes one parcel from every answer (a protocol violation).
void serve(std::unique_ptr<bc::Transport> t, std::string* error) {
  try {
    bc::Channel cfd(std::move(t), config(bc::Role::Cfd));
    cfd.handshake();
    while (auto req = cfd.recv_parcels()) cfd.send_parcels(bgkfake::cfd_reply(cfd.schema(), *req));
  } catch (const std::exception& e) {
    *error = e.what();
  }
}

// DEM side: k exchanges with the fake parcels; returns the number of mismatching values.
std::size_t drive(std::unique_ptr<bc::Transport> t, int exchanges) {
  bc::Channel dem(std::move(t), config(bc::Role::Dem));
  dem.handshake();
  std::size_t bad = 0;
  for (int k = 0; k < exchanges; ++k) {
    auto m = bgkfake::dem_parcels(dem.schema(), k, 0);
    m.step = 10 * (k + 1);
    const auto req = m;
    dem.send_parcels(std::move(m));
    auto rep = dem.recv_parcels();
    if (!rep) return 1000000;
    EXPECT_EQ(rep->i64("tag"), req.i64("tag"));  // rows back in request order
    bad += bgkfake::count_mismatches(dem.schema(), req, *rep);
  }
  dem.close();
  return bad;
}

bc::Message sample(const bc::Schema& s) {
  auto m = bgkfake::dem_parcels(s, 2, 1);
  m.step = 30; m.time = 3e-4; m.sender_rank = 1; m.channel = 1; m.seq = 7;
  return m;
}

}  // namespace

TEST(Crc32, KnownVector) {
  const std::string s = "123456789";
  EXPECT_EQ(bc::crc32(reinterpret_cast<const std::uint8_t*>(s.data()), s.size()), 0xCBF43926U);
  // incremental == one shot
  const auto* p = reinterpret_cast<const std::uint8_t*>(s.data());
  EXPECT_EQ(bc::crc32(p + 4, 5, bc::crc32(p, 4)), 0xCBF43926U);
}

TEST(Codec, RoundTrip) {
  const auto s = bc::default_schema();
  const auto m = sample(s);
  const auto b = bc::encode(m, &s);
  ASSERT_EQ(b.size(), 64U + m.parcel_count() * 8 * 10);
  const auto d = bc::decode(b, &s);
  EXPECT_EQ(d.step, 30);
  EXPECT_EQ(d.seq, 7U);
  EXPECT_EQ(d.channel, 1);
  EXPECT_EQ(d.i64("tag"), m.i64("tag"));
  EXPECT_EQ(d.f64("position"), m.f64("position"));
  EXPECT_EQ(bc::encode(d, &s), b);
}

TEST(Codec, InPlaceEncodingAndDecodingCopyNothing) {
  const auto s = bc::default_schema();
  auto m = sample(s);
  const bc::Bytes copied = bc::encode(m, &s);
  const std::uint8_t* columns = m.wire.data();
  bc::Buffer wire = bc::encode_in_place(std::move(m), &s);
  EXPECT_EQ(wire.data(), columns);  // header and CRC written into the columns' own buffer
  EXPECT_EQ(wire.bytes(), copied);
  const std::uint8_t* received = wire.data();
  const bc::Message d = bc::decode(std::move(wire), &s);
  EXPECT_EQ(d.wire.data(), received);  // the columns are read where they arrived
  EXPECT_EQ(reinterpret_cast<const std::uint8_t*>(d.f64("position").data()),
            received + bc::kHeaderSize + 8 * d.parcel_count());
  EXPECT_EQ(d.i64("tag"), sample(s).i64("tag"));
  // a message whose values the memory does not align is copied, with the same values
  std::vector<std::uint8_t> odd(copied.size() + 1);
  std::copy(copied.begin(), copied.end(), odd.begin() + 1);
  const bc::Message u = bc::decode(bc::Buffer(std::shared_ptr<void>(), odd.data() + 1, copied.size()), &s);
  EXPECT_NE(u.wire.data(), odd.data() + 1);
  EXPECT_EQ(u.f64("velocity"), d.f64("velocity"));
  // a copy of a message is a copy of its values
  bc::Message c = d;
  c.f64("radius")[0] = 7.0;
  EXPECT_NE(d.f64("radius")[0], 7.0);
  // columns out of wire order (a field dropped) are encoded into a new buffer
  auto r = sample(s);
  r.columns.erase(r.columns.begin() + 1);
  auto reduced = s;
  reduced.dem_to_cfd.erase(reduced.dem_to_cfd.begin() + 1);
  const bc::Bytes expected = bc::encode(r, &reduced);
  const std::uint8_t* before = r.wire.data();
  const bc::Buffer moved = bc::encode_in_place(std::move(r), &reduced);
  EXPECT_NE(moved.data(), before);
  EXPECT_EQ(moved.bytes(), expected);
  EXPECT_EQ(bc::decode(moved, &reduced).f64("velocity"), d.f64("velocity"));
}

TEST(Codec, EveryFlippedBitIsDetected) {
  const auto s = bc::default_schema();
  const auto b = bc::encode(sample(s), &s);
  for (std::size_t i = 0; i < b.size(); i += 7) {
    auto c = b;
    c[i] ^= 0x01;
    EXPECT_THROW(bc::decode(c, &s), bc::ProtocolError) << "byte " << i;
  }
  auto c = b;
  c[200] ^= 0x10;
  try {
    bc::decode(c, &s);
    FAIL() << "no exception";
  } catch (const bc::ChecksumError& e) {
    EXPECT_NE(std::string(e.what()).find("checksum mismatch in DEM_TO_CFD message at step 30"), std::string::npos) << e.what();
  }
}

TEST(Codec, VersionTruncationAndFieldErrors) {
  const auto s = bc::default_schema();
  auto b = bc::encode(sample(s), &s);
  auto v = b;
  v[4] = bc::kSchemaVersion + 1;
  EXPECT_THROW(bc::decode(v, &s), bc::SchemaVersionError);
  EXPECT_THROW(bc::decode(bc::Bytes(b.begin(), b.begin() + 40), &s), bc::ProtocolError);
  EXPECT_THROW(bc::decode(bc::Bytes(b.begin(), b.end() - 8), &s), bc::ProtocolError);
  auto other = s;
  other.dem_to_cfd.pop_back();
  EXPECT_THROW(bc::decode(b, &other), bc::FieldMismatchError);
  try {
    s.check_same(other);
    FAIL() << "no exception";
  } catch (const bc::FieldMismatchError& e) {
    EXPECT_NE(std::string(e.what()).find("dem_to_cfd at index 5: this side has density:f64:1, peer has (none)"),
              std::string::npos) << e.what();
  }
}

TEST(Channel, ExchangeWithInsertionDeletionAndTagMatching) {
  auto pipe = std::make_shared<Pipe>();
  std::string err;
  std::thread cfd(serve, std::make_unique<MemTransport>(pipe, 1), &err);
  EXPECT_EQ(drive(std::make_unique<MemTransport>(pipe, 0), 4), 0U);
  cfd.join();
  EXPECT_EQ(err, "");
}

TEST(Channel, RecordThenReplayAgainstDemAlone) {
  const auto dir = std::filesystem::temp_directory_path() / ("bgkc-gtest-" + std::to_string(::getpid()));
  std::filesystem::remove_all(dir);
  auto pipe = std::make_shared<Pipe>();
  std::string err;
  std::thread cfd(serve, std::make_unique<bc::RecordingTransport>(std::make_unique<MemTransport>(pipe, 1), dir, 0, bc::Role::Cfd), &err);
  EXPECT_EQ(drive(std::make_unique<MemTransport>(pipe, 0), 3), 0U);
  cfd.join();
  ASSERT_EQ(err, "");
  EXPECT_TRUE(std::filesystem::exists(bc::message_path(dir, 0, bc::Role::Dem, 4)));  // HELLO, 3 x parcels, BYE
  EXPECT_EQ(drive(std::make_unique<bc::ReplayTransport>(dir, 0, bc::Role::Dem, bc::Verify::Exact), 3), 0U);
  // a DEM that wants a 4th exchange runs past the end of the recording
  try {
    drive(std::make_unique<bc::ReplayTransport>(dir, 0, bc::Role::Dem, bc::Verify::Header), 4);
    FAIL() << "no exception";
  } catch (const bc::ReplayError& e) {
    EXPECT_NE(std::string(e.what()).find("replay diverges at dem message #4"), std::string::npos) << e.what();
  }
  std::filesystem::remove_all(dir);
}

TEST(Channel, MismatchedFieldsAbortBothSides) {
  auto pipe = std::make_shared<Pipe>();
  std::string err;
  std::thread cfd(serve, std::make_unique<MemTransport>(pipe, 1), &err);
  auto c = config(bc::Role::Dem);
  c.schema.cfd_to_dem[1].name = "kappa";
  bc::Channel dem(std::make_unique<MemTransport>(pipe, 0), c);
  EXPECT_THROW(dem.handshake(), bc::PeerAbortError);  // CFD checks first and aborts with the reason
  cfd.join();
  EXPECT_NE(err.find("field mismatch in cfd_to_dem at index 1: this side has ksl:f64:1, peer has kappa:f64:1"),
            std::string::npos) << err;
}

TEST(Access, EndpointsBeyondLoopbackAreNamed) {
  for (const char* local : {"tcp://127.0.0.1:5600", "tcp://127.5.6.7:1", "tcp://localhost:5600", "tcp://[::1]:5600",
                            "ipc:///tmp/run/ch0", "inproc://x"})
    EXPECT_EQ(bc::exposure(local), "") << local;
  EXPECT_EQ(bc::exposure("tcp://*:5600"), "host '*' is every network interface");
  EXPECT_EQ(bc::exposure("tcp://0.0.0.0:5600"), "host '0.0.0.0' is every network interface");
  EXPECT_EQ(bc::exposure("tcp://[::]:5600"), "host '[::]' is every network interface");
  EXPECT_EQ(bc::exposure("tcp://192.0.2.7:5600"), "host '192.0.2.7' is not a loopback address");
  EXPECT_EQ(bc::exposure("tcp://eth0:5600"), "host 'eth0' is a name or an interface, not a loopback address");
  EXPECT_EQ(bc::exposure("tcp://127.0.0.1:5601;192.0.2.7:5600"), "host '192.0.2.7' is not a loopback address");
  EXPECT_NE(bc::exposure("pgm://eth0;239.192.1.1:5555").find("transport 'pgm'"), std::string::npos);
  EXPECT_THROW(bc::ZmqTransport("tcp://*:5600", true), std::invalid_argument);
}

TEST(Access, PortsOutsideTheirRangeAreNamed) {
  EXPECT_EQ(bc::channel_endpoint("tcp://127.0.0.1:65534", 1), "tcp://127.0.0.1:65535");
  const auto message = [](const std::string& base, int channel) {
    try {
      bc::channel_endpoint(base, channel);
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_EQ(message("tcp://127.0.0.1:99999999999", 0),
            "endpoint 'tcp://127.0.0.1:99999999999': port 99999999999: expected 1 to 65535");
  EXPECT_EQ(message("tcp://127.0.0.1:70000", 0), "endpoint 'tcp://127.0.0.1:70000': port 70000: expected 1 to 65535");
  EXPECT_EQ(message("tcp://127.0.0.1:0", 0), "endpoint 'tcp://127.0.0.1:0': port 0: expected 1 to 65535");
  EXPECT_EQ(message("tcp://127.0.0.1:65535", 2),
            "endpoint 'tcp://127.0.0.1:65535': port 65535 + channel 2 = 65537: expected at most 65535");
}

TEST(Access, TokensAreCheckedAndComparedWithoutNamingThem) {
  const std::string a(32, 'a'), b = std::string(31, 'a') + "b";
  EXPECT_TRUE(bc::same_token(a, a));
  EXPECT_FALSE(bc::same_token(a, b));
  EXPECT_FALSE(bc::same_token(a, a + "a"));
  EXPECT_FALSE(bc::same_token("", a));
  EXPECT_EQ(bc::check_token(a), a);
  try {
    bc::check_token("hushhush-16chars");
    FAIL() << "no exception";
  } catch (const std::invalid_argument& e) {
    EXPECT_EQ(std::string(e.what()).find("hushhush"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("BGK_COUPLING_TOKEN: 16 characters: expected 32 to 1024"), std::string::npos)
        << e.what();
  }
  EXPECT_THROW(bc::check_token(std::string(20, 'x') + " " + std::string(20, 'x')), std::invalid_argument);
}

// A stranger: a raw DEALER that sends one HELLO (with `token`, or none) and keeps its connection open.
struct Stranger {
  zmq::context_t ctx{1};
  zmq::socket_t sock{ctx, zmq::socket_type::dealer};
  Stranger(const std::string& ep, const std::optional<std::string>& token) {
    sock.set(zmq::sockopt::linger, 0);
    sock.connect(ep);
    bc::Entries e{{"schema_version", std::to_string(bc::kSchemaVersion)}, {"role", "dem"}, {"channel", "0"},
                  {"dem_ranks", "1"}, {"coupling_interval", "1"}, {"timeout", "2"}};
    if (token) e.emplace_back("token", *token);
    bc::Message m;
    m.type = bc::MessageType::Hello;
    m.text = bc::format_entries(e);
    const bc::Bytes b = bc::encode(m);
    sock.send(zmq::buffer(b), zmq::send_flags::none);
  }
  /// The text of the ABORT it got back (empty: nothing within 5 s).
  std::string answer() {
    zmq::pollitem_t item{sock.handle(), 0, ZMQ_POLLIN, 0};
    if (zmq::poll(&item, 1, std::chrono::milliseconds(5000)) <= 0) return "";
    zmq::message_t m;
    (void)sock.recv(m);
    const auto* p = static_cast<const std::uint8_t*>(m.data());
    const bc::Message a = bc::decode(bc::Buffer(p, m.size()));
    return a.type == bc::MessageType::Abort ? a.text : std::string("not an ABORT");
  }
};

TEST(Admission, StrangersAreRefusedWithoutTakingThePeersPlace) {
  const auto dir = std::filesystem::temp_directory_path() / ("bgkc-adm-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const std::string ep = "ipc://" + (dir / "ch0").string();
  const std::string token(64, 'c'), stale(64, 'd');
  std::vector<std::string> refusals;
  std::string err;
  std::thread cfd([&] {
    try {
      auto c = config(bc::Role::Cfd);
      c.token = token;
      c.handshake_timeout_s = 20.0;
      c.on_refusal = [&](const std::string& line) { refusals.push_back(line); };
      bc::Channel ch(std::make_unique<bc::ZmqTransport>(ep, true), c);
      ch.handshake();
      EXPECT_EQ(ch.peer_entries().count("token"), 0U);  // never kept where it could be printed
      while (auto req = ch.recv_parcels()) ch.send_parcels(bgkfake::cfd_reply(ch.schema(), *req));
    } catch (const std::exception& e) {
      err = e.what();
    }
  });
  // one after the other (each answer arrives before the next stranger connects); both stay connected
  Stranger none(ep, std::nullopt);
  EXPECT_EQ(none.answer(), "handshake refused by the CFD side of channel 0: its HELLO carries no token, this run requires one");
  Stranger other(ep, stale);
  EXPECT_EQ(other.answer(), "handshake refused by the CFD side of channel 0: its HELLO carries another run's token");
  auto d = config(bc::Role::Dem);
  d.token = token;
  bc::Channel dem(std::make_unique<bc::ZmqTransport>(ep, false), d);
  dem.handshake();
  for (int k = 0; k < 3; ++k) {
    auto m = bgkfake::dem_parcels(dem.schema(), k, 0);
    m.step = k + 1;
    const auto req = m;
    dem.send_parcels(std::move(m));
    auto rep = dem.recv_parcels();
    ASSERT_TRUE(rep.has_value());
    EXPECT_EQ(bgkfake::count_mismatches(dem.schema(), req, *rep), 0U);
  }
  dem.close();
  cfd.join();
  EXPECT_EQ(err, "");
  ASSERT_EQ(refusals.size(), 2U);
  EXPECT_EQ(refusals[0], "channel 0: refused a connection (role 'dem', channel '0'): its HELLO carries no token, this "
                         "run requires one; still waiting for this run's DEM");
  for (const auto& line : refusals) {
    EXPECT_EQ(line.find(token), std::string::npos);
    EXPECT_EQ(line.find(stale), std::string::npos);
  }
  std::filesystem::remove_all(dir);
}
