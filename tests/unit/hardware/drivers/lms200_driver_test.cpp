// The LMS 200 driver against the LMS 200 emulator, byte for byte over a pseudo-terminal:
// every command, streaming in both output modes, and each fault the emulator injects.
// Ranges depend on the beam angle and on the scan's sequence number, so each line is
// checked beam by beam and matched to the moment the emulator measured it.

#include "hardware/drivers/lms200_driver.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <map>
#include <mutex>
#include <thread>

#include "hardware/devices/device_error.hpp"
#include "hardware/emulators/lms200_emulator.hpp"

namespace patrol::drivers {
namespace {

using emulators::FaultSettings;
using emulators::Lms200Emulator;
using emulators::LmsEmulatorOptions;
using emulators::LmsScanRequest;
using sick::BaudRate;
using sick::Units;
using sick::Variant;
using namespace std::chrono_literals;

/// The steady clock in seconds since its own epoch: the emulator's LmsScanRequest::time
/// is on it too, so the driver's stamps and the emulator's measurement times compare.
class EpochClock final : public Clock {
 public:
  double now_s() const override {
    return std::chrono::duration<double>(std::chrono::steady_clock::now().time_since_epoch())
        .count();
  }
  void sleep_until(double t_s) override {
    const double dt = t_s - now_s();
    if (dt > 0) std::this_thread::sleep_for(std::chrono::duration<double>(dt));
  }
};

/// Ranges of scan n: 1 m + 4 mm per degree of LMS angle + (n mod 400) mm (whole
/// millimetres at every 0.25 deg beam), no return between 170 and 175 deg. The scan number is
/// recoverable from any beam, and the emulator's measurement time of every scan is kept.
struct Scene {
  std::mutex mutex;
  std::uint64_t next = 0;
  std::map<std::uint64_t, double> time_s;  ///< scan number -> measurement time (steady)

  static double metres(double deg, std::uint64_t n) {
    if (deg > 170.0 && deg < 175.0) return std::nan("");
    return 1.0 + 0.004 * deg + 0.001 * static_cast<double>(n % 400);
  }
  std::vector<double> operator()(const LmsScanRequest& r) {
    const std::lock_guard lock(mutex);
    const std::uint64_t n = next++;
    time_s[n % 400] = std::chrono::duration<double>(r.time.time_since_epoch()).count();
    std::vector<double> out(r.count);
    for (std::size_t i = 0; i < r.count; ++i) {
      out[i] = metres(r.first_beam_deg + r.step_deg * static_cast<double>(i), n);
    }
    return out;
  }
  /// The scan number of a line (mod 400), or -1 when the line is not a scan of this
  /// scene beam for beam.
  static int identify(const LaserLine& line) {
    int n = -1;
    for (std::size_t i = 0; i < line.size(); ++i) {
      const double lms_deg = line.angle_deg(i) + 90.0;
      const double base = metres(lms_deg, 0);
      if (std::isnan(base)) {
        if (line.no_return[i] != NoReturn::kMaxRange) return -1;
        continue;
      }
      if (line.no_return[i] != NoReturn::kNone) return -1;
      const long extra = std::lround(line.range_mm[i] - std::round(base * 1000.0));
      if (extra < 0 || extra >= 400 || (n >= 0 && extra != n)) return -1;
      n = static_cast<int>(extra);
    }
    return n;
  }
};

struct Rig {
  explicit Rig(LmsEmulatorOptions o = {}, std::uint64_t seed = 1) {
    o.seed = seed;
    o.ranges = [this](const LmsScanRequest& r) { return scene(r); };
    emulator = std::make_unique<Lms200Emulator>(o);
    config.device = emulator->device_path();
    config.reconnect_initial_s = 0.1;
    config.reconnect_max_s = 0.4;
  }
  Lms200Driver make() { return Lms200Driver(config, clock); }

