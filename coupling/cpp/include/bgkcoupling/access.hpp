// bgkcoupling/access.hpp - who may couple: the per-run token, the endpoint's reach, timeout bounds.
// Mirrors bgk_coupling._access (Python); the rules are PROTOCOL.md sections 1 and 5.
#pragma once

#include <arpa/inet.h>

#include <algorithm>
#include <cstdlib>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

namespace bgkcoupling {

/// Environment variable that carries the run's token to both codes. Not a command-line
/// argument: `ps` shows those to every user, a process's environment only to its owner.
constexpr const char* kTokenVariable = "BGK_COUPLING_TOKEN";
constexpr std::size_t kMinTokenLength = 32;    ///< 32 hex digits are 128 bits
constexpr std::size_t kMaxTokenLength = 1024;  ///< longest token accepted
constexpr double kMinTimeout = 0.1;            ///< shortest timeout [s] the codes accept (coupled.toml's range)
constexpr double kMaxTimeout = 86400.0;        ///< longest timeout [s] the codes accept: one day

/// The token if it is 32 to 1024 printable ASCII characters without spaces, else
/// std::invalid_argument naming `where`, the length or the bad character's position (never the token).
inline const std::string& check_token(const std::string& token, const std::string& where = kTokenVariable) {
  if (token.size() < kMinTokenLength || token.size() > kMaxTokenLength)
    throw std::invalid_argument(where + ": " + std::to_string(token.size()) + " characters: expected " +
                                std::to_string(kMinTokenLength) + " to " + std::to_string(kMaxTokenLength) +
                                " printable ASCII characters without spaces (e.g. 64 hex digits from "
                                "python3 -c 'import secrets; print(secrets.token_hex(32))')");
  for (std::size_t i = 0; i < token.size(); ++i) {
    const unsigned char c = static_cast<unsigned char>(token[i]);
    if (c < '!' || c > '~')
      throw std::invalid_argument(where + ": character " + std::to_string(i + 1) + " of " +
                                  std::to_string(token.size()) +
                                  " is not printable ASCII or is a space: expected printable ASCII characters "
                                  "without spaces");
  }
  return token;
}

/// The run's token from BGK_COUPLING_TOKEN; std::nullopt if it is not set.
/// Throws std::invalid_argument if it is set but empty or not a valid token.
inline std::optional<std::string> token_from_environment() {
  const char* value = std::getenv(kTokenVariable);
  if (value == nullptr) return std::nullopt;
  return check_token(value);
}

/// Whether two tokens are equal, in a time that depends on their lengths only, not on
/// where they differ (every byte of the longer one is compared).
inline bool same_token(const std::string& given, const std::string& expected) {
  const std::size_t n = std::max(given.size(), expected.size());
  volatile unsigned char diff = given.size() != expected.size();
  for (std::size_t i = 0; i < n; ++i) {
    const unsigned char a = i < given.size() ? static_cast<unsigned char>(given[i]) : 0;
    const unsigned char b = i < expected.size() ? static_cast<unsigned char>(expected[i]) : 0;
    diff = static_cast<unsigned char>(diff | (a ^ b));
  }
  return diff == 0;
}

namespace detail {
inline std::string host_exposure(const std::string& host) {
  if (host == "*" || host == "0.0.0.0" || host == "::" || host == "[::]")
    return "host '" + host + "' is every network interface";
  if (host == "localhost") return "";
  std::string bare = host;
  if (bare.size() >= 2 && bare.front() == '[' && bare.back() == ']') bare = bare.substr(1, bare.size() - 2);
  unsigned char a4[4], a6[16];
  if (inet_pton(AF_INET, bare.c_str(), a4) == 1)
    return a4[0] == 127 ? "" : "host '" + host + "' is not a loopback address";
  if (inet_pton(AF_INET6, bare.c_str(), a6) == 1) {
    static const unsigned char loop[16] = {0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 0, 1};
    return std::equal(a6, a6 + 16, loop) ? "" : "host '" + host + "' is not a loopback address";
  }
  return "host '" + host + "' is a name or an interface, not a loopback address";
}
}  // namespace detail

/// Why `endpoint` reaches beyond this machine; empty if it does not (a tcp host in
/// 127.0.0.0/8, ::1 or localhost; ipc://, inproc://). Wildcards (*, 0.0.0.0, ::), other
/// addresses, host and interface names, and every other ZeroMQ transport reach other machines.
inline std::string exposure(const std::string& endpoint) {
  if (endpoint.rfind("ipc://", 0) == 0 || endpoint.rfind("inproc://", 0) == 0) return "";
  if (endpoint.rfind("tcp://", 0) != 0) {
    const auto sep = endpoint.find("://");
    return "transport '" + (sep == std::string::npos ? endpoint : endpoint.substr(0, sep)) +
           "' is not a local one (tcp on a loopback host, ipc, inproc)";
  }
  const std::string rest = endpoint.substr(6);
  std::size_t start = 0;
  for (;;) {  // connect endpoints may be "source;destination"
    const std::size_t end = rest.find(';', start);
    const std::string part = rest.substr(start, end == std::string::npos ? std::string::npos : end - start);
    const std::size_t colon = part.rfind(':');
    const bool has_port = colon != std::string::npos && part.back() != ']';
    const std::string problem = detail::host_exposure(has_port ? part.substr(0, colon) : part);
    if (!problem.empty()) return problem;
    if (end == std::string::npos) return "";
    start = end + 1;
  }
}

}  // namespace bgkcoupling
