// bgkcoupling/channel.hpp - protocol logic of one channel (one DEM rank and its CFD owner).
// Mirrors bgk_coupling.Channel (Python): handshake, lock-step exchange, tag matching,
// ABORT/BYE, timeouts with messages naming step and channel.  On the CFD side it also
// decides who the peer is: the first connection whose HELLO carries this run's token
// (PROTOCOL.md section 5); any other is refused, told why, logged once and ignored.
#pragma once

#include <algorithm>
#include <cmath>
#include <deque>
#include <functional>
#include <iostream>
#include <limits>
#include <memory>
#include <optional>
#include <unordered_map>
#include <unordered_set>

#include "access.hpp"
#include "tag_set.hpp"
#include "transport.hpp"

namespace bgkcoupling {

/// Configuration of a Channel; all values are echoed in the handshake.
struct ChannelConfig {
  Role role = Role::Dem;              ///< local side
  int channel = 0;                    ///< channel = DEM rank
  int dem_ranks = 1;                  ///< number of DEM ranks (= channels)
  int cfd_ranks = 1;                  ///< CFD side: number of CFD ranks (DEM side: learnt at handshake)
  int cfd_rank = 0;                   ///< CFD side: own rank; owner of channel c is c % cfd_ranks
  int coupling_interval = 1;          ///< DEM steps between exchanges
  int lag = 0;                        ///< DEM side: requests sent ahead of their answers (0: lock step)
  double timeout_s = 30.0;            ///< wait for any message after the handshake
  double handshake_timeout_s = -1.0;  ///< wait for the handshake; < 0: timeout_s
  Schema schema = default_schema();   ///< field lists of both directions
  std::string software = "bgkcoupling-cpp";  ///< free text for the handshake
  /// The run's token (check_token; usually token_from_environment()). DEM: sent in the HELLO.
  /// CFD: a HELLO is admitted only if it carries the same token, or neither side has one.
  std::optional<std::string> token;
  /// CFD: one line per refused connection (claimed role and channel, why; never a token).
  /// Default: "bgkcoupling: warning: ..." on stderr.
  std::function<void(const std::string&)> on_refusal;
};

/// Refused connections logged per channel; later ones are only counted (a flood cannot fill the log).
constexpr std::size_t kMaxLoggedRefusals = 10;

class Channel {
 public:
  Channel(std::unique_ptr<Transport> transport, ChannelConfig cfg) : t_(std::move(transport)), c_(std::move(cfg)) {
    c_.schema.validate();
    if (c_.channel < 0 || c_.channel >= c_.dem_ranks)
      throw std::invalid_argument("channel " + std::to_string(c_.channel) + ": expected 0 <= channel < dem_ranks=" +
                                  std::to_string(c_.dem_ranks));
    if (c_.coupling_interval < 1) throw std::invalid_argument("coupling_interval must be >= 1");
    if (!(c_.timeout_s > 0 && c_.timeout_s <= kMaxTimeout))
      throw std::invalid_argument("timeout " + format_g(c_.timeout_s) + ": expected > 0 and <= " +
                                  format_g(kMaxTimeout) + " s");
    if (c_.handshake_timeout_s > kMaxTimeout || std::isnan(c_.handshake_timeout_s))
      throw std::invalid_argument("handshake timeout " + format_g(c_.handshake_timeout_s) + ": expected <= " +
                                  format_g(kMaxTimeout) + " s (< 0: the timeout)");
    if (c_.token) check_token(*c_.token, "token");
    if (!c_.on_refusal)
      c_.on_refusal = [](const std::string& line) { std::cerr << "bgkcoupling: warning: " << line << std::endl; };
    if (c_.lag < 0 || c_.lag > 1 || (c_.lag && c_.role != Role::Dem))
      throw std::invalid_argument("lag " + std::to_string(c_.lag) + ": expected 0 or 1, and 1 only on the DEM side");
    if (c_.handshake_timeout_s < 0) c_.handshake_timeout_s = c_.timeout_s;
    if (c_.role == Role::Cfd && (c_.cfd_ranks < 1 || c_.channel % c_.cfd_ranks != c_.cfd_rank))
      throw std::invalid_argument("channel " + std::to_string(c_.channel) + " is owned by CFD rank " +
                                  std::to_string(c_.channel % std::max(c_.cfd_ranks, 1)) + ", not " +
                                  std::to_string(c_.cfd_rank));
    rank_ = c_.role == Role::Dem ? c_.channel : c_.cfd_rank;
    if (c_.role == Role::Cfd) t_->set_gate([this](const Buffer& data) { return judge(data); });
  }
  ~Channel() {
    try { close(); } catch (...) {}
  }
  Channel(const Channel&) = delete;
  Channel& operator=(const Channel&) = delete;

