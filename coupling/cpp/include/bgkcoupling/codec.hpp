// bgkcoupling/codec.hpp - message layout, CRC-32, schema (see coupling/PROTOCOL.md).
// Byte-identical with bgk_coupling._codec (Python).  Little-endian hosts only.
#pragma once

#include <array>
#include <cstdint>
#include <cstring>
#include <map>
#include <memory>
#include <type_traits>
#include <algorithm>
#include <sstream>
#include <string>
#include <vector>

#include <isa-l/crc.h>  // Debian: libisal-dev

#include "errors.hpp"

#if !defined(__BYTE_ORDER__) || __BYTE_ORDER__ != __ORDER_LITTLE_ENDIAN__
#error "bgkcoupling: the wire format is little-endian and this implementation needs a little-endian host"
#endif

namespace bgkcoupling {

using Bytes = std::vector<std::uint8_t>;

constexpr std::uint16_t kSchemaVersion = 2;      ///< schema version spoken here
constexpr std::size_t kHeaderSize = 64;          ///< fixed header size in bytes
constexpr std::size_t kCrcOffset = 60;           ///< offset of the CRC-32 field
constexpr char kMagic[4] = {'B', 'G', 'K', 'C'};  ///< first four bytes of a message

enum class MessageType : std::uint16_t {
  Hello = 1, Welcome = 2, DemToCfd = 3, CfdToDem = 4, Abort = 5, Bye = 6
};

inline const char* type_name(MessageType t) {
  switch (t) {
    case MessageType::Hello: return "HELLO";
    case MessageType::Welcome: return "WELCOME";
    case MessageType::DemToCfd: return "DEM_TO_CFD";
    case MessageType::CfdToDem: return "CFD_TO_DEM";
    case MessageType::Abort: return "ABORT";
    case MessageType::Bye: return "BYE";
  }
  return "UNKNOWN";
}

/// CRC-32 (IEEE 802.3, reflected polynomial 0xEDB88320), same as zlib.crc32.
/// crc32(b, crc32(a)) == crc32(a + b); crc32("123456789") == 0xCBF43926.
/// Intel ISA-L's folding implementation (PCLMULQDQ where the CPU has it,
/// dispatched at run time): the checksum runs at several GB/s, so it stays
/// a small part of an exchange (a byte-table loop took 20 % of a DEM rank).
inline std::uint32_t crc32(const std::uint8_t* data, std::size_t n, std::uint32_t value = 0) {
  // ISA-L takes a 64-bit length; zlib chaining semantics (init = previous CRC)
  return crc32_gzip_refl(value, data, static_cast<std::uint64_t>(n));
}

enum class DType { F64, I64 };

/// One exchanged per-parcel quantity: name, dtype, components.
struct FieldSpec {
  std::string name;    ///< identifier [a-z0-9_]+
  DType dtype;         ///< f64 or i64
  int components = 1;  ///< values per parcel

  std::string text() const {
    return name + (dtype == DType::F64 ? ":f64:" : ":i64:") + std::to_string(components);
  }
  bool operator==(const FieldSpec& o) const {
    return name == o.name && dtype == o.dtype && components == o.components;
  }
  bool operator!=(const FieldSpec& o) const { return !(*this == o); }

  static FieldSpec parse(const std::string& t) {
    const auto a = t.find(':');
    const auto b = a == std::string::npos ? a : t.find(':', a + 1);
    if (b == std::string::npos) throw ProtocolError("field spec '" + t + "': expected name:dtype:components");
    FieldSpec f;
    f.name = t.substr(0, a);
    const std::string d = t.substr(a + 1, b - a - 1), c = t.substr(b + 1);
    if (d == "f64") f.dtype = DType::F64;
    else if (d == "i64") f.dtype = DType::I64;
    else throw FieldMismatchError("field spec '" + t + "': dtype '" + d + "', expected f64 or i64");
    if (c.empty() || c.find_first_not_of("0123456789") != std::string::npos || c.size() > 2)
      throw FieldMismatchError("field spec '" + t + "': components '" + c + "', expected 1..64");
    f.components = std::stoi(c);
    if (f.name.empty() || f.name.find_first_not_of("abcdefghijklmnopqrstuvwxyz0123456789_") != std::string::npos ||
        f.components < 1 || f.components > 64)
      throw FieldMismatchError("field spec '" + t + "': expected name [a-z0-9_]+ and 1..64 components");
    return f;
  }
};

using FieldList = std::vector<FieldSpec>;

inline std::string fields_text(const FieldList& fl) {
  std::string s;
  for (std::size_t i = 0; i < fl.size(); ++i) s += (i ? "," : "") + fl[i].text();
  return s;
}

inline FieldList parse_fields(const std::string& text) {
  FieldList out;
  std::stringstream ss(text);
  std::string item;
  while (std::getline(ss, item, ','))
    if (!item.empty()) out.push_back(FieldSpec::parse(item));
  return out;
}

/// Field lists of both directions, agreed at the handshake; first field is tag:i64:1.
struct Schema {
  FieldList dem_to_cfd;  ///< DEM -> CFD fields, in wire order
  FieldList cfd_to_dem;  ///< CFD -> DEM fields, in wire order

