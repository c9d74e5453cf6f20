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

/// The second camera of a two-eye head (ARMAR-III, config/armar3_head_7dof.urdf):
/// one revolute pan joint that branches off the main chain at the moving
/// frame of chain joint `parent`, and its camera. The main chain ends with
/// the main eye's pan joint; the second pan is joint dof() - 1.
struct SecondEye {
  int parent = -1;  ///< index of the chain joint whose moving frame carries the pan joint
  Joint pan;        ///< origin: from joint `parent`'s moving frame
  Eigen::Isometry3d tip = Eigen::Isometry3d::Identity();  ///< pan joint's moving frame -> second camera frame
  std::string camera_link;
};

/// Where an eye's optical axis meets its pan axis, in the pan joint's frame
/// (before its rotation): the point o on the axis and the optical direction d
/// at q_pan = 0 (unit, perpendicular to the pan axis). Fixation by pan alone
/// is exact for targets in the plane through o perpendicular to the axis.
struct EyeGeometry {
  Eigen::Vector3d o_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d d = Eigen::Vector3d::UnitX();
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

  /// Two-eye head: the chain base_link -> camera_link (the main, left eye)
  /// plus the pan joint of second_camera_link, which must branch off that
  /// chain just before its last joint (both eyes on a common tilt), with the
  /// pan axes parallel, both optical axes parallel at q = 0 and each optical
  /// axis crossing its pan axis at right angles. Joint order: the main chain,
  /// then the second pan (docs/CORE.md "Two eyes"). Throws ModelError naming
  /// the file and the joint otherwise.
  static HeadModel from_urdf_file_two_eyes(const std::string& path, const std::string& base_link,
                                           const std::string& camera_link, const std::string& second_camera_link);
  static HeadModel from_urdf_string_two_eyes(const std::string& xml, const std::string& base_link,
                                             const std::string& camera_link, const std::string& second_camera_link,
                                             const std::string& source);

  /// All joints, the second eye's pan included (last): joints() of a
  /// two-eye head is no serial chain (do not rebuild one from it).
  int dof() const { return static_cast<int>(joints_.size()); }
  /// Joints of the serial chain base -> main camera (dof() for one eye, dof() - 1 for two).
  int chain_dof() const { return chain_dof_; }
  bool two_eyes() const { return two_eyes_; }
  /// Index of the main eye's pan joint (chain_dof() - 1) and of the second eye's (chain_dof()); two eyes only.
  int main_pan_index() const { return chain_dof_ - 1; }
  int second_pan_index() const { return chain_dof_; }
  const SecondEye& second_eye() const { return second_; }
  /// Geometry of eye 0 (main) or 1 (second); two eyes only.
  const EyeGeometry& eye_geometry(int eye) const { return eye_geometry_[eye == 0 ? 0 : 1]; }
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
  VecJ centre() const;  ///< range centres (q_max + q_min) / 2 (paper erratum, docs/PLATFORM_NOTES.md)

  /// Builds a model directly (tests, synthetic chains). Validates sizes and limits.
  HeadModel(std::vector<Joint> joints, const Eigen::Isometry3d& tip, std::string source);

 private:
  std::vector<Joint> joints_;
  int chain_dof_ = 0;
  bool two_eyes_ = false;
  SecondEye second_;
  EyeGeometry eye_geometry_[2];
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
