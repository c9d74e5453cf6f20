#include "stereo_pipeline.hpp"

#include "gaze/config.hpp"

#include <fmt/format.h>

#include <cmath>

namespace gaze::vision {

DetectorParams detector_params(const StereoParams& s) {
  DetectorParams p;
  p.classes.clear();
  static const char* const kNames[] = {"red", "green", "blue", "yellow", "target4", "target5", "target6", "target7"};
  for (size_t k = 0; k + 6 <= s.target_hsv.size(); k += 6) {
    ColourClass c;
    c.target_id = static_cast<uint32_t>(k / 6);
    c.name = c.target_id < 8 ? kNames[c.target_id] : "target";
    c.h_lo = static_cast<int>(s.target_hsv[k]);
    c.h_hi = static_cast<int>(s.target_hsv[k + 1]);
    c.s_lo = static_cast<int>(s.target_hsv[k + 2]);
    c.s_hi = static_cast<int>(s.target_hsv[k + 3]);
    c.v_lo = static_cast<int>(s.target_hsv[k + 4]);
    c.v_hi = static_cast<int>(s.target_hsv[k + 5]);
    p.classes.push_back(c);
  }
  p.open_px = s.open_px;
  p.close_px = s.close_px;
  p.min_area_px = s.min_area_px;
  p.max_area_px = s.max_area_px;
  p.min_circularity = s.min_circularity;
  p.max_epipolar_px = s.max_epipolar_px;
  p.min_disparity_px = s.min_disparity_px;
  p.max_disparity_px = s.max_disparity_px;
  p.pixel_sigma_px = s.pixel_sigma_px;
  p.roi_half_px = s.roi_half_px;
  p.lost_after_frames = s.lost_after_frames;
  return p;
}

StereoPipeline::StereoPipeline(const GazeConfig& config, const StereoRig& rig, const JointHistory& history, VecJ fixed_q,
                               const StereoRig* wide_rig)
    : rig_(rig),
      history_(history),
      fixed_q_(std::move(fixed_q)),
      detector_(rig.calibration(), detector_params(config.stereo)),
      wide_rig_(wide_rig),
      max_gap_ns_(static_cast<int64_t>(config.stereo.joint_state_max_gap_s * 1e9)),
      max_range_m_(config.services.vision.max_range_m) {
  q_.resize(rig.model().dof());
  wide_q_.resize(rig.model().dof());
  if (wide_rig_ != nullptr) {
    wide_detector_ = std::make_unique<StereoDetector>(wide_rig_->calibration(), detector_params(config.stereo));
  }
}

int StereoPipeline::emit(const std::array<StereoPoint, kMaxTargets>& pts, int n, const StereoPoses& poses, bool wide,
                         int64_t capture_ns, std::array<StereoObservation, kMaxTargets>& out, int k) {
  const Eigen::Matrix3d& R = poses.T_base_left.linear();
  const int first = k;
  for (int i = 0; i < n && k < kMaxTargets; ++i) {
    const StereoPoint& pt = pts[static_cast<size_t>(i)];
    bool taken = false;
    for (int j = 0; j < first; ++j) taken = taken || out[static_cast<size_t>(j)].target_id == pt.target_id;
    if (taken) continue;
    const Eigen::Vector3d p_b = poses.T_base_left * pt.p_left_m;
    if (!p_b.allFinite() || p_b.norm() > max_range_m_ || p_b.x() <= 0.0) {
      ++counters_.out_of_range;
      continue;
    }
    const Eigen::Matrix3d cov_b = R * pt.cov_left_m2 * R.transpose();
    StereoObservation& o = out[static_cast<size_t>(k++)];
    o.target_id = pt.target_id;
    for (int a = 0; a < 3; ++a) o.position_m[static_cast<size_t>(a)] = p_b[a];
    o.covariance_m2 = {cov_b(0, 0), cov_b(0, 1), cov_b(0, 2), cov_b(1, 1), cov_b(1, 2), cov_b(2, 2)};
    o.point = pt;
    o.wide = wide;
    o.capture_ns = capture_ns;
    if (wide && pt.target_id < kMaxTargets) {
      // The handover: the narrow cameras search the next frame where the wide
      // pair saw it (in B: posed then at that frame's posture).
      seed_b_[pt.target_id] = p_b;
      has_seed_[pt.target_id] = true;
    }
  }
  return k;
}

void StereoPipeline::count_pairs(const std::array<StereoObservation, kMaxTargets>& out, int k) {
  for (int i = 0; i < k; ++i) {
    const StereoObservation& o = out[static_cast<size_t>(i)];
    if (o.target_id >= kMaxTargets) continue;
    uint8_t& last = last_pair_[o.target_id];
    const uint8_t now = o.wide ? 2 : 1;
    if (o.wide) ++counters_.wide_points;
    if (now == 2 && last != 2) ++counters_.acquisitions;
    if (now == 1 && last == 2) ++counters_.handovers;
    last = now;
  }
}

int StereoPipeline::process_wide(const StereoFrame& frame, std::array<StereoObservation, kMaxTargets>& out, int k) {
  // The wide pair searches only for the targets the narrow one missed.
  uint64_t missed = 0;
  for (const ColourClass& c : detector_.params().classes) {
    bool seen = false;
    for (int i = 0; i < k; ++i) seen = seen || out[static_cast<size_t>(i)].target_id == c.target_id;
    if (!seen && c.target_id < kMaxTargets) missed |= uint64_t{1} << c.target_id;
  }
  if (fixed_q_.size() > 0 || frame.wide_exposure_mid_ns == frame.exposure_mid_ns) {
    wide_rig_->poses(kin_, wide_poses_);
  } else if (history_.at(frame.wide_exposure_mid_ns, max_gap_ns_, wide_q_) == JointLookup::kOk) {
    wide_rig_->poses(wide_q_, wide_kin_, wide_poses_);  // its own exposure (real cameras)
  } else {
    ++counters_.no_joint_state;
    return k;
  }
  for (uint32_t id = 0; id < kMaxTargets; ++id) {
    const bool searched = (missed >> id & 1U) != 0;
    if (searched && narrow_had_[id]) {
      // Just left the narrow field (or was lost there): the wide cameras look
      // first where the narrow ones saw it last.
      wide_detector_->forget(id);
      wide_detector_->set_prediction(id, wide_poses_.T_base_left.inverse() * last_narrow_b_[id]);
    }
    narrow_had_[id] = !searched;
  }
  for (int i = 0; i < k; ++i) {
    const StereoObservation& o = out[static_cast<size_t>(i)];
    if (o.target_id < kMaxTargets) last_narrow_b_[o.target_id] = Eigen::Map<const Eigen::Vector3d>(o.position_m.data());
  }
  if (missed == 0) return k;
  const int nw = wide_detector_->detect(frame.wide_left, frame.wide_right, wide_poses_.R, wide_poses_.T_m,
                                        wide_points_.data(), kMaxTargets, missed);
  return emit(wide_points_, nw, wide_poses_, true, frame.wide_exposure_mid_ns, out, k);
}

int StereoPipeline::process(const StereoFrame& frame, std::array<StereoObservation, kMaxTargets>& out) {
  ++counters_.frames;
  if (fixed_q_.size() > 0) {
    q_ = fixed_q_;
  } else if (history_.at(frame.exposure_mid_ns, max_gap_ns_, q_) != JointLookup::kOk) {
    ++counters_.no_joint_state;
    return 0;
  }
  rig_.poses(q_, kin_, poses_);
  for (uint32_t id = 0; id < kMaxTargets; ++id) {
    if (!has_seed_[id]) continue;
    detector_.set_prediction(id, poses_.T_base_left.inverse() * seed_b_[id]);
    has_seed_[id] = false;
  }
  const int n = detector_.detect(frame.left, frame.right, poses_.R, poses_.T_m, points_.data(), kMaxTargets);
  int k = emit(points_, n, poses_, false, frame.exposure_mid_ns, out, 0);
  if (wide_detector_ && frame.has_wide) k = process_wide(frame, out, k);
  count_pairs(out, k);
  counters_.points += static_cast<uint64_t>(k);
  return k;
}

std::string StereoPipeline::summary() const {
  const DetectorCounters& d = detector_.counters();
  std::string s = fmt::format("{} frames, {} points ({} in the region of interest, {} full searches)", counters_.frames,
                              counters_.points, d.roi_hits, d.full_searches);
  std::string rej;
  for (size_t r = 0; r < d.rejected.size(); ++r) {
    if (d.rejected[r] > 0) {
      rej += fmt::format("{}{} {}", rej.empty() ? "" : ", ", to_string(static_cast<DetectReject>(r)), d.rejected[r]);
    }
  }
  if (counters_.no_joint_state > 0) {
    rej += fmt::format("{}no joint state {}", rej.empty() ? "" : ", ", counters_.no_joint_state);
  }
  if (counters_.out_of_range > 0) rej += fmt::format("{}out of range {}", rej.empty() ? "" : ", ", counters_.out_of_range);
  if (!rej.empty()) s += "; not seen: " + rej;
  if (wide_detector_) {
    s += fmt::format("; wide pair: {} points, {} acquisitions, {} handovers to the narrow pair", counters_.wide_points,
                     counters_.acquisitions, counters_.handovers);
  }
  return s;
}

}  // namespace gaze::vision
