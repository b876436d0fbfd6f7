#pragma once

// An Amtec PowerCube wrist (two rotary modules, pan and tilt, on one RS-232 line) on a
// pseudo-terminal, speaking the M5 frames of hardware/powercube. Built from the facts
// in docs/protocols.md ("Amtec PowerCube") and nothing else: every command is answered
// by one message echoing its command (and parameter) id; positions are float radians;
// a ramp move runs at the module's max velocity (acceleration is stored, not modelled);
// a target beyond the module's min/max position is clipped to it and sets the
// corresponding limit bit of the state, as the vendor documents soft limits [the exact
// module behaviour is unverified]. Host frames with a wrong BCC are ignored (no reply),
// the reaction this page assumes. Faults: those of SerialEmulator.

#include <cstdint>
#include <string>

#include "hardware/emulators/serial_emulator.hpp"
#include "hardware/powercube/powercube_protocol.hpp"

namespace patrol::emulators {

struct PowerCubeModuleOptions {
  int id = 11;
  double min_rad = -2.9;   ///< soft limit, rad
  double max_rad = 2.9;    ///< soft limit, rad
  double max_vel = 1.0;    ///< rad/s at power-on
  double max_acc = 2.0;    ///< rad/s^2 (stored only)
  double limit_vel = 3.0;  ///< the largest max velocity the module accepts, rad/s
};

struct PowerCubeEmulatorOptions {
  std::string link_path;
  std::uint64_t seed = 1;
  unsigned baud = 9600;
  PowerCubeModuleOptions pan{11, -2.9, 2.9, 1.0, 2.0, 3.0};
  /// PTU-46-like tilt travel of the simulated rig (-47..+31 deg) so the paper's sweep fits.
  PowerCubeModuleOptions tilt{12, -0.82, 0.54, 1.0, 2.0, 3.0};
};

/// State bits of parameter 0x27 that the emulator sets [public: the short state byte of
/// the Bosch `amtec` package; where they sit in the 32-bit state is unverified].
inline constexpr std::uint32_t kStateError = 0x01;
inline constexpr std::uint32_t kStateHomeOk = 0x02;
inline constexpr std::uint32_t kStateLimit1 = 0x04;  ///< at the min position
inline constexpr std::uint32_t kStateLimit2 = 0x08;  ///< at the max position
inline constexpr std::uint32_t kStateMotion = 0x10;
inline constexpr std::uint32_t kStateRampEnd = 0x20;

class PowerCubeEmulator final : public SerialEmulator {
 public:
  explicit PowerCubeEmulator(PowerCubeEmulatorOptions options = {});
  ~PowerCubeEmulator() override;

  double position_rad(int module_id) const;
  std::uint32_t state(int module_id) const;
  std::uint64_t frames_ignored() const;  ///< host frames with a bad BCC or for no module

 private:
  struct Module {
    PowerCubeModuleOptions o;
    double position = 0.0;
    double target = 0.0;
    double max_vel = 0.0;
    double max_acc = 0.0;
    std::uint32_t limit_bits = 0;
    bool homed = false;
    bool error = false;
  };

  void on_input(std::span<const std::uint8_t> bytes, Clock::time_point now) override;
  void on_tick(Clock::time_point now) override;
  void on_power_on(Clock::time_point now) override;
  unsigned line_baud() const override { return options_.baud; }

  void execute(const powercube::Message& m);
  void reply(const Module& module, std::vector<std::uint8_t> data);
  std::uint32_t state_of(const Module& module) const;
  Module* find(int id);
  const Module* find(int id) const;

  PowerCubeEmulatorOptions options_;
  Module pan_;
  Module tilt_;
  powercube::FrameDecoder decoder_;
  Clock::time_point last_tick_;
  std::uint64_t ignored_ = 0;
};

}  // namespace patrol::emulators