  Scene scene;
  EpochClock clock;
  std::unique_ptr<Lms200Emulator> emulator;
  Lms200Config config;
};

/// Reads lines for `duration`, tolerating timeouts; counts lines and wrong ones.
struct Collected {
  std::vector<LaserLine> lines;
  std::size_t wrong = 0;
  std::size_t timeouts = 0;
};
Collected collect(Lms200Driver& driver, std::chrono::milliseconds duration) {
  Collected c;
  const auto end = std::chrono::steady_clock::now() + duration;
  while (std::chrono::steady_clock::now() < end) {
    try {
      LaserLine line = driver.read_line(0.5);
      if (Scene::identify(line) < 0) ++c.wrong;
      c.lines.push_back(std::move(line));
    } catch (const DeviceError& e) {
      if (e.kind() != DeviceErrorKind::kTimeout) throw;
      ++c.timeouts;
    }
  }
  return c;
}

TEST(Lms200Driver, OpensFromPowerOnIntoTheConfiguredState) {
  Rig rig;
  Lms200Driver driver = rig.make();
  driver.open();
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k500000);
  EXPECT_EQ(rig.emulator->variant(), (Variant{100, 25}));
  EXPECT_EQ(rig.emulator->mode(), sick::OperatingMode::kOnRequest);
  const Lms200Identity id = driver.identity();
  EXPECT_EQ(id.type, "LMS200;30106;V02.10 ");
  EXPECT_EQ(id.software_version, "V02.10 ");
  EXPECT_EQ(id.detected_baud, 9600U);  // the power-on rate
  EXPECT_TRUE(id.status.healthy());
  EXPECT_EQ(id.config.units(), Units::kMillimetres);
  const Lms200Metrics m = driver.metrics();
  EXPECT_EQ(m.command_timeouts, 0U);
  EXPECT_EQ(m.naks, 0U);
  EXPECT_EQ(m.decoder.bad_crc, 0U);
  const LaserScannerInfo info = driver.info();
  EXPECT_EQ(info.beams, 401);
  EXPECT_DOUBLE_EQ(info.first_angle_deg, -50.0);
  EXPECT_DOUBLE_EQ(info.step_deg, 0.25);
  // 75 Hz / 4 revolutions; 812 bytes per scan fit 500 kBd 6 times over at that rate.
  EXPECT_DOUBLE_EQ(info.line_rate_hz, 18.75);
  EXPECT_DOUBLE_EQ(info.max_range_m, 8.182);
}

TEST(Lms200Driver, RejectsConfigurationsTheDeviceCannotTake) {
  Rig rig;
  rig.config.variant = {180, 25};
  EXPECT_THROW(rig.make(), std::invalid_argument);
  rig.config.variant = {180, 50};
  rig.config.partial_scans = true;  // interlaced partials exist only at 0.25 deg
  EXPECT_THROW(rig.make(), std::invalid_argument);
}

TEST(Lms200Driver, WritesTheUnitsThroughSetupMode) {
  LmsEmulatorOptions o;
  o.units = Units::kCentimetres;
  Rig rig(o);
  Lms200Driver driver = rig.make();
  driver.open();
  EXPECT_EQ(driver.identity().config.units(), Units::kMillimetres);
  const LaserLine line = driver.single_scan();
  EXPECT_GE(Scene::identify(line), 0);  // millimetre ranges, beam for beam
}

TEST(Lms200Driver, AWrongPasswordIsAFault) {
  LmsEmulatorOptions o;
  o.units = Units::kCentimetres;  // forces a configuration write
  Rig rig(o);
  rig.config.password = "NOT_SICK";
  Lms200Driver driver = rig.make();
  try {
    driver.open();
    FAIL() << "open succeeded with a wrong password";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kFault);
    EXPECT_NE(std::string(e.what()).find("setup mode refused"), std::string::npos) << e.what();
  }
}

TEST(Lms200Driver, SessionRate38400AndCentimetres) {
  Rig rig;
  rig.config.baud = BaudRate::k38400;
  rig.config.units = Units::kCentimetres;
  rig.config.variant = {180, 100};
  Lms200Driver driver = rig.make();
  driver.open();
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k38400);
  const LaserLine line = driver.single_scan();
  ASSERT_EQ(line.size(), 181U);
  // Beam 90 (straight ahead): 1 m + 0.36 m + n mm (n < 400), in whole centimetres.
  EXPECT_EQ(line.range_mm[90] % 10, 0);
  EXPECT_GE(line.range_mm[90], 1360);
  EXPECT_LE(line.range_mm[90], 1760);
  EXPECT_EQ(line.no_return[172], NoReturn::kMaxRange);  // 172 deg: the scene's gap
}