  const FieldList& fields(MessageType t) const {
    if (t == MessageType::DemToCfd) return dem_to_cfd;
    if (t == MessageType::CfdToDem) return cfd_to_dem;
    throw ProtocolError(std::string(type_name(t)) + " carries no parcel fields");
  }
  void validate() const {
    for (const FieldList* fl : {&dem_to_cfd, &cfd_to_dem}) {
      const char* label = fl == &dem_to_cfd ? "dem_to_cfd" : "cfd_to_dem";
      if (fl->empty() || (*fl)[0] != FieldSpec{"tag", DType::I64, 1})
        throw FieldMismatchError(std::string("schema ") + label + ": first field must be tag:i64:1");
      for (std::size_t i = 0; i < fl->size(); ++i)
        for (std::size_t j = i + 1; j < fl->size(); ++j)
          if ((*fl)[i].name == (*fl)[j].name)
            throw FieldMismatchError(std::string("schema ") + label + ": duplicate field '" + (*fl)[i].name + "'");
    }
  }
  /// Throw FieldMismatchError naming the first difference to the peer's schema.
  void check_same(const Schema& peer) const {
    const std::pair<const char*, std::pair<const FieldList*, const FieldList*>> dirs[] = {
        {"dem_to_cfd", {&dem_to_cfd, &peer.dem_to_cfd}}, {"cfd_to_dem", {&cfd_to_dem, &peer.cfd_to_dem}}};
    for (const auto& d : dirs) {
      const FieldList& a = *d.second.first;
      const FieldList& b = *d.second.second;
      for (std::size_t i = 0; i < std::max(a.size(), b.size()); ++i) {
        const std::string x = i < a.size() ? a[i].text() : "(none)";
        const std::string y = i < b.size() ? b[i].text() : "(none)";
        if (x != y)
          throw FieldMismatchError(std::string("field mismatch in ") + d.first + " at index " + std::to_string(i) +
                                   ": this side has " + x + ", peer has " + y + " (this side: " + fields_text(a) +
                                   "; peer: " + fields_text(b) + ")");
      }
    }
  }
};

/// The schema of the BGK CFD-DEM coupling (PROTOCOL.md, section Fields).
inline Schema default_schema() {
  const DType f = DType::F64, i = DType::I64;
  return Schema{{{"tag", i, 1}, {"position", f, 3}, {"velocity", f, 3}, {"radius", f, 1}, {"n_p", f, 1},
                 {"density", f, 1}},
                {{"tag", i, 1}, {"ksl", f, 1}, {"gas_velocity", f, 3}, {"explicit_force", f, 3},
                 {"cell_id", i, 1}, {"cell_volume", f, 1}}};
}

/// Contiguous bytes of one encoded message: allocated here, or memory adopted from a transport
/// (a received ZeroMQ message) and released with the buffer. A copy copies the bytes; a move
/// hands them on, so a message travels from the columns a code fills to the socket and from the
/// socket to the columns a code reads without being copied.
class Buffer {
 public:
  Buffer() = default;
  /// n bytes, not initialised.
  explicit Buffer(std::size_t n) { allocate(n); }
  /// A copy of n bytes at p.
  Buffer(const std::uint8_t* p, std::size_t n) {
    allocate(n);
    if (n) std::memcpy(data_, p, n);
  }
  explicit Buffer(const Bytes& b) : Buffer(b.data(), b.size()) {}
  /// Adopts n bytes at p that `owner` keeps alive (released when the last buffer holding it is).
  Buffer(std::shared_ptr<void> owner, std::uint8_t* p, std::size_t n) : owner_(std::move(owner)), data_(p), size_(n) {}
  Buffer(const Buffer& o) : Buffer(o.data_, o.size_) {}
  Buffer(Buffer&& o) noexcept : owner_(std::move(o.owner_)), data_(o.data_), size_(o.size_) {
    o.data_ = nullptr;
    o.size_ = 0;
  }
  Buffer& operator=(const Buffer& o) {
    if (this != &o) *this = Buffer(o);
    return *this;
  }
  Buffer& operator=(Buffer&& o) noexcept {
    owner_ = std::move(o.owner_);
    data_ = o.data_;
    size_ = o.size_;
    o.data_ = nullptr;
    o.size_ = 0;
    return *this;
  }

