// patrolctl emulate lms200 / ptu / powercube: the protocol emulators in the foreground, on
// pseudo-terminals, until interrupted, so patrold (or any LMS 200 / PTU client) can run
// "on hardware" with the simulated world behind the wire.

#include <pthread.h>
#include <signal.h>

#include <cstdio>
#include <filesystem>
#include <memory>

#include "daemon/patrolctl/cli.hpp"
#include "hardware/emulators/lms200_emulator.hpp"
#include "hardware/emulators/powercube_emulator.hpp"
#include "hardware/emulators/ptu_emulator.hpp"
#include "hardware/emulators/world_ranges.hpp"
#include "hardware/sim/scene.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

namespace {

/// Blocks SIGINT/SIGTERM in every thread (the emulators' threads are started after
/// this) and waits for one of them.
class SignalWait {
 public:
  SignalWait() {
    sigemptyset(&set_);
    sigaddset(&set_, SIGINT);
    sigaddset(&set_, SIGTERM);
    pthread_sigmask(SIG_BLOCK, &set_, nullptr);
  }
  int wait() const {
    int sig = 0;
    sigwait(&set_, &sig);
    return sig;
  }

 private:
  sigset_t set_{};
};

void add_fault_options(po::options_description& opt) {
  opt.add_options()("corrupt", po::value<double>(), "probability a sent byte is corrupted")(
      "drop", po::value<double>(), "probability a sent byte is lost")(
      "refuse", po::value<double>(), "probability a command is refused (LMS NAK, PTU '!')")(
      "seed", po::value<unsigned long long>(), "seed of the injected faults (default 1)");
}

emulators::FaultSettings faults_from(const po::variables_map& vm) {
  emulators::FaultSettings f;
  const auto probability = [&](const char* name) {
    if (!vm.count(name)) return 0.0;
    const double p = vm[name].as<double>();
    if (!(p >= 0.0 && p <= 1.0)) throw UsageError(std::string("--") + name + ": not in [0, 1]");
    return p;
  };
  f.corrupt_byte_probability = probability("corrupt");
  f.drop_byte_probability = probability("drop");
  f.refuse_probability = probability("refuse");
  return f;
}

std::uint64_t seed_from(const po::variables_map& vm) {
  return vm.count("seed") ? vm["seed"].as<unsigned long long>() : 1ULL;
}

void print_counters(const char* name, const emulators::EmulatorCounters& c) {
  std::printf("%s: %llu bytes in, %llu out, %llu corrupted, %llu dropped, %llu refused\n", name,
              static_cast<unsigned long long>(c.bytes_in),
              static_cast<unsigned long long>(c.bytes_out),
              static_cast<unsigned long long>(c.corrupted_bytes),
              static_cast<unsigned long long>(c.dropped_bytes),
              static_cast<unsigned long long>(c.refused_commands));
}

}  // namespace

