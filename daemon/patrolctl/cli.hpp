#pragma once

#include <boost/program_options.hpp>
#include <chrono>
#include <cstdint>
#include <cstdio>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "core/cloud/transform.hpp"

namespace patrol::cli {

/// Bad command-line arguments: main prints the message with the command's usage and
/// exits with code 2.
class UsageError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// Parses `args` against `options`, failing with UsageError on unknown options, missing
/// required ones or bad values. `--help` prints the options and returns false.
bool parse(const std::vector<std::string>& args,
           const boost::program_options::options_description& options,
           boost::program_options::variables_map& vm, std::string_view usage);

/// The string option `name`, or `fallback` when it was not given. (String options are
/// read this way, not through po::value(&s): GCC 12 warns inside Boost on the latter.)
std::string option(const boost::program_options::variables_map& vm, const char* name,
                   const std::string& fallback = {});

/// "a,b,c" as numbers; UsageError naming `option` unless there are exactly `n`.
std::vector<double> parse_numbers(const std::string& text, std::size_t n, std::string_view option);

/// A one-line progress display, drawn only when stdout is a terminal (so logs and pipes
/// stay clean).
class Progress {
 public:
  Progress(std::string label, int total);
  ~Progress();
  Progress(const Progress&) = delete;
  Progress& operator=(const Progress&) = delete;
  void update(int done, std::string_view detail = {});
  /// Ends the display line, so what is printed next starts on a line of its own.
  void finish();

 private:
  std::string label_;
  int total_;
  bool tty_;
  bool drawn_ = false;
  std::chrono::steady_clock::time_point start_;
};

/// Seconds of the steady clock since `t0`.
double seconds_since(std::chrono::steady_clock::time_point t0);

/// Prints one result line; on a terminal it first clears the progress line it replaces.
void print_line(const std::string& text);

/// printf into a string (up to 511 characters).
template <typename... Args>
std::string format(const char* fmt, Args... args) {
  char buf[512];
  std::snprintf(buf, sizeof buf, fmt, args...);
  return buf;
}

/// The bytes of the file `path`; UsageError naming `option` when it cannot be opened.
std::vector<std::uint8_t> read_file(const std::string& path, std::string_view option);

/// Writes `bytes` to `path` through a temporary file, so a crash never leaves half a file.
void write_file(const std::string& path, const std::vector<std::uint8_t>& bytes);

/// A rigid transform as {"translation_m": [x, y, z], "quaternion_wxyz": [w, x, y, z]}.
nlohmann::json pose_json(const Transform& T);

/// Subcommands: each takes the arguments after "<group> <command>" and returns the exit code.
int sim_record(const std::vector<std::string>& args);
int sim_render(const std::vector<std::string>& args);
int scan_colourise(const std::vector<std::string>& args);
int dataset_import_rgbd(const std::vector<std::string>& args);
int dataset_check(const std::vector<std::string>& args);
int db_info(const std::vector<std::string>& args);
int db_check(const std::vector<std::string>& args);
int db_backup(const std::vector<std::string>& args);
int db_prune(const std::vector<std::string>& args);
int cloud_render(const std::vector<std::string>& args);
int model_build(const std::vector<std::string>& args);
int register_scans(const std::vector<std::string>& args);
int detect_scans(const std::vector<std::string>& args);
int eval_scene(const std::vector<std::string>& args);
int emulate_lms200(const std::vector<std::string>& args);
int emulate_ptu(const std::vector<std::string>& args);
int emulate_powercube(const std::vector<std::string>& args);
int token_create(const std::vector<std::string>& args);
int token_list(const std::vector<std::string>& args);
int token_revoke(const std::vector<std::string>& args);

}  // namespace patrol::cli
