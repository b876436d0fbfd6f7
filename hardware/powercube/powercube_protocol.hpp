#pragma once

// Amtec / SCHUNK PowerCube "M5" protocol over RS-232 (the paper's pan-tilt, Sec. VI-A):
// pure framing of one M5 message per serial frame, and builders and readers of the
// messages a pan-tilt driver needs. No I/O, no clocks. The facts and their sources
// (SCHUNK's libm5api host library, Bosch's ROS `amtec` package) and what stays
// unverified without a unit are in docs/protocols.md ("Amtec PowerCube").
//
// Frame: STX 0x02, header byte 0, header byte 1, data (1..8 bytes), BCC, ETX 0x03; the
// bytes between STX and ETX are escaped: 0x02, 0x03 and 0x10 travel as 0x10 followed by
// the byte + 0x80. Header byte 0 = module id >> 3 with the direction bit (0x04 host to
// module, 0x08 module to host), header byte 1 = (module id << 5) | data length.
// BCC = low byte of (s + (s >> 8)), s = the 16-bit sum of both header bytes and the data.

#include <cstddef>
#include <cstdint>
#include <optional>
#include <span>
#include <vector>

namespace patrol::powercube {

inline constexpr std::uint8_t kStx = 0x02;
inline constexpr std::uint8_t kEtx = 0x03;
inline constexpr std::uint8_t kDle = 0x10;
inline constexpr std::size_t kMaxData = 8;  ///< an M5 message is one CAN payload
inline constexpr int kMaxModuleId = 31;     ///< 5 bits of module id in the header
/// Longest frame on the wire: STX, every one of header, data and BCC escaped, ETX.
inline constexpr std::size_t kMaxFrameBytes = 2 + 2 * (2 + kMaxData + 1);

enum class Direction : std::uint8_t { kToModule = 0x04, kFromModule = 0x08 };

/// One M5 message: data[0] is the command id, data[1] the parameter or motion id.
struct Message {
  int module_id = 0;
  Direction direction = Direction::kToModule;
  std::vector<std::uint8_t> data;
  bool operator==(const Message&) const = default;
};

/// The BCC of header and data (the bytes before escaping).
std::uint8_t checksum(std::span<const std::uint8_t> header_and_data);

/// The bytes on the wire. Throws std::invalid_argument for a module id outside 0..31 or
/// data of 0 or more than 8 bytes.
std::vector<std::uint8_t> encode(const Message& message);

struct DecoderCounters {
  std::uint64_t frames = 0;         ///< frames that decoded (checksum right or not)
  std::uint64_t bad_checksum = 0;   ///< of those, with a BCC that does not match
  std::uint64_t garbage_bytes = 0;  ///< bytes outside any frame
  std::uint64_t bad_frames = 0;     ///< bad escape, length disagreeing with the header, too short
  std::uint64_t overlong = 0;       ///< no ETX within kMaxFrameBytes: dropped before growing
};

struct DecodedFrame {
  Message message;
  bool checksum_ok = false;
};

/// Incremental decoder of the byte stream. A STX inside a frame starts a new frame (the
/// protocol escapes every STX in a frame, so a raw one means the old frame was cut);
/// nothing beyond kMaxFrameBytes is ever buffered. Whether modules send a correct BCC
/// is unverified, so frames with a wrong BCC are returned flagged, and counted: the
/// caller decides.
class FrameDecoder {
 public:
  void feed(std::span<const std::uint8_t> bytes, std::vector<DecodedFrame>& out);
  const DecoderCounters& counters() const { return counters_; }
  void reset();

 private:
  void finish(std::vector<DecodedFrame>& out);

  bool in_frame_ = false;
  std::vector<std::uint8_t> raw_;  ///< escaped bytes after STX, before ETX
  DecoderCounters counters_;
};

// ---- Command, motion and parameter ids [public: libm5api ProtocolCommands.h] ----
inline constexpr std::uint8_t kCmdReset = 0x00;  ///< clears an error state
inline constexpr std::uint8_t kCmdHome = 0x01;
inline constexpr std::uint8_t kCmdHalt = 0x02;
inline constexpr std::uint8_t kCmdSetParameter = 0x08;
inline constexpr std::uint8_t kCmdGetParameter = 0x0A;
inline constexpr std::uint8_t kCmdSetMotion = 0x0B;
inline constexpr std::uint8_t kMotionRamp = 0x04;  ///< ramp to a float position
inline constexpr std::uint8_t kParamState = 0x27;  ///< 32-bit module state
inline constexpr std::uint8_t kParamPosition = 0x3C;
inline constexpr std::uint8_t kParamVelocity = 0x41;
inline constexpr std::uint8_t kParamMinPosition = 0x45;
inline constexpr std::uint8_t kParamMaxPosition = 0x46;
inline constexpr std::uint8_t kParamMaxVelocity = 0x48;
inline constexpr std::uint8_t kParamMaxAcceleration = 0x4A;

Message reset(int module_id);
Message home(int module_id);
Message halt(int module_id);
Message get_parameter(int module_id, std::uint8_t parameter);
/// Sets a float parameter (positions in rad, velocities in rad/s for rotary modules).
Message set_parameter(int module_id, std::uint8_t parameter, float value);
/// Ramp motion to `position` (rad) at the module's max velocity and acceleration.
Message move_ramp(int module_id, float position);

/// A reply (module to host, from `module_id`) that echoes `command` and, when given,
/// `parameter`; false for any other message (another module's, another command's).
/// The vendor's host library matches replies exactly this way (there is no ACK/NAK).
bool is_reply_to(const Message& reply, int module_id, std::uint8_t command,
                 std::optional<std::uint8_t> parameter = std::nullopt);
/// The float of a get-parameter reply (data[2..5], little-endian IEEE-754); nullopt
/// when the reply is not one for `parameter` of `module_id` or is too short.
std::optional<float> float_reply(const Message& reply, int module_id, std::uint8_t parameter);
/// The 32-bit value of a get-parameter reply (e.g. the state).
std::optional<std::uint32_t> u32_reply(const Message& reply, int module_id, std::uint8_t parameter);

/// A float as the 4 little-endian bytes of the wire, and back.
std::vector<std::uint8_t> float_bytes(float value);
float bytes_float(std::span<const std::uint8_t, 4> bytes);

}  // namespace patrol::powercube