  std::uint8_t* data() { return data_; }
  const std::uint8_t* data() const { return data_; }
  std::size_t size() const { return size_; }
  bool empty() const { return size_ == 0; }
  Bytes bytes() const { return Bytes(data_, data_ + size_); }
  /// The owner of the bytes, for a transport that hands them to a library without copying;
  /// the buffer is empty afterwards.
  std::shared_ptr<void> release() {
    data_ = nullptr;
    size_ = 0;
    return std::move(owner_);
  }
  bool operator==(const Buffer& o) const { return size_ == o.size_ && (!size_ || !std::memcmp(data_, o.data_, size_)); }
  bool operator!=(const Buffer& o) const { return !(*this == o); }

 private:
  void allocate(std::size_t n) {
    // operator new aligns for every fundamental type: the columns (at offset 64) hold doubles
    auto* p = new std::uint8_t[n ? n : 1];
    owner_ = std::shared_ptr<void>(p, [](void* q) { delete[] static_cast<std::uint8_t*>(q); });
    data_ = p;
    size_ = n;
  }
  std::shared_ptr<void> owner_;   ///< keeps the bytes alive
  std::uint8_t* data_ = nullptr;  ///< first byte
  std::size_t size_ = 0;          ///< number of bytes
};

/// The values of one column, in place in its message: n*components values, parcel-major.
template <class T>
class Span {
 public:
  using value_type = std::remove_cv_t<T>;
  using iterator = T*;
  using const_iterator = T*;
  Span() = default;
  Span(T* p, std::size_t n) : p_(p), n_(n) {}
  Span(const Span&) = default;
  /// Not assignable: `m.f64("a") = other` would rebind a view, not copy values (std::copy them)
  Span& operator=(const Span&) = delete;
  operator Span<const T>() const { return {p_, n_}; }  // NOLINT: as a const view
  T* data() const { return p_; }
  std::size_t size() const { return n_; }
  bool empty() const { return n_ == 0; }
  T& operator[](std::size_t i) const { return p_[i]; }
  T* begin() const { return p_; }
  T* end() const { return p_ + n_; }
  std::vector<value_type> to_vector() const { return std::vector<value_type>(p_, p_ + n_); }

 private:
  T* p_ = nullptr;     ///< first value
  std::size_t n_ = 0;  ///< number of values
};
template <class A, class B>
bool operator==(const Span<A>& a, const Span<B>& b) {
  return a.size() == b.size() && std::equal(a.begin(), a.end(), b.begin());
}
template <class A, class B>
bool operator!=(const Span<A>& a, const Span<B>& b) {
  return !(a == b);
}

/// Where one column of a parcel message lies in the message's buffer.
struct Column {
  FieldSpec spec;           ///< what the column holds
  std::size_t offset = 0;   ///< byte offset of its first value in Message::wire
  std::size_t values = 0;   ///< number of values (parcels * components)
};

/// Whether Message::parcels zero-fills the columns (Fill::None: the caller writes every value).
enum class Fill { Zeros, None };

/// A decoded (or to-be-encoded) message. The columns of a parcel message live in `wire`, the
/// encoded message itself (header, then the columns in schema order), so that encoding writes
/// only the header and CRC and decoding copies nothing.
struct Message {
  MessageType type = MessageType::Bye;  ///< header msg_type
  std::int64_t step = 0;                ///< DEM time step
  double time = 0.0;                    ///< simulated time [s]
  std::int32_t sender_rank = 0;         ///< MPI rank of the sender in its own code
  std::int32_t channel = 0;             ///< channel = DEM rank
  std::uint64_t seq = 0;                ///< per-sender message counter on this channel
  std::string text;                     ///< payload of HELLO/WELCOME/ABORT
  std::vector<Column> columns;          ///< parcel fields in schema order
  std::size_t parcels_n = 0;            ///< parcels in the columns
  Buffer wire;                          ///< header + columns (parcel messages)

