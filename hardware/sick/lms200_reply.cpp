#include "hardware/sick/lms200_reply.hpp"

#include <cassert>
#include <cmath>
#include <cstdio>
#include <string>
#include <type_traits>

namespace patrol::sick {

NoReturn classify_distance(std::uint16_t value13) {
  switch (value13 & kDistanceMask) {
    case 8191:
      return NoReturn::kInvalid;
    case 8190:
      return NoReturn::kDazzled;
    case 8189:
      return NoReturn::kOverflow;
    case 8187:
      return NoReturn::kLowSignal;
    case 8186:
      return NoReturn::kReadError;
    case 8183:
      return NoReturn::kBeyondRange;
    case 8184:
    case 8185:
    case 8188:
      return NoReturn::kReservedCode;
    default:
      return NoReturn::kNone;
  }
}

std::uint16_t special_code(NoReturn reason) {
  switch (reason) {
    case NoReturn::kInvalid:
      return 8191;
    case NoReturn::kDazzled:
      return 8190;
    case NoReturn::kOverflow:
      return 8189;
    case NoReturn::kLowSignal:
      return 8187;
    case NoReturn::kReadError:
      return 8186;
    case NoReturn::kBeyondRange:
      return 8183;
    case NoReturn::kNone:
    case NoReturn::kReservedCode:
      break;
  }
  assert(false && "no single code for this reason");
  return 8191;
}

std::string_view to_string(NoReturn reason) {
  switch (reason) {
    case NoReturn::kNone:
      return "return";
    case NoReturn::kInvalid:
      return "invalid measurement";
    case NoReturn::kDazzled:
      return "dazzled";
    case NoReturn::kOverflow:
      return "operation overflow";
    case NoReturn::kLowSignal:
      return "signal too low";
    case NoReturn::kReadError:
      return "channel read error";
    case NoReturn::kBeyondRange:
      return "beyond maximum range";
    case NoReturn::kReservedCode:
      return "reserved code";
  }
  return "unknown";
}

std::optional<std::uint32_t> Measurement::range_mm(Units units) const {
  if (!has_return()) return std::nullopt;
  switch (units) {
    case Units::kMillimetres:
      return value;
    case Units::kCentimetres:
      return value * 10U;
    case Units::kDecimetres:
      return value * 100U;
  }
  return std::nullopt;
}

std::uint16_t measurement_word(const Measurement& m) {
  return static_cast<std::uint16_t>((m.value & kDistanceMask) | ((m.flags & 0x7U) << 13U));
}

Measurement decode_measurement(std::uint16_t word) {
  Measurement m;
  m.value = static_cast<std::uint16_t>(word & kDistanceMask);
  m.flags = static_cast<std::uint8_t>(word >> 13U);
  m.no_return = classify_distance(m.value);
  return m;
}

Measurement measurement_from_mm(double range_mm, Units units) {
  double per_unit = 1.0;
  if (units == Units::kCentimetres) per_unit = 10.0;
  if (units == Units::kDecimetres) per_unit = 100.0;
  Measurement m;
  if (!std::isfinite(range_mm) || range_mm < 0.0) {
    m.value = special_code(NoReturn::kBeyondRange);
    m.no_return = NoReturn::kBeyondRange;
    return m;
  }
  const double v = std::round(range_mm / per_unit);
  if (v >= kFirstSpecialCode) {
    m.value = special_code(NoReturn::kBeyondRange);
    m.no_return = NoReturn::kBeyondRange;
  } else {
    m.value = static_cast<std::uint16_t>(v);
  }
  return m;
}

std::string StatusReply::software_version() const {
  const std::size_t n = data.size() < 7 ? data.size() : 7;
  return {data.begin(), data.begin() + static_cast<std::ptrdiff_t>(n)};
}

std::optional<std::uint8_t> StatusReply::operating_mode() const {
  if (data.size() < 8) return std::nullopt;
  return data[7];
}

namespace {

std::uint16_t le16(const std::vector<std::uint8_t>& p, std::size_t at) {
  return static_cast<std::uint16_t>(p[at] | (p[at + 1] << 8U));
}

MalformedReply malformed(std::uint8_t command, const std::string& what) {
  char code[8];
  std::snprintf(code, sizeof code, "0x%02X", command);
  return {command, std::string("LMS reply ") + code + ": " + what};
}

std::string text_of(const std::vector<std::uint8_t>& p, std::size_t begin, std::size_t end) {
  std::string s(p.begin() + static_cast<std::ptrdiff_t>(begin),
                p.begin() + static_cast<std::ptrdiff_t>(end));
  return s;
}

Reply parse_scan(const std::vector<std::uint8_t>& p) {
  // command, count word, 2 * count value bytes, [trailer], status.
  if (p.size() < 4) return malformed(p[0], "scan shorter than its count word");
  const std::uint16_t word = le16(p, 1);
  const std::size_t count = word & 0x3FFU;
  const std::size_t needed = 1 + 2 + 2 * count + 1;
  if (p.size() < needed) {
    return malformed(p[0], "count " + std::to_string(count) + " needs " + std::to_string(needed) +
                               " bytes, telegram has " + std::to_string(p.size()));
  }
  // At most the real-time index bytes may follow the values (public sources: 0 or 1).
  constexpr std::size_t kMaxTrailer = 2;
  if (p.size() > needed + kMaxTrailer) {
    return malformed(p[0], "count " + std::to_string(count) + " leaves " +
                               std::to_string(p.size() - needed) + " unexplained bytes");
  }
  const unsigned units = word >> 14U;
  if (units > 2) return malformed(p[0], "units bits 14-15 = 3 are reserved");
  ScanReply scan;
  scan.partial_bits = static_cast<std::uint8_t>((word >> 11U) & 0x7U);
  scan.units = static_cast<Units>(units);
  scan.values.reserve(count);
  for (std::size_t i = 0; i < count; ++i) {
    scan.values.push_back(decode_measurement(le16(p, 3 + 2 * i)));
  }
  scan.trailer.assign(p.begin() + static_cast<std::ptrdiff_t>(3 + 2 * count), p.end() - 1);
  scan.status.raw = p.back();
  return scan;
}

}  // namespace

Reply parse_reply(const Telegram& telegram) {
  const std::vector<std::uint8_t>& p = telegram.payload;
  if (p.empty()) return malformed(0, "empty payload");
  const std::uint8_t command = p[0];
  // Every typed reply ends with the status byte.
  const auto need = [&](std::size_t n) { return p.size() >= n; };
  const DeviceStatus status{p.back()};
  switch (command) {
    case reply_code::kModeSwitch:
      if (p.size() != 3) return malformed(command, "mode switch reply must be 3 bytes");
      return ModeSwitchReply{p[1], status};
    case reply_code::kScan:
      return parse_scan(p);
    case reply_code::kVariant:
      if (p.size() != 7) return malformed(command, "variant reply must be 7 bytes");
      return VariantReply{p[1] == 0x01, Variant{le16(p, 2), le16(p, 4)}, status};
    case reply_code::kConfig:
      if (!need(1 + kMinConfigLength + 1)) {
        return malformed(
            command, "configuration shorter than " + std::to_string(kMinConfigLength) + " bytes");
      }
      return ConfigReply{ConfigBlock{{p.begin() + 1, p.end() - 1}}, status};
    case reply_code::kConfigWrite:
      if (!need(2 + kMinConfigLength + 1)) {
        return malformed(
            command, "configuration shorter than " + std::to_string(kMinConfigLength) + " bytes");
      }
      return ConfigWriteReply{p[1] == 0x01, ConfigBlock{{p.begin() + 2, p.end() - 1}}, status};
    case reply_code::kType:
      if (!need(2)) return malformed(command, "no status byte");
      return TypeReply{text_of(p, 1, p.size() - 1), status};
    case reply_code::kStatus:
      if (!need(2)) return malformed(command, "no status byte");
      return StatusReply{{p.begin() + 1, p.end() - 1}, status};
    case reply_code::kReset:
      if (p.size() != 2) return malformed(command, "reset reply must be 2 bytes");
      return ResetReply{status};
    case reply_code::kPowerOn:
      if (!need(2)) return malformed(command, "no status byte");
      return PowerOnReply{text_of(p, 1, p.size() - 1), status};
    case reply_code::kIncorrectCommand:
      if (!need(2)) return malformed(command, "no status byte");
      return IncorrectCommandReply{{p.begin() + 1, p.end() - 1}, status};
    default:
      return UnknownReply{command, {p.begin() + 1, p.end()}};
  }
}

namespace {

void put_le16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFFU));
  out.push_back(static_cast<std::uint8_t>(v >> 8U));
}

