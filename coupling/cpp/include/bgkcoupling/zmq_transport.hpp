// bgkcoupling/zmq_transport.hpp - ZeroMQ ROUTER/DEALER transport (cppzmq, libzmq >= 4.3).
// The CFD side binds (ROUTER), the DEM side connects (DEALER); one socket per channel.
#pragma once

#include <malloc.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <memory>
#include <vector>
#include <set>
#include <thread>
#include <zmq.hpp>

#include "access.hpp"
#include "transport.hpp"

namespace bgkcoupling {

namespace detail {
/// Every window sends and receives messages of 100 bytes per parcel, each
/// in buffers malloc'd and freed by libzmq and this library. glibc returns
/// freed memory of that size to the kernel (mmap threshold, heap trimming),
/// so every window paid page faults and page clearing again: a third of the
/// CFD side's exchange time. Keep such buffers in the heap instead (a
/// process-wide setting: both executables that use this transport are this
/// project's). Messages above 32 MB (glibc's largest mmap threshold) are
/// still mapped per message.
inline void keep_message_memory() {
  static const bool done = [] {
    mallopt(M_MMAP_THRESHOLD, 32 * 1024 * 1024);
    mallopt(M_TRIM_THRESHOLD, 256 * 1024 * 1024);
    return true;
  }();
  (void)done;
}
}  // namespace detail

/// One channel's ZeroMQ socket: ROUTER on the CFD side (it binds), DEALER on the DEM side.
/// The binding side serves one peer: the first connection whose first message the gate admits
/// (set_gate; without a gate, the first connection that sends anything). Connections the gate
/// refuses get its answer and are ignored from then on; connections after the admitted one are
/// judged the same way, so a stranger neither takes the peer's place nor disturbs it.
class ZmqTransport : public Transport {
 public:
  /// bind = true on the CFD side.  `context` may be shared by several channels.  An endpoint
  /// that reaches other machines (exposure()) is refused unless all_interfaces is true.
  ZmqTransport(const std::string& endpoint, bool bind, std::shared_ptr<zmq::context_t> context = nullptr,
               bool all_interfaces = false)
      : endpoint_(endpoint), bind_(bind), ctx_(context ? std::move(context) : std::make_shared<zmq::context_t>(1)),
        sock_(*ctx_, bind ? zmq::socket_type::router : zmq::socket_type::dealer) {
    detail::keep_message_memory();
    const std::string problem = exposure(endpoint);
    if (!problem.empty() && !all_interfaces)
      throw std::invalid_argument("endpoint '" + endpoint + "': " + problem +
                                  ", so other machines could reach the channel: expected a loopback host "
                                  "(127.0.0.1, ::1, localhost) or an ipc:// address");
    sock_.set(zmq::sockopt::linger, 0);
    // a send to a connection that is gone fails instead of vanishing
    if (bind) sock_.set(zmq::sockopt::router_mandatory, 1);
    try {
      if (bind) sock_.bind(endpoint);
      else sock_.connect(endpoint);
    } catch (const zmq::error_t& e) {
      throw CouplingError(std::string("cannot ") + (bind ? "bind " : "connect ") + endpoint + ": " + e.what());
    }
  }
  ~ZmqTransport() override { close(); }

  void set_gate(Gate gate) override { gate_ = std::move(gate); }

  void send(Buffer data, double timeout_s) override {
    zmq::message_t msg = adopt(std::move(data));
    if (!bind_) {
      if (!wait(ZMQ_POLLOUT, timeout_s))
        throw PeerTimeoutError("peer timeout after " + format_g(timeout_s) + " s: cannot send on " + endpoint_);
      sock_.send(msg, zmq::send_flags::dontwait);
      return;
    }
    if (!peer_) throw PeerTimeoutError("cannot send on " + endpoint_ + ": no peer has been admitted");
    const auto deadline = std::chrono::steady_clock::now() + seconds(timeout_s);
    for (;;) {
      try {
        if (send_to(*peer_, msg)) return;
      } catch (const zmq::error_t& e) {
        if (e.num() == EHOSTUNREACH)
          throw PeerTimeoutError("cannot send on " + endpoint_ + ": the peer has disconnected");
        throw CouplingError("cannot send on " + endpoint_ + ": " + e.what());
      }
      // the peer's pipe is full: retry until the timeout
      if (std::chrono::steady_clock::now() >= deadline)
        throw PeerTimeoutError("peer timeout after " + format_g(timeout_s) + " s: cannot send on " + endpoint_);
      std::this_thread::sleep_for(std::chrono::milliseconds(1));
    }
  }

