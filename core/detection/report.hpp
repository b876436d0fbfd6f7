#pragma once

// What detection hands to an operator: the difference cloud (written by write_ply), the
// regions as JSON, and a top-down map of the patrol with the regions drawn on the
// reference model (a cv::Mat; the caller encodes it, e.g. cv::imencode(".png")).
// docs/detection.md describes every field.

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <opencv2/core/mat.hpp>
#include <span>
#include <string>

#include "core/cloud/point_cloud.hpp"
#include "core/detection/change_detector.hpp"
#include "core/detection/fusion.hpp"
#include "core/ndt/colour_ndt.hpp"

namespace patrol {

/// The difference cloud of one scan for write_ply: the scan's points in the model frame
/// with their colours and the per-point fields scalar_spatial, scalar_colour and
/// scalar_label (PointLabel), then (when `with_disappeared`) the points where rays
/// crossed vanished reference surfaces, magenta, scalar_label 3. Every other field of
/// the scan is kept with a "scalar_" prefix (CloudCompare loads such vertex properties
/// as scalar fields); NaN where a value does not exist.
PointCloud difference_cloud(const ScanDetection& detection, bool with_disappeared = true);

/// One region as JSON: kind, centroid, box (to_json(OrientedBox)), point_count,
/// mean/max score, seen_by, contradicted_by, transient, and the crops' provenance
/// (scan, image, rectangle; the pixels are the caller's to write).
nlohmann::json to_json(const ChangeRegion& region);
/// A scan's detection as JSON: id, pose, label counts and statistics, regions.
nlohmann::json to_json(const ScanDetection& detection);
/// A fused patrol as JSON: statistics and regions.
nlohmann::json to_json(const FusionResult& fusion);

/// How the top-down map is drawn.
struct MapParams {
  double pixels_per_m = 60.0;  ///< scale
  double margin_m = 0.5;       ///< around the model's extent
  int max_side_px = 4000;      ///< the scale shrinks to keep the image within this
  /// Model Gaussians whose mean lies above this height are not drawn (a ceiling would
  /// hide the floor plan), metres in the model frame.
  double max_height_m = 2.0;
};

/// A top-down (x right, y up) BGR picture of the reference model (its Gaussians as
/// ellipses in their mean colour, lower ones first) with the patrol poses (numbered
/// dots) and the regions' box footprints, numbered in order: appeared red, disappeared
/// blue, colour orange, transient ones grey.
cv::Mat top_down_map(const ColourNdt& model, std::span<const ChangeRegion> regions,
                     std::span<const Eigen::Vector3f> poses, const MapParams& params = {});

}  // namespace patrol
