// bgkcoupling/transport.hpp - transport interface, file recording and replay.
// Directory layout (PROTOCOL.md, File transport):
//   <dir>/channel-<CCCC>/<sender>/<NNNNNNNN>.bgkc   sender = dem | cfd
#pragma once

#include <cstdio>
#include <filesystem>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <regex>
#include <string>

#include "codec.hpp"

namespace bgkcoupling {

/// Judges the first message of each connection to a binding transport: std::nullopt admits
/// the connection as the channel's peer (only while there is none); bytes refuse it: they are
/// sent back to that connection (an ABORT saying why), and everything else it sends is dropped.
using Gate = std::function<std::optional<Buffer>(const Buffer&)>;

/// Moves whole encoded messages of one channel. A message is handed over with its buffer
/// (send) and comes back in one (recv), so that a transport can pass the bytes on without
/// copying them.
class Transport {
 public:
  virtual ~Transport() = default;
  /// Send one message; throw PeerTimeoutError if impossible within timeout_s.
  virtual void send(Buffer data, double timeout_s) = 0;
  /// Receive one message; std::nullopt if nothing arrived within timeout_s.
  virtual std::optional<Buffer> recv(double timeout_s) = 0;
  /// Release resources; never blocks.
  virtual void close() = 0;
  /// Judge the connections with `gate` (a transport whose peer is whoever connects, i.e.
  /// ZmqTransport binding). Others have no strangers to refuse: replay ignores it.
  virtual void set_gate(Gate) {}
};

enum class Role { Dem, Cfd };
inline const char* role_name(Role r) { return r == Role::Dem ? "dem" : "cfd"; }
inline Role peer_of(Role r) { return r == Role::Dem ? Role::Cfd : Role::Dem; }

inline std::string format_g(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%g", v);
  return buf;
}

/// Endpoint of a channel: "{channel}" replaced, or tcp://host:port -> port + channel (ports 1..65535).
inline std::string channel_endpoint(const std::string& base, int channel) {
  if (channel < 0) throw std::invalid_argument("channel " + std::to_string(channel) + ": expected >= 0");
  const auto pos = base.find("{channel}");
  if (pos != std::string::npos) return base.substr(0, pos) + std::to_string(channel) + base.substr(pos + 9);
  static const std::regex tcp(R"((tcp://.*):(\d+))");
  std::smatch m;
  if (!std::regex_match(base, m, tcp))
    throw std::invalid_argument("endpoint '" + base + "': expected tcp://host:port or a '{channel}' placeholder");
  // at most 5 digits: std::stoi of a longer number throws out_of_range ("stoi")
  const std::string digits = m[2].str();
  const long port = digits.size() <= 5 ? std::stol(digits) : 0;
  if (port < 1 || port > 65535)
    throw std::invalid_argument("endpoint '" + base + "': port " + digits + ": expected 1 to 65535");
  if (port + channel > 65535)
    throw std::invalid_argument("endpoint '" + base + "': port " + digits + " + channel " + std::to_string(channel) +
                                " = " + std::to_string(port + channel) + ": expected at most 65535");
  return m[1].str() + ":" + std::to_string(port + channel);
}

/// Path of the index-th message (0-based) sent by `sender` on `channel`.
inline std::filesystem::path message_path(const std::filesystem::path& dir, int channel, Role sender, std::uint64_t index) {
  char ch[32], ix[32];
  std::snprintf(ch, sizeof ch, "channel-%04d", channel);
  std::snprintf(ix, sizeof ix, "%08llu.bgkc", static_cast<unsigned long long>(index));
  return dir / ch / role_name(sender) / ix;
}

namespace detail {
inline Buffer read_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary | std::ios::ate);
  if (!in) throw CouplingError("cannot read " + p.string());
  Buffer b(static_cast<std::size_t>(in.tellg()));
  in.seekg(0);
  in.read(reinterpret_cast<char*>(b.data()), static_cast<std::streamsize>(b.size()));
  if (!in) throw CouplingError("cannot read " + p.string());
  return b;
}
inline void write_atomic(const std::filesystem::path& p, const Buffer& b) {
  std::filesystem::create_directories(p.parent_path());
  auto tmp = p;
  tmp.replace_extension(".tmp");
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(b.data()), static_cast<std::streamsize>(b.size()));
    if (!out) throw CouplingError("cannot write " + tmp.string());
  }
  std::filesystem::rename(tmp, p);
}
}  // namespace detail

