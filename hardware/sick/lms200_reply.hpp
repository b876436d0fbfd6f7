#pragma once

// Replies of the SICK LMS 200, parsed from (and, for the emulator, encoded into) the
// payload of a telegram. Byte layouts and their sources are in docs/protocols.md.

#include <cstdint>
#include <optional>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "hardware/sick/lms200_telegram.hpp"

namespace patrol::sick {

/// Status byte closing every reply. 0x10 is what a healthy LMS 200 sends; the low three
/// bits are the error class (0 none, 1 info, 2 warning, 3 error, 4 fatal) and bit 7 is
/// the pollution flag, per the telegram listing (not verified on hardware).
struct DeviceStatus {
  std::uint8_t raw = 0x10;
  int error_class() const { return raw & 0x07; }
  bool polluted() const { return (raw & 0x80) != 0; }
  bool healthy() const { return error_class() == 0 && !polluted(); }
  bool operator==(const DeviceStatus&) const = default;
};

/// Why a beam has no range. The distance field has 13 bits; its top codes are reserved.
enum class NoReturn : std::uint8_t {
  kNone = 0,      ///< a valid distance
  kInvalid,       ///< 8191: measured value not valid
  kDazzled,       ///< 8190: dazzled
  kOverflow,      ///< 8189: operation overflow
  kLowSignal,     ///< 8187: signal-to-noise ratio too small
  kReadError,     ///< 8186: error reading channel 1
  kBeyondRange,   ///< 8183: measured value beyond the maximum range
  kReservedCode,  ///< 8184, 8185, 8188: codes above the range with no published meaning
};
inline constexpr std::uint16_t kDistanceMask = 0x1FFF;  ///< 13-bit distances
inline constexpr std::uint16_t kFirstSpecialCode = 8183;
/// The reason a 13-bit distance value is not a range (kNone for 0..8182).
NoReturn classify_distance(std::uint16_t value13);
/// The 13-bit code the scanner sends for a reason (inverse of classify_distance; kNone
/// and kReservedCode have no single code and are not accepted).
std::uint16_t special_code(NoReturn reason);
std::string_view to_string(NoReturn reason);

/// One beam of a 0xB0 scan.
struct Measurement {
  std::uint16_t value = 0;  ///< 13-bit distance in the scan's units, or a special code
  std::uint8_t flags = 0;   ///< bits 13-15 of the word (fields A/B/dazzle in mode 0x00)
  NoReturn no_return = NoReturn::kNone;

  bool has_return() const { return no_return == NoReturn::kNone; }
  /// The range in millimetres, or nullopt for no return.
  std::optional<std::uint32_t> range_mm(Units units) const;
  bool operator==(const Measurement&) const = default;
};
/// The 16-bit word of a measurement: flags in bits 13-15 over the 13-bit value.
std::uint16_t measurement_word(const Measurement& m);
Measurement decode_measurement(std::uint16_t word);
/// The measurement encoding a range in millimetres: rounded to the units, and the
/// beyond-range code when it does not fit the 13 bits.
Measurement measurement_from_mm(double range_mm, Units units);

/// 0xA0: answer to 0x20 (operating mode / baud rate).
struct ModeSwitchReply {
  std::uint8_t result = 0;  ///< 0 success, 1 wrong password, 2 refused by an LMS error
  DeviceStatus status;
  bool accepted() const { return result == 0; }
  bool operator==(const ModeSwitchReply&) const = default;
};

/// 0xB0: one scan (complete, or one partial scan of an interlaced 0.25 deg scan).
struct ScanReply {
  /// Bits 11-13 of the count word as sent. Bits 11-12 are the partial-scan index
  /// (offset 0, 0.25, 0.5, 0.75 deg); bit 13 is kept but has no published meaning.
  std::uint8_t partial_bits = 0;
  Units units = Units::kMillimetres;  ///< bits 14-15 of the count word
  std::vector<Measurement> values;    ///< count = values.size(), bits 0-9 (at most 1023)
  /// Bytes between the values and the status (real-time scan index when configured).
  std::vector<std::uint8_t> trailer;
  DeviceStatus status;

