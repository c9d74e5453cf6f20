#include "gaze/gaze_controller.hpp"

namespace gaze {

const char* to_string(GazeStatus s) {
  switch (s) {
    case GazeStatus::kWaitingForTarget: return "WAITING_FOR_TARGET";
    case GazeStatus::kTracking: return "TRACKING";
    case GazeStatus::kCoasting: return "COASTING";
    case GazeStatus::kTargetLost: return "TARGET_LOST";
    case GazeStatus::kNoJointState: return "NO_JOINT_STATE";
  }
  return "UNKNOWN";
}

const char* describe(GazeStatus s) {
  switch (s) {
    case GazeStatus::kWaitingForTarget: return "no target observation received yet; head held still";
    case GazeStatus::kTracking: return "tracking the target with fresh observations";
    case GazeStatus::kCoasting: return "observations missing; following the predicted target motion";
    case GazeStatus::kTargetLost: return "observations missing for longer than the coast time; gaze held still";
    case GazeStatus::kNoJointState: return "joint state missing or invalid; no motion commanded";
  }
  return "unknown status";
}

GazeController::GazeController(const HeadModel& model, const GazeControllerParams& params)
    : model_(model),
      params_(params),
      estimator_(params.estimator),
      control_(params.control),
      ik_(model, params.ik) {
  out_.qd_cmd_radps = VecJ::Zero(model.dof());
  out_.ik = ik_.last();
  kin_.J.resize(2, model.dof());
}

MeasurementVerdict GazeController::add_measurement(const Measurement& m, double now_s) {
  const MeasurementVerdict v = estimator_.add_measurement(m, now_s);
  if (v == MeasurementVerdict::kFused) {
    last_capture_s_ = m.capture_time_s;
    lost_ = false;
  }
  return v;
}

void GazeController::no_motion(GazeStatus s) {
  out_.status = s;
  out_.qd_cmd_radps.setZero(model_.dof());
  ik_.reset();  // the next motion starts from rest: no stale velocity weights
}

const CycleOutput& GazeController::step(const CycleInput& in) {
  const int n = model_.dof();
  out_.observation_age_s = in.t_s - last_capture_s_;  // reported in every status
  if (!in.joint_state_valid || in.q_rad.size() != n || !in.q_rad.allFinite()) {
    no_motion(GazeStatus::kNoJointState);
    return out_;
  }
  kinematics(model_, in.q_rad, kin_);
  out_.control.theta_rad = kin_.theta_rad;
  if (!estimator_.initialised()) {
    no_motion(lost_ ? GazeStatus::kTargetLost : GazeStatus::kWaitingForTarget);
    return out_;
  }
  if (out_.observation_age_s > params_.supervisor.coast_s) {
    // Lost: hold the gaze, and start a fresh track when the target returns so
    // that a stale velocity estimate cannot make the head jump.
    estimator_.reset();
    lost_ = true;
    no_motion(GazeStatus::kTargetLost);
    return out_;
  }
  estimator_.predict_to(in.t_s);
  out_.estimate_m = estimator_.estimate_m();
  out_.prediction_m = estimator_.prediction_m();
  out_.control = control_.step(kin_.theta_rad, kin_.p_m, out_.estimate_m, out_.prediction_m);
  out_.ik = ik_.step(in.q_rad, kin_.J, out_.control.theta_dot_radps);
  out_.qd_cmd_radps = out_.ik.qd_radps;
  // Coasting: measurements are older than one camera period plus latency.
  out_.status = out_.observation_age_s > params_.supervisor.stale_after_s ? GazeStatus::kCoasting : GazeStatus::kTracking;
  return out_;
}

}  // namespace gaze
