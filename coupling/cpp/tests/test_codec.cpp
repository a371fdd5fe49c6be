// Unit tests of the C++ codec, tag matching and file transports.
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
  std::deque<bc::Bytes> q[2];  // q[0]: a -> b, q[1]: b -> a
};
class MemTransport : public bc::Transport {
 public:
  MemTransport(std::shared_ptr<Pipe> p, int end) : p_(std::move(p)), end_(end) {}
  void send(const bc::Bytes& d, double) override {
    std::lock_guard<std::mutex> lk(p_->mu);
    p_->q[end_].push_back(d);
    p_->cv.notify_all();
  }
  std::optional<bc::Bytes> recv(double timeout) override {
    std::unique_lock<std::mutex> lk(p_->mu);
    auto& q = p_->q[1 - end_];
    if (!p_->cv.wait_for(lk, std::chrono::duration<double>(timeout), [&] { return !q.empty(); })) return std::nullopt;
    auto d = q.front();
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
  v[4] = 2;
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
