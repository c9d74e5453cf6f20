#include "gaze/vergence.hpp"

#include <cmath>

namespace gaze {

double fixation_pan(const HeadModel& model, const KinematicsData& data, int eye, const Eigen::Vector3d& target_m) {
  const EyeGeometry& g = model.eye_geometry(eye);
  const Eigen::Vector3d& a = eye == 0 ? model.joint(model.main_pan_index()).axis : model.second_eye().pan.axis;
  // Target in the pan joint's frame, from where the optical axis crosses the
  // pan axis, projected on the plane perpendicular to the axis; the pan
  // rotates d toward a x d.
  Eigen::Vector3d v = data.T_base_pan[eye == 0 ? 0 : 1].inverse() * target_m - g.o_m;
  v -= a.dot(v) * a;
  return std::atan2(v.dot(a.cross(g.d)), v.dot(g.d));
}

void fixation_jacobian(const HeadModel& model, const KinematicsData& data, FixationJacobian& J3) {
  const int n = model.dof();
  J3.resize(3, n);
  J3.topRows<2>() = data.J;
  J3.row(2).setZero();
  J3(2, model.main_pan_index()) = -1.0;
  J3(2, model.second_pan_index()) = 1.0;
}

EyeErrors eye_errors(const HeadModel& model, const KinematicsData& data, const VecJ& q_rad, const Eigen::Vector3d& target_m) {
  EyeErrors e;
  e.main_rad = angle_between(data.n, target_m - data.p_m);
  e.second_rad = angle_between(data.n2, target_m - data.p2_m);
  e.vergence_rad = wrap_angle(vergence_demand(model, data, target_m) - vergence_angle(model, q_rad));
  return e;
}

}  // namespace gaze
