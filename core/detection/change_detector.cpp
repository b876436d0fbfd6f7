#include "core/detection/change_detector.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <stdexcept>
#include <string>
#include <utility>

#include "core/cloud/transform.hpp"
#include "core/detection/cell_clusters.hpp"

namespace patrol {
namespace {

using ndt_detail::FlatCellMap;
using ndt_detail::pack;

// Fusion's ray ends: one per cell of this edge and label.
constexpr double kRayCellM = 0.05;

bool spatially_flagged(const NdtScores& s, std::size_t i, float threshold) {
  if (s.spatial_status[i] == ScoreStatus::kNoModel) return true;
  return s.spatial_status[i] == ScoreStatus::kScored && s.spatial[i] >= threshold;
}

// Every `step`-th of `points` so that at most `cap` remain.
std::vector<Eigen::Vector3f> capped(const std::vector<Eigen::Vector3f>& points, std::size_t cap) {
  if (points.size() <= cap || cap == 0) return points;
  std::vector<Eigen::Vector3f> out;
  out.reserve(cap);
  for (std::size_t k = 0; k < cap; ++k) out.push_back(points[k * points.size() / cap]);
  return out;
}

}  // namespace

void validate(const DetectionParams& p) {
  const auto fail = [](const std::string& what) {
    throw std::invalid_argument("detection parameters: " + what);
  };
  if (!(p.spatial_threshold > 0.0F && p.spatial_threshold < 1.0F)) {
    fail("spatial_threshold outside (0, 1)");
  }
  if (!(p.colour_threshold > 0.0F && p.colour_threshold < 1.0F)) {
    fail("colour_threshold outside (0, 1)");
  }
  if (!(p.registration_tolerance_m >= 0.0 && p.registration_tolerance_m <= 1.0)) {
    fail("registration_tolerance_m outside 0..1 m");
  }
  if (!(p.planar_ratio > 0.0 && p.planar_ratio <= 1.0)) fail("planar_ratio outside (0, 1]");
  if (!(p.pass_max_mahalanobis > 0.0)) fail("pass_max_mahalanobis must be positive");
  if (!(p.pass_min_penetration_sigma >= 0.0)) fail("pass_min_penetration_sigma negative");
  if (!(p.behind_surface_m >= 0.0)) fail("behind_surface_m negative");
  if (!(p.disappeared_min_fraction >= 0.0 && p.disappeared_min_fraction <= 1.0)) {
    fail("disappeared_min_fraction outside 0..1");
  }
  if (!(p.cluster_cell_m >= 0.01 && p.cluster_cell_m <= 2.0)) {
    fail("cluster_cell_m outside 0.01..2 m");
  }
  if (!(p.crop_margin >= 0.0) || p.min_crop_px < 1) fail("crop_margin or min_crop_px");
  if (!(p.pass_interior_margin_m <= 1.0)) fail("pass_interior_margin_m above 1 m");
  if (!(p.vanished_max_share >= 0.0 && p.vanished_max_share < 1.0)) {
    fail("vanished_max_share outside [0, 1)");
  }
  if (!(p.white_balance_max_factor >= 1.0)) fail("white_balance_max_factor below 1");
  if (!(p.free_space_sigma_m > 0.0)) fail("free_space_sigma_m must be positive");
  if (!(p.white_balance_min_channel >= 0.0 && p.white_balance_min_channel < 255.0)) {
    fail("white_balance_min_channel outside 0..255");
  }
}

ChangeDetector::ChangeDetector(const ColourNdt& model, const VisibilityMap* visibility,
                               std::vector<ReferenceView> views, const DetectionParams& params,
                               const SurfaceSamples* surfaces, const FreeSpace* free_space)
    : model_(model),
      visibility_(visibility),
      surfaces_(surfaces),
      free_space_(free_space),
      views_(std::move(views)),
      params_(params),
      query_(params.query.value_or(model.params().query)) {
  validate(params_);
  const double floor = model.params().spatial_noise_sigma * model.params().spatial_noise_sigma;
  const double margin = spatial_support_margin(model.params(), query_);
  frames_.reserve(model.gaussians().size());
  for (const NdtGaussian& g : model.gaussians()) {
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> es(g.covariance.cast<double>());
    const Eigen::Vector3d lambda = es.eigenvalues().cwiseMax(1e-12);
    Frame f;
    f.mean = g.mean;
    f.axes = es.eigenvectors().transpose().cast<float>();
    f.sigma = lambda.cwiseSqrt().cast<float>();
    f.inv_sigma = f.sigma.cwiseInverse();
    // The support of ColourNdt's ScoreDistance::kOutsideSupport (docs/ndt.md): the
    // half-width of a uniform patch with the variance beyond the noise floor, widened
    // so any in-plane orientation of the patch is covered.
    f.half_width = (6.0 * (lambda.array() - floor).max(0.0)).sqrt().matrix().cast<float>();
    if (g.has_colour()) {
      const Eigen::Array3d extent = 2.0 * (f.half_width.cast<double>().array() + margin);
      f.log_density = static_cast<float>(std::log(static_cast<double>(g.colour_point_count)) -
                                         std::log(extent.prod()));
      const Eigen::Matrix3d c = g.colour_covariance.cast<double>();
      f.colour_inv = c.inverse().cast<float>();
      f.colour_log_norm = static_cast<float>(-0.5 * std::log(std::max(c.determinant(), 1e-12)));
    }
    frames_.push_back(f);
  }
}

bool ChangeDetector::within_tolerance(const Eigen::Vector3f& p) const {
  if (params_.registration_tolerance_m <= 0.0) return false;
  // On top of the query's own allowance for sensor noise beyond the support.
  const double tol =
      params_.registration_tolerance_m + spatial_support_margin(model_.params(), query_);
  const std::optional<CellIndex> c = model_.cell_of(p);
  if (!c) return false;
  const auto tol2 = static_cast<float>(tol * tol);
  const NdtGaussian* first = model_.gaussians().data();
  // The support reaches at most ~1.4 cells from a Gaussian's own cell (a sqrt(6) sigma
  // half-width of a cell-sized patch), so the 26 neighbours hold every candidate within
  // a tolerance below half a cell.
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dz = -1; dz <= 1; ++dz) {
        for (const NdtGaussian& g : model_.gaussians_in({c->x + dx, c->y + dy, c->z + dz})) {
          const Frame& f = frames_[static_cast<std::size_t>(&g - first)];
          const Eigen::Vector3f y = f.axes * (p - f.mean);
          const Eigen::Vector3f u = (y.cwiseAbs() - f.half_width).cwiseMax(0.0F);
          if (u.squaredNorm() <= tol2) return true;
        }
      }
    }
  }
  return false;
}

