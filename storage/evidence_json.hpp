#pragma once

// The JSON form of a registration's verdict and evidence (paper Sec. III-D), one for every
// writer: the daemon stores it with each patrol detection (detections.registration_json,
// GET /api/v1/detections/{id}) and patrolctl prints it. Here rather than in core, which
// has no JSON.

#include <nlohmann/json.hpp>
#include <optional>

#include "core/cloud/transform.hpp"
#include "core/registration/registration.hpp"

namespace patrol::storage {

/// A transform: "translation_m" [x, y, z], "quaternion_wxyz" [w, x, y, z] and
/// "matrix_row_major" (the 16 entries of the 4 x 4 matrix).
nlohmann::json pose_json(const Transform& T);

/// The inverse of pose_json, from its "matrix_row_major"; nullopt when that is absent or
/// not 16 numbers.
std::optional<Transform> pose_from_json(const nlohmann::json& j);

/// similarity, matches, correspondences, inliers, rmse_m, spread_m, translation_std_m,
/// rotation_std_deg, overlap, ransac_iterations, svd_iterations, svd_converged.
nlohmann::json to_json(const RegistrationEvidence& e);

/// reference_scan (id or null), trusted, reason, explanation, the evidence's fields (above)
/// at the same level, and T_ref_current.
nlohmann::json to_json(const RegistrationResult& r);

}  // namespace patrol::storage