  const ChannelConfig& config() const { return c_; }
  const Schema& schema() const { return c_.schema; }
  const std::map<std::string, std::string>& peer_entries() const { return peer_; }
  /// DEM side: requests sent whose answers have not been received.
  std::size_t outstanding() const { return sent_.size(); }

  /// HELLO (DEM) / WELCOME (CFD); throws SchemaVersionError, FieldMismatchError, HandshakeError, PeerTimeoutError.
  void handshake() {
    if (handshaken_) throw ProtocolError("handshake already done");
    const std::string text = format_entries(entries());
    const double t = c_.handshake_timeout_s;
    Message m;
    if (c_.role == Role::Dem) {
      send_(simple(MessageType::Hello, 0, text), t);
      m = recv_("WELCOME", "0 (handshake)", t);
      if (m.type != MessageType::Welcome) fail<ProtocolError>(std::string("handshake: expected WELCOME, got ") + type_name(m.type));
      check_peer(parse_entries(m.text));
    } else {
      try {
        m = recv_("HELLO", "0 (handshake)", t);
      } catch (const PeerTimeoutError& e) {
        throw PeerTimeoutError(e.what() + refusal_summary());
      }
      if (m.type != MessageType::Hello) fail<ProtocolError>(std::string("handshake: expected HELLO, got ") + type_name(m.type));
      check_peer(parse_entries(m.text));
      send_(simple(MessageType::Welcome, 0, text), t);
    }
    peer_ = parse_entries(m.text);
    peer_.erase("token");
    handshaken_ = true;
  }

  /// Parcel message of this side's direction for n parcels (fill, then send_parcels); its
  /// columns are zeros, or not initialised with Fill::None (every value is then the caller's).
  Message make_parcels(std::size_t n, Fill fill = Fill::Zeros) const {
    return Message::parcels(c_.role == Role::Dem ? MessageType::DemToCfd : MessageType::CfdToDem, c_.schema, n, fill);
  }

  /// DEM: full snapshot of the rank's parcels at `step`.  CFD: answer for the pending step, same tag set.
  void send_parcels(Message m) {
    if (!handshaken_ || closed_) throw ProtocolError("send_parcels before handshake or after close");
    const Span<const std::int64_t> tags = m.i64("tag");
    check_unique(tags, "send at step " + std::to_string(m.step));
    if (c_.role == Role::Dem) {
      if (sent_.size() > static_cast<std::size_t>(c_.lag))
        throw ProtocolError("send_parcels at step " + std::to_string(m.step) + ": reply to step " +
                            std::to_string(sent_.front().step) + " not received yet");
      if (m.step <= step_) throw ProtocolError("send_parcels: step " + std::to_string(m.step) + " not after previous step " +
                                               std::to_string(step_));
      m.type = MessageType::DemToCfd;
    } else {
      if (!pending_ || m.step != step_)
        throw ProtocolError("send_parcels at step " + std::to_string(m.step) + ": no request for that step is pending");
      if (!same_tags(tags, pending_tags_)) throw ProtocolError("reply at step " + std::to_string(m.step) + " must carry exactly the request's tags");
      m.type = MessageType::CfdToDem;
    }
    m.sender_rank = rank_;
    m.channel = c_.channel;
    const std::int64_t step = m.step;
    // the tags outlive the message, which goes to the transport with its buffer
    if (c_.role == Role::Dem) sent_.push_back({step, tags.to_vector()});
    try {
      send_(std::move(m), c_.timeout_s);
    } catch (...) {
      if (c_.role == Role::Dem) sent_.pop_back();
      throw;
    }
    if (c_.role == Role::Dem) step_ = step;
    else pending_ = false;
  }

