#include "storage/evidence_json.hpp"

#include <Eigen/Geometry>

namespace patrol::storage {

nlohmann::json pose_json(const Transform& T) {
  const Eigen::Quaterniond q(T.linear());
  nlohmann::json m = nlohmann::json::array();
  for (int r = 0; r < 4; ++r) {
    for (int c = 0; c < 4; ++c) m.push_back(T.matrix()(r, c));
  }
  return {{"translation_m", {T.translation().x(), T.translation().y(), T.translation().z()}},
          {"quaternion_wxyz", {q.w(), q.x(), q.y(), q.z()}},
          {"matrix_row_major", m}};
}

std::optional<Transform> pose_from_json(const nlohmann::json& j) {
  if (!j.is_object() || !j.contains("matrix_row_major")) return std::nullopt;
  const auto& m = j["matrix_row_major"];
  if (!m.is_array() || m.size() != 16) return std::nullopt;
  Transform T = Transform::Identity();
  for (std::size_t r = 0; r < 3; ++r) {
    for (std::size_t c = 0; c < 4; ++c) {
      if (!m[r * 4 + c].is_number()) return std::nullopt;
      T.matrix()(static_cast<int>(r), static_cast<int>(c)) = m[r * 4 + c].get<double>();
    }
  }
  return T;
}

nlohmann::json to_json(const RegistrationEvidence& e) {
  return {{"similarity", e.similarity},
          {"matches", e.matches},
          {"correspondences", e.correspondences},
          {"inliers", e.inliers},
          {"rmse_m", e.inlier_rmse_m},
          {"spread_m", e.inlier_spread_m},
          {"translation_std_m", e.translation_std_m},
          {"rotation_std_deg", e.rotation_std_deg},
          {"overlap", e.overlap},
          {"ransac_iterations", e.ransac_iterations},
          {"svd_iterations", e.svd_iterations},
          {"svd_converged", e.svd_converged}};
}

nlohmann::json to_json(const RegistrationResult& r) {
  nlohmann::json j = {
      {"reference_scan", r.reference ? nlohmann::json(r.reference_id) : nlohmann::json(nullptr)},
      {"trusted", r.trusted},
      {"reason", to_string(r.reason)},
      {"explanation", r.explanation}};
  j.update(to_json(r.evidence));
  j["T_ref_current"] = pose_json(r.T_ref_current);
  return j;
}

}  // namespace patrol::storage
