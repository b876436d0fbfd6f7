#pragma once

// The five real RGB-D frames of ../shared/testdata/real-rgbd/living-room as Scans (robot
// frame = camera frame), with their reference poses. Test-only: it reads files.

#include <Eigen/Geometry>
#include <fstream>
#include <opencv2/imgcodecs.hpp>
#include <stdexcept>
#include <string>
#include <vector>

#include "core/scan/scan.hpp"

namespace patrol::testdata {

inline const std::string kLivingRoom = PATROL_TESTDATA_DIR "/real-rgbd/living-room";

inline PinholeCamera living_room_camera() { return {518.0, 519.0, 325.5, 253.5, 640, 480}; }

/// Frame `n` (1..5): colour, depth in metres, and the depth unprojected every
/// `point_stride` pixels as the scan's points.
inline Scan living_room_frame(int n, int point_stride = 2) {
  const std::string id = std::to_string(n);
  Scan scan;
  scan.id = "living-room/" + id;
  ScanImage im;
  im.bgr = cv::imread(kLivingRoom + "/color/" + id + ".png", cv::IMREAD_COLOR);
  const cv::Mat raw = cv::imread(kLivingRoom + "/depth/" + id + ".pgm", cv::IMREAD_UNCHANGED);
  if (im.bgr.empty() || raw.empty() || raw.type() != CV_16U) {
    throw std::runtime_error("cannot read living-room frame " + id + " under " + kLivingRoom);
  }
  raw.convertTo(im.depth_m, CV_32F, 1.0 / 1000.0);
  im.camera = living_room_camera();
  for (int y = 0; y < im.depth_m.rows; y += point_stride) {
    for (int x = 0; x < im.depth_m.cols; x += point_stride) {
      const float z = im.depth_m.at<float>(y, x);
      if (z > 0.0F) scan.points.push_back(im.camera.unproject(x, y, z).cast<float>());
    }
  }
  scan.images.push_back(std::move(im));
  return scan;
}

/// The reference poses (camera to world), frames 1..5 at indices 0..4.
inline std::vector<Transform> living_room_poses() {
  std::ifstream in(kLivingRoom + "/pose.txt");
  std::vector<Transform> out;
  double tx, ty, tz, qx, qy, qz, qw;
  while (in >> tx >> ty >> tz >> qx >> qy >> qz >> qw) {
    Transform T = Transform::Identity();
    T.linear() = Eigen::Quaterniond(qw, qx, qy, qz).normalized().toRotationMatrix();
    T.translation() = Eigen::Vector3d(tx, ty, tz);
    out.push_back(T);
  }
  if (out.size() != 5) throw std::runtime_error("living-room pose.txt: expected 5 poses");
  return out;
}

}  // namespace patrol::testdata
