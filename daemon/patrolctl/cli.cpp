#include "daemon/patrolctl/cli.hpp"

#include <unistd.h>

#include <Eigen/Geometry>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <iterator>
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

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

void print_line(const std::string& text) {
  if (::isatty(STDOUT_FILENO) != 0) std::printf("\r\033[K");
  std::printf("%s\n", text.c_str());
  std::fflush(stdout);
}

std::vector<std::uint8_t> read_file(const std::string& path, std::string_view option) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw UsageError(std::string(option) + ": cannot open '" + path + "'");
  return {std::istreambuf_iterator<char>(in), std::istreambuf_iterator<char>()};
}

void write_file(const std::string& path, const std::vector<std::uint8_t>& bytes) {
  const std::string tmp = path + ".tmp";
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    out.write(reinterpret_cast<const char*>(bytes.data()),
              static_cast<std::streamsize>(bytes.size()));
    if (!out) throw std::runtime_error("cannot write '" + tmp + "'");
  }
  std::filesystem::rename(tmp, path);
}

nlohmann::json pose_json(const Transform& T) {
  const Eigen::Quaterniond q(T.linear());
  return {{"translation_m", {T.translation().x(), T.translation().y(), T.translation().z()}},
          {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}}};
}

}  // namespace patrol::cli
