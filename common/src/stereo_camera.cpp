#include "gaze/stereo_camera.hpp"

#include <cmath>

namespace gaze {

namespace {

/// OpenCV's distortion of normalized coordinates (k1, k2, p1, p2, k3).
Eigen::Vector2d distort(const std::array<double, 5>& d, const Eigen::Vector2d& xy) {
  const double x = xy.x(), y = xy.y();
  const double r2 = x * x + y * y;
  const double radial = 1.0 + r2 * (d[0] + r2 * (d[1] + r2 * d[4]));
  return {x * radial + 2.0 * d[2] * x * y + d[3] * (r2 + 2.0 * x * x),
          y * radial + d[2] * (r2 + 2.0 * y * y) + 2.0 * d[3] * x * y};
}

}  // namespace

bool CameraIntrinsics::has_distortion() const {
  for (double k : dist) {
    if (k != 0.0) return true;
  }
  return false;
}

Eigen::Vector2d CameraIntrinsics::project(const Eigen::Vector3d& p) const {
  const Eigen::Vector2d xy(p.x() / p.z(), p.y() / p.z());
  const Eigen::Vector2d d = has_distortion() ? distort(dist, xy) : xy;
  return {fx_px * d.x() + cx_px, fy_px * d.y() + cy_px};
}

Eigen::Vector2d CameraIntrinsics::undistort(const Eigen::Vector2d& px) const {
  const Eigen::Vector2d xd((px.x() - cx_px) / fx_px, (px.y() - cy_px) / fy_px);
  if (!has_distortion()) return xd;
  // cv::undistortPoints' fixed-point iteration, run to convergence.
  Eigen::Vector2d x = xd;
  for (int it = 0; it < 20; ++it) {
    const double r2 = x.squaredNorm();
    const double radial = 1.0 + r2 * (dist[0] + r2 * (dist[1] + r2 * dist[4]));
    const Eigen::Vector2d tangential(2.0 * dist[2] * x.x() * x.y() + dist[3] * (r2 + 2.0 * x.x() * x.x()),
                                     dist[2] * (r2 + 2.0 * x.y() * x.y()) + 2.0 * dist[3] * x.x() * x.y());
    const Eigen::Vector2d next = (xd - tangential) / radial;
    if ((next - x).squaredNorm() < 1e-24) return next;
    x = next;
  }
  return x;
}

Eigen::Isometry3d StereoCalibration::left_T_right() const {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  T.linear() = R.transpose();
  T.translation() = -R.transpose() * T_m;
  return T;
}

StereoCalibration default_stereo_calibration() {
  StereoCalibration c;
  c.R.setIdentity();
  c.T_m = Eigen::Vector3d(-0.093, 0.0, 0.0);
  return c;
}

StereoCalibration default_wide_stereo_calibration() {
  StereoCalibration c = default_stereo_calibration();
  for (CameraIntrinsics* k : {&c.left, &c.right}) {
    k->fx_px = k->fy_px = 260.0;
    k->dist = {-0.15, 0.02, 0.0, 0.0, 0.0};
  }
  return c;
}

Eigen::Matrix3d camera_R_optical() {
  // Columns: the optical axes x (right), y (down), z (forward) in E.
  Eigen::Matrix3d r;
  r << 0.0, 0.0, 1.0,  //
      -1.0, 0.0, 0.0,  //
      0.0, -1.0, 0.0;
  return r;
}

StereoRig::StereoRig(const HeadModel& model, const StereoCalibration& calibration, const Eigen::Vector3d& mount_offset_m)
    : model_(&model), cal_(calibration) {
  E_T_left_ = Eigen::Isometry3d::Identity();
  E_T_left_.linear() = camera_R_optical();
  E_T_left_.translation() = mount_offset_m;
  if (!model.two_eyes()) {
    // Parallel eyes: the left camera half a baseline to the left of E.
    E_T_left_.translation() += Eigen::Vector3d(0.0, 0.5 * cal_.baseline_m(), 0.0);
    E2_T_right_ = E_T_left_ * cal_.left_T_right();
    return;
  }
  // Two eyes: the right camera on the second eye, mounted so that at q = 0
  // the pair is the calibrated one.
  KinematicsData k0;
  forward_kinematics(model, VecJ::Zero(model.dof()), k0);
  const Eigen::Isometry3d B_T_right0 = k0.T_base_cam * E_T_left_ * cal_.left_T_right();
  E2_T_right_ = k0.T_base_cam2.inverse() * B_T_right0;
}

void StereoRig::poses(const VecJ& q_rad, KinematicsData& work, StereoPoses& out) const {
  forward_kinematics(*model_, q_rad, work);
  poses(work, out);
}

void StereoRig::poses(const KinematicsData& kin, StereoPoses& out) const {
  out.T_base_left = kin.T_base_cam * E_T_left_;
  out.T_base_right = (model_->two_eyes() ? kin.T_base_cam2 : kin.T_base_cam) * E2_T_right_;
  // X_right = R X_left + T  <=>  right_T_left = [R | T].
  const Eigen::Isometry3d right_T_left = out.T_base_right.inverse() * out.T_base_left;
  out.R = right_T_left.linear();
  out.T_m = right_T_left.translation();
}

}  // namespace gaze
