#pragma once

// Where patrolctl takes a reference model from and puts it: a model file (serialise_model),
// or a model by name in a patrold database (storage/, as the daemon keeps it).

#include <boost/program_options.hpp>
#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "core/model/reference_model.hpp"
#include "core/scan/scan.hpp"

namespace patrol::cli {

/// Adds `--model FILE` (required) and `--db FILE`; with --db, --model is a model's name.
void add_model_source_options(boost::program_options::options_description& options);

/// The model the options name. Throws std::runtime_error naming the file or the database
/// and the model when it cannot be read (unknown name, not built, damaged bytes).
ReferenceModel load_model_source(const boost::program_options::variables_map& vm);

/// Stores a built model under `name` in the database at `db_file` (created if absent),
/// with the colourised tour scans it was built from as raw scans (their images are the
/// reference views of evidence crops) and its visibility map. Returns the model's id.
/// A name already taken is an error naming it; nothing is stored then.
std::int64_t store_model_in_db(const std::string& db_file, const std::string& name,
                               const std::string& params_json, const ReferenceModel& model,
                               const std::vector<Scan>& tour_scans);

}  // namespace patrol::cli
