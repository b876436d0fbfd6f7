#include "hardware/powercube/powercube_protocol.hpp"

#include <bit>
#include <cstring>
#include <stdexcept>
#include <string>

namespace patrol::powercube {

namespace {

bool special(std::uint8_t b) { return b == kStx || b == kEtx || b == kDle; }

std::uint8_t header0(int module_id, Direction direction) {
  return static_cast<std::uint8_t>((module_id >> 3) | static_cast<int>(direction));
}
std::uint8_t header1(int module_id, std::size_t length) {
  return static_cast<std::uint8_t>(((module_id & 0x07) << 5) | static_cast<int>(length));
}

Message make(int module_id, std::vector<std::uint8_t> data) {
  return {module_id, Direction::kToModule, std::move(data)};
}

}  // namespace

std::uint8_t checksum(std::span<const std::uint8_t> header_and_data) {
  std::uint16_t sum = 0;
  for (const std::uint8_t b : header_and_data) sum = static_cast<std::uint16_t>(sum + b);
  return static_cast<std::uint8_t>((sum + (sum >> 8)) & 0xFF);
}

std::vector<std::uint8_t> encode(const Message& message) {
  if (message.module_id < 0 || message.module_id > kMaxModuleId) {
    throw std::invalid_argument("PowerCube: module id " + std::to_string(message.module_id) +
                                " outside 0..31");
  }
  if (message.data.empty() || message.data.size() > kMaxData) {
    throw std::invalid_argument("PowerCube: a message carries 1..8 data bytes, not " +
                                std::to_string(message.data.size()));
  }
  std::vector<std::uint8_t> plain;
  plain.reserve(message.data.size() + 3);
  plain.push_back(header0(message.module_id, message.direction));
  plain.push_back(header1(message.module_id, message.data.size()));
  plain.insert(plain.end(), message.data.begin(), message.data.end());
  plain.push_back(checksum(plain));
  std::vector<std::uint8_t> out;
  out.reserve(kMaxFrameBytes);
  out.push_back(kStx);
  for (const std::uint8_t b : plain) {
    if (special(b)) {
      out.push_back(kDle);
      out.push_back(static_cast<std::uint8_t>(b + 0x80));
    } else {
      out.push_back(b);
    }
  }
  out.push_back(kEtx);
  return out;
}

void FrameDecoder::reset() {
  in_frame_ = false;
  raw_.clear();
}

void FrameDecoder::feed(std::span<const std::uint8_t> bytes, std::vector<DecodedFrame>& out) {
  for (const std::uint8_t b : bytes) {
    if (b == kStx) {
      // A raw STX always starts a frame; one inside a frame means the old one was cut.
      if (in_frame_) ++counters_.bad_frames;
      in_frame_ = true;
      raw_.clear();
      continue;
    }
    if (!in_frame_) {
      ++counters_.garbage_bytes;
      continue;
    }
    if (b == kEtx) {
      finish(out);
      in_frame_ = false;
      raw_.clear();
      continue;
    }
    // Bound what is held: STX + raw_ + ETX never exceeds kMaxFrameBytes.
    if (raw_.size() + 2 >= kMaxFrameBytes) {
      ++counters_.overlong;
      in_frame_ = false;
      raw_.clear();
      continue;
    }
    raw_.push_back(b);
  }
}

void FrameDecoder::finish(std::vector<DecodedFrame>& out) {
  std::vector<std::uint8_t> plain;
  plain.reserve(raw_.size());
  for (std::size_t i = 0; i < raw_.size(); ++i) {
    if (raw_[i] != kDle) {
      plain.push_back(raw_[i]);
      continue;
    }
    if (i + 1 >= raw_.size()) {
      ++counters_.bad_frames;
      return;
    }
    const auto decoded = static_cast<std::uint8_t>(raw_[++i] - 0x80);
    if (!special(decoded)) {  // only 0x82, 0x83, 0x90 follow a DLE
      ++counters_.bad_frames;
      return;
    }
    plain.push_back(decoded);
  }
  // Header (2) + at least one data byte + BCC, and the header's length must agree.
  if (plain.size() < 4) {
    ++counters_.bad_frames;
    return;
  }
  const std::size_t length = plain[1] & 0x0F;
  const std::uint8_t direction_bits = plain[0] & 0x0C;
  if (length != plain.size() - 3 || length > kMaxData ||
      (direction_bits != static_cast<std::uint8_t>(Direction::kToModule) &&
       direction_bits != static_cast<std::uint8_t>(Direction::kFromModule))) {
    ++counters_.bad_frames;
    return;
  }
  DecodedFrame f;
  f.message.module_id = ((plain[0] & 0x03) << 3) | (plain[1] >> 5);
  f.message.direction = static_cast<Direction>(direction_bits);
  f.message.data.assign(plain.begin() + 2, plain.end() - 1);
  f.checksum_ok =
      checksum(std::span<const std::uint8_t>(plain.data(), plain.size() - 1)) == plain.back();
  ++counters_.frames;
  if (!f.checksum_ok) ++counters_.bad_checksum;
  out.push_back(std::move(f));
}

Message reset(int module_id) { return make(module_id, {kCmdReset}); }
Message home(int module_id) { return make(module_id, {kCmdHome}); }
Message halt(int module_id) { return make(module_id, {kCmdHalt}); }
Message get_parameter(int module_id, std::uint8_t parameter) {
  return make(module_id, {kCmdGetParameter, parameter});
}
Message set_parameter(int module_id, std::uint8_t parameter, float value) {
  std::vector<std::uint8_t> data{kCmdSetParameter, parameter};
  const auto v = float_bytes(value);
  data.insert(data.end(), v.begin(), v.end());
  return make(module_id, std::move(data));
}
Message move_ramp(int module_id, float position) {
  std::vector<std::uint8_t> data{kCmdSetMotion, kMotionRamp};
  const auto v = float_bytes(position);
  data.insert(data.end(), v.begin(), v.end());
  return make(module_id, std::move(data));
}

bool is_reply_to(const Message& reply, int module_id, std::uint8_t command,
                 std::optional<std::uint8_t> parameter) {
  if (reply.direction != Direction::kFromModule || reply.module_id != module_id) return false;
  if (reply.data.empty() || reply.data[0] != command) return false;
  if (parameter && (reply.data.size() < 2 || reply.data[1] != *parameter)) return false;
  return true;
}

std::optional<float> float_reply(const Message& reply, int module_id, std::uint8_t parameter) {
  if (!is_reply_to(reply, module_id, kCmdGetParameter, parameter) || reply.data.size() < 6) {
    return std::nullopt;
  }
  return bytes_float(std::span<const std::uint8_t, 4>(reply.data.data() + 2, 4));
}

std::optional<std::uint32_t> u32_reply(const Message& reply, int module_id,
                                       std::uint8_t parameter) {
  if (!is_reply_to(reply, module_id, kCmdGetParameter, parameter) || reply.data.size() < 6) {
    return std::nullopt;
  }
  std::uint32_t v = 0;
  for (int i = 3; i >= 0; --i) v = (v << 8) | reply.data[2 + static_cast<std::size_t>(i)];
  return v;
}

std::vector<std::uint8_t> float_bytes(float value) {
  const auto bits = std::bit_cast<std::uint32_t>(value);
  return {static_cast<std::uint8_t>(bits & 0xFF), static_cast<std::uint8_t>((bits >> 8) & 0xFF),
          static_cast<std::uint8_t>((bits >> 16) & 0xFF),
          static_cast<std::uint8_t>((bits >> 24) & 0xFF)};
}

float bytes_float(std::span<const std::uint8_t, 4> bytes) {
  const std::uint32_t bits =
      static_cast<std::uint32_t>(bytes[0]) | (static_cast<std::uint32_t>(bytes[1]) << 8) |
      (static_cast<std::uint32_t>(bytes[2]) << 16) | (static_cast<std::uint32_t>(bytes[3]) << 24);
  return std::bit_cast<float>(bits);
}

}  // namespace patrol::powercube