  /// Parcel message with columns for n parcels (zero-filled unless fill is Fill::None).
  static Message parcels(MessageType t, const Schema& s, std::size_t n, Fill fill = Fill::Zeros) {
    Message m;
    m.type = t;
    m.parcels_n = n;
    std::size_t off = kHeaderSize;
    for (const auto& f : s.fields(t)) {
      const std::size_t values = n * static_cast<std::size_t>(f.components);
      m.columns.push_back(Column{f, off, values});
      off += 8 * values;
    }
    m.wire = Buffer(off);
    std::memset(m.wire.data(), 0, kHeaderSize);
    if (fill == Fill::Zeros) std::memset(m.wire.data() + kHeaderSize, 0, off - kHeaderSize);
    return m;
  }
  std::size_t parcel_count() const { return parcels_n; }
  const Column& column(const std::string& name) const {
    for (const auto& c : columns)
      if (c.spec.name == name) return c;
    throw FieldMismatchError("message has no field '" + name + "'");
  }
  Span<double> f64(const std::string& name) { return values<double>(column(name), DType::F64, name); }
  Span<std::int64_t> i64(const std::string& name) { return values<std::int64_t>(column(name), DType::I64, name); }
  Span<const double> f64(const std::string& n) const { return const_cast<Message*>(this)->f64(n); }
  Span<const std::int64_t> i64(const std::string& n) const { return const_cast<Message*>(this)->i64(n); }
  /// The values of column c (of either dtype) as raw 8-byte words.
  Span<std::uint64_t> words(const Column& c) {
    return {reinterpret_cast<std::uint64_t*>(wire.data() + c.offset), c.values};
  }

 private:
  template <class T>
  Span<T> values(const Column& c, DType want, const std::string& name) {
    if (c.spec.dtype != want)
      throw FieldMismatchError("field '" + name + "' is not " + (want == DType::F64 ? "f64" : "i64"));
    return {reinterpret_cast<T*>(wire.data() + c.offset), c.values};
  }
};

namespace detail {
template <class T>
void put(std::uint8_t* b, std::size_t off, T v) { std::memcpy(b + off, &v, sizeof(T)); }
template <class T>
void put(Bytes& b, std::size_t off, T v) { put(b.data(), off, v); }
template <class T>
T get(const std::uint8_t* p, std::size_t off) {
  T v;
  std::memcpy(&v, p + off, sizeof(T));
  return v;
}
inline std::string hex32(std::uint32_t v) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%08x", v);
  return buf;
}
/// Header fields and CRC-32 of a message of n parcels whose payload follows the header at b.
inline void write_header(std::uint8_t* b, const Message& m, std::size_t n, std::uint64_t payload) {
  std::memcpy(b, kMagic, 4);
  put<std::uint16_t>(b, 4, kSchemaVersion);
  put<std::uint16_t>(b, 6, static_cast<std::uint16_t>(m.type));
  put<std::int64_t>(b, 8, m.step);
  put<double>(b, 16, m.time);
  put<std::int32_t>(b, 24, m.sender_rank);
  put<std::int32_t>(b, 28, m.channel);
  put<std::int64_t>(b, 32, static_cast<std::int64_t>(n));
  put<std::uint64_t>(b, 40, payload);
  put<std::uint64_t>(b, 48, m.seq);
  put<std::uint32_t>(b, 56, 0);
  std::uint32_t crc = crc32(b, kCrcOffset);
  crc = crc32(b + kHeaderSize, payload, crc);
  put<std::uint32_t>(b, kCrcOffset, crc);
}
/// Payload bytes of a parcel message, after checking its columns against the schema.
inline std::uint64_t parcel_payload(const Message& m, const Schema* schema) {
  if (!schema) throw std::invalid_argument("encode: a schema is needed for parcel messages");
  const FieldList& fl = schema->fields(m.type);
  if (m.columns.size() != fl.size())
    throw FieldMismatchError(std::string("encode ") + type_name(m.type) + ": " + std::to_string(m.columns.size()) +
                             " columns, schema has " + std::to_string(fl.size()) + " fields (" + fields_text(fl) + ")");
  const std::size_t n = m.parcel_count();
  std::uint64_t payload = 0;
  for (std::size_t i = 0; i < fl.size(); ++i) {
    const Column& c = m.columns[i];
    if (c.spec != fl[i])
      throw FieldMismatchError("encode: column " + std::to_string(i) + " is " + c.spec.text() + ", schema has " +
                               fl[i].text());
    if (c.values != n * static_cast<std::size_t>(c.spec.components))
      throw FieldMismatchError("encode: field '" + c.spec.name + "' has " + std::to_string(c.values) +
                               " values, expected " + std::to_string(n * c.spec.components) + " for " +
                               std::to_string(n) + " parcels");
    if (c.offset + 8 * c.values > m.wire.size())
      throw std::invalid_argument("encode: field '" + c.spec.name + "' lies outside the message's buffer");
    payload += 8 * c.values;
  }
  return payload;
}
/// The columns lie one after the other from the end of the header to the end of the buffer.
inline bool in_wire_order(const Message& m, std::uint64_t payload) {
  std::size_t off = kHeaderSize;
  for (const Column& c : m.columns) {
    if (c.offset != off) return false;
    off += 8 * c.values;
  }
  return m.wire.size() == kHeaderSize + payload;
}
inline bool is_parcel(MessageType t) { return t == MessageType::DemToCfd || t == MessageType::CfdToDem; }
}  // namespace detail