TEST(Lms200Driver, SingleScanIsTheEmulatorsScanBeamForBeam) {
  Rig rig;
  rig.config.variant = {180, 50};
  Lms200Driver driver = rig.make();
  driver.open();
  const LaserLine line = driver.single_scan();
  ASSERT_EQ(line.size(), 361U);
  EXPECT_TRUE(line.valid());
  EXPECT_GE(Scene::identify(line), 0);
  EXPECT_DOUBLE_EQ(line.first_angle_deg, -90.0);
  EXPECT_EQ(line.no_return[345], NoReturn::kMaxRange);  // 172.5 deg
}

TEST(Lms200Driver, StatusReply) {
  Rig rig;
  Lms200Driver driver = rig.make();
  driver.open();
  const sick::StatusReply s = driver.request_status();
  EXPECT_EQ(s.software_version(), "V02.10 ");
  EXPECT_EQ(s.operating_mode(), static_cast<std::uint8_t>(sick::OperatingMode::kOnRequest));
}

// Stamps: a line is stamped with the middle of its measurement, estimated from its
// arrival. The emulator starts sending within its 2 ms loop period of the measurement
// time and the reader wakes within its poll; 5 ms for the median is that plus
// scheduling, the 60 ms bound for any line allows for a loaded 2-core machine.
void expect_stamps_match(Rig& rig, const Collected& c) {
  std::vector<double> errors;
  const std::lock_guard lock(rig.scene.mutex);
  for (const LaserLine& line : c.lines) {
    const int n = Scene::identify(line);
    ASSERT_GE(n, 0);
    const auto it = rig.scene.time_s.find(static_cast<std::uint64_t>(n));
    ASSERT_NE(it, rig.scene.time_s.end());
    errors.push_back(std::abs(line.stamp_s - it->second));
  }
  ASSERT_FALSE(errors.empty());
  std::sort(errors.begin(), errors.end());
  EXPECT_LT(errors[errors.size() / 2], 0.005);
  EXPECT_LT(errors.back(), 0.06);
}

TEST(Lms200Driver, StreamsCompleteQuarterDegreeScansStampedOnArrival) {
  Rig rig;
  Lms200Driver driver = rig.make();
  driver.open();
  driver.start();
  const Collected c = collect(driver, 600ms);
  driver.stop();
  EXPECT_EQ(rig.emulator->mode(), sick::OperatingMode::kOnRequest);
  // 18.75 lines/s for 0.6 s = 11; 6 allows for a stalled emulator thread.
  EXPECT_GE(c.lines.size(), 6U);
  EXPECT_LE(c.lines.size(), 13U);
  EXPECT_EQ(c.wrong, 0U);
  for (std::size_t i = 1; i < c.lines.size(); ++i) {
    EXPECT_GT(c.lines[i].stamp_s, c.lines[i - 1].stamp_s);
  }
  ASSERT_FALSE(c.lines.empty());
  EXPECT_EQ(c.lines[0].size(), 401U);
  expect_stamps_match(rig, c);
  EXPECT_EQ(driver.metrics().scans_rejected, 0U);
}

TEST(Lms200Driver, AssemblesInterlacedPartialScans) {
  Rig rig;
  rig.config.partial_scans = true;
  Lms200Driver driver = rig.make();
  driver.open();
  driver.start();
  const Collected c = collect(driver, 600ms);
  driver.stop();
  // The emulator numbers each partial; a complete line is made of four numbers, so
  // identify() rejects every assembled line -- check the beams against the angles.
  // 18.75 lines/s for 0.6 s = 11; at least 3 even when a loaded machine stalls threads.
  ASSERT_GE(c.lines.size(), 3U);
  for (const LaserLine& line : c.lines) {
    ASSERT_EQ(line.size(), 401U);
    for (std::size_t i = 0; i < line.size(); ++i) {
      const double base_mm = std::round(Scene::metres(line.angle_deg(i) + 90.0, 0) * 1000.0);
      ASSERT_EQ(line.no_return[i], NoReturn::kNone);
      // Partial k (beams 4j+k) is revolution k of its cycle: its scan number is the
      // cycle's first plus k.
      const double extra = line.range_mm[i] - base_mm;
      const double extra0 = line.range_mm[i - i % 4] -
                            std::round(Scene::metres(line.angle_deg(i - i % 4) + 90.0, 0) * 1000.0);
      const double expect = std::fmod(extra0 + static_cast<double>(i % 4), 400.0);
      ASSERT_DOUBLE_EQ(extra, expect) << "beam " << i;
    }
  }
  // A cycle whose partials arrived more than 5 revolutions apart (a thread stalled on
  // a loaded machine) is rejected by design, so rejections are not asserted: the lines
  // that come through are, beam by beam.
}