template <class... Ts>
struct overloaded : Ts... {
  using Ts::operator()...;
};
template <class... Ts>
overloaded(Ts...) -> overloaded<Ts...>;

}  // namespace

Telegram reply_telegram(const Reply& reply) {
  Telegram t;
  t.address = kScannerAddress;
  std::vector<std::uint8_t>& p = t.payload;
  std::visit(overloaded{
                 [&](const ModeSwitchReply& r) {
                   p = {reply_code::kModeSwitch, r.result, r.status.raw};
                 },
                 [&](const ScanReply& r) {
                   assert(r.values.size() <= 0x3FFU);
                   p.push_back(reply_code::kScan);
                   put_le16(p, static_cast<std::uint16_t>(r.values.size() |
                                                          ((r.partial_bits & 0x7U) << 11U) |
                                                          (static_cast<unsigned>(r.units) << 14U)));
                   for (const Measurement& m : r.values) put_le16(p, measurement_word(m));
                   p.insert(p.end(), r.trailer.begin(), r.trailer.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const VariantReply& r) {
                   p = {reply_code::kVariant, static_cast<std::uint8_t>(r.accepted ? 1 : 0)};
                   put_le16(p, r.variant.angle_deg);
                   put_le16(p, r.variant.resolution_cdeg);
                   p.push_back(r.status.raw);
                 },
                 [&](const ConfigReply& r) {
                   p = {reply_code::kConfig};
                   p.insert(p.end(), r.config.bytes.begin(), r.config.bytes.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const ConfigWriteReply& r) {
                   p = {reply_code::kConfigWrite, static_cast<std::uint8_t>(r.accepted ? 1 : 0)};
                   p.insert(p.end(), r.config.bytes.begin(), r.config.bytes.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const TypeReply& r) {
                   p = {reply_code::kType};
                   p.insert(p.end(), r.type.begin(), r.type.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const StatusReply& r) {
                   p = {reply_code::kStatus};
                   p.insert(p.end(), r.data.begin(), r.data.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const ResetReply& r) {
                   p = {reply_code::kReset, r.status.raw};
                 },
                 [&](const PowerOnReply& r) {
                   p = {reply_code::kPowerOn};
                   p.insert(p.end(), r.text.begin(), r.text.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const IncorrectCommandReply& r) {
                   p = {reply_code::kIncorrectCommand};
                   p.insert(p.end(), r.data.begin(), r.data.end());
                   p.push_back(r.status.raw);
                 },
                 [&](const UnknownReply& r) {
                   p = {r.command};
                   p.insert(p.end(), r.data.begin(), r.data.end());
                 },
                 [&](const MalformedReply& r) {
                   assert(false && "a malformed reply has no telegram");
                   p = {r.command};
                 },
             },
             reply);
  assert(!p.empty() && p.size() <= kMaxPayloadLength);
  return t;
}

}  // namespace patrol::sick
