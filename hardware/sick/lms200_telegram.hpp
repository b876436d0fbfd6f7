#pragma once

// SICK LMS 200 telegram framing (RS-232/RS-422): pure byte-exact encoding of host
// commands and an incremental decoder of the byte stream. No I/O, no clocks: the driver
// feeds the bytes it read and times its own requests. Protocol facts and their sources
// are in docs/protocols.md.

#include <cstddef>
#include <cstdint>
#include <span>
#include <string_view>
#include <vector>

namespace patrol::sick {

inline constexpr std::uint8_t kStx = 0x02;  ///< start of every telegram
inline constexpr std::uint8_t kAck = 0x06;  ///< single byte before a reply: command accepted
inline constexpr std::uint8_t kNak = 0x15;  ///< single byte: command refused (e.g. bad CRC)
inline constexpr std::uint8_t kHostAddress = 0x00;     ///< address byte of host commands
inline constexpr std::uint8_t kScannerAddress = 0x80;  ///< address byte of scanner replies

/// Largest length field (command + data + status bytes) any LMS 2xx telegram carries: a
/// 0xB0 scan of 401 values plus optional indices is 806 bytes; 812 is the limit the
/// widely used open-source LMS 2xx driver assumes too. A length above this is not a
/// telegram, so the decoder rejects it before buffering anything.
inline constexpr std::size_t kMaxPayloadLength = 812;
/// STX + address + 2 length bytes.
inline constexpr std::size_t kHeaderLength = 4;
inline constexpr std::size_t kCrcLength = 2;

/// SICK's CRC-16 of the LMS 2xx telegram listing (generator constant 0x8005 applied the
/// way SICK's reference C code does: shift, xor the constant on carry, then xor the
/// current and previous byte as one 16-bit word). Computed over everything from STX up
/// to, excluding, the CRC itself; sent low byte first.
std::uint16_t crc16(std::span<const std::uint8_t> bytes);

/// One telegram: address byte and payload (command byte, data, and for replies the
/// trailing status byte). The length field is payload.size().
struct Telegram {
  std::uint8_t address = kHostAddress;
  std::vector<std::uint8_t> payload;

  std::uint8_t command() const { return payload.empty() ? 0 : payload.front(); }
  bool operator==(const Telegram&) const = default;
};

/// The bytes on the wire: STX, address, little-endian length, payload, CRC (low first).
/// Precondition: 1 <= payload.size() <= kMaxPayloadLength.
std::vector<std::uint8_t> encode(const Telegram& telegram);
std::vector<std::uint8_t> encode(std::uint8_t address, std::span<const std::uint8_t> payload);

// ---- Host commands (each returns the complete telegram bytes, address kHostAddress) ----

/// Serial rates of the LMS 2xx; the value is the mode byte of command 0x20.
enum class BaudRate : std::uint8_t {
  k9600 = 0x42,
  k19200 = 0x41,
  k38400 = 0x40,
  k500000 = 0x48,
};
/// Bits per second of a rate (for pacing and for the termios speed).
unsigned baud_bits_per_second(BaudRate rate);

/// Operating modes of command 0x20 (the subset patrold uses).
enum class OperatingMode : std::uint8_t {
  kSetup = 0x00,              ///< installation mode, needs the password
  kContinuousAll = 0x24,      ///< stream every scan, all values (0xB0 telegrams)
  kOnRequest = 0x25,          ///< values only on request (the power-on mode)
  kContinuousPartial = 0x2A,  ///< stream each partial scan of an interlaced 0.25 deg scan
};

inline constexpr std::string_view kDefaultPassword = "SICK_LMS";

std::vector<std::uint8_t> encode_switch_baud(BaudRate rate);  // 0x20 0x4x
std::vector<std::uint8_t> encode_setup_mode(std::string_view password = kDefaultPassword);
std::vector<std::uint8_t> encode_operating_mode(OperatingMode mode);  // 0x20 mode
std::vector<std::uint8_t> encode_continuous_output();                 ///< 0x20 0x24
std::vector<std::uint8_t> encode_stop_continuous();  ///< 0x20 0x25 (back to on request)

/// Angular variant of command 0x3B: field of view and step. The LMS 200 supports 100 deg
/// at 0.25, 0.5, 1 deg and 180 deg at 0.5, 1 deg (no 180 deg at 0.25 deg).
struct Variant {
  std::uint16_t angle_deg = 180;       ///< field of view, degrees: 100 or 180
  std::uint16_t resolution_cdeg = 50;  ///< angular step, 1/100 deg: 25, 50 or 100

