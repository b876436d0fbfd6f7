#pragma once

// The SICK LMS 200 behind the LaserScanner interface: start-up, configuration and
// continuous output over a serial line (libserial), with the telegram protocol of
// hardware/sick. A reader thread takes every byte off the line as it arrives, so each
// scan is stamped on arrival even while the caller is busy with the pan-tilt; commands
// run on the caller's thread and wait for their replies. Faults are counted in
// Lms200Metrics and recovered from: garbage and bad CRCs by resynchronising on STX,
// NAKs and lost replies by retrying, a vanished device by reopening with backoff.
// Protocol facts and how far they were checked: docs/protocols.md.

#include <condition_variable>
#include <cstdint>
#include <deque>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "hardware/devices/clock.hpp"
#include "hardware/devices/laser_scanner.hpp"
#include "hardware/drivers/backoff.hpp"
#include "hardware/drivers/serial_link.hpp"
#include "hardware/sick/lms200_interlace.hpp"
#include "hardware/sick/lms200_reply.hpp"
#include "hardware/sick/lms200_telegram.hpp"

namespace patrol::drivers {

struct Lms200Config {
  std::string device;  ///< serial device path, e.g. /dev/serial/by-id/usb-FTDI_...-port0
  /// Session rate the driver switches to after start-up at the power-on 9600 Bd. 38400 is
  /// the fastest RS-232 rate; 500000 needs the RS-422 interface and is the only rate that
  /// carries 0.25 deg scans at the mirror's pace.
  sick::BaudRate baud = sick::BaudRate::k500000;
  /// Field of view and step (paper Sec. VI-A: 0.25 deg, hence 100 deg).
  sick::Variant variant{100, 25};
  /// Distance units written to the configuration: mm (8.18 m range) or cm (81.8 m).
  sick::Units units = sick::Units::kMillimetres;
  /// Stream each interlaced partial scan (mode 0x2A) and assemble the 0.25 deg scan here,
  /// instead of complete scans (mode 0x24). Only with the 0.25 deg variant.
  bool partial_scans = false;
  std::string password = std::string(sick::kDefaultPassword);  ///< for setup mode
  double command_timeout_s = 1.0;                              ///< reply to an ordinary command, s
  double mode_switch_timeout_s = 3.0;  ///< reply to 0x20 (mode, baud rate), s
  double config_timeout_s = 15.0;      ///< reply to 0x77 (configuration write, EEPROM), s
  double reset_timeout_s = 15.0;       ///< from the 0x91 reply to the 0x90 power-on telegram, s
  /// A probe for the device's rate (a type request) waits this long: the longest probe
  /// reply takes 30 ms at 9600 Bd, so a silent rate costs little.
  double probe_timeout_s = 0.3;
  int attempts = 3;  ///< tries per command before it fails (NAK, timeout, corrupted reply)
  double reconnect_initial_s = 0.2;    ///< first wait before reopening a vanished device, s
  double reconnect_max_s = 5.0;        ///< longest wait between reopening attempts, s
  std::size_t max_queued_lines = 256;  ///< lines kept for read_line; beyond, the oldest go
  /// Time from the end of the measurement to the first byte of its telegram, s. Not
  /// published; 0 until measured on a device (docs/protocols.md).
  double output_latency_s = 0.0;
  /// While streaming, no scan for this long means the device stopped (it rebooted, or
  /// lost its mode): the next read_line brings it back into the configured state, s.
  double stall_timeout_s = 1.0;
};

/// Everything the driver counted since it was made (across reconnections).
struct Lms200Metrics {
  sick::DecoderCounters decoder;           ///< garbage bytes, bad CRCs, bad lengths, resyncs
  std::uint64_t commands = 0;              ///< command telegrams sent (each attempt)
  std::uint64_t naks = 0;                  ///< commands the device refused (NAK)
  std::uint64_t command_timeouts = 0;      ///< attempts without a reply in time
  std::uint64_t probe_misses = 0;          ///< rate probes without an answer (start-up)
  std::uint64_t damaged_replies = 0;       ///< attempts ended by a reply that failed its CRC
  std::uint64_t retries = 0;               ///< attempts after the first
  std::uint64_t incorrect_commands = 0;    ///< 0x92 replies
  std::uint64_t unexpected_telegrams = 0;  ///< well-formed telegrams nobody waited for
  std::uint64_t scans = 0;                 ///< 0xB0 telegrams received while streaming
  std::uint64_t scans_rejected = 0;        ///< wrong count, units, partial index or bad status
  std::uint64_t lines = 0;                 ///< complete lines queued for read_line
  std::uint64_t lines_dropped = 0;         ///< lines lost to a full queue (caller too slow)
  std::uint64_t partials_dropped = 0;      ///< partial scans of incomplete interlace cycles
  std::uint64_t ranges_clipped = 0;        ///< ranges above 65.535 m (cm units), made "no return"
  std::uint64_t line_timeouts = 0;         ///< read_line calls that timed out
  std::uint64_t disconnects = 0;           ///< times the device went away
  std::uint64_t reconnects = 0;            ///< successful reopenings after a disconnect
  std::uint64_t reconnect_failures = 0;
  std::uint64_t revivals = 0;  ///< re-configurations after the stream stalled
};

/// What the device said about itself at the last start-up.
struct Lms200Identity {
  std::string type;  ///< 0xBA text, e.g. "LMS200;30106;V02.10 "
  std::string software_version;
  sick::DeviceStatus status;
  sick::ConfigBlock config;    ///< as in force after start-up
  unsigned detected_baud = 0;  ///< the rate the device answered at before the switch
};

/// The LaserLine of one LMS scan (pure): LMS angles (0 right .. 180 left, 90 ahead)
/// become laser-frame angles (0 ahead, counter-clockwise), values become millimetres,
/// special codes become "no return" with the reason (8183 beyond range and 8189
/// overflow: kMaxRange; 8190 kDazzled; 8187 kLowSignal; 8186 kReadError; 8191 and the
/// reserved 8184/8185/8188: kInvalid). A distance of 0 has no published meaning and is
/// kInvalid; a range above 65.535 m (cm units) does not fit the line and is kMaxRange,
/// counted in `*clipped`.
LaserLine lms200_laser_line(const std::vector<sick::Measurement>& values, sick::Units units,
                            const sick::Variant& variant, double stamp_s,
                            std::uint64_t* clipped = nullptr);

class Lms200Driver final : public LaserScanner {
 public:
  /// Does not touch the device: open() does. Throws std::invalid_argument for a config
  /// the LMS 200 cannot take (e.g. 180 deg at 0.25 deg, partial scans above 0.25 deg).
  Lms200Driver(Lms200Config config, Clock& clock);
  ~Lms200Driver() override;
  Lms200Driver(const Lms200Driver&) = delete;
  Lms200Driver& operator=(const Lms200Driver&) = delete;

