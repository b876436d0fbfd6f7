#include "hardware/drivers/serial_link.hpp"

#include <libserial/SerialPort.h>
#include <poll.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <stdexcept>

#include "hardware/devices/device_error.hpp"

namespace patrol::drivers {
namespace {

LibSerial::BaudRate libserial_rate(unsigned bits_per_second) {
  using LibSerial::BaudRate;
  switch (bits_per_second) {
    case 9600:
      return BaudRate::BAUD_9600;
    case 19200:
      return BaudRate::BAUD_19200;
    case 38400:
      return BaudRate::BAUD_38400;
    case 57600:
      return BaudRate::BAUD_57600;
    case 115200:
      return BaudRate::BAUD_115200;
    case 500000:
      return BaudRate::BAUD_500000;
    default:
      throw std::invalid_argument("serial: no termios rate for " + std::to_string(bits_per_second) +
                                  " Bd");
  }
}

}  // namespace

SerialLink::SerialLink(std::string device) : device_(std::move(device)) {}

SerialLink::~SerialLink() { close(); }

void SerialLink::fail(const std::string& what, const std::exception& e) {
  // The port stays open: another thread may be reading it; the owner closes it.
  throw DeviceError(DeviceErrorKind::kDisconnected, device_, what + ": " + e.what());
}

void SerialLink::open(const std::string& path, unsigned bits_per_second) {
  close();
  const LibSerial::BaudRate rate = libserial_rate(bits_per_second);
  path_ = path;
  port_ = std::make_unique<LibSerial::SerialPort>();
  try {
    port_->Open(path);
    port_->SetBaudRate(rate);
    port_->SetCharacterSize(LibSerial::CharacterSize::CHAR_SIZE_8);
    port_->SetParity(LibSerial::Parity::PARITY_NONE);
    port_->SetStopBits(LibSerial::StopBits::STOP_BITS_1);
    port_->SetFlowControl(LibSerial::FlowControl::FLOW_CONTROL_NONE);
  } catch (const std::exception& e) {
    close();
    fail("cannot open " + path, e);
  }
  baud_ = bits_per_second;
}

void SerialLink::close() {
  if (!port_) return;
  if (port_->IsOpen()) {
    try {
      port_->Close();
    } catch (const std::exception&) {
      // libserial 1.0 restores the saved termios before closing and throws when that
      // fails (EIO on a hung-up port), leaving the descriptor open; its destructor would
      // try again and throw out of a destructor. Release the descriptor here and never
      // destroy that object: a few hundred bytes per unplugging.
      ::close(port_->GetFileDescriptor());
      (void)port_.release();
      return;
    }
  }
  port_.reset();
}

bool SerialLink::is_open() const { return port_ && port_->IsOpen(); }

void SerialLink::set_baud(unsigned bits_per_second) {
  const LibSerial::BaudRate rate = libserial_rate(bits_per_second);
  if (!is_open()) throw DeviceError(DeviceErrorKind::kDisconnected, device_, "port not open");
  try {
    port_->SetBaudRate(rate);
  } catch (const std::exception& e) {
    fail("cannot set " + std::to_string(bits_per_second) + " Bd on " + path_, e);
  }
  baud_ = bits_per_second;
}

void SerialLink::write(std::span<const std::uint8_t> bytes) {
  if (!is_open()) throw DeviceError(DeviceErrorKind::kDisconnected, device_, "port not open");
  try {
    port_->Write(LibSerial::DataBuffer(bytes.begin(), bytes.end()));
  } catch (const std::exception& e) {
    fail("write to " + path_, e);
  }
}

void SerialLink::write(std::string_view text) {
  write(std::span(reinterpret_cast<const std::uint8_t*>(text.data()), text.size()));
}

SerialLink::ReadStatus SerialLink::read(std::vector<std::uint8_t>& out, double timeout_s) {
  if (!is_open()) return ReadStatus::kHangUp;
  pollfd pfd{port_->GetFileDescriptor(), POLLIN, 0};
  const int ms = static_cast<int>(std::ceil(std::max(timeout_s, 0.0) * 1000.0));
  const int ready = ::poll(&pfd, 1, ms);
  if (ready < 0) return errno == EINTR ? ReadStatus::kTimeout : ReadStatus::kHangUp;
  if (ready == 0) return ReadStatus::kTimeout;
  if ((pfd.revents & (POLLERR | POLLNVAL)) != 0) return ReadStatus::kHangUp;
  if ((pfd.revents & POLLIN) != 0) {
    try {
      const int available = port_->GetNumberOfBytesAvailable();
      if (available > 0) {
        LibSerial::DataBuffer buffer;
        port_->Read(buffer, static_cast<std::size_t>(available), 100);
        out.insert(out.end(), buffer.begin(), buffer.end());
        return ReadStatus::kData;
      }
    } catch (const std::exception&) {
      return ReadStatus::kHangUp;  // EIO: the device went away between poll and read
    }
  }
  // Readable with nothing to read, or hung up: the other side closed.
  return (pfd.revents & POLLHUP) != 0 || (pfd.revents & POLLIN) != 0 ? ReadStatus::kHangUp
                                                                     : ReadStatus::kTimeout;
}

SerialLink::ReadStatus SerialLink::drain(std::vector<std::uint8_t>& out) {
  ReadStatus last = ReadStatus::kTimeout;
  for (int i = 0; i < 8; ++i) {
    const ReadStatus status = read(out, 0.0);
    if (status == ReadStatus::kHangUp) return status;
    if (status != ReadStatus::kData) break;
    last = status;
  }
  return last;
}

void SerialLink::discard_input() {
  if (!is_open()) return;
  try {
    port_->FlushInputBuffer();
  } catch (const std::exception&) {
    // A port that went away has no input to discard; the next read reports the hang-up.
  }
}

}  // namespace patrol::drivers