  /// Next parcel message, or std::nullopt if the peer said BYE.  DEM side: rows reordered to the tags sent.
  std::optional<Message> recv_parcels() {
    if (!handshaken_ || closed_) throw ProtocolError("recv_parcels before handshake or after close");
    if (c_.role == Role::Dem) {
      if (sent_.empty()) throw ProtocolError("recv_parcels: nothing sent since the last reply");
      const std::int64_t want = sent_.front().step;
      Message m = recv_("CFD->DEM parcels", std::to_string(want), c_.timeout_s);
      if (m.type == MessageType::Bye) { closed_ = true; return std::nullopt; }
      if (m.type != MessageType::CfdToDem || m.step != want)
        fail<ProtocolError>("expected CFD_TO_DEM at step " + std::to_string(want) + ", got " + type_name(m.type) +
                            " at step " + std::to_string(m.step));
      pending_tags_.swap(sent_.front().tags);
      sent_.pop_front();
      reorder(m);
      return m;
    }
    if (pending_) throw ProtocolError("recv_parcels: reply to step " + std::to_string(step_) + " not sent yet");
    const std::string label = step_ == kNoStep ? "(first exchange)" : "> " + std::to_string(step_);
    Message m = recv_("DEM->CFD parcels", label, c_.timeout_s);
    if (m.type == MessageType::Bye) { closed_ = true; return std::nullopt; }
    if (m.type != MessageType::DemToCfd)
      fail<ProtocolError>("expected DEM_TO_CFD after step " + std::to_string(step_) + ", got " + type_name(m.type) +
                          " at step " + std::to_string(m.step));
    if (m.step <= step_)
      fail<ProtocolError>("DEM_TO_CFD step " + std::to_string(m.step) + " not after previous step " + std::to_string(step_));
    try {
      check_unique(m.i64("tag"), "DEM_TO_CFD at step " + std::to_string(m.step));
    } catch (const ProtocolError& e) {
      fail<ProtocolError>(e.what());
    }
    step_ = m.step;
    const Span<const std::int64_t> tags = m.i64("tag");
    pending_tags_.assign(tags.begin(), tags.end());
    pending_ = true;
    return m;
  }

  /// Tell the peer this side gives up (best effort, at most 1 s).
  void abort(const std::string& reason) noexcept {
    if (closed_) return;
    closed_ = true;
    try {
      send_(simple(MessageType::Abort, step_ == kNoStep ? 0 : step_, reason.substr(0, 4000)), std::min(c_.timeout_s, 1.0));
    } catch (...) {
    }
    // closing flushes the ABORT (bounded linger): a process that exits right
    // after aborting (FatalError, error->one) would otherwise lose it
    try {
      if (t_) t_->close();
    } catch (...) {
    }
  }
  /// Send BYE (best effort, once) and close the transport.
  void close() {
    // lagged DEM: the answers still on their way are received first, so
    // that the CFD's last send finds its peer (discarded; best effort)
    try {
      while (!closed_ && handshaken_ && c_.role == Role::Dem && !sent_.empty()) recv_parcels();
    } catch (const CouplingError&) {
    }
    if (!closed_ && handshaken_) {
      closed_ = true;
      try {
        send_(simple(MessageType::Bye, step_ == kNoStep ? 0 : step_), std::min(c_.timeout_s, 1.0));
      } catch (const CouplingError&) {
      }
    }
    closed_ = true;
    if (t_) t_->close();
  }

 private:
  static constexpr std::int64_t kNoStep = std::numeric_limits<std::int64_t>::min();

