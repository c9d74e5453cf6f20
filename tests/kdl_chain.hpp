#pragma once
/// Conversion of a gaze::HeadModel into an Orocos KDL chain, shared by the
/// KDL cross-check test and the benchmarks (tests/bench_control_cycle.cpp).
///
/// Two equivalent layouts:
///  - kUrdf (default): one segment per joint, as kdl_parser builds it from a
///    URDF: a RotAxis joint whose axis passes through the joint origin (both
///    expressed in the parent frame) with f_tip = joint origin, then one fixed
///    segment for the tip (the camera link). n + 1 segments.
///  - kSplit: for each joint a fixed segment carrying the origin followed by a
///    segment with a RotAxis joint through (0, 0, 0) about the axis in the
///    joint frame, then the fixed tip segment. 2n + 1 segments.
/// Both give B T_E(q) = prod_i (origin_i * R(axis_i, q_i)) * tip.
#include "gaze/head_model.hpp"

#include <kdl/chain.hpp>
#include <kdl/frames.hpp>
#include <kdl/jacobian.hpp>
#include <kdl/jntarray.hpp>
#include <kdl/joint.hpp>
#include <kdl/segment.hpp>

#include <string>

namespace gaze_test {

inline KDL::Vector to_kdl_vector(const Eigen::Vector3d& v) { return KDL::Vector(v.x(), v.y(), v.z()); }

inline KDL::Rotation to_kdl_rotation(const Eigen::Matrix3d& r) {
  // KDL::Rotation's 9-argument constructor takes the matrix row by row.
  return KDL::Rotation(r(0, 0), r(0, 1), r(0, 2), r(1, 0), r(1, 1), r(1, 2), r(2, 0), r(2, 1), r(2, 2));
}

inline KDL::Frame to_kdl_frame(const Eigen::Isometry3d& t) {
  return KDL::Frame(to_kdl_rotation(t.linear()), to_kdl_vector(t.translation()));
}

inline Eigen::Isometry3d from_kdl(const KDL::Frame& f) {
  Eigen::Isometry3d t = Eigen::Isometry3d::Identity();
  for (int r = 0; r < 3; ++r) {
    for (int c = 0; c < 3; ++c) t.linear()(r, c) = f.M(r, c);
    t.translation()[r] = f.p(r);
  }
  return t;
}

enum class KdlLayout { kUrdf, kSplit };

inline KDL::Chain to_kdl_chain(const gaze::HeadModel& model, KdlLayout layout = KdlLayout::kUrdf) {
  KDL::Chain chain;
  for (const gaze::Joint& j : model.joints()) {
    const KDL::Frame origin = to_kdl_frame(j.origin);
    if (layout == KdlLayout::kUrdf) {
      const KDL::Joint joint(j.name, origin.p, origin.M * to_kdl_vector(j.axis), KDL::Joint::RotAxis);
      chain.addSegment(KDL::Segment(j.name + "_link", joint, origin));
    } else {
      chain.addSegment(KDL::Segment(j.name + "_origin", KDL::Joint(j.name + "_fixed", KDL::Joint::Fixed), origin));
      const KDL::Joint joint(j.name, KDL::Vector::Zero(), to_kdl_vector(j.axis), KDL::Joint::RotAxis);
      chain.addSegment(KDL::Segment(j.name + "_link", joint, KDL::Frame::Identity()));
    }
  }
  chain.addSegment(KDL::Segment(model.camera_link().empty() ? std::string("tip") : model.camera_link(),
                                KDL::Joint("tip_fixed", KDL::Joint::Fixed), to_kdl_frame(model.tip())));
  return chain;
}

inline KDL::JntArray to_kdl_joints(const gaze::VecJ& q) {
  KDL::JntArray a(static_cast<unsigned int>(q.size()));
  for (int i = 0; i < q.size(); ++i) a(static_cast<unsigned int>(i)) = q[i];
  return a;
}

}  // namespace gaze_test
