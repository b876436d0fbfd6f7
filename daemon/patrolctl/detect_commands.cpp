// patrolctl detect: change detection of recorded patrol scans against a reference model
// (issue 5), without ground truth.

#include <memory>
#include <optional>

#include "core/model/model_serialisation.hpp"
#include "daemon/patrolctl/cli.hpp"
#include "daemon/patrolctl/model_source.hpp"
#include "daemon/patrolctl/patrol_run.hpp"

namespace patrol::cli {
namespace po = boost::program_options;

int detect_scans(const std::vector<std::string>& args) {
  po::options_description opt("options");
  add_model_source_options(opt);
  opt.add_options()("dataset", po::value<std::string>()->required(),
                    "patrol scans to detect (dataset)")("out", po::value<std::string>()->required(),
                                                        "directory for the outputs")(
      "tour", po::value<std::string>(),
      "the tour dataset the model was built from: reference images for the evidence crops")(
      "no-visibility", "the paper's detection: no unknown space, no disappeared surfaces")(
      "no-scan-outputs", "write only the fused report and map, no per-scan clouds and crops");
  po::variables_map vm;
  if (!parse(args, opt, vm,
             "patrolctl detect (--model FILE | --db FILE --model NAME) --dataset DIR --out DIR "
             "[--tour DIR] "
             "[--no-visibility] [--no-scan-outputs]")) {
    return 0;
  }
  const ReferenceModel model = load_model_source(vm);
  const DatasetReader patrol(option(vm, "dataset"));
  if (patrol.size() == 0)
    throw UsageError("--dataset: '" + option(vm, "dataset") + "' holds no scans");
  std::optional<DatasetReader> tour;
  if (vm.count("tour") != 0) tour.emplace(option(vm, "tour"));
  PatrolRunOptions options;
  options.use_visibility = vm.count("no-visibility") == 0;
  options.per_scan_outputs = vm.count("no-scan-outputs") == 0;
  run_patrol(model, patrol, tour ? &*tour : nullptr, options, option(vm, "out"));
  return 0;
}

}  // namespace patrol::cli