/// Decoded fixed header.
struct Header {
  std::uint16_t version;       ///< schema version
  MessageType type;            ///< message type
  std::int64_t step;           ///< DEM step
  double time;                 ///< simulated time
  std::int32_t sender_rank;    ///< sender's rank
  std::int32_t channel;        ///< channel
  std::int64_t parcel_count;   ///< parcels in payload
  std::uint64_t payload_bytes; ///< payload length
  std::uint64_t seq;           ///< sequence number
  std::uint32_t crc;           ///< stored CRC-32
};

/// Encode with header and CRC-32 into new bytes.  Parcel messages are checked against the schema.
inline Bytes encode(const Message& m, const Schema* schema = nullptr) {
  const bool parcel = detail::is_parcel(m.type);
  const std::size_t n = parcel ? m.parcel_count() : 0;
  const std::uint64_t payload =
      parcel ? detail::parcel_payload(m, schema) : m.type == MessageType::Bye ? 0 : m.text.size();
  Bytes b(kHeaderSize + payload);
  std::size_t off = kHeaderSize;
  if (parcel) {
    for (const Column& c : m.columns) {
      const std::size_t bytes = 8 * c.values;
      if (bytes) std::memcpy(b.data() + off, m.wire.data() + c.offset, bytes);
      off += bytes;
    }
  } else if (payload) {
    std::memcpy(b.data() + off, m.text.data(), payload);
  }
  detail::write_header(b.data(), m, n, payload);
  return b;
}

/// Encode a message into its own buffer and hand that on: a parcel message made by
/// Message::parcels or decode() gets its header and CRC-32 written in place, without a copy of
/// its columns; any other is encoded into a new buffer.
inline Buffer encode_in_place(Message&& m, const Schema* schema = nullptr) {
  if (detail::is_parcel(m.type)) {
    const std::uint64_t payload = detail::parcel_payload(m, schema);
    if (detail::in_wire_order(m, payload)) {
      detail::write_header(m.wire.data(), m, m.parcel_count(), payload);
      m.columns.clear();
      m.parcels_n = 0;
      return std::move(m.wire);
    }
  }
  const Bytes b = encode(static_cast<const Message&>(m), schema);
  return Buffer(b);
}

