#pragma once

// Building the reference model from a guided tour (paper Sec. III-B end, Sec. IV, VI-C):
// each scan registered to the previous one starting from odometry, the poses chained, all
// clouds carried into the model frame, colour-normalised and built into the Colour 3D-NDT.

#include <cstddef>

#include "core/model/reference_model.hpp"

namespace patrol {

struct ModelBuildParams {
  /// SIFT and keypoint depth (PLIC by default); kept in the model for the patrol scans.
  FeatureParams features;
  /// The pairwise registration of each scan to the previous one. The odometry step is its
  /// prior; the default estimator (RANSAC, then the trimmed SVD) does not need it.
  RegistrationParams registration;
  /// Sec. IV-B: colours normalised before they enter the NDT.
  IlluminationParams illumination;
  NdtParams ndt;  ///< Sec. IV (the NDT's own defaults)
  /// Each reference scan keeps its cloud (robot frame) reduced to voxels of this edge, for
  /// the registration's overlap check and the visibility reasoning. The NDT is built from
  /// the full clouds. Metres.
  double scan_cloud_voxel_m = 0.02;
  /// A trusted registration whose step differs from the odometry step by more than this
  /// is not believed and odometry is chained instead: between neighbouring stops of a
  /// tour, odometry drifts by centimetres and a degree or two, never by this much. Metres.
  double max_odometry_disagreement_m = 0.5;
  double max_odometry_disagreement_deg = 10.0;  ///< as above, degrees
  SimilarityIndexParams similarity;             ///< kept in the model for patrol registration
};

/// How one tour scan was placed.
struct TourStep {
  std::size_t index = 0;  ///< position in the tour
  ModelScanInfo info;     ///< as it is kept in the model
  /// The registration to the previous scan (first scan: none); its verdict and evidence.
  RegistrationResult registration;
  std::size_t keypoints = 0;                ///< SIFT keypoints of the scan
  std::size_t keypoints_with_position = 0;  ///< of them with a 3D position (Sec. III-C)
};

/// Places the scans of a tour one after another, then builds the model.
class ReferenceModelBuilder {
 public:
  explicit ReferenceModelBuilder(ModelBuildParams params = {});

  /// Sec. III-B end: places `scan` after the previous one. `features` must be
  /// extract_features(scan, params.features) (the caller may have computed it, e.g. to
  /// time it). The first scan's odometry pose defines the model frame; every later scan
  /// is registered to its predecessor, and when that is not trusted (or disagrees with
  /// odometry beyond the limits) the odometry step is chained instead, as the result says.
  /// Throws InvalidScanError for a malformed scan.
  TourStep add(const Scan& scan, ScanFeatures features);
  /// add() with the features extracted here.
  TourStep add(const Scan& scan);

  std::size_t size() const { return info_.size(); }

  /// Builds the Colour 3D-NDT of all scans (model frame, normalised colours) and the
  /// model. The builder is left empty. `stats`, if given, receives the NDT's build counts.
  ReferenceModel finish(NdtBuildStats* stats = nullptr);

 private:
  ModelBuildParams params_;
  std::vector<ModelScanInfo> info_;
  std::vector<ReferenceScan> scans_;
  PointCloud model_cloud_;  // every point of every scan, model frame, normalised colour
};

}  // namespace patrol
