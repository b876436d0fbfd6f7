#include "hardware/sick/lms200_telegram.hpp"

#include <cassert>
#include <stdexcept>
#include <string>

namespace patrol::sick {

std::uint16_t crc16(std::span<const std::uint8_t> bytes) {
  // SICK's reference algorithm: not a table-driven CRC-16/BUYPASS, but a shift-and-xor
  // that mixes each byte together with the previous one as a 16-bit word.
  constexpr std::uint16_t kGenerator = 0x8005;
  std::uint16_t crc = 0;
  std::uint8_t previous = 0;
  std::uint8_t current = 0;
  for (const std::uint8_t byte : bytes) {
    previous = current;
    current = byte;
    if ((crc & 0x8000U) != 0) {
      crc = static_cast<std::uint16_t>(((crc & 0x7FFFU) << 1U) ^ kGenerator);
    } else {
      crc = static_cast<std::uint16_t>(crc << 1U);
    }
    crc = static_cast<std::uint16_t>(crc ^ (current | (previous << 8U)));
  }
  return crc;
}

std::vector<std::uint8_t> encode(std::uint8_t address, std::span<const std::uint8_t> payload) {
  assert(!payload.empty() && payload.size() <= kMaxPayloadLength);
  std::vector<std::uint8_t> out;
  out.reserve(kHeaderLength + payload.size() + kCrcLength);
  out.push_back(kStx);
  out.push_back(address);
  out.push_back(static_cast<std::uint8_t>(payload.size() & 0xFFU));
  out.push_back(static_cast<std::uint8_t>(payload.size() >> 8U));
  out.insert(out.end(), payload.begin(), payload.end());
  const std::uint16_t crc = crc16(out);
  out.push_back(static_cast<std::uint8_t>(crc & 0xFFU));
  out.push_back(static_cast<std::uint8_t>(crc >> 8U));
  return out;
}

std::vector<std::uint8_t> encode(const Telegram& telegram) {
  return encode(telegram.address, telegram.payload);
}

namespace {
std::vector<std::uint8_t> host(std::initializer_list<std::uint8_t> payload) {
  return encode(kHostAddress, std::span<const std::uint8_t>(payload.begin(), payload.size()));
}
void push_le16(std::vector<std::uint8_t>& out, std::uint16_t v) {
  out.push_back(static_cast<std::uint8_t>(v & 0xFFU));
  out.push_back(static_cast<std::uint8_t>(v >> 8U));
}
}  // namespace

unsigned baud_bits_per_second(BaudRate rate) {
  switch (rate) {
    case BaudRate::k9600:
      return 9600;
    case BaudRate::k19200:
      return 19200;
    case BaudRate::k38400:
      return 38400;
    case BaudRate::k500000:
      return 500000;
  }
  assert(false && "unknown BaudRate");
  return 9600;
}

std::vector<std::uint8_t> encode_switch_baud(BaudRate rate) {
  return host({0x20, static_cast<std::uint8_t>(rate)});
}

std::vector<std::uint8_t> encode_setup_mode(std::string_view password) {
  // The telegram listing fixes the password at 8 characters.
  if (password.size() != 8) {
    throw std::invalid_argument("LMS setup-mode password must be 8 characters, got " +
                                std::to_string(password.size()));
  }
  std::vector<std::uint8_t> payload{0x20, static_cast<std::uint8_t>(OperatingMode::kSetup)};
  for (const char c : password) payload.push_back(static_cast<std::uint8_t>(c));
  return encode(kHostAddress, payload);
}

std::vector<std::uint8_t> encode_operating_mode(OperatingMode mode) {
  if (mode == OperatingMode::kSetup) return encode_setup_mode();
  return host({0x20, static_cast<std::uint8_t>(mode)});
}

std::vector<std::uint8_t> encode_continuous_output() {
  return encode_operating_mode(OperatingMode::kContinuousAll);
}

std::vector<std::uint8_t> encode_stop_continuous() {
  return encode_operating_mode(OperatingMode::kOnRequest);
}

bool Variant::supported() const {
  if (angle_deg == 100) {
    return resolution_cdeg == 25 || resolution_cdeg == 50 || resolution_cdeg == 100;
  }
  if (angle_deg == 180) return resolution_cdeg == 50 || resolution_cdeg == 100;
  return false;
}

std::size_t Variant::beam_count() const {
  assert(resolution_cdeg > 0);
  return static_cast<std::size_t>(angle_deg) * 100U / resolution_cdeg + 1U;
}

double Variant::first_beam_deg() const { return (180.0 - angle_deg) / 2.0; }

std::vector<std::uint8_t> encode_set_variant(Variant variant) {
  if (!variant.supported()) {
    throw std::invalid_argument("LMS 200 has no variant " + std::to_string(variant.angle_deg) +
                                " deg at " + std::to_string(variant.resolution_cdeg) + "/100 deg");
  }
  std::vector<std::uint8_t> payload{0x3B};
  push_le16(payload, variant.angle_deg);
  push_le16(payload, variant.resolution_cdeg);
  return encode(kHostAddress, payload);
}

std::vector<std::uint8_t> encode_read_config() { return host({0x74}); }

std::vector<std::uint8_t> encode_write_config(const ConfigBlock& config) {
  if (config.bytes.size() < kMinConfigLength || config.bytes.size() + 1 > kMaxPayloadLength) {
    throw std::invalid_argument("LMS configuration block must be at least " +
                                std::to_string(kMinConfigLength) + " bytes, got " +
                                std::to_string(config.bytes.size()));
  }
  std::vector<std::uint8_t> payload{0x77};
  payload.insert(payload.end(), config.bytes.begin(), config.bytes.end());
  return encode(kHostAddress, payload);
}

std::vector<std::uint8_t> encode_request_type() { return host({0x3A}); }
std::vector<std::uint8_t> encode_request_status() { return host({0x31}); }
std::vector<std::uint8_t> encode_reset() { return host({0x10}); }
std::vector<std::uint8_t> encode_single_scan() { return host({0x30, 0x01}); }

// ---- decoder ----

std::vector<DecoderEvent> TelegramDecoder::feed(std::span<const std::uint8_t> bytes) {
  std::vector<DecoderEvent> events;
  feed(bytes, events);
  return events;
}

void TelegramDecoder::feed(std::span<const std::uint8_t> bytes, std::vector<DecoderEvent>& events) {
  for (const std::uint8_t byte : bytes) {
    push(byte, events);
  }
}

void TelegramDecoder::push(std::uint8_t byte, std::vector<DecoderEvent>& events) {
  // Bytes of an abandoned frame are re-scanned before the new byte: iterative, so a long
  // run of false STX bytes cannot grow the stack.
  pending_.clear();
  pending_.push_back(byte);
  std::size_t next = 0;
  while (next < pending_.size()) {
    const std::uint8_t b = pending_[next++];
    if (buffer_.empty()) {
      if (b == kStx) {
        buffer_.push_back(b);
      } else if (options_.accept_ack_nak && b == kAck) {
        ++counters_.acks;
        events.push_back({DecoderEvent::Kind::kAckByte, {}});
      } else if (options_.accept_ack_nak && b == kNak) {
        ++counters_.naks;
        events.push_back({DecoderEvent::Kind::kNakByte, {}});
      } else {
        ++counters_.garbage_bytes;
      }
      continue;
    }
    buffer_.push_back(b);
    bool abandon = false;
    if (buffer_.size() == kHeaderLength) {
      // The length is checked the moment it is known, before any payload is buffered.
      const std::size_t length = buffer_[2] | (static_cast<std::size_t>(buffer_[3]) << 8U);
      if (length == 0 || length > kMaxPayloadLength) {
        ++counters_.bad_length;
        abandon = true;
      }
    } else if (buffer_.size() > kHeaderLength) {
      const std::size_t length = buffer_[2] | (static_cast<std::size_t>(buffer_[3]) << 8U);
      const std::size_t total = kHeaderLength + length + kCrcLength;
      assert(buffer_.size() <= total);
      if (buffer_.size() == total) {
        const std::uint16_t expected =
            crc16(std::span<const std::uint8_t>(buffer_.data(), total - kCrcLength));
        const std::uint16_t got =
            static_cast<std::uint16_t>(buffer_[total - 2] | (buffer_[total - 1] << 8U));
        if (expected == got) {
          ++counters_.telegrams;
          DecoderEvent event{DecoderEvent::Kind::kTelegram, {}};
          event.telegram.address = buffer_[1];
          event.telegram.payload.assign(buffer_.begin() + kHeaderLength,
                                        buffer_.end() - kCrcLength);
          events.push_back(std::move(event));
          buffer_.clear();
        } else {
          ++counters_.bad_crc;
          abandon = true;
        }
      }
    }
    if (abandon) {
      // The STX was garbage (or the frame was hit by noise): count it, and re-scan what
      // followed it, since a real telegram may start inside.
      ++counters_.resyncs;
      ++counters_.garbage_bytes;
      std::vector<std::uint8_t> rest(buffer_.begin() + 1, buffer_.end());
      buffer_.clear();
      rest.insert(rest.end(), pending_.begin() + static_cast<std::ptrdiff_t>(next), pending_.end());
      pending_ = std::move(rest);
      next = 0;
    }
  }
}

}  // namespace patrol::sick
