// bgkcoupling/zmq_transport.hpp - ZeroMQ PAIR transport (cppzmq, libzmq >= 4.3).
// The CFD side binds, the DEM side connects; one socket per channel.
#pragma once

#include <malloc.h>

#include <chrono>
#include <zmq.hpp>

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

class ZmqTransport : public Transport {
 public:
  /// bind = true on the CFD side.  `context` may be shared by several channels.
  ZmqTransport(const std::string& endpoint, bool bind, std::shared_ptr<zmq::context_t> context = nullptr)
      : endpoint_(endpoint), ctx_(context ? std::move(context) : std::make_shared<zmq::context_t>(1)),
        sock_(*ctx_, zmq::socket_type::pair) {
    detail::keep_message_memory();
    sock_.set(zmq::sockopt::linger, 0);
    try {
      if (bind) sock_.bind(endpoint);
      else sock_.connect(endpoint);
    } catch (const zmq::error_t& e) {
      throw CouplingError(std::string("cannot ") + (bind ? "bind " : "connect ") + endpoint + ": " + e.what());
    }
  }
  ~ZmqTransport() override { close(); }

  void send(const Bytes& data, double timeout_s) override {
    if (!wait(ZMQ_POLLOUT, timeout_s))
      throw PeerTimeoutError("peer timeout after " + format_g(timeout_s) + " s: cannot send on " + endpoint_);
    sock_.send(zmq::buffer(data), zmq::send_flags::dontwait);
  }
  std::optional<Bytes> recv(double timeout_s) override {
    if (!wait(ZMQ_POLLIN, timeout_s)) return std::nullopt;
    zmq::message_t m;
    if (!sock_.recv(m, zmq::recv_flags::dontwait)) return std::nullopt;
    const auto* p = static_cast<const std::uint8_t*>(m.data());
    return Bytes(p, p + m.size());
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
  bool wait(short events, double timeout_s) {
    zmq::pollitem_t item{sock_.handle(), 0, events, 0};
    const auto ms = std::chrono::milliseconds(static_cast<long long>(timeout_s * 1000.0));
    return zmq::poll(&item, 1, ms) > 0 && (item.revents & events);
  }
  std::string endpoint_;                  ///< endpoint of this channel
  std::shared_ptr<zmq::context_t> ctx_;   ///< ZeroMQ context (shared or own)
  zmq::socket_t sock_;                    ///< the PAIR socket
};

}  // namespace bgkcoupling