  std::optional<Buffer> recv(double timeout_s) override {
    if (!bind_) {
      if (!wait(ZMQ_POLLIN, timeout_s)) return std::nullopt;
      zmq::message_t m;
      if (!sock_.recv(m, zmq::recv_flags::dontwait)) return std::nullopt;
      return adopt(std::move(m));
    }
    const auto deadline = std::chrono::steady_clock::now() + seconds(timeout_s);
    for (bool first = true;; first = false) {
      const double left = std::chrono::duration<double>(deadline - std::chrono::steady_clock::now()).count();
      if (!first && left <= 0) return std::nullopt;  // strangers that keep sending do not prolong the wait
      if (!wait(ZMQ_POLLIN, std::max(left, 0.0))) return std::nullopt;
      zmq::message_t id;
      if (!sock_.recv(id, zmq::recv_flags::dontwait)) continue;
      const std::string ident(static_cast<const char*>(id.data()), id.size());
      Buffer data = frames(id.more());
      if (peer_ && ident == *peer_) return data;
      if (refused_.count(ident)) continue;
      std::optional<Buffer> reply;
      if (gate_) reply = gate_(data);
      if (!reply && !peer_) {
        peer_ = ident;
        return data;
      }
      refused_.insert(ident);
      if (reply) {
        try {  // best effort: a stranger that does not read is not waited for
          zmq::message_t answer = adopt(std::move(*reply));
          (void)send_to(ident, answer);
        } catch (const zmq::error_t&) {
        }
      }
    }
  }

  void close() override {
    // A last ABORT or BYE may still be queued: give it up to 1 s to leave (a
    // dead peer cannot hold the close longer). zmq_close returns at once; the
    // linger is served when the context terminates, so the last transport of
    // a context terminates it: a process that exits right after (FatalError,
    // error->one) would otherwise drop the message with its I/O thread.
    if (sock_.handle() != nullptr) {
      sock_.set(zmq::sockopt::linger, 1000);
      sock_.close();
      if (ctx_.use_count() == 1) ctx_->close();
    }
  }

 private:
  static std::chrono::steady_clock::duration seconds(double s) {
    return std::chrono::duration_cast<std::chrono::steady_clock::duration>(
        std::chrono::duration<double>(std::min(s, kMaxTimeout)));
  }
  bool wait(short events, double timeout_s) {
    zmq::pollitem_t item{sock_.handle(), 0, events, 0};
    // bounded: a huge timeout must not overflow the milliseconds
    const auto ms = std::chrono::milliseconds(static_cast<long long>(std::min(timeout_s, kMaxTimeout) * 1000.0));
    return zmq::poll(&item, 1, ms) > 0 && (item.revents & events);
  }
  /// ROUTER: one message to the connection `ident`; false if its pipe is full (EAGAIN), and
  /// `msg` is then still ours to retry with.
  bool send_to(const std::string& ident, zmq::message_t& msg) {
    if (!sock_.send(zmq::buffer(ident), zmq::send_flags::sndmore | zmq::send_flags::dontwait)) return false;
    sock_.send(msg, zmq::send_flags::dontwait);
    return true;
  }
  /// A buffer handed to ZeroMQ without a copy: released by ZeroMQ's I/O thread once written.
  static zmq::message_t adopt(Buffer&& b) {
    std::uint8_t* p = b.data();
    const std::size_t n = b.size();
    auto owner = std::make_unique<std::shared_ptr<void>>(b.release());
    zmq::message_t m(p, n, [](void*, void* hint) { delete static_cast<std::shared_ptr<void>*>(hint); }, owner.get());
    owner.release();  // ZeroMQ's now
    return m;
  }
  /// A received message as a buffer, without a copy.
  static Buffer adopt(zmq::message_t&& m) {
    auto owner = std::make_shared<zmq::message_t>(std::move(m));
    return Buffer(owner, static_cast<std::uint8_t*>(owner->data()), owner->size());
  }
  /// ROUTER: the frames after the routing id (one, from a peer of this protocol), joined if several.
  Buffer frames(bool more) {
    std::vector<zmq::message_t> parts;
    while (more) {
      parts.emplace_back();
      (void)sock_.recv(parts.back(), zmq::recv_flags::none);  // the rest of a message is there at once
      more = parts.back().more();
    }
    if (parts.size() == 1) return adopt(std::move(parts[0]));
    std::size_t n = 0;
    for (const auto& part : parts) n += part.size();
    Buffer data(n);
    std::size_t off = 0;
    for (const auto& part : parts) {
      if (part.size()) std::memcpy(data.data() + off, part.data(), part.size());
      off += part.size();
    }
    return data;
  }
  std::string endpoint_;                  ///< endpoint of this channel
  bool bind_;                             ///< CFD side: ROUTER, binds
  std::shared_ptr<zmq::context_t> ctx_;   ///< ZeroMQ context (shared or own)
  zmq::socket_t sock_;                    ///< ROUTER (bind) or DEALER (connect)
  Gate gate_;                             ///< admission check of new connections (bind side)
  std::optional<std::string> peer_;       ///< routing id of the admitted connection
  std::set<std::string> refused_;         ///< routing ids of refused connections
};

}  // namespace bgkcoupling