bool ChangeDetector::behind_reference_surface(const Eigen::Vector3f& p,
                                              const Eigen::Vector3f& seen_along) const {
  // Hits from many sides (their mean direction is short): every side was seen.
  if (seen_along.norm() < 0.3F) return false;
  const Eigen::Vector3f along = seen_along.normalized();
  const std::optional<CellIndex> c = model_.cell_of(p);
  if (!c) return false;
  const NdtGaussian* first = model_.gaussians().data();
  const auto planar = static_cast<float>(params_.planar_ratio);
  // The nearest planar Gaussian (by distance to its support).
  float best = std::numeric_limits<float>::infinity();
  float offset = 0.0F;  // p along the normal
  float facing = 0.0F;  // the normal's component along the reference rays
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dz = -1; dz <= 1; ++dz) {
        for (const NdtGaussian& g : model_.gaussians_in({c->x + dx, c->y + dy, c->z + dz})) {
          const Frame& f = frames_[static_cast<std::size_t>(&g - first)];
          if (f.sigma[0] > planar * f.sigma[1]) continue;
          const Eigen::Vector3f y = f.axes * (p - f.mean);
          const float d = (y.cwiseAbs() - f.half_width).cwiseMax(0.0F).squaredNorm();
          if (d < best) {
            best = d;
            offset = y[0];
            facing = f.axes.row(0).dot(along);
          }
        }
      }
    }
  }
  // The reference rays travel along `along` towards the surface, so their sensors lie on
  // the side where the normal coordinate has the sign opposite to `facing`; p is behind
  // when its offset has the same sign. Rays grazing the plane (|facing| small) do not
  // tell the sides apart.
  return std::abs(facing) > 0.2F && offset * facing > 0.0F &&
         static_cast<double>(std::abs(offset)) > params_.behind_surface_m;
}

