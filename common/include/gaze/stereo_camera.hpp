#pragma once
/// The stereo cameras of the head, without OpenCV: each camera's pinhole
/// model with lens distortion (OpenCV's convention), the calibration of the
/// pair (OpenCV's stereoCalibrate: X_right = R X_left + T), its files
/// (OpenCV FileStorage YAML as OpenCV's stereo_calib sample writes them, ROS
/// camera_info YAML), and the rig: where each camera's optical frame is in
/// the head base frame B for a posture q (docs/VISION.md "Frames").
///
/// Optical frame (OpenCV, ROS "_optical_frame"): x right, y down, z forward
/// along the optical axis, origin at the projection centre, metres. The head
/// model's camera frame E (URDF) has x forward, y left, z up.
#include "gaze/head_model.hpp"
#include "gaze/kinematics.hpp"

#include <array>
#include <stdexcept>
#include <string>
#include <vector>

namespace gaze {

/// A calibration file that cannot be read or makes no sense; the message
/// names the file and the key ("FILE: KEY: WHAT").
class CalibrationError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

/// One camera: image size, intrinsic matrix K = [fx 0 cx; 0 fy cy; 0 0 1]
/// and the distortion (k1, k2, p1, p2, k3) of OpenCV's model (ROS "plumb_bob").
struct CameraIntrinsics {
  int width_px = 640;
  int height_px = 480;
  double fx_px = 500.0, fy_px = 500.0;
  double cx_px = 320.0, cy_px = 240.0;
  std::array<double, 5> dist{};  ///< k1, k2, p1, p2, k3 [-]

  /// Pixel (u right, v down) of a point in the optical frame (z > 0), with
  /// distortion. No allocation.
  Eigen::Vector2d project(const Eigen::Vector3d& p_optical_m) const;
  /// Normalized undistorted image coordinates (x/z, y/z) of a pixel
  /// (iterative inverse of the distortion, as cv::undistortPoints). No allocation.
  Eigen::Vector2d undistort(const Eigen::Vector2d& px) const;
  bool has_distortion() const;
};

/// A calibrated stereo pair. R, T: the right camera's optical frame from the
/// left's, X_right = R X_left + T [m] (so T is about (-baseline, 0, 0)).
struct StereoCalibration {
  CameraIntrinsics left, right;
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T_m{-0.093, 0.0, 0.0};
  double rms_px = 0.0;  ///< reprojection error of the calibration, if the file has it (0: unknown) [px]
  std::string source;   ///< the file(s) it came from ("" for the built-in default)

