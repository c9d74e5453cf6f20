#pragma once
/// The whole estimation-and-control step of the paper (Fig. 3), as one stage:
/// target estimator -> control law -> (weighted) inverse kinematics with
/// self-motion -> limited joint velocity command, plus the supervision that a
/// real head needs (no joint state: no motion; no observations: coast on the
/// prediction, then hold the gaze). No threads, no middleware, no allocation
/// in step().
#include "gaze/control_law.hpp"
#include "gaze/inverse_kinematics.hpp"
#include "gaze/kinematics.hpp"
#include "gaze/target_estimator.hpp"

namespace gaze {

/// Why the controller commands what it commands. Mirrored in the IDL.
enum class GazeStatus : uint8_t {
  kWaitingForTarget = 0,  ///< no observation yet: no motion
  kTracking = 1,          ///< fresh observations, tracking
  kCoasting = 2,          ///< observations missing: following the prediction
  kTargetLost = 3,        ///< observations missing for longer than coast_s: gaze held still
  kNoJointState = 4,      ///< joint state missing or invalid: no motion
};
const char* to_string(GazeStatus s);
/// A sentence for operators.
const char* describe(GazeStatus s);

struct SupervisorParams {
  double stale_after_s = 0.12;  ///< observation age beyond which the status is COASTING [s]
  double coast_s = 0.30;        ///< observation age beyond which the target is lost and the gaze held [s]
};

struct GazeControllerParams {
  EstimatorParams estimator;
  ControlParams control;
  IkParams ik;
  SupervisorParams supervisor;
};

/// One control cycle's inputs (joint state as read at t_s).
struct CycleInput {
  double t_s = 0.0;  ///< control instant t_k on the controller's clock [s]
  VecJ q_rad;        ///< joint positions
  bool joint_state_valid = true;
};

struct CycleOutput {
  GazeStatus status = GazeStatus::kWaitingForTarget;
  VecJ qd_cmd_radps;  ///< command to the servos
  Eigen::Vector3d estimate_m = Eigen::Vector3d::Zero();
  Eigen::Vector3d prediction_m = Eigen::Vector3d::Zero();
  double observation_age_s = 0.0;  ///< t_k minus the capture time of the newest fused observation
  ControlOutput control;
  IkOutput ik;
};

class GazeController {
 public:
  GazeController(const HeadModel& model, const GazeControllerParams& params);
  /// Offers an observation that arrived at now_s. Returns the filter's verdict.
  MeasurementVerdict add_measurement(const Measurement& m, double now_s);
  /// Runs one cycle. No allocation.
  const CycleOutput& step(const CycleInput& in);

  const HeadModel& model() const { return model_; }
  const TargetEstimator& estimator() const { return estimator_; }
  const KinematicsData& kinematics_data() const { return kin_; }
  const GazeControllerParams& params() const { return params_; }
  const CycleOutput& last() const { return out_; }

 private:
  void no_motion(GazeStatus s);

  const HeadModel& model_;
  GazeControllerParams params_;
  TargetEstimator estimator_;
  ControlLaw control_;
  InverseKinematics ik_;
  KinematicsData kin_;
  CycleOutput out_;
  double last_capture_s_ = -1e300;
  bool lost_ = false;
};

}  // namespace gaze