bool ChangeDetector::sampled_around(const Eigen::Vector3f& x, const Eigen::Vector3f& a,
                                    const Eigen::Vector3f& b, const Eigen::Vector3f& n) const {
  const auto m = static_cast<float>(params_.pass_interior_margin_m);
  const auto c = static_cast<float>(surfaces_->cell_m());
  const std::array<Eigen::Vector3f, 5> probes = {x, x + m * a, x - m * a, x + m * b, x - m * b};
  for (const Eigen::Vector3f& q : probes) {
    // The reference's returns scatter about the surface by the range noise: one sample
    // cell either side of it.
    if (!surfaces_->occupied(q) && !surfaces_->occupied(q + c * n) &&
        !surfaces_->occupied(q - c * n)) {
      return false;
    }
  }
  return true;
}

bool ChangeDetector::confirm_pass(const RayPass& pass, Eigen::Vector3f& crossing,
                                  bool& by_samples) const {
  by_samples = false;
  const Eigen::Vector3f centre = visibility_->centre_of(pass.voxel);
  const std::optional<CellIndex> cell = model_.cell_of(centre);
  if (!cell) return false;
  const Eigen::Vector3f ray = pass.end - pass.origin;
  const float length = ray.norm();
  if (!(length > 0.0F)) return false;
  const auto slack =
      static_cast<float>(0.5 * visibility_->params().voxel_size / static_cast<double>(length));
  const auto tol = static_cast<float>(params_.registration_tolerance_m);
  const auto planar = static_cast<float>(params_.planar_ratio);
  const auto edge = static_cast<float>(params_.pass_edge_margin_m);
  const auto max_d2 =
      static_cast<float>(params_.pass_max_mahalanobis * params_.pass_max_mahalanobis);
  const auto beyond = static_cast<float>(params_.pass_min_penetration_sigma);
  const float sqrt3 = std::sqrt(3.0F);
  const NdtGaussian* first = model_.gaussians().data();
  for (const NdtGaussian& g : model_.gaussians_in(*cell)) {
    if (g.point_count < params_.pass_min_gaussian_points) continue;
    const Frame& f = frames_[static_cast<std::size_t>(&g - first)];
    // The ray in the Gaussian's principal frame, y(t) = y0 + t w (t = 0 at the origin,
    // 1 at the return); axis 0 has the smallest deviation.
    const Eigen::Vector3f y0 = f.axes * (pass.origin - f.mean);
    const Eigen::Vector3f w = f.axes * ray;
    const Eigen::Vector3f& sigma = f.sigma;
    float t = 0.0F;
    if (sigma[0] <= planar * sigma[1]) {
      // A surface patch: the ray crosses its plane (the normal coordinate changes sign)
      // inside the patch, and the return lies well behind it.
      const float s0 = y0[0];
      const float s1 = y0[0] + w[0];
      if (!(s0 * s1 < 0.0F) || std::abs(s1) < beyond * sigma[0] + tol) continue;
      t = s0 / (s0 - s1);
      const Eigen::Vector3f y = y0 + t * w;
      if (std::abs(y[1]) > sqrt3 * sigma[1] - edge || std::abs(y[2]) > sqrt3 * sigma[2] - edge) {
        continue;
      }
    } else {
      // A corner or clutter: the ray goes through the Gaussian's core (closest approach
      // in the whitened frame) and ends well beyond it.
      const Eigen::Vector3f u0 = y0.cwiseProduct(f.inv_sigma);
      const Eigen::Vector3f u = w.cwiseProduct(f.inv_sigma);
      const float uu = u.squaredNorm();
      if (!(uu > 0.0F)) continue;
      t = -u0.dot(u) / uu;
      if ((u0 + t * u).squaredNorm() > max_d2 || (1.0F - t) * std::sqrt(uu) < beyond) continue;
    }
    if (t < pass.t_enter - slack || t > pass.t_exit + slack) continue;  // not in this voxel
    const Eigen::Vector3f x = pass.origin + t * ray;
    if (surfaces_ != nullptr && params_.pass_interior_margin_m >= 0.0) {
      // The Gaussian's extent is not the surface's: the reference must have returned
      // points all around the crossing (DetectionParams::pass_interior_margin_m).
      Eigen::Vector3f a, b, n;
      if (sigma[0] <= planar * sigma[1]) {
        n = f.axes.row(0).transpose();
        a = f.axes.row(1).transpose();
        b = f.axes.row(2).transpose();
      } else {
        n = ray / length;
        a = n.unitOrthogonal();
        b = n.cross(a);
      }
      if (!sampled_around(x, a, b, n)) {
        by_samples = true;
        continue;
      }
    }
    crossing = x;
    return true;
  }
  return false;
}