/// Check magic, version, length, type and CRC-32; the payload is not interpreted.
inline Header peek_header(const std::uint8_t* p, std::size_t size) {
  if (size < 8) throw ProtocolError("truncated message: " + std::to_string(size) + " bytes, header needs 64");
  if (std::memcmp(p, kMagic, 4) != 0) throw ProtocolError("bad magic, expected 'BGKC'");
  Header h{};
  h.version = detail::get<std::uint16_t>(p, 4);
  if (h.version != kSchemaVersion)
    throw SchemaVersionError("schema version mismatch: message has version " + std::to_string(h.version) +
                             ", this side speaks " + std::to_string(kSchemaVersion));
  if (size < kHeaderSize) throw ProtocolError("truncated message: " + std::to_string(size) + " bytes, header needs 64");
  const auto t = detail::get<std::uint16_t>(p, 6);
  h.step = detail::get<std::int64_t>(p, 8);
  if (t < 1 || t > 6) throw ProtocolError("unknown message type " + std::to_string(t) + " at step " + std::to_string(h.step));
  h.type = static_cast<MessageType>(t);
  h.time = detail::get<double>(p, 16);
  h.sender_rank = detail::get<std::int32_t>(p, 24);
  h.channel = detail::get<std::int32_t>(p, 28);
  h.parcel_count = detail::get<std::int64_t>(p, 32);
  h.payload_bytes = detail::get<std::uint64_t>(p, 40);
  h.seq = detail::get<std::uint64_t>(p, 48);
  h.crc = detail::get<std::uint32_t>(p, kCrcOffset);
  if (h.payload_bytes != size - kHeaderSize)
    throw ProtocolError(std::string("length mismatch in ") + type_name(h.type) + " message at step " +
                        std::to_string(h.step) + ": header says " + std::to_string(h.payload_bytes) +
                        " payload bytes, received " + std::to_string(size - kHeaderSize));
  const std::uint32_t computed = crc32(p + kHeaderSize, size - kHeaderSize, crc32(p, kCrcOffset));
  if (computed != h.crc)
    throw ChecksumError(std::string("checksum mismatch in ") + type_name(h.type) + " message at step " +
                        std::to_string(h.step) + " (channel " + std::to_string(h.channel) + "): header CRC-32 " +
                        detail::hex32(h.crc) + ", computed " + detail::hex32(computed));
  return h;
}
inline Header peek_header(const Bytes& b) { return peek_header(b.data(), b.size()); }
inline Header peek_header(const Buffer& b) { return peek_header(b.data(), b.size()); }

/// Decode and validate a message produced by encode() (C++ or Python). The columns of a
/// parcel message stay where they are, in the buffer the message keeps (moved in: no copy;
/// copied only if the transport's memory does not align the values to 8 bytes).
inline Message decode(Buffer b, const Schema* schema = nullptr) {
  const Header h = peek_header(b);
  Message m;
  m.type = h.type; m.step = h.step; m.time = h.time; m.sender_rank = h.sender_rank; m.channel = h.channel; m.seq = h.seq;
  const std::uint8_t* p = b.data() + kHeaderSize;
  if (detail::is_parcel(h.type)) {
    if (!schema) throw std::invalid_argument("decode: a schema is needed for parcel messages");
    const FieldList& fl = schema->fields(h.type);
    std::uint64_t per = 0;
    for (const auto& f : fl) per += 8 * static_cast<std::uint64_t>(f.components);
    if (h.parcel_count < 0 || static_cast<std::uint64_t>(h.parcel_count) * per != h.payload_bytes)
      throw FieldMismatchError(std::string(type_name(h.type)) + " message at step " + std::to_string(h.step) + ": " +
                               std::to_string(h.payload_bytes) + " payload bytes do not fit " +
                               std::to_string(h.parcel_count) + " parcels of fields " + fields_text(fl));
    const std::size_t n = static_cast<std::size_t>(h.parcel_count);
    m.parcels_n = n;
    std::size_t off = kHeaderSize;
    for (const auto& f : fl) {
      const std::size_t values = n * static_cast<std::size_t>(f.components);
      m.columns.push_back(Column{f, off, values});
      off += 8 * values;
    }
    if (reinterpret_cast<std::uintptr_t>(p) % alignof(double) != 0) b = Buffer(b.data(), b.size());
    m.wire = std::move(b);
  } else if (h.type != MessageType::Bye) {
    m.text.assign(reinterpret_cast<const char*>(p), h.payload_bytes);
  }
  return m;
}
inline Message decode(const Bytes& b, const Schema* schema = nullptr) { return decode(Buffer(b), schema); }

/// Handshake payload: key=value lines ended by '\n', in insertion order.
using Entries = std::vector<std::pair<std::string, std::string>>;

inline std::string format_entries(const Entries& e) {
  std::string s;
  for (const auto& kv : e) s += kv.first + "=" + kv.second + "\n";
  return s;
}
inline std::map<std::string, std::string> parse_entries(const std::string& text) {
  std::map<std::string, std::string> out;
  std::stringstream ss(text);
  std::string line;
  while (std::getline(ss, line)) {
    if (line.empty()) continue;
    const auto eq = line.find('=');
    if (eq == std::string::npos) throw ProtocolError("handshake line '" + line + "': expected key=value");
    out[line.substr(0, eq)] = line.substr(eq + 1);
  }
  return out;
}

}  // namespace bgkcoupling
