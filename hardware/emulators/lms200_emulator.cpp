#include "hardware/emulators/lms200_emulator.hpp"

#include <cmath>
#include <stdexcept>
#include <string>
#include <variant>

namespace patrol::emulators {

using namespace patrol::sick;

Lms200Emulator::Lms200Emulator(LmsEmulatorOptions options)
    : SerialEmulator("lms200", options.link_path, options.seed), options_(std::move(options)) {
  if (!options_.ranges) {
    options_.ranges = [](const LmsScanRequest& r) { return std::vector<double>(r.count, 4.0); };
  }
  if (!options_.variant.supported()) {
    throw std::invalid_argument("LMS emulator: unsupported variant " +
                                std::to_string(options_.variant.angle_deg) + " deg at " +
                                std::to_string(options_.variant.resolution_cdeg) + "/100 deg");
  }
  if (options_.config_length < kMinConfigLength) options_.config_length = kMinConfigLength;
  // Variant and configuration live in the device's EEPROM: set once, kept across
  // power cycles.
  variant_ = options_.variant;
  config_.bytes.assign(options_.config_length, 0);
  config_.set_units(options_.units);
  started_ = Clock::now();
  start();
}

Lms200Emulator::~Lms200Emulator() { stop(); }

LmsEmulatorCounters Lms200Emulator::lms_counters() const {
  std::lock_guard lock(mutex_);
  LmsEmulatorCounters c = lms_counters_;
  c.bad_range_vectors = bad_range_vectors_;
  return c;
}

BaudRate Lms200Emulator::baud() const {
  std::lock_guard lock(mutex_);
  return baud_;
}

Variant Lms200Emulator::variant() const {
  std::lock_guard lock(mutex_);
  return variant_;
}

OperatingMode Lms200Emulator::mode() const {
  std::lock_guard lock(mutex_);
  return mode_;
}

unsigned Lms200Emulator::line_baud() const { return baud_bits_per_second(baud_); }

void Lms200Emulator::on_power_on(Clock::time_point now) {
  // After power-on the LMS talks at 9600 Bd and sends values only on request; the
  // variant and the configuration are kept in its EEPROM (here: in the options).
  baud_ = BaudRate::k9600;
  pending_baud_.reset();
  mode_ = OperatingMode::kOnRequest;
  setup_ = false;
  reboot_at_.reset();
  decoder_.reset();
  next_revolution_ = now;
}

std::vector<Measurement> Lms200Emulator::measure(Clock::time_point time, double first_deg,
                                                 double step_deg, std::size_t count) const {
  const LmsScanRequest request{time, std::chrono::duration<double>(time - started_).count(),
                               first_deg, step_deg, count};
  std::vector<double> ranges = options_.ranges(request);
  if (ranges.size() != count) {
    ++bad_range_vectors_;
    ranges.resize(count, std::nan(""));
  }
  std::vector<Measurement> values;
  values.reserve(count);
  for (const double r : ranges) {
    Measurement m = measurement_from_mm(r * 1000.0, config_.units());
    values.push_back(m);
  }
  return values;
}

std::vector<Measurement> Lms200Emulator::expected_scan(Clock::time_point time) const {
  std::lock_guard lock(mutex_);
  return measure(time, variant_.first_beam_deg(), variant_.step_deg(), variant_.beam_count());
}

void Lms200Emulator::reply(const Reply& r) { send(encode(reply_telegram(r))); }

void Lms200Emulator::send_scan(Clock::time_point time, int partial) {
  if (faults_.silent) return;
  ScanReply scan;
  scan.units = config_.units();
  if (partial < 0) {
    scan.values =
        measure(time, variant_.first_beam_deg(), variant_.step_deg(), variant_.beam_count());
  } else {
    // Partial k of an interlaced 0.25 deg scan: 1 deg steps shifted by 0.25 k deg.
    const std::size_t count = variant_.angle_deg + (partial == 0 ? 1U : 0U);
    scan.values = measure(time, variant_.first_beam_deg() + 0.25 * partial, 1.0, count);
    scan.partial_bits = static_cast<std::uint8_t>(partial);
  }
  reply(scan);
  ++lms_counters_.scans_sent;
}

void Lms200Emulator::on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) {
  if (reboot_at_) return;  // rebooting: deaf
  const std::uint64_t bad_before = decoder_.counters().bad_crc;
  const std::vector<DecoderEvent> events = decoder_.feed(bytes);
  // A frame that fails its CRC is answered with NAK, like the device does.
  for (std::uint64_t i = bad_before; i < decoder_.counters().bad_crc; ++i) {
    send(std::span<const std::uint8_t>(&kNak, 1));
    ++lms_counters_.naks_sent;
  }
  for (const DecoderEvent& e : events) {
    if (e.kind == DecoderEvent::Kind::kTelegram) handle(e.telegram, now);
  }
}