Eigen::Vector3f ChangeDetector::estimate_white_balance(const PointCloud& cloud,
                                                       std::size_t& used) const {
  used = 0;
  const std::size_t n = cloud.size();
  const std::size_t want = std::max<std::size_t>(1, params_.white_balance_samples);
  const std::size_t step = std::max<std::size_t>(1, n / want);
  // The spatially explaining candidates of each sample: the own cell's Gaussians with
  // colour whose support (widened by the query's noise allowance) holds the point.
  const auto margin = static_cast<float>(spatial_support_margin(model_.params(), query_));
  const NdtGaussian* first = model_.gaussians().data();
  struct Sample {
    Eigen::Vector3f colour;
    std::vector<const NdtGaussian*> candidates;
  };
  std::vector<Sample> samples;
  for (std::size_t i = 0; i < n; i += step) {
    if (!cloud.is_coloured(i)) continue;
    const Eigen::Vector3f& p = cloud.positions[i];
    const std::optional<CellIndex> c = model_.cell_of(p);
    if (!c) continue;
    Sample s{Eigen::Vector3f(cloud.colours[i].r, cloud.colours[i].g, cloud.colours[i].b), {}};
    for (const NdtGaussian& g : model_.gaussians_in(*c)) {
      if (!g.has_colour()) continue;
      const Frame& f = frames_[static_cast<std::size_t>(&g - first)];
      const Eigen::Vector3f y = f.axes * (p - f.mean);
      const Eigen::Vector3f out =
          (y.cwiseAbs() - f.half_width - Eigen::Vector3f::Constant(margin)).cwiseMax(0.0F);
      if (out.cwiseProduct(f.inv_sigma).squaredNorm() <= 1.0F) {
        s.candidates.push_back(&g);
      }
    }
    if (!s.candidates.empty()) samples.push_back(std::move(s));
  }
  if (samples.size() < params_.white_balance_min_samples) return Eigen::Vector3f::Ones();
  used = samples.size();
  const auto lo = static_cast<float>(params_.white_balance_min_channel);
  const auto max_factor = static_cast<float>(params_.white_balance_max_factor);
  Eigen::Vector3f factor = Eigen::Vector3f::Ones();
  // Twice: the first pass pairs each sample with its candidate nearest in colour as it
  // was measured, the second with the one nearest after the first correction (a colour
  // split leaves sub-cells that overlap in space, e.g. a striped floor).
  for (int pass = 0; pass < 2; ++pass) {
    std::array<std::vector<float>, 3> ratios;
    const Eigen::Vector3f inv = factor.cwiseInverse();
    for (const Sample& s : samples) {
      const Eigen::Vector3f corrected = s.colour.cwiseProduct(inv);
      const NdtGaussian* best = nullptr;
      float best_d = std::numeric_limits<float>::infinity();
      for (const NdtGaussian* g : s.candidates) {
        const float dist = (g->colour_mean - corrected).squaredNorm();
        if (dist < best_d) {
          best_d = dist;
          best = g;
        }
      }
      for (int k = 0; k < 3; ++k) {
        if (s.colour[k] >= lo && best->colour_mean[k] >= lo) {
          ratios[static_cast<std::size_t>(k)].push_back(s.colour[k] / best->colour_mean[k]);
        }
      }
    }
    for (int k = 0; k < 3; ++k) {
      std::vector<float>& r = ratios[static_cast<std::size_t>(k)];
      if (r.size() < params_.white_balance_min_samples) {
        factor[k] = 1.0F;
        continue;
      }
      const auto mid = r.begin() + static_cast<std::ptrdiff_t>(r.size() / 2);
      std::nth_element(r.begin(), mid, r.end());
      factor[k] = std::clamp(*mid, 1.0F / max_factor, max_factor);
    }
  }
  return factor;
}

void ChangeDetector::score_free_space(ScanDetection& d) const {
  d.free_space.assign(d.cloud.size(), 0.0F);
  if (free_space_ == nullptr) return;
  const auto inv_sigma = static_cast<float>(1.0 / params_.free_space_sigma_m);
  const std::vector<std::size_t> scans =
      params_.free_space_scans == 0
          ? std::vector<std::size_t>{}
          : free_space_->nearest_scans(d.origin, params_.free_space_scans);
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    // A point with no Gaussian near already scores 1.
    if (d.scores.spatial_status[i] != ScoreStatus::kScored) continue;
    ++d.stats.free_space_queries;
    const float e = free_space_->excess(d.cloud.positions[i], scans);
    if (!(e > 0.0F)) continue;
    const float u = e * inv_sigma;
    const float s = 1.0F - std::exp(-u * u);
    d.free_space[i] = s;
    d.scores.spatial[i] = std::max(d.scores.spatial[i], s);
    if (s >= params_.spatial_threshold) ++d.stats.free_space_points;
  }
}