int emulate_lms200(const std::vector<std::string>& args) {
  double pan = 0.0;
  double tilt = 0.0;
  po::options_description opt("options");
  opt.add_options()("scene", po::value<std::string>()->required(), "scene JSON file")(
      "variant", po::value<std::string>(), "scene variant (default reference)")(
      "pose", po::value<std::string>(), "robot pose x,y,yaw (m, m, rad; default 0,0,0)")(
      "pan", po::value(&pan), "fixed pan of the laser, degrees (default 0)")(
      "tilt", po::value(&tilt), "fixed tilt of the laser, degrees (+ down; default 0)")(
      "ptu", "also emulate the pan-tilt unit; its position steers the laser")(
      "link", po::value<std::string>(), "path of the LMS device link (default: a temp dir)")(
      "ptu-link", po::value<std::string>(), "path of the PTU device link (with --ptu)")(
      "noise", po::value<double>(), "range noise, standard deviation in m (default 0.01)");
  add_fault_options(opt);
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl emulate lms200 --scene FILE [--variant NAME] [--pose x,y,yaw] "
             "[--pan DEG --tilt DEG | --ptu] [--link PATH] [--corrupt P --drop P --refuse P]"))
    return 0;
  const std::string scene_file = option(vm, "scene");
  if (!std::filesystem::exists(scene_file))
    throw UsageError("--scene: no file '" + scene_file + "'");
  const sim::Scene scene = sim::load_scene(scene_file);
  const std::string variant = option(vm, "variant", "reference");
  if (!scene.find_variant(variant)) throw UsageError("--variant: scene has no '" + variant + "'");
  const auto world = std::make_shared<const sim::World>(sim::build_world(scene, variant));
  const std::vector<double> pose = vm.count("pose") ? parse_numbers(option(vm, "pose"), 3, "pose")
                                                    : std::vector<double>{0, 0, 0};

  emulators::WorldLaserOptions wo;
  wo.seed = seed_from(vm);
  if (vm.count("noise")) wo.range_sigma_m = vm["noise"].as<double>();
  emulators::WorldLaserView view(world, wo);
  view.set_robot_pose(planar_pose(pose[0], pose[1], pose[2]));
  view.set_pantilt(emulators::PanTiltAngles{pan, tilt});

  const SignalWait signals;
  std::unique_ptr<emulators::PtuEmulator> pantilt;
  if (vm.count("ptu")) {
    emulators::PtuEmulatorOptions ptu_options;
    ptu_options.link_path = option(vm, "ptu-link");
    ptu_options.seed = seed_from(vm) + 1;
    pantilt = std::make_unique<emulators::PtuEmulator>(ptu_options);
    pantilt->set_faults(faults_from(vm));
    // The laser sits on the unit: its angles are the unit's positions, in degrees.
    const double pan_deg_per_step = ptu_options.pan.arcsec_per_step / 3600.0;
    const double tilt_deg_per_step = ptu_options.tilt.arcsec_per_step / 3600.0;
    emulators::PtuEmulator* unit = pantilt.get();
    view.set_pantilt([unit, pan_deg_per_step, tilt_deg_per_step](const emulators::LmsScanRequest&) {
      return emulators::PanTiltAngles{unit->position_steps(ptu::Axis::kPan) * pan_deg_per_step,
                                      unit->position_steps(ptu::Axis::kTilt) * tilt_deg_per_step};
    });
  }
  emulators::LmsEmulatorOptions lo;
  lo.link_path = option(vm, "link");
  lo.seed = seed_from(vm);
  lo.ranges = view.source();
  emulators::Lms200Emulator lms(lo);
  lms.set_faults(faults_from(vm));

  std::printf("lms200: %s\n", lms.device_path().c_str());
  if (pantilt) std::printf("ptu: %s\n", pantilt->device_path().c_str());
  std::printf("scene %s, variant %s, pose %g,%g,%g; 9600 Bd at power-on; Ctrl-C to stop\n",
              scene_file.c_str(), variant.c_str(), pose[0], pose[1], pose[2]);
  std::fflush(stdout);
  signals.wait();
  const emulators::LmsEmulatorCounters c = lms.lms_counters();
  std::printf("lms200: %llu commands, %llu scans sent, %llu skipped (line busy)\n",
              static_cast<unsigned long long>(c.commands),
              static_cast<unsigned long long>(c.scans_sent),
              static_cast<unsigned long long>(c.scans_skipped));
  print_counters("lms200", lms.counters());
  if (pantilt) print_counters("ptu", pantilt->counters());
  return 0;
}

int emulate_ptu(const std::vector<std::string>& args) {
  po::options_description opt("options");
  opt.add_options()("link", po::value<std::string>(),
                    "path of the device link (default: a temp dir)");
  add_fault_options(opt);
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl emulate ptu [--link PATH] [--corrupt P --drop P --refuse P]"))
    return 0;
  const SignalWait signals;
  emulators::PtuEmulatorOptions o;
  o.link_path = option(vm, "link");
  o.seed = seed_from(vm);
  emulators::PtuEmulator unit(o);
  unit.set_faults(faults_from(vm));
  std::printf("ptu: %s\n", unit.device_path().c_str());
  std::printf("9600 Bd, echo and verbose at power-on; Ctrl-C to stop\n");
  std::fflush(stdout);
  signals.wait();
  std::printf("ptu: %llu commands\n", static_cast<unsigned long long>(unit.commands()));
  print_counters("ptu", unit.counters());
  return 0;
}

int emulate_powercube(const std::vector<std::string>& args) {
  po::options_description opt("options");
  opt.add_options()("link", po::value<std::string>(),
                    "path of the device link (default: a temp dir)");
  add_fault_options(opt);
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl emulate powercube [--link PATH] [--corrupt P --drop P --refuse P]"))
    return 0;
  const SignalWait signals;
  emulators::PowerCubeEmulatorOptions o;
  o.link_path = option(vm, "link");
  o.seed = seed_from(vm);
  emulators::PowerCubeEmulator unit(o);
  unit.set_faults(faults_from(vm));
  std::printf("powercube: %s\n", unit.device_path().c_str());
  std::printf("%u Bd, modules %d (pan) and %d (tilt); Ctrl-C to stop\n", o.baud, o.pan.id,
              o.tilt.id);
  std::fflush(stdout);
  signals.wait();
  std::printf("powercube: %llu frames ignored\n",
              static_cast<unsigned long long>(unit.frames_ignored()));
  print_counters("powercube", unit.counters());
  return 0;
}

}  // namespace patrol::cli