  /// Opens the port and brings the device into the configured state: finds the rate it
  /// talks at, stops any output, switches to the session rate, checks type and status,
  /// sets variant and units (setup mode with the password, configuration write when they
  /// differ), and leaves it sending values on request. Throws DeviceError.
  void open();
  /// Stops output (best effort) and closes the port.
  void close();

  // LaserScanner. read_line reconnects (with backoff) after the device went away and
  // resumes streaming; the call that first notices the loss throws kDisconnected.
  LaserScannerInfo info() const override;
  void start() override;
  void stop() override;
  LaserLine read_line(double timeout_s) override;

  /// One scan on request (0x30 0x01) while not streaming.
  LaserLine single_scan();
  /// Reset (0x10): waits for the 0x91 reply, then for the 0x90 power-on telegram at
  /// 9600 Bd, then brings the device back into the configured state.
  void reset();
  /// 0x31: the status reply.
  sick::StatusReply request_status();
  /// Tries to reopen a vanished device now if the backoff allows; true when connected.
  bool ensure_connected();

  bool connected() const;
  Lms200Identity identity() const;
  Lms200Metrics metrics() const;
  /// Complete scans per second the mirror produces in this variant (75 Hz per revolution,
  /// 2 or 4 revolutions per 0.5 or 0.25 deg scan).
  double mirror_line_rate_hz() const;

 private:
  enum class Expect { kReply, kAckOnly };

  // Caller side (api_mutex_ held).
  void connect();
  void disconnect_locked_port();
  void configure();
  void start_streaming();
  void find_rate();
  sick::StatusReply status_locked();
  bool probe(unsigned bits_per_second);
  void set_line_rate(unsigned bits_per_second);
  sick::Telegram transact(const std::vector<std::uint8_t>& request, std::uint8_t reply_code,
                          double timeout_s, const char* what, int attempts);
  void switch_mode(sick::OperatingMode mode);
  void require_connected(const char* what);
  void start_reader();
  void stop_reader();

  // Reader thread.
  void read_loop();
  void route(const sick::Telegram& telegram, double first_byte_s);
  void handle_scan(const sick::ScanReply& scan, double first_byte_s);

  Lms200Config config_;
  Clock& clock_;
  SerialLink link_;

  // Caller side only, under api_mutex_ (one public call at a time).
  std::mutex api_mutex_;
  bool want_streaming_ = false;  ///< streaming was asked for: resume it after a reconnect
  bool ever_connected_ = false;
  unsigned detected_baud_ = 0;  ///< the rate the device answered at, last time
  Backoff backoff_;
  std::thread reader_;

  // Shared with the reader thread, under mutex_.
  mutable std::mutex mutex_;
  std::condition_variable cv_;
  bool reader_stop_ = false;
  bool connected_ = false;
  bool disconnect_reported_ = true;  ///< the loss was thrown to a caller already
  bool streaming_ = false;           ///< 0xB0 telegrams go to lines_, not to the inbox
  bool probing_ = false;             ///< timeouts now are rate probes, not command failures
  double byte_s_ = 0.0;              ///< one byte's time on the line at the current rate, s
  double last_scan_s_ = 0.0;         ///< arrival of the last 0xB0 while streaming (clock_)
  double last_rx_s_ = 0.0;           ///< arrival of the last byte (clock_)
  std::string last_error_;
  std::deque<sick::DecoderEvent> inbox_;
  std::deque<LaserLine> lines_;
  sick::TelegramDecoder decoder_;
  std::optional<sick::InterlaceAssembler> assembler_;
  Lms200Metrics metrics_;
  Lms200Identity identity_;
};

}  // namespace patrol::drivers