void ChangeDetector::label_points(ScanDetection& d) const {
  const std::size_t n = d.cloud.size();
  d.labels.assign(n, PointLabel::kUnchanged);
  const bool vis = visibility_ != nullptr && params_.use_visibility;
  for (std::size_t i = 0; i < n; ++i) {
    const Eigen::Vector3f& p = d.cloud.positions[i];
    PointLabel& label = d.labels[i];
    if (d.scores.spatial_status[i] == ScoreStatus::kInvalidPoint) {
      label = PointLabel::kInvalid;
      continue;
    }
    if (params_.free_space_appears && d.free_space[i] >= params_.spatial_threshold) {
      label = PointLabel::kAppeared;
      continue;
    }
    if (d.scores.spatial_status[i] == ScoreStatus::kNoModel) ++d.stats.no_model;
    if (spatially_flagged(d.scores, i, params_.spatial_threshold)) {
      if (within_tolerance(p)) {
        ++d.stats.within_tolerance;
      } else {
        // A point unexplained by the model: new where the reference saw the space, no
        // evidence where it never looked.
        bool unseen = false;
        if (vis) {
          const std::optional<CellIndex> v = visibility_->voxel_of(p);
          const VoxelCounts counts = v ? visibility_->counts(*v) : VoxelCounts{};
          const SpaceState state = v ? visibility_->state(*v) : SpaceState::kUnseen;
          unseen = state == SpaceState::kUnseen ||
                   (state == SpaceState::kOccupied &&
                    behind_reference_surface(p, direction_bins_mean(counts.hit_directions)));
          for (int k = 0; k < 6 && !unseen && params_.unseen_neighbour_is_unknown; ++k) {
            CellIndex face = *v;
            (k / 2 == 0 ? face.x : k / 2 == 1 ? face.y : face.z) += (k % 2 == 0) ? 1 : -1;
            unseen = visibility_->state(face) == SpaceState::kUnseen;
          }
        }
        label = unseen ? PointLabel::kUnknown : PointLabel::kAppeared;
        continue;
      }
    }
    // Sec. V-B: the colour of a spatially explained point.
    if (d.scores.colour_status[i] == ScoreStatus::kScored &&
        d.scores.colour[i] >= params_.colour_threshold) {
      label = PointLabel::kColour;
    }
  }
}

void ChangeDetector::find_disappeared(ScanDetection& d) const {
  if (visibility_ == nullptr || !params_.use_visibility) return;
  struct Crossing {
    std::uint64_t voxel;
    Eigen::Vector3f point;
    Eigen::Vector3f ray_end;
  };
  std::vector<Crossing> crossings;
  const VisibilityMap::PassFilter filter = [&](const RayPass& pass) {
    Eigen::Vector3f x;
    bool by_samples = false;
    if (!confirm_pass(pass, x, by_samples)) {
      if (by_samples) ++d.stats.rejected_by_samples;
      return false;
    }
    crossings.push_back({pack(pass.voxel), x, pass.end});
    return true;
  };
  const DisappearedResult r =
      visibility_->disappeared(d.origin, d.cloud.positions, params_.disappeared, filter);
  d.stats.candidate_passes = r.candidate_passes;
  d.stats.rejected_direction = r.rejected_direction;
  d.stats.rejected_by_ndt = r.rejected_by_caller;
  d.stats.passed_voxels = r.voxels.size();

  // A voxel is disappeared when the confirmed passes dominate what the current scan saw
  // of it: current returns inside it mean the surface is (partly) still there.
  FlatCellMap<float> accepted;
  bool inserted = false;
  for (const PassedVoxel& v : r.voxels) {
    const double share = static_cast<double>(v.passes) / (v.passes + v.current_hits);
    if (v.passes >= params_.disappeared_min_passes && share >= params_.disappeared_min_fraction) {
      accepted.find_or_insert(pack(v.voxel), static_cast<float>(share), inserted);
      d.disappeared_voxels.push_back(v.voxel);
    }
  }
  d.stats.disappeared_voxels = d.disappeared_voxels.size();

  // The crossing points of accepted voxels, and the ray ends seen through them.
  PointCloud& out = d.disappeared_points;
  std::vector<float> score;
  FlatCellMap<std::uint8_t> seen_through;
  const auto inv_ray_cell = static_cast<float>(1.0 / visibility_->params().ray_dedupe_m);
  const bool deduped = visibility_->params().ray_dedupe_m > 0.0;
  for (const Crossing& c : crossings) {
    const float* s = accepted.find(c.voxel);
    if (s == nullptr) continue;
    out.push_back(c.point);
    score.push_back(*s);
    if (deduped) {
      const std::optional<CellIndex> e = ndt_detail::cell_of(c.ray_end, inv_ray_cell);
      if (e) seen_through.find_or_insert(pack(*e), 1, inserted);
    }
  }
  out.add_field(kSpatialScoreField).values = std::move(score);
  out.add_field(kLabelField, static_cast<float>(PointLabel::kDisappeared));
  if (!deduped) return;
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    if (d.labels[i] != PointLabel::kUnchanged) continue;
    const std::optional<CellIndex> e = ndt_detail::cell_of(d.cloud.positions[i], inv_ray_cell);
    if (e && seen_through.find(pack(*e)) != nullptr) d.labels[i] = PointLabel::kDisappeared;
  }
}

