#pragma once
/// The head as an immutable kinematic model: a serial chain of revolute
/// joints between a base link (frame B) and a camera link (frame E), built
/// once from a URDF with urdfdom. Fixed joints are folded into the origins.
#include "gaze/types.hpp"

#include <stdexcept>
#include <string>
#include <vector>

namespace gaze {

/// Raised when a URDF cannot be turned into a head model. The message names
/// the file and the offending element (link or joint).
class ModelError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One revolute joint of the chain.
struct Joint {
  std::string name;
  /// Transform from the previous joint's moving frame (or B for the first
  /// joint) to this joint's frame at q = 0, fixed joints folded in.
  Eigen::Isometry3d origin = Eigen::Isometry3d::Identity();
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  ///< unit rotation axis, in the joint frame
  double q_min_rad = 0.0;
  double q_max_rad = 0.0;
  double qd_max_radps = 0.0;  ///< symmetric velocity limit [rad/s]

  double centre_rad() const { return 0.5 * (q_min_rad + q_max_rad); }
  double range_rad() const { return q_max_rad - q_min_rad; }
};

class HeadModel {
 public:
  /// Loads the chain base_link -> camera_link from a URDF file. Throws
  /// ModelError for a missing or unparsable file, a missing link, a chain that
  /// does not connect the two links, a joint in the chain that is prismatic,
  /// continuous, floating or planar, a revolute joint without limits, a zero
  /// axis, or more than kMaxJoints revolute joints.
  static HeadModel from_urdf_file(const std::string& path, const std::string& base_link,
                                  const std::string& camera_link);
  /// Same from URDF text; `source` names it in error messages.
  static HeadModel from_urdf_string(const std::string& xml, const std::string& base_link,
                                    const std::string& camera_link, const std::string& source);

  int dof() const { return static_cast<int>(joints_.size()); }
  const Joint& joint(int i) const { return joints_[static_cast<size_t>(i)]; }
  const std::vector<Joint>& joints() const { return joints_; }
  /// Transform from the last joint's moving frame to the camera frame E.
  const Eigen::Isometry3d& tip() const { return tip_; }
  const std::string& base_link() const { return base_link_; }
  const std::string& camera_link() const { return camera_link_; }
  const std::string& source() const { return source_; }

  VecJ q_min() const;
  VecJ q_max() const;
  VecJ qd_max() const;
  VecJ centre() const;  ///< range centres (q_max + q_min) / 2 (paper erratum, see NOTES)

  /// Builds a model directly (tests, synthetic chains). Validates sizes and limits.
  HeadModel(std::vector<Joint> joints, const Eigen::Isometry3d& tip, std::string source);

 private:
  std::vector<Joint> joints_;
  Eigen::Isometry3d tip_ = Eigen::Isometry3d::Identity();
  std::string base_link_, camera_link_, source_;
};

/// One row of a Denavit-Hartenberg table (standard convention):
/// T_i = Rz(q_i + theta_offset) Tz(d) Tx(a) Rx(alpha).
struct DhRow {
  double alpha_rad = 0.0;
  double a_m = 0.0;
  double d_m = 0.0;
  double theta_offset_rad = 0.0;
};

/// B T_E = base * prod_i T_i(q_i) * tip (eq. 3), for cross-checking a URDF.
Eigen::Isometry3d dh_forward(const std::vector<DhRow>& table, const Eigen::Isometry3d& base,
                             const Eigen::Isometry3d& tip, const VecJ& q);

}  // namespace gaze
