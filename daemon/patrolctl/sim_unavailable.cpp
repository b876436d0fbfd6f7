// Built only while the simulator (hardware/sim) is absent from the tree.
#include "daemon/patrolctl/cli.hpp"

namespace patrol::cli {
int sim_record(const std::vector<std::string>&) {
  throw std::runtime_error("this build has no simulator (hardware/sim)");
}
int sim_render(const std::vector<std::string>&) {
  throw std::runtime_error("this build has no simulator (hardware/sim)");
}
int eval_scene(const std::vector<std::string>&) {
  throw std::runtime_error("this build has no simulator (hardware/sim)");
}
}  // namespace patrol::cli