void Lms200Emulator::handle(const Telegram& command, Clock::time_point now) {
  if (command.address != kHostAddress) return;  // for another device on the bus
  ++lms_counters_.commands;
  if (chance(faults_.refuse_probability)) {
    ++counters_.refused_commands;
    ++lms_counters_.naks_sent;
    send(std::span<const std::uint8_t>(&kNak, 1));
    return;
  }
  send(std::span<const std::uint8_t>(&kAck, 1));
  const std::vector<std::uint8_t>& p = command.payload;
  const DeviceStatus ok{0x10};
  const auto incorrect = [&] {
    ++lms_counters_.incorrect_commands;
    reply(IncorrectCommandReply{{}, ok});
  };
  switch (p[0]) {
    case 0x20: {
      if (p.size() < 2) return incorrect();
      const std::uint8_t m = p[1];
      if (m == static_cast<std::uint8_t>(OperatingMode::kSetup)) {
        if (p.size() != 10) return incorrect();
        const std::string password(p.begin() + 2, p.end());
        setup_ = password == kDefaultPassword;
        reply(ModeSwitchReply{static_cast<std::uint8_t>(setup_ ? 0 : 1), ok});
        return;
      }
      if (p.size() != 2) return incorrect();
      switch (m) {
        case 0x40:
        case 0x41:
        case 0x42:
        case 0x48:
          // The reply leaves at the old rate; the new one applies once it is out.
          reply(ModeSwitchReply{0, ok});
          pending_baud_ = static_cast<BaudRate>(m);
          return;
        case static_cast<std::uint8_t>(OperatingMode::kContinuousAll):
        case static_cast<std::uint8_t>(OperatingMode::kOnRequest):
        case static_cast<std::uint8_t>(OperatingMode::kContinuousPartial):
          mode_ = static_cast<OperatingMode>(m);
          setup_ = false;
          next_revolution_ = now;
          reply(ModeSwitchReply{0, ok});
          return;
        default:
          reply(ModeSwitchReply{2, ok});  // a mode this emulator does not model
          return;
      }
    }
    case 0x3B: {
      if (p.size() != 5) return incorrect();
      const Variant requested{static_cast<std::uint16_t>(p[1] | (p[2] << 8U)),
                              static_cast<std::uint16_t>(p[3] | (p[4] << 8U))};
      const bool accepted = requested.supported();
      if (accepted) variant_ = requested;
      reply(VariantReply{accepted, variant_, ok});
      return;
    }
    case 0x74:
      if (p.size() != 1) return incorrect();
      reply(ConfigReply{config_, ok});
      return;
    case 0x77: {
      const std::size_t n = p.size() - 1;
      const bool accepted =
          setup_ && n >= kMinConfigLength && p[1 + ConfigBlock::kUnitsOffset] <= 1;
      if (accepted) config_.bytes.assign(p.begin() + 1, p.end());
      reply(ConfigWriteReply{accepted, config_, ok});
      return;
    }
    case 0x3A:
      if (p.size() != 1) return incorrect();
      reply(TypeReply{options_.type, ok});
      return;
    case 0x31: {
      if (p.size() != 1) return incorrect();
      // Emulator's layout: 7-byte version, operating mode, then zeros (see docs).
      StatusReply status{std::vector<std::uint8_t>(32, 0), ok};
      const std::string version =
          options_.type.size() >= 19 ? options_.type.substr(13, 7) : std::string("V00.00 ");
      for (std::size_t i = 0; i < 7 && i < version.size(); ++i) {
        status.data[i] = static_cast<std::uint8_t>(version[i]);
      }
      status.data[7] = static_cast<std::uint8_t>(mode_);
      reply(status);
      return;
    }
    case 0x10:
      if (p.size() != 1) return incorrect();
      reply(ResetReply{ok});
      reboot_at_ = now + options_.reset_time;
      return;
    case 0x30:
      if (p.size() != 2 || p[1] != 0x01) return incorrect();
      send_scan(now, -1);
      return;
    default:
      return incorrect();
  }
}

void Lms200Emulator::on_tick(Clock::time_point now) {
  if (reboot_at_) {
    if (now < *reboot_at_ || !output_idle(now)) return;
    reboot_at_.reset();
    on_power_on(now);
    reply(PowerOnReply{options_.type, DeviceStatus{0x10}});  // at 9600 Bd
    return;
  }
  if (pending_baud_ && output_idle(now)) {
    baud_ = *pending_baud_;
    pending_baud_.reset();
  }
  const auto period = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(1.0 / options_.revolution_hz));
  if (mode_ == OperatingMode::kOnRequest) {
    next_revolution_ = now;
    return;
  }
  if (now - next_revolution_ > 20 * period) next_revolution_ = now;  // stalled thread
  while (now >= next_revolution_) {
    const Clock::time_point time = next_revolution_;
    next_revolution_ += period;
    const std::uint64_t rev = revolution_++;
    // A 1 deg scan takes one revolution; 0.5 deg interlaces two and 0.25 deg four, each
    // shifted by the step (the datasheet's response times 13 / 26 / 53 ms).
    const auto turns = static_cast<std::uint64_t>(100 / variant_.resolution_cdeg);
    int partial = -1;
    Clock::time_point measured = time;
    if (turns == 4 && mode_ == OperatingMode::kContinuousPartial) {
      partial = static_cast<int>(rev % 4);
    } else if (rev % turns != turns - 1) {
      continue;  // the complete scan is not done yet
    } else {
      // The scan is sampled once, at the middle of its revolutions.
      measured -= std::chrono::duration_cast<Clock::duration>(
          period * (0.5 * static_cast<double>(turns - 1)));
    }
    if (!output_idle(now)) {
      ++lms_counters_.scans_skipped;  // the line is slower than the mirror
      continue;
    }
    send_scan(measured, partial);
  }
}

}  // namespace patrol::emulators