TEST(Lms200Driver, ResetComesBackAtPowerOnRateAndIsReconfigured) {
  Rig rig;
  Lms200Driver driver = rig.make();
  driver.open();
  driver.reset();
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k500000);
  EXPECT_GE(Scene::identify(driver.single_scan()), 0);
  driver.start();
  const Collected c = collect(driver, 300ms);
  EXPECT_GE(c.lines.size(), 2U);
  EXPECT_EQ(c.wrong, 0U);
}

// ---- Faults ------------------------------------------------------------------------------

// 101-beam scans at 75 Hz with faults switched on once streaming.
Collected stream_with_faults(Rig& rig, Lms200Driver& driver, const FaultSettings& faults,
                             std::chrono::milliseconds duration) {
  driver.open();
  driver.start();
  rig.emulator->set_faults(faults);
  Collected c = collect(driver, duration);
  rig.emulator->set_faults({});
  return c;
}

TEST(Lms200Driver, CorruptedBytesCostScansNeverCorruptThem) {
  Rig rig({}, 7);
  rig.config.variant = {100, 100};
  Lms200Driver driver = rig.make();
  // 0.2 % per byte: a 212-byte scan is hit with probability 35 %.
  const Collected c = stream_with_faults(rig, driver, {.corrupt_byte_probability = 0.002}, 800ms);
  const Lms200Metrics m = driver.metrics();
  EXPECT_EQ(c.wrong, 0U);  // every delivered line is the emulator's, beam for beam
  EXPECT_GT(rig.emulator->counters().corrupted_bytes, 0U);
  EXPECT_GT(m.decoder.bad_crc + m.decoder.bad_length, 0U);
  EXPECT_GT(m.decoder.garbage_bytes, 0U);
  // 75 Hz x 0.8 s = 60 scans, about 65 % intact; 20 allows for a loaded machine.
  EXPECT_GE(c.lines.size(), 20U);
}

TEST(Lms200Driver, DroppedBytesCostScansNeverCorruptThem) {
  Rig rig({}, 8);
  rig.config.variant = {100, 100};
  Lms200Driver driver = rig.make();
  const Collected c = stream_with_faults(rig, driver, {.drop_byte_probability = 0.002}, 800ms);
  const Lms200Metrics m = driver.metrics();
  EXPECT_EQ(c.wrong, 0U);
  EXPECT_GT(rig.emulator->counters().dropped_bytes, 0U);
  EXPECT_GT(m.decoder.bad_crc + m.decoder.bad_length + m.decoder.resyncs, 0U);
  EXPECT_GE(c.lines.size(), 20U);
}

TEST(Lms200Driver, CommandsSurviveCorruptionAndDrops) {
  Rig rig({}, 9);
  rig.config.attempts = 8;
  rig.config.variant = {100, 100};     // 212-byte scans: 43 % come through intact
  rig.config.command_timeout_s = 0.3;  // a reply cut short by a drop waits this long
  rig.emulator->set_faults({.corrupt_byte_probability = 0.002, .drop_byte_probability = 0.002});
  Lms200Driver driver = rig.make();
  driver.open();  // every reply of the start-up through the faults
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k500000);
  for (int i = 0; i < 5; ++i) EXPECT_GE(Scene::identify(driver.single_scan()), 0);
  const Lms200Metrics m = driver.metrics();
  EXPECT_GT(m.decoder.bad_crc + m.decoder.bad_length, 0U);  // the faults did hit replies
  EXPECT_GT(m.retries, 0U);
}