template <typename F>
void ChangeDetector::for_colour_candidates(const Eigen::Vector3f& p, F&& f) const {
  const std::optional<CellIndex> c = model_.cell_of(p);
  if (!c) return;
  const auto margin = static_cast<float>(spatial_support_margin(model_.params(), query_));
  const NdtGaussian* first = model_.gaussians().data();
  for (int dx = -1; dx <= 1; ++dx) {
    for (int dy = -1; dy <= 1; ++dy) {
      for (int dz = -1; dz <= 1; ++dz) {
        for (const NdtGaussian& g : model_.gaussians_in({c->x + dx, c->y + dy, c->z + dz})) {
          if (!g.has_colour()) continue;
          const auto k = static_cast<std::uint32_t>(&g - first);
          const Frame& fr = frames_[k];
          const Eigen::Vector3f y = fr.axes * (p - fr.mean);
          if (((y.cwiseAbs() - fr.half_width).array() > margin).any()) continue;
          f(k, g, fr);
        }
      }
    }
  }
}

void ChangeDetector::label_vanished_colours(ScanDetection& d, const PointCloud& normalised) const {
  if (!params_.vanished_colours || !model_.has_colour() || !normalised.has_colour()) return;
  const std::size_t n = d.cloud.size();
  const std::size_t m = model_.gaussians().size();
  // Per reference Gaussian: the points it is expected to explain (its share of the
  // density where each point lies) and those it explains (its share once the point's
  // colour is weighed in).
  std::vector<float> expected(m, 0.0F);
  std::vector<float> explained(m, 0.0F);
  std::vector<std::uint32_t> winner(n, UINT32_MAX);
  std::vector<std::uint32_t> cand;
  std::vector<float> log_w;
  std::vector<float> log_post;
  const auto colour_of = [&](std::size_t i) {
    return Eigen::Vector3f(normalised.colours[i].r, normalised.colours[i].g,
                           normalised.colours[i].b);
  };
  const auto candidates = [&](std::size_t i) {
    cand.clear();
    log_w.clear();
    log_post.clear();
    const Eigen::Vector3f colour = colour_of(i);
    for_colour_candidates(
        d.cloud.positions[i], [&](std::uint32_t k, const NdtGaussian& g, const Frame& f) {
          const Eigen::Vector3f e = colour - g.colour_mean;
          cand.push_back(k);
          log_w.push_back(f.log_density);
          log_post.push_back(f.log_density + f.colour_log_norm - 0.5F * e.dot(f.colour_inv * e));
        });
  };
  const auto eligible = [&](std::size_t i) {
    return d.labels[i] == PointLabel::kUnchanged && normalised.is_coloured(i) &&
           d.scores.colour_status[i] == ScoreStatus::kScored;
  };
  for (std::size_t i = 0; i < n; ++i) {
    if (!eligible(i)) continue;
    candidates(i);
    if (cand.empty()) continue;
    const float max_w = *std::max_element(log_w.begin(), log_w.end());
    const auto best = std::max_element(log_post.begin(), log_post.end());
    const float max_p = *best;
    winner[i] = cand[static_cast<std::size_t>(best - log_post.begin())];
    float sum_w = 0.0F;
    float sum_p = 0.0F;
    for (std::size_t k = 0; k < cand.size(); ++k) {
      log_w[k] = std::exp(log_w[k] - max_w);
      log_post[k] = std::exp(log_post[k] - max_p);
      sum_w += log_w[k];
      sum_p += log_post[k];
    }
    for (std::size_t k = 0; k < cand.size(); ++k) {
      expected[cand[k]] += log_w[k] / sum_w;
      explained[cand[k]] += log_post[k] / sum_p;
    }
  }
  // A colour gone from where its Gaussian should explain many points.
  std::vector<std::uint8_t> vanished(m, 0);
  bool any = false;
  for (std::size_t g = 0; g < m; ++g) {
    if (static_cast<double>(expected[g]) < static_cast<double>(params_.vanished_min_expected)) {
      continue;
    }
    ++d.stats.colours_tested;
    if (static_cast<double>(explained[g]) <=
        params_.vanished_max_share * static_cast<double>(expected[g])) {
      vanished[g] = 1;
      any = true;
      ++d.stats.colours_vanished;
    }
  }
  if (!any) return;
  // The points where a vanished colour should be, now of another colour.
  for (std::size_t i = 0; i < n; ++i) {
    if (winner[i] == UINT32_MAX || vanished[winner[i]] != 0) continue;
    bool in_vanished = false;
    for_colour_candidates(d.cloud.positions[i],
                          [&](std::uint32_t k, const NdtGaussian&, const Frame&) {
                            in_vanished = in_vanished || vanished[k] != 0;
                          });
    if (in_vanished) {
      d.labels[i] = PointLabel::kColour;
      ++d.stats.vanished_colour_points;
    }
  }
}