  Message simple(MessageType t, std::int64_t step, const std::string& text = "") const {
    Message m;
    m.type = t; m.step = step; m.sender_rank = rank_; m.channel = c_.channel; m.text = text;
    return m;
  }
  void send_(Message m, double timeout) {
    m.seq = seq_;
    t_->send(encode_in_place(std::move(m), &c_.schema), timeout);
    ++seq_;
  }
  template <class E>
  [[noreturn]] void fail(const std::string& text) {
    abort(text);
    throw E(text);
  }
  Message recv_(const std::string& waiting_for, const std::string& step_label, double timeout) {
    auto data = t_->recv(timeout);
    if (!data)
      throw PeerTimeoutError("peer timeout after " + format_g(timeout) + " s at step " + step_label + " (channel " +
                             std::to_string(c_.channel) + ", " + role_name(c_.role) + " side waiting for " + waiting_for + ")");
    Message m;
    try {
      m = decode(std::move(*data), &c_.schema);
    } catch (const ProtocolError& e) {
      abort(e.what());
      throw;
    }
    if (m.type == MessageType::Abort) {
      closed_ = true;
      throw PeerAbortError("peer aborted at step " + std::to_string(m.step) + " (channel " + std::to_string(m.channel) +
                               ", peer rank " + std::to_string(m.sender_rank) + "): " + m.text, m.text);
    }
    if (m.channel != c_.channel)
      fail<ProtocolError>("message for channel " + std::to_string(m.channel) + " arrived on channel " + std::to_string(c_.channel));
    return m;
  }
  Entries entries() const {
    Entries e{{"schema_version", std::to_string(kSchemaVersion)},
              {"role", role_name(c_.role)},
              {"channel", std::to_string(c_.channel)},
              {"dem_ranks", std::to_string(c_.dem_ranks)},
              {"coupling_interval", std::to_string(c_.coupling_interval)},
              {"timeout", format_g(c_.timeout_s)}};
    if (c_.role == Role::Dem && c_.lag) e.emplace_back("lag", std::to_string(c_.lag));
    if (c_.role == Role::Cfd) {
      e.emplace_back("cfd_ranks", std::to_string(c_.cfd_ranks));
      e.emplace_back("cfd_rank", std::to_string(rank_));
    }
    e.emplace_back("fields.dem_to_cfd", fields_text(c_.schema.dem_to_cfd));
    e.emplace_back("fields.cfd_to_dem", fields_text(c_.schema.cfd_to_dem));
    e.emplace_back("software", c_.software);
    if (c_.role == Role::Dem && c_.token) e.emplace_back("token", *c_.token);
    return e;
  }
  /// A peer's claim as it may be logged: printable ASCII, at most 40 characters.
  static std::string shown(const std::string& v) {
    std::string out = "'";
    for (std::size_t i = 0; i < v.size() && i < 37; ++i) out += (v[i] >= ' ' && v[i] <= '~') ? v[i] : '?';
    return out + (v.size() > 37 ? "...'" : "'");
  }
  /// Why the first message of a connection is refused (empty: admitted); `claim` gets what it claims to be.
  std::string admission_problem(const Buffer& data, std::string& claim) const {
    claim = "no readable header";
    Message m;
    try {
      const Header h = peek_header(data);
      claim = "channel " + std::to_string(h.channel) + " in its header";
      m = decode(data, &c_.schema);
    } catch (const SchemaVersionError& e) {
      return e.what();
    } catch (const ProtocolError& e) {
      return std::string("not a message of this protocol: ") + e.what();
    }
    if (admitted_) return "channel " + std::to_string(c_.channel) + " already has its DEM";
    if (m.type != MessageType::Hello) return std::string("its first message is ") + type_name(m.type) + ", expected HELLO";
    std::map<std::string, std::string> e;
    try {
      e = parse_entries(m.text);
    } catch (const ProtocolError& x) {
      return std::string("its HELLO is not key=value lines: ") + x.what();
    }
    const auto role = e.find("role"), channel = e.find("channel"), token = e.find("token");
    claim = "role " + (role == e.end() ? std::string("None") : shown(role->second)) + ", channel " +
            (channel == e.end() ? std::string("None") : shown(channel->second));
    if (!c_.token) {
      if (token != e.end())
        return std::string("its HELLO carries a token and this CFD has none (give ") + kTokenVariable +
               " to both codes or to neither)";
      return "";
    }
    if (token == e.end()) return "its HELLO carries no token, this run requires one";
    if (!same_token(token->second, *c_.token)) return "its HELLO carries another run's token";
    return "";
  }
  /// The gate of the CFD-side transport (see Gate).
  std::optional<Buffer> judge(const Buffer& data) {
    std::string claim;
    const std::string problem = admission_problem(data, claim);
    if (problem.empty()) {
      admitted_ = true;
      return std::nullopt;
    }
    const std::string line = "channel " + std::to_string(c_.channel) + ": refused a connection (" + claim + "): " + problem;
    refusals_.push_back(line);
    if (refusals_.size() <= kMaxLoggedRefusals)
      c_.on_refusal(line + (admitted_ ? "" : "; still waiting for this run's DEM"));
    else if (refusals_.size() == kMaxLoggedRefusals + 1)
      c_.on_refusal("channel " + std::to_string(c_.channel) + ": more connections refused, no longer logged one by one");
    const std::string reason = "handshake refused by the CFD side of channel " + std::to_string(c_.channel) + ": " + problem;
    return encode_in_place(simple(MessageType::Abort, 0, reason.substr(0, 4000)), &c_.schema);
  }
  std::string refusal_summary() const {
    if (refusals_.empty()) return "";
    return "; " + std::to_string(refusals_.size()) + " connection(s) refused, the first: " + refusals_.front();
  }
  static long long int_entry(const std::map<std::string, std::string>& e, const std::string& key) {
    const auto it = e.find(key);
    if (it == e.end()) throw HandshakeError("handshake lacks entry '" + key + "'");
    try {
      std::size_t pos = 0;
      const long long v = std::stoll(it->second, &pos);
      if (pos != it->second.size()) throw std::invalid_argument(key);
      return v;
    } catch (const std::exception&) {
      throw HandshakeError("handshake entry " + key + "='" + it->second + "': expected an integer");
    }
  }
  void check_peer(const std::map<std::string, std::string>& p) {
    try {
      const std::string want = role_name(peer_of(c_.role));
      const auto r = p.find("role");
      if (r == p.end() || r->second != want)
        throw HandshakeError("handshake: peer role '" + (r == p.end() ? std::string() : r->second) + "', expected '" + want + "'");
      if (int_entry(p, "schema_version") != kSchemaVersion)
        throw HandshakeError("schema version mismatch: peer announces " + p.at("schema_version") + ", this side speaks " +
                             std::to_string(kSchemaVersion));
      const std::pair<const char*, long long> mine[] = {
          {"channel", c_.channel}, {"dem_ranks", c_.dem_ranks}, {"coupling_interval", c_.coupling_interval}};
      for (const auto& kv : mine) {
        const long long theirs = int_entry(p, kv.first);
        if (theirs != kv.second)
          throw HandshakeError(std::string("handshake mismatch: ") + kv.first + " is " + std::to_string(kv.second) +
                               " here, " + std::to_string(theirs) + " on the peer");
      }
      if (c_.role == Role::Dem) {
        const long long n = int_entry(p, "cfd_ranks"), owner = int_entry(p, "cfd_rank");
        if (n < 1 || owner != c_.channel % n)
          throw HandshakeError("handshake: channel " + std::to_string(c_.channel) + " answered by CFD rank " +
                               std::to_string(owner) + " of " + std::to_string(n) + ", expected rank " +
                               std::to_string(c_.channel % std::max(n, 1LL)));
        c_.cfd_ranks = static_cast<int>(n);
      }
      const auto a = p.find("fields.dem_to_cfd"), b = p.find("fields.cfd_to_dem");
      if (a == p.end() || b == p.end()) throw ProtocolError("handshake lacks the field lists");
      Schema peer{parse_fields(a->second), parse_fields(b->second)};
      c_.schema.check_same(peer);
    } catch (const ProtocolError& e) {
      abort(e.what());
      throw;
    }
  }
  void check_unique(Span<const std::int64_t> tags, const std::string& what) {
    const std::int64_t k = tag_set_.first_duplicate(tags.data(), tags.size());
    if (k >= 0) throw ProtocolError(what + ": duplicate tag " + std::to_string(tags[static_cast<std::size_t>(k)]));
  }
  /// Same set of (unique) tags; in the same order, which the CFD side keeps, it is one comparison.
  static bool same_tags(Span<const std::int64_t> a, const std::vector<std::int64_t>& b) {
    if (a.size() != b.size()) return false;
    if (std::equal(a.begin(), a.end(), b.begin())) return true;
    std::unordered_set<std::int64_t> set(b.begin(), b.end());
    for (auto t : a)
      if (!set.count(t)) return false;
    return true;
  }
  void reorder(Message& m) {
    const Span<const std::int64_t> rep = m.i64("tag");
    if (rep.size() == pending_tags_.size() && std::equal(rep.begin(), rep.end(), pending_tags_.begin()))
      return;  // answered in request order: nothing to move
    std::unordered_map<std::int64_t, std::size_t> row;
    row.reserve(rep.size());
    for (std::size_t i = 0; i < rep.size(); ++i) row.emplace(rep[i], i);
    std::vector<std::size_t> perm;
    perm.reserve(pending_tags_.size());
    std::size_t missing = 0;
    for (auto t : pending_tags_) {
      const auto it = row.find(t);
      if (it == row.end()) ++missing;
      else perm.push_back(it->second);
    }
    if (missing || rep.size() != pending_tags_.size() || row.size() != rep.size())
      fail<ProtocolError>("CFD_TO_DEM at step " + std::to_string(m.step) + " does not answer the tags sent: " +
                          std::to_string(missing) + " missing, " + std::to_string(rep.size()) + " rows for " +
                          std::to_string(pending_tags_.size()) + " parcels");
    for (const Column& c : m.columns) {
      const std::size_t k = static_cast<std::size_t>(c.spec.components);
      const Span<std::uint64_t> v = m.words(c);  // f64 or i64: permuted as 8-byte words
      const std::vector<std::uint64_t> in = v.to_vector();
      for (std::size_t i = 0; i < perm.size(); ++i) std::copy_n(in.begin() + perm[i] * k, k, v.begin() + i * k);
    }
  }

  std::unique_ptr<Transport> t_;                 ///< transport of this channel
  ChannelConfig c_;                              ///< configuration (cfd_ranks updated at handshake on DEM)
  std::int32_t rank_ = 0;                        ///< sender rank written into headers
  std::map<std::string, std::string> peer_;      ///< peer's handshake entries
  std::uint64_t seq_ = 0;                        ///< next sequence number
  std::int64_t step_ = kNoStep;                  ///< last step sent (DEM) or received (CFD)
  bool pending_ = false;                         ///< CFD: a request awaits its reply
  std::vector<std::int64_t> pending_tags_;       ///< CFD: tags of that request; DEM: of the one being answered
  struct Sent {
    std::int64_t step;
    std::vector<std::int64_t> tags;
  };
  std::deque<Sent> sent_;                        ///< DEM: requests awaiting their reply, oldest first
  bool handshaken_ = false;                      ///< handshake completed
  bool admitted_ = false;                        ///< CFD: a connection was admitted as the peer
  std::vector<std::string> refusals_;            ///< CFD: one line per refused connection
  bool closed_ = false;                          ///< ABORT/BYE sent or received
  TagSet tag_set_;                               ///< duplicate check of each message's tags
};

}  // namespace bgkcoupling