  bool supported() const;
  /// Beams in a complete scan: angle / step + 1 (e.g. 401 for 100 deg at 0.25 deg).
  std::size_t beam_count() const;
  /// Angle of the first beam in the scanner's frame (0 = rightmost, 90 = straight ahead):
  /// (180 - angle) / 2 degrees.
  double first_beam_deg() const;
  double step_deg() const { return resolution_cdeg / 100.0; }
  bool operator==(const Variant&) const = default;
};
/// 0x3B angle(LE16) resolution(LE16). Throws std::invalid_argument on an unsupported pair.
std::vector<std::uint8_t> encode_set_variant(Variant variant);

/// Configuration block of 0x74/0x77. Public sources disagree on its length (32 to 35
/// bytes by firmware), so it is kept as raw bytes of at least kMinConfigLength, with
/// accessors for the fields patrold uses.
inline constexpr std::size_t kMinConfigLength = 32;
enum class Units : std::uint8_t { kCentimetres = 0, kMillimetres = 1, kDecimetres = 2 };
struct ConfigBlock {
  std::vector<std::uint8_t> bytes;  ///< as read by 0x74, size >= kMinConfigLength

  static constexpr std::size_t kMeasuringModeOffset = 4;  ///< 0x00 = 8/80 m, fields A, B, dazzle
  static constexpr std::size_t kUnitsOffset = 5;          ///< 0x00 cm, 0x01 mm
  std::uint8_t measuring_mode() const { return bytes.at(kMeasuringModeOffset); }
  Units units() const { return static_cast<Units>(bytes.at(kUnitsOffset)); }
  void set_units(Units units) { bytes.at(kUnitsOffset) = static_cast<std::uint8_t>(units); }
  bool operator==(const ConfigBlock&) const = default;
};
std::vector<std::uint8_t> encode_read_config();  ///< 0x74
/// 0x77 + block (needs setup mode first). Throws std::invalid_argument if the block is
/// shorter than kMinConfigLength or does not fit a telegram.
std::vector<std::uint8_t> encode_write_config(const ConfigBlock& config);
std::vector<std::uint8_t> encode_request_type();    ///< 0x3A
std::vector<std::uint8_t> encode_request_status();  ///< 0x31
std::vector<std::uint8_t> encode_reset();           ///< 0x10
std::vector<std::uint8_t> encode_single_scan();     ///< 0x30 0x01: one scan, all values

// ---- Incremental decoder ----

/// What the byte stream yielded, in arrival order.
struct DecoderEvent {
  enum class Kind { kAckByte, kNakByte, kTelegram };
  Kind kind = Kind::kTelegram;
  Telegram telegram;  ///< for kTelegram only
};

/// Counters of everything the decoder threw away (for the driver's metrics).
struct DecoderCounters {
  std::uint64_t telegrams = 0;  ///< good telegrams (CRC verified)
  std::uint64_t acks = 0;
  std::uint64_t naks = 0;
  std::uint64_t garbage_bytes = 0;  ///< bytes skipped while hunting for STX
  std::uint64_t bad_crc = 0;        ///< complete frames whose CRC did not match
  std::uint64_t bad_length = 0;     ///< length fields of 0 or above kMaxPayloadLength
  std::uint64_t resyncs = 0;        ///< times a candidate frame was abandoned
};

struct DecoderOptions {
  /// Whether 0x06/0x15 between telegrams are ACK/NAK (scanner -> host). A scanner
  /// reading host commands sets false: there these bytes are garbage.
  bool accept_ack_nak = true;
};

/// Feeds bytes in any chunking, yields ACK/NAK/telegram events. On a bad CRC or an
/// impossible length it abandons the candidate frame and re-scans its bytes after the
/// false STX, so a real telegram that began inside the garbage is still found. It never
/// holds more than kHeaderLength + kMaxPayloadLength + kCrcLength bytes.
class TelegramDecoder {
 public:
  explicit TelegramDecoder(DecoderOptions options = {}) : options_(options) {}

  /// Appends the events found in `bytes` to `events`.
  void feed(std::span<const std::uint8_t> bytes, std::vector<DecoderEvent>& events);
  std::vector<DecoderEvent> feed(std::span<const std::uint8_t> bytes);

  /// Drops a partial frame (e.g. after the port was reopened or the baud rate changed).
  void reset() { buffer_.clear(); }
  /// Bytes of a partial frame held now (0 while hunting for STX).
  std::size_t buffered() const { return buffer_.size(); }
  const DecoderCounters& counters() const { return counters_; }

 private:
  void push(std::uint8_t byte, std::vector<DecoderEvent>& events);

  DecoderOptions options_;
  std::vector<std::uint8_t> buffer_;   ///< the candidate frame, from its STX
  std::vector<std::uint8_t> pending_;  ///< bytes to (re-)scan, reused to avoid allocations
  DecoderCounters counters_;
};

}  // namespace patrol::sick