void ChangeDetector::build_regions(ScanDetection& d, const Scan& scan) const {
  struct Member {
    Eigen::Vector3f p;
    float score;  // of the member's own kind
    RegionKind kind;
  };
  // Connected cells of the members; a region takes the kind most of its members have.
  const auto make_regions = [&](const std::vector<Member>& members, double cell_m) {
    const auto inv = static_cast<float>(1.0 / cell_m);
    std::vector<CellIndex> cells;
    std::vector<std::uint32_t> cell_of_member(members.size());
    FlatCellMap<std::uint32_t> index(members.size() / 4 + 16);
    bool inserted = false;
    for (std::size_t i = 0; i < members.size(); ++i) {
      const CellIndex c = *ndt_detail::cell_of(members[i].p, inv);
      cell_of_member[i] =
          index.find_or_insert(pack(c), static_cast<std::uint32_t>(cells.size()), inserted);
      if (inserted) cells.push_back(c);
    }
    std::size_t count = 0;
    const std::vector<std::uint32_t> component = connected_cells(cells, count);
    std::vector<std::vector<Eigen::Vector3f>> points(count);
    std::vector<std::array<std::size_t, kRegionKindCount>> kinds(count);
    std::vector<double> sum(count, 0.0);
    std::vector<float> max(count, 0.0F);
    for (std::size_t i = 0; i < members.size(); ++i) {
      const std::uint32_t k = component[cell_of_member[i]];
      points[k].push_back(members[i].p);
      ++kinds[k][static_cast<std::size_t>(members[i].kind)];
      sum[k] += static_cast<double>(members[i].score);
      max[k] = std::max(max[k], members[i].score);
    }
    for (std::size_t k = 0; k < count; ++k) {
      ChangeRegion r;
      r.kind = static_cast<RegionKind>(std::max_element(kinds[k].begin(), kinds[k].end()) -
                                       kinds[k].begin());
      r.point_count = points[k].size();
      r.box = oriented_box(points[k]);
      if (r.point_count < params_.min_region_points ||
          static_cast<double>(r.box.size()[0]) < params_.min_region_extent_m ||
          static_cast<double>(r.box.size()[1]) < params_.min_region_width_m) {
        ++d.stats.regions_dropped;
        continue;
      }
      Eigen::Vector3d c = Eigen::Vector3d::Zero();
      for (const Eigen::Vector3f& p : points[k]) c += p.cast<double>();
      r.centroid = (c / static_cast<double>(points[k].size())).cast<float>();
      r.mean_score = static_cast<float>(sum[k] / static_cast<double>(points[k].size()));
      r.max_score = max[k];
      r.seen_by.push_back(d.scan_id);
      r.points = capped(points[k], params_.max_region_points);
      add_evidence(r, scan, d.T_model_robot);
      d.regions.push_back(std::move(r));
    }
  };

  // Appeared and colour points cluster together: the foot of a new object lies within
  // the registration tolerance of the floor and is flagged by its colour only, yet it is
  // the same change.
  std::vector<Member> flagged;
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    if (d.labels[i] == PointLabel::kAppeared) {
      // No model near: as different as can be.
      const float s =
          d.scores.spatial_status[i] == ScoreStatus::kScored ? d.scores.spatial[i] : 1.0F;
      flagged.push_back({d.cloud.positions[i], s, RegionKind::kAppeared});
    } else if (d.labels[i] == PointLabel::kColour) {
      flagged.push_back({d.cloud.positions[i], d.scores.colour[i], RegionKind::kColour});
    }
  }
  make_regions(flagged, params_.cluster_cell_m);
  if (!d.disappeared_points.empty()) {
    std::vector<Member> gone;
    const ScalarField* s = d.disappeared_points.field(kSpatialScoreField);
    for (std::size_t i = 0; i < d.disappeared_points.size(); ++i) {
      gone.push_back({d.disappeared_points.positions[i], s->values[i], RegionKind::kDisappeared});
    }
    make_regions(gone, params_.cluster_cell_m);
  }
}