TEST(Lms200Driver, NaksAreRetriedAndCounted) {
  Rig rig({}, 3);
  rig.config.attempts = 8;  // 0.3^8: a command refused 8 times running is 1 in 15000
  rig.emulator->set_faults({.refuse_probability = 0.3});
  Lms200Driver driver = rig.make();
  driver.open();
  EXPECT_GE(Scene::identify(driver.single_scan()), 0);
  const Lms200Metrics m = driver.metrics();
  EXPECT_GT(m.naks, 0U);
  EXPECT_EQ(m.naks, rig.emulator->counters().refused_commands);
  // Each NAK cost one more attempt, except one that ended a rate probe (a NAK proves the
  // rate); nothing else was retried.
  EXPECT_LE(m.retries, m.naks);
  EXPECT_GE(m.retries + 1, m.naks);
  EXPECT_EQ(m.command_timeouts, 0U);
}

TEST(Lms200Driver, ACommandRefusedEveryTimeIsAFault) {
  Rig rig;
  Lms200Driver driver = rig.make();
  driver.open();
  rig.emulator->set_faults({.refuse_probability = 1.0});
  try {
    driver.request_status();
    FAIL() << "status succeeded although every command is refused";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kFault);
  }
  EXPECT_EQ(driver.metrics().naks, 3U);
}

TEST(Lms200Driver, SilenceTimesOutThenStreamingResumes) {
  Rig rig;
  rig.config.variant = {100, 100};
  rig.config.command_timeout_s = 0.2;
  Lms200Driver driver = rig.make();
  driver.open();
  driver.start();
  ASSERT_GE(Scene::identify(driver.read_line(0.5)), 0);
  rig.emulator->set_faults({.silent = true});
  std::this_thread::sleep_for(50ms);
  const auto t0 = std::chrono::steady_clock::now();
  bool timed_out = false;
  try {
    for (int i = 0; i < 20; ++i) driver.read_line(0.2);  // lines queued before the silence
  } catch (const DeviceError& e) {
    timed_out = e.kind() == DeviceErrorKind::kTimeout;
  }
  EXPECT_TRUE(timed_out);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1s);
  EXPECT_GE(driver.metrics().line_timeouts, 1U);
  rig.emulator->set_faults({});
  const Collected c = collect(driver, 400ms);
  EXPECT_GE(c.lines.size(), 10U);
  EXPECT_EQ(c.wrong, 0U);
}

TEST(Lms200Driver, SilentDeviceFailsToOpenAfterProbingEveryRate) {
  Rig rig;
  rig.emulator->set_faults({.silent = true});
  Lms200Driver driver = rig.make();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    driver.open();
    FAIL() << "opened a silent device";
  } catch (const DeviceError& e) {
    EXPECT_EQ(e.kind(), DeviceErrorKind::kTimeout);
  }
  // Four rates (9600, 500000, 38400, 19200) at 0.3 s each plus the settle after each
  // rate change: 1.3 s; 3 s allows for a loaded machine.
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 3s);
  EXPECT_EQ(driver.metrics().probe_misses, 4U);
}

/// Reads up to `wanted` lines within 3 s, riding out the errors of a recovery; each
/// line must be a scene scan, beam for beam.
std::size_t lines_after_recovery(Lms200Driver& driver, std::size_t wanted) {
  std::size_t lines = 0;
  const auto end = std::chrono::steady_clock::now() + 3s;
  while (lines < wanted && std::chrono::steady_clock::now() < end) {
    try {
      EXPECT_GE(Scene::identify(driver.read_line(0.5)), 0);
      ++lines;
    } catch (const DeviceError&) {
      std::this_thread::sleep_for(20ms);
    }
  }
  return lines;
}

TEST(Lms200Driver, StalledStreamIsRevived) {
  Rig rig;
  rig.config.variant = {100, 100};
  rig.config.stall_timeout_s = 0.3;
  Lms200Driver driver = rig.make();
  driver.open();
  driver.start();
  ASSERT_GE(Scene::identify(driver.read_line(0.5)), 0);
  // A power glitch reboots the device behind the driver's back: 9600 Bd, values on
  // request. The port is fine, the stream just stops.
  rig.emulator->power_cycle();
  EXPECT_EQ(lines_after_recovery(driver, 5), 5U);
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k500000);
  EXPECT_GE(driver.metrics().revivals, 1U);
  EXPECT_EQ(driver.metrics().disconnects, 0U);
}