  double baseline_m() const { return T_m.norm(); }
  /// The pose of the right optical frame in the left one (inverse of [R|T]).
  Eigen::Isometry3d left_T_right() const;
};

/// The built-in pair: ARMAR-III's narrow cameras as the simulator renders them
/// (640x480, f 500 px, no distortion, baseline 0.093 m, parallel).
StereoCalibration default_stereo_calibration();
/// The built-in wide-angle pair (ARMAR-III's peripheral cameras, each eye's
/// second camera): 640x480, f 260 px, barrel distortion k1 -0.15, k2 0.02
/// (about 118 x 94 deg, the narrow pair 65 x 51 deg), baseline 0.093 m, parallel.
StereoCalibration default_wide_stereo_calibration();

/// Reads a stereo calibration (docs/VISION.md "Calibration files"). Accepted:
///   - one OpenCV FileStorage YAML file with M1, D1, M2, D2, R, T (and
///     optionally image_width/image_height or imageSize [w, h], rms), as
///     save_stereo_calibration and gaze_calibrate write it;
///   - `path` = intrinsics.yml (M1, D1, M2, D2) and `path2` = extrinsics.yml
///     (R, T; R1, R2, P1, P2, Q are ignored), as OpenCV's stereo_calib sample
///     writes them;
///   - `path` and `path2` = ROS camera_info YAML of the left and right camera
///     (image_width, image_height, camera_matrix, distortion_coefficients,
///     rectification_matrix, projection_matrix). A camera_info pair has no
///     R, T: they are recovered from the rectification, R = R2^T R1 and
///     T = R2^T (P2[0,3]/P2[0,0], P2[1,3]/P2[1,1], 0).
/// T is taken in metres (OpenCV's sample writes it in the board's square
/// units: run it with -s=<square size in m>). Distortion: 4, 5, 8, 12 or 14
/// coefficients in OpenCV's order; past the fifth (k4, k5, k6, s1..s4,
/// tau_x, tau_y) they must be zero (the model here has k1, k2, p1, p2, k3).
/// `width_px`, `height_px` (both > 0): the image size for files that lack it
/// (OpenCV's sample writes none); a file that has one must agree with it.
/// Throws CalibrationError "FILE: KEY: WHAT" (missing key, malformed matrix,
/// wrong rows/cols, non-finite value, fx or fy <= 0, skew, principal point
/// outside the image, no image size, R not a rotation, zero baseline).
StereoCalibration load_stereo_calibration(const std::string& path, const std::string& path2 = "", int width_px = 0,
                                          int height_px = 0);
/// Writes one OpenCV FileStorage YAML file (%YAML:1.0, !!opencv-matrix) that
/// cv::FileStorage and load_stereo_calibration read back (M1, D1, M2, D2, R,
/// T, image_width, image_height, rms; right_image_width/right_image_height
/// when the right camera's size differs), every number to 17 significant
/// digits. Throws CalibrationError if it cannot be written.
void save_stereo_calibration(const StereoCalibration& cal, const std::string& path);

/// The rectification of a pair (Bouguet's, as cv::stereoRectify with
/// CALIB_ZERO_DISPARITY): R1, R2 rotate each optical frame into the common
/// rectified frame (X_rect = R1 X_left = R2 X_right - R2 T), P1 = K' [I | 0],
/// P2 = K' [I | (Tx, Ty, 0)] with Tx or Ty = the baseline [m] times f'. The
/// rotations are OpenCV's; K' is simpler than OpenCV's (which fits the
/// undistorted image into the frame): f' = the smallest of the four focal
/// lengths, principal point the mean of the two cameras'. [px]
struct StereoRectification {
  Eigen::Matrix3d R1 = Eigen::Matrix3d::Identity(), R2 = Eigen::Matrix3d::Identity();
  Eigen::Matrix<double, 3, 4> P1 = Eigen::Matrix<double, 3, 4>::Zero(), P2 = Eigen::Matrix<double, 3, 4>::Zero();
};
StereoRectification stereo_rectification(const StereoCalibration& cal);

/// Writes the two ROS camera_info YAML files (camera_name left/right,
/// distortion_model plumb_bob), with the rectification of the pair
/// (stereo_rectification), 17 significant digits. Throws CalibrationError.
void save_ros_camera_info(const StereoCalibration& cal, const std::string& left_path, const std::string& right_path,
                          const std::string& left_name = "left", const std::string& right_name = "right");
/// The same with a given rectification (e.g. cv::stereoRectify's R1, R2, P1,
/// P2, as gaze_calibrate writes them); load_stereo_calibration recovers R, T
/// from any Bouguet rectification (R2 R = R1, R2 T along x or y).
void save_ros_camera_info(const StereoCalibration& cal, const StereoRectification& rect, const std::string& left_path,
                          const std::string& right_path, const std::string& left_name = "left",
                          const std::string& right_name = "right");

/// Each camera's optical frame in B at a posture.
struct StereoPoses {
  Eigen::Isometry3d T_base_left = Eigen::Isometry3d::Identity();   ///< B T_left_optical
  Eigen::Isometry3d T_base_right = Eigen::Isometry3d::Identity();  ///< B T_right_optical
  /// The right optical frame from the left at this posture: X_right = R X_left + T.
  Eigen::Matrix3d R = Eigen::Matrix3d::Identity();
  Eigen::Vector3d T_m = Eigen::Vector3d::Zero();
};

/// Where the two cameras are on the head model (docs/VISION.md "Frames"):
///   - one-eye model (config/armar3_head_6dof.urdf, eyes parallel): the left
///     camera at +baseline/2 along E's y (left), the right one where the
///     calibration puts it from the left: the pair is rigid;
///   - two-eye model (armar3_head_7dof.urdf): the left camera on the main eye
///     (E), the right camera on the second eye (E2), mounted so that at
///     q = 0 the pair is the calibrated one; with the eye pans apart the
///     relative pose follows the joints.
/// `mount_offset_m`: where this pair's left camera is from the left camera
/// of the narrow pair, in E's axes (x forward, y left, z up) [m]: zero for
/// the narrow pair, stereo.wide_offset_m for the wide one (each eye's second
/// camera; the right camera is mounted the same way on its eye).
class StereoRig {
 public:
  StereoRig(const HeadModel& model, const StereoCalibration& calibration,
            const Eigen::Vector3d& mount_offset_m = Eigen::Vector3d::Zero());
  /// Both optical frames in B at q (kinematics computed into `work`). No allocation.
  void poses(const VecJ& q_rad, KinematicsData& work, StereoPoses& out) const;
  /// The same from kinematics already computed at q.
  void poses(const KinematicsData& kin, StereoPoses& out) const;
  const StereoCalibration& calibration() const { return cal_; }
  const HeadModel& model() const { return *model_; }