/// Forwards to an inner transport and writes every message sent or received.
class RecordingTransport : public Transport {
 public:
  RecordingTransport(std::unique_ptr<Transport> inner, std::filesystem::path dir, int channel, Role role)
      : inner_(std::move(inner)), dir_(std::move(dir)), channel_(channel), role_(role) {
    for (Role who : {role_, peer_of(role_)}) {
      const auto d = message_path(dir_, channel_, who, 0).parent_path();
      if (std::filesystem::exists(d) && !std::filesystem::is_empty(d))
        throw CouplingError("recording directory " + d.string() + " is not empty");
    }
  }
  void send(Buffer data, double timeout_s) override {
    detail::write_atomic(message_path(dir_, channel_, role_, n_sent_++), data);
    inner_->send(std::move(data), timeout_s);
  }
  std::optional<Buffer> recv(double timeout_s) override {
    auto data = inner_->recv(timeout_s);
    if (data) detail::write_atomic(message_path(dir_, channel_, peer_of(role_), n_recv_++), *data);
    return data;
  }
  void close() override { inner_->close(); }
  /// Forwarded to the live transport: refused connections are not recorded.
  void set_gate(Gate gate) override { inner_->set_gate(std::move(gate)); }

 private:
  std::unique_ptr<Transport> inner_;  ///< live transport
  std::filesystem::path dir_;         ///< recording root
  int channel_;                       ///< channel number
  Role role_;                         ///< local role
  std::uint64_t n_sent_ = 0;          ///< messages written by the local side
  std::uint64_t n_recv_ = 0;          ///< messages written by the peer
};

enum class Verify { None, Header, Exact };

/// Plays the peer's recorded messages; checks the local side's messages against the recording.
class ReplayTransport : public Transport {
 public:
  ReplayTransport(std::filesystem::path dir, int channel, Role local_role, Verify verify = Verify::Header)
      : dir_(std::move(dir)), channel_(channel), role_(local_role), verify_(verify) {
    if (!std::filesystem::exists(message_path(dir_, channel_, peer_of(role_), 0)))
      throw ReplayError(std::string("no recording of ") + role_name(peer_of(role_)) + " messages for channel " +
                        std::to_string(channel_) + " in " + dir_.string());
  }
  void send(Buffer data, double) override {
    const auto idx = n_sent_++;
    if (verify_ == Verify::None) return;
    const auto p = message_path(dir_, channel_, role_, idx);
    if (!std::filesystem::exists(p))
      throw ReplayError(std::string("replay diverges: ") + role_name(role_) + " sent message #" + std::to_string(idx) +
                        ", recording has none (" + p.string() + ")");
    const Buffer rec = detail::read_file(p);
    if (verify_ == Verify::Exact) {
      if (rec != data)
        throw ReplayError(std::string("replay diverges at ") + role_name(role_) + " message #" + std::to_string(idx) +
                          " (step " + std::to_string(peek_header(data).step) + "): bytes differ from " + p.string());
      return;
    }
    const Header a = peek_header(data), b = peek_header(rec);
    if (a.type != b.type || a.step != b.step || a.channel != b.channel)
      throw ReplayError(std::string("replay diverges at ") + role_name(role_) + " message #" + std::to_string(idx) +
                        ": sent " + type_name(a.type) + " step " + std::to_string(a.step) + " channel " +
                        std::to_string(a.channel) + ", recording has " + type_name(b.type) + " step " +
                        std::to_string(b.step) + " channel " + std::to_string(b.channel) + " (" + p.string() + ")");
  }
  std::optional<Buffer> recv(double) override {
    const auto p = message_path(dir_, channel_, peer_of(role_), n_recv_);
    if (!std::filesystem::exists(p))
      throw ReplayError(std::string("recording exhausted: no ") + role_name(peer_of(role_)) + " message #" +
                        std::to_string(n_recv_) + " for channel " + std::to_string(channel_) + " (" + p.string() + ")");
    ++n_recv_;
    return detail::read_file(p);
  }
  void close() override {}

 private:
  std::filesystem::path dir_;  ///< recording root
  int channel_;                ///< channel number
  Role role_;                  ///< local role (the peer is replayed)
  Verify verify_;              ///< how sent messages are checked
  std::uint64_t n_sent_ = 0;   ///< local messages seen
  std::uint64_t n_recv_ = 0;   ///< peer messages played
};

}  // namespace bgkcoupling