ScanDetection ChangeDetector::detect(const Scan& scan, const Transform& T_model_robot) const {
  ScanDetection d;
  d.scan_id = scan.id;
  d.T_model_robot = T_model_robot;
  d.origin = (T_model_robot * scan.sensor_origin).cast<float>();
  d.cloud = transformed(scan.points, T_model_robot);
  d.stats.points = d.cloud.size();

  // Sec. IV-B: colours normalised as the model's were, for the score only; the
  // difference cloud keeps the camera's colours.
  PointCloud normalised;
  normalised.positions = d.cloud.positions;
  normalised.colours = d.cloud.colours;
  normalised.colour_valid = d.cloud.colour_valid;
  normalise_illumination(normalised, params_.illumination);
  if (params_.white_balance && model_.has_colour() && normalised.has_colour()) {
    d.stats.white_balance = estimate_white_balance(normalised, d.stats.white_balance_samples);
    const Eigen::Vector3f inv = d.stats.white_balance.cwiseInverse();
    for (Rgb& c : normalised.colours) {
      const auto apply = [](std::uint8_t v, float k) {
        return static_cast<std::uint8_t>(std::clamp(std::lround(v * k), 0L, 255L));
      };
      c = {apply(c.r, inv[0]), apply(c.g, inv[1]), apply(c.b, inv[2])};
    }
  }
  d.scores = model_.query(normalised, query_);  // Sec. V-A, V-B
  score_free_space(d);

  label_points(d);
  find_disappeared(d);
  label_vanished_colours(d, normalised);
  for (PointLabel l : d.labels) ++d.stats.labels[static_cast<std::size_t>(l)];

  // The scan's own fields (e.g. the simulator's object ids) stay; the scores join them.
  // A point with no model near scores 1 in the cloud (as different as can be).
  std::vector<float>& spatial = d.cloud.add_field(kSpatialScoreField).values;
  spatial = d.scores.spatial;
  for (std::size_t i = 0; i < spatial.size(); ++i) {
    if (d.scores.spatial_status[i] == ScoreStatus::kNoModel) spatial[i] = 1.0F;
  }
  d.cloud.add_field(kColourScoreField).values = d.scores.colour;
  std::vector<float>& labels = d.cloud.add_field(kLabelField).values;
  for (std::size_t i = 0; i < d.labels.size(); ++i) labels[i] = static_cast<float>(d.labels[i]);

  build_regions(d, scan);

  // Ray ends for fusion: one per small cell and label.
  const auto inv = static_cast<float>(1.0 / kRayCellM);
  std::array<FlatCellMap<std::uint8_t>, kPointLabelCount> seen;
  bool inserted = false;
  for (std::size_t i = 0; i < d.cloud.size(); ++i) {
    if (d.labels[i] == PointLabel::kInvalid) continue;
    const std::optional<CellIndex> c = ndt_detail::cell_of(d.cloud.positions[i], inv);
    if (!c) continue;
    seen[static_cast<std::size_t>(d.labels[i])].find_or_insert(pack(*c), 1, inserted);
    if (inserted) d.rays.push_back({d.cloud.positions[i], d.labels[i]});
  }
  return d;
}

}  // namespace patrol
