// libserial (used by the drivers) on a pseudo-terminal: one command round trip with the
// LMS emulator, so we know the library works on ptys. DTR/RTS are never touched: the
// modem-control ioctls fail on ptys.

#include <gtest/gtest.h>
#include <libserial/SerialPort.h>

#include "hardware/emulators/lms200_emulator.hpp"

namespace patrol::emulators {
namespace {

TEST(LibSerialOnPty, RequestTypeRoundTrip) {
  Lms200Emulator emulator;
  LibSerial::SerialPort port;
  port.Open(emulator.device_path());
  port.SetBaudRate(LibSerial::BaudRate::BAUD_9600);
  port.SetCharacterSize(LibSerial::CharacterSize::CHAR_SIZE_8);
  port.SetParity(LibSerial::Parity::PARITY_NONE);
  port.SetStopBits(LibSerial::StopBits::STOP_BITS_1);
  port.SetFlowControl(LibSerial::FlowControl::FLOW_CONTROL_NONE);

  const std::vector<std::uint8_t> request = sick::encode_request_type();
  port.Write(LibSerial::DataBuffer(request.begin(), request.end()));
  port.DrainWriteBuffer();

  sick::TelegramDecoder decoder;
  std::optional<sick::Telegram> reply;
  // ACK + 28 bytes at 9600 Bd take 30 ms; read byte by byte with a 1 s timeout each.
  for (int i = 0; i < 64 && !reply; ++i) {
    std::uint8_t byte = 0;
    try {
      port.ReadByte(byte, 1000);
    } catch (const LibSerial::ReadTimeout&) {
      break;
    }
    for (const auto& e : decoder.feed(std::span(&byte, 1))) {
      if (e.kind == sick::DecoderEvent::Kind::kTelegram) reply = e.telegram;
    }
  }
  ASSERT_TRUE(reply.has_value());
  const sick::Reply parsed = sick::parse_reply(*reply);
  ASSERT_TRUE(std::holds_alternative<sick::TypeReply>(parsed));
  EXPECT_EQ(std::get<sick::TypeReply>(parsed).type, "LMS200;30106;V02.10 ");
  EXPECT_EQ(decoder.counters().acks, 1U);
  port.Close();
}

}  // namespace
}  // namespace patrol::emulators
