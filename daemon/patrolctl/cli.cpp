#include "daemon/patrolctl/cli.hpp"

#include <unistd.h>

#include <cstdio>
#include <iostream>
#include <sstream>

namespace patrol::cli {
namespace po = boost::program_options;

bool parse(const std::vector<std::string>& args, const po::options_description& options,
           po::variables_map& vm, std::string_view usage) {
  for (const auto& a : args) {
    if (a == "--help" || a == "-h") {
      std::cout << "usage: " << usage << "\n" << options;
      return false;
    }
  }
  try {
    po::store(po::command_line_parser(args).options(options).run(), vm);
    po::notify(vm);
  } catch (const po::error& e) {
    throw UsageError(std::string(e.what()) + "\nusage: " + std::string(usage));
  }
  return true;
}

std::string option(const po::variables_map& vm, const char* name, const std::string& fallback) {
  return vm.count(name) ? vm[name].as<std::string>() : fallback;
}

std::vector<double> parse_numbers(const std::string& text, std::size_t n, std::string_view option) {
  std::vector<double> out;
  std::stringstream s(text);
  std::string item;
  while (std::getline(s, item, ',')) {
    try {
      std::size_t used = 0;
      out.push_back(std::stod(item, &used));
      if (used != item.size()) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      throw UsageError("--" + std::string(option) + ": '" + item + "' is not a number");
    }
  }
  if (out.size() != n) {
    throw UsageError("--" + std::string(option) + ": expected " + std::to_string(n) +
                     " comma-separated numbers, got '" + text + "'");
  }
  return out;
}

Progress::Progress(std::string label, int total)
    : label_(std::move(label)),
      total_(total),
      tty_(::isatty(STDOUT_FILENO) != 0),
      start_(std::chrono::steady_clock::now()) {}

Progress::~Progress() { finish(); }

void Progress::finish() {
  if (drawn_) std::printf("\n");
  drawn_ = false;
}

void Progress::update(int done, std::string_view detail) {
  if (!tty_) return;
  drawn_ = true;
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
  const int width = 30;
  const int filled = total_ > 0 ? width * done / total_ : 0;
  std::printf("\r%s [%-*s] %d/%d %.0fs %.*s\033[K", label_.c_str(), width,
              std::string(static_cast<std::size_t>(filled), '#').c_str(), done, total_, elapsed,
              static_cast<int>(detail.size()), detail.data());
  std::fflush(stdout);
}

}  // namespace patrol::cli