TEST(Lms200Driver, DisappearanceIsReportedThenTheDeviceIsReopened) {
  Rig rig;
  rig.config.variant = {100, 100};
  Lms200Driver driver = rig.make();
  driver.open();
  driver.start();
  ASSERT_GE(Scene::identify(driver.read_line(0.5)), 0);
  rig.emulator->disappear();
  // Lines queued before the loss come out, then the loss is reported once.
  DeviceErrorKind first = DeviceErrorKind::kTimeout;
  for (int i = 0; i < 100; ++i) {
    try {
      driver.read_line(0.5);
    } catch (const DeviceError& e) {
      first = e.kind();
      break;
    }
  }
  EXPECT_EQ(first, DeviceErrorKind::kDisconnected);
  EXPECT_FALSE(driver.connected());
  // Absent: reopening fails fast, with backoff.
  const auto t0 = std::chrono::steady_clock::now();
  for (int i = 0; i < 3; ++i) {
    try {
      driver.read_line(0.5);
      ADD_FAILURE() << "a line from an absent device";
    } catch (const DeviceError& e) {
      EXPECT_EQ(e.kind(), DeviceErrorKind::kDisconnected);
    }
  }
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 200ms);
  rig.emulator->reappear();
  EXPECT_EQ(lines_after_recovery(driver, 5), 5U);
  const Lms200Metrics m = driver.metrics();
  EXPECT_EQ(m.disconnects, 1U);
  EXPECT_EQ(m.reconnects, 1U);
  EXPECT_EQ(rig.emulator->baud(), BaudRate::k500000);
  EXPECT_EQ(rig.emulator->mode(), sick::OperatingMode::kContinuousAll);
}

// ---- Conversion --------------------------------------------------------------------------

TEST(Lms200LaserLine, EverySpecialCodeIsNoReturnWithItsReason) {
  const std::vector<std::pair<std::uint16_t, NoReturn>> cases = {
      {8191, NoReturn::kInvalid}, {8190, NoReturn::kDazzled},   {8189, NoReturn::kMaxRange},
      {8188, NoReturn::kInvalid}, {8187, NoReturn::kLowSignal}, {8186, NoReturn::kReadError},
      {8185, NoReturn::kInvalid}, {8184, NoReturn::kInvalid},   {8183, NoReturn::kMaxRange},
      {8182, NoReturn::kNone},    {1, NoReturn::kNone},         {0, NoReturn::kInvalid}};
  std::vector<sick::Measurement> values;
  values.reserve(cases.size());
  for (const auto& [code, reason] : cases) values.push_back(sick::decode_measurement(code));
  const LaserLine line = lms200_laser_line(values, Units::kMillimetres, {100, 25}, 1.5);
  ASSERT_TRUE(line.valid());
  for (std::size_t i = 0; i < cases.size(); ++i) {
    EXPECT_EQ(line.no_return[i], cases[i].second) << "code " << cases[i].first;
  }
  EXPECT_EQ(line.range_mm[9], 8182);
  EXPECT_EQ(line.range_mm[10], 1);
  EXPECT_DOUBLE_EQ(line.stamp_s, 1.5);
  EXPECT_DOUBLE_EQ(line.first_angle_deg, -50.0);
  EXPECT_DOUBLE_EQ(line.step_deg, 0.25);
}

TEST(Lms200LaserLine, CentimetresBeyondALinesRangeAreClipped) {
  const std::vector<sick::Measurement> values = {sick::decode_measurement(6553),
                                                 sick::decode_measurement(6554)};
  std::uint64_t clipped = 0;
  const LaserLine line = lms200_laser_line(values, Units::kCentimetres, {180, 100}, 0.0, &clipped);
  EXPECT_EQ(line.range_mm[0], 65530);
  EXPECT_EQ(line.no_return[1], NoReturn::kMaxRange);
  EXPECT_EQ(clipped, 1U);
}

}  // namespace
}  // namespace patrol::drivers