  int partial_index() const { return partial_bits & 0x3; }
  bool operator==(const ScanReply&) const = default;
};

/// 0xBB: answer to 0x3B.
struct VariantReply {
  bool accepted = false;  ///< first data byte 0x01
  Variant variant;
  DeviceStatus status;
  bool operator==(const VariantReply&) const = default;
};

/// 0xF4: answer to 0x74.
struct ConfigReply {
  ConfigBlock config;
  DeviceStatus status;
  bool operator==(const ConfigReply&) const = default;
};

/// 0xF7: answer to 0x77.
struct ConfigWriteReply {
  bool accepted = false;  ///< first data byte 0x01
  ConfigBlock config;     ///< the configuration now in force
  DeviceStatus status;
  bool operator==(const ConfigWriteReply&) const = default;
};

/// 0xBA: answer to 0x3A, e.g. "LMS200;30106;V02.10 ".
struct TypeReply {
  std::string type;
  DeviceStatus status;
  bool operator==(const TypeReply&) const = default;
};

/// 0xB1: answer to 0x31. Only the software version (first 7 bytes) and the operating
/// mode (byte 7) are interpreted; the rest differs by firmware and is kept raw.
struct StatusReply {
  std::vector<std::uint8_t> data;
  DeviceStatus status;
  std::string software_version() const;
  std::optional<std::uint8_t> operating_mode() const;
  bool operator==(const StatusReply&) const = default;
};

/// 0x91: answer to 0x10 (reset); a 0x90 power-on telegram follows at 9600 baud.
struct ResetReply {
  DeviceStatus status;
  bool operator==(const ResetReply&) const = default;
};

/// 0x90: sent after power-on or reset, text naming the device.
struct PowerOnReply {
  std::string text;
  DeviceStatus status;
  bool operator==(const PowerOnReply&) const = default;
};

/// 0x92: the scanner did not understand the last command.
struct IncorrectCommandReply {
  std::vector<std::uint8_t> data;
  DeviceStatus status;
  bool operator==(const IncorrectCommandReply&) const = default;
};

/// A well-framed reply this parser has no type for.
struct UnknownReply {
  std::uint8_t command = 0;
  std::vector<std::uint8_t> data;  ///< everything after the command byte
  bool operator==(const UnknownReply&) const = default;
};

/// A reply whose content contradicts its type (e.g. count and length disagree).
struct MalformedReply {
  std::uint8_t command = 0;
  std::string message;  ///< names the problem
  bool operator==(const MalformedReply&) const = default;
};

using Reply = std::variant<ModeSwitchReply, ScanReply, VariantReply, ConfigReply, ConfigWriteReply,
                           TypeReply, StatusReply, ResetReply, PowerOnReply, IncorrectCommandReply,
                           UnknownReply, MalformedReply>;

/// Reply codes (request code + 0x80, except the spontaneous 0x90 and 0x92).
namespace reply_code {
inline constexpr std::uint8_t kPowerOn = 0x90;
inline constexpr std::uint8_t kReset = 0x91;
inline constexpr std::uint8_t kIncorrectCommand = 0x92;
inline constexpr std::uint8_t kModeSwitch = 0xA0;
inline constexpr std::uint8_t kScan = 0xB0;
inline constexpr std::uint8_t kStatus = 0xB1;
inline constexpr std::uint8_t kType = 0xBA;
inline constexpr std::uint8_t kVariant = 0xBB;
inline constexpr std::uint8_t kConfig = 0xF4;
inline constexpr std::uint8_t kConfigWrite = 0xF7;
}  // namespace reply_code

/// Interprets a telegram from the scanner. Never throws: content that contradicts its
/// type comes back as MalformedReply with the reason.
Reply parse_reply(const Telegram& telegram);

/// The telegram (address kScannerAddress) carrying a reply: the emulator's encoder, and
/// the inverse of parse_reply for every type but UnknownReply/MalformedReply data
/// invariants. Precondition: the reply fits a telegram.
Telegram reply_telegram(const Reply& reply);

}  // namespace patrol::sick
