// bgkcoupling/errors.hpp - exception hierarchy of the coupler.
// Mirrors bgk_coupling._errors in Python; every message names what failed.
#pragma once

#include <stdexcept>
#include <string>

namespace bgkcoupling {

/// Base of every error thrown by bgkcoupling.
class CouplingError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};
/// Malformed or out-of-order message (magic, length, type, step, tags).
class ProtocolError : public CouplingError {
 public:
  using CouplingError::CouplingError;
};
/// Stored CRC-32 does not match the received bytes.
class ChecksumError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};
/// Peer speaks another schema version.
class SchemaVersionError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};
/// Field lists differ (name, dtype, components or order).
class FieldMismatchError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};
/// Handshake parameters (role, ranks, channel, interval) disagree.
class HandshakeError : public ProtocolError {
 public:
  using ProtocolError::ProtocolError;
};
/// Nothing could be sent/received within the timeout.
class PeerTimeoutError : public CouplingError {
 public:
  using CouplingError::CouplingError;
};
/// Peer sent ABORT; reason() is its text.
class PeerAbortError : public CouplingError {
 public:
  PeerAbortError(const std::string& what, std::string reason)
      : CouplingError(what), reason_(std::move(reason)) {}
  const std::string& reason() const noexcept { return reason_; }

 private:
  std::string reason_;  ///< text of the peer's ABORT message
};
/// Replayed run diverges from its recording, or the recording is exhausted.
class ReplayError : public CouplingError {
 public:
  using CouplingError::CouplingError;
};

}  // namespace bgkcoupling