 private:
  const HeadModel* model_;
  StereoCalibration cal_;
  Eigen::Isometry3d E_T_left_;    ///< left optical frame in E
  Eigen::Isometry3d E2_T_right_;  ///< right optical frame in E (one eye) or E2 (two eyes)
};

/// The rotation from an optical frame (x right, y down, z forward) to a
/// camera frame E (x forward, y left, z up): E R_optical.
Eigen::Matrix3d camera_R_optical();

}  // namespace gaze

namespace gaze {

/// The stereo front end's settings (configuration section `stereo`,
/// docs/VISION.md): the calibration, shared by the vision gateway (detection,
/// triangulation, the rendered camera) and the controller (LOOK_AT_PIXEL),
/// and the vision side's detector, renderer and camera-source parameters as
/// plain numbers (the vision side builds its OpenCV objects from them).
struct StereoParams {
  std::string calibration;         ///< calibration file ("": the built-in default_stereo_calibration()), resolved path
  std::string calibration_second;  ///< second file of a pair (extrinsics.yml, or the right camera_info), resolved
  StereoCalibration cal = default_stereo_calibration();  ///< what they hold (loaded with the configuration)
  // The wide-angle pair (ARMAR-III: each eye's peripheral camera), docs/VISION.md "The wide-angle pair"
  bool wide = false;                    ///< acquire in the wide pair, track in the narrow one
  std::string wide_calibration;         ///< its calibration ("": default_wide_stereo_calibration()), resolved
  std::string wide_calibration_second;  ///< its second file, as calibration_second
  StereoCalibration wide_cal = default_wide_stereo_calibration();
  /// The wide left camera from the narrow left camera, in E's axes (x forward, y left, z up) [m].
  Eigen::Vector3d wide_offset_m{0.0, 0.0, 0.03};
  std::string wide_left_source;   ///< camera: the wide pair's cameras, as left_source / right_source
  std::string wide_right_source;
  bool wide_side_by_side = false;
  // Detection (gaze::vision::DetectorParams)
  /// Six numbers per target id (id = position / 6): h_lo h_hi s_lo s_hi v_lo v_hi (OpenCV: H 0..179, S V 0..255).
  std::vector<double> target_hsv{170, 10, 120, 255, 70, 255, 45, 75, 120, 255, 70, 255};
  int open_px = 1;
  int close_px = 2;
  double min_area_px = 12.0;
  double max_area_px = 60000.0;
  double min_circularity = 0.55;
  double max_epipolar_px = 3.0;
  double min_disparity_px = 1.0;
  double max_disparity_px = 400.0;
  double pixel_sigma_px = 0.3;
  int roi_half_px = 60;
  int lost_after_frames = 2;
  // The rendered camera (vision_gateway --source render; gaze::vision::RenderParams)
  double ball_radius_m = 0.03;
  /// Three numbers per target id: the ball's B G R colour (0..255).
  std::vector<double> ball_bgr{30, 30, 220, 40, 190, 40};
  double exposure_s = 0.008;
  int blur_samples = 4;
  double noise_sigma_dn = 2.0;
  double wall_distance_m = 3.0;
  // Cameras (vision_gateway --source camera)
  std::string left_source;   ///< /dev/videoN, a video file or a folder of images
  std::string right_source;  ///< the same for the right camera; "" with side_by_side
  bool side_by_side = false; ///< one device/file whose frames hold left | right side by side
  double frame_rate_hz = 20.0;     ///< folders: frames per second; devices: requested rate
  double exposure_offset_s = 0.0;  ///< devices: exposure midpoint = the driver's frame stamp - this [s]
  double joint_state_max_gap_s = 0.05;  ///< joint state must bracket the exposure within this [s]
};

}  // namespace gaze
