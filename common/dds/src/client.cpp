#include "gaze/dds/client.hpp"

#include "gaze/dds/convert.hpp"
#include "gaze/dds/service.hpp"

#include <unistd.h>

#include <chrono>
#include <cstring>
#include <stdexcept>
#include <thread>

namespace gaze {
namespace {

uint32_t default_client_id() {
  // Nonzero, different for each process and each start.
  const auto t = static_cast<uint64_t>(std::chrono::steady_clock::now().time_since_epoch().count());
  uint32_t id = static_cast<uint32_t>((static_cast<uint64_t>(::getpid()) << 16) ^ (t >> 10) ^ (t << 7));
  return id == 0 ? 1U : id;
}

double seconds_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

}  // namespace

const char* event_name(uint32_t type) {
  return type < static_cast<uint32_t>(kGazeEventTypeCount) ? to_string(static_cast<GazeEventType>(type)) : "UNKNOWN";
}

Client::Client(const GazeConfig& config, uint32_t client_id)
    : client_id_(client_id != 0 ? client_id : default_client_id()) {
  participant_ = std::make_unique<dds::Participant>("gaze_client", config.services.dds.domain_id, config.robot_id);
  const dds::SystemQos qos = dds::system_qos(config);
  goal_writer_ = std::make_unique<dds::Writer<gaze_msgs_GazeGoal>>(*participant_, dds::topic::kGoal, qos.goal);
  event_reader_ = std::make_unique<dds::Reader<gaze_msgs_GazeEvent>>(*participant_, dds::topic::kEvent, qos.event);
  dds::QosSpec st = qos.status;
  st.history_depth = 1;
  st.deadline_s = 0.0;  // a client is not a monitor: no deadline alarms of its own
  status_reader_ = std::make_unique<dds::Reader<gaze_msgs_ControllerStatus>>(*participant_, dds::topic::kStatus, st);
  waitset_ = dds::check(dds_create_waitset(participant_->id()), "dds_create_waitset");
  guard_ = dds::check(dds_create_guardcondition(participant_->id()), "dds_create_guardcondition");
  dds::check(dds_waitset_attach(waitset_, event_reader_->read_condition(), 1), "dds_waitset_attach");
  dds::check(dds_waitset_attach(waitset_, status_reader_->read_condition(), 2), "dds_waitset_attach");
  dds::check(dds_waitset_attach(waitset_, guard_, 3), "dds_waitset_attach");
  // Goal sequence numbers from the realtime clock in microseconds: they keep
  // increasing across runs of a client that reuses its id.
  last_seq_ = static_cast<uint64_t>(dds::now_ns() / 1000);
}

Client::~Client() = default;  // the participant deletes every entity

void Client::interrupt() { dds_set_guardcondition(guard_, true); }

void Client::pump(double timeout_s) {
  dds_attach_t hits[4];
  dds_waitset_wait(waitset_, hits, 4, timeout_s > 0.0 ? dds::seconds_to_ns(timeout_s) : 0);
  gaze_msgs_GazeEvent ev[16];
  dds_sample_info_t info[16];
  for (;;) {
    const int k = event_reader_->take(ev, info, 16);
    for (int i = 0; i < k; ++i) events_.push_back(ev[i]);
    if (k < 16) break;
  }
  if (status_reader_->take_newest(last_status_)) have_status_ = true;
}

bool Client::wait_for_controller(double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  while (seconds_since(t0) < timeout_s) {
    if (goal_writer_->matched() > 0 && have_status_) return true;
    pump(0.02);
    bool interrupted = false;
    dds_read_guardcondition(guard_, &interrupted);
    if (interrupted) return false;
  }
  return goal_writer_->matched() > 0 && have_status_;
}

uint64_t Client::send(GazeGoal g) {
  g.client_id = client_id_;
  last_seq_ = std::max(last_seq_ + 1, static_cast<uint64_t>(dds::now_ns() / 1000));
  g.goal_seq = last_seq_;
  gaze_msgs_GazeGoal s;
  dds::goal_to_idl(g, s);
  s.stamp_ns = dds::now_ns();
  if (!goal_writer_->write(s)) throw dds::DdsError("gaze::Client: writing the goal failed");
  return g.goal_seq;
}

namespace {
GazeGoal with(GoalMode m, const Client::Options& o) {
  GazeGoal g;
  g.mode = m;
  g.lock_mask = o.lock_mask;
  g.max_speed_radps = o.max_speed_radps;
  g.movement_time_s = o.movement_time_s;
  g.tolerance_rad = o.tolerance_rad;
  g.dwell_s = o.dwell_s;
  g.saccades = o.saccades;
  return g;
}
}  // namespace

uint64_t Client::look_at(const Eigen::Vector3d& p, const Options& o, GoalFrame frame) {
  GazeGoal g = with(GoalMode::kLookAtPoint, o);
  g.point_m = p;
  g.frame = frame;
  return send(g);
}

uint64_t Client::look_at_angles(double pan, double tilt, bool relative, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtAngles, o);
  g.angles_rad = Eigen::Vector2d(pan, tilt);
  g.relative = relative;
  return send(g);
}

uint64_t Client::look_at_pixel(double u, double v, double depth, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtPixel, o);
  g.pixel_px = {u, v, 0.0, 0.0};
  g.depth_m = depth;
  return send(g);
}

uint64_t Client::look_at_stereo_pixels(double ul, double vl, double ur, double vr, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtPixel, o);
  g.stereo = true;
  g.pixel_px = {ul, vl, ur, vr};
  return send(g);
}

uint64_t Client::track(uint32_t id, const Options& o) {
  GazeGoal g = with(GoalMode::kTrackTarget, o);
  g.target_id = id;
  return send(g);
}

uint64_t Client::hold(const Options& o) { return send(with(GoalMode::kHold, o)); }
uint64_t Client::home(const Options& o) { return send(with(GoalMode::kHome, o)); }
uint64_t Client::relax() { return send(with(GoalMode::kRelax, Options{})); }

Client::Result Client::wait_for(uint64_t seq, double timeout_s, bool until_done) {
  const auto t0 = std::chrono::steady_clock::now();
  Result r;
  for (;;) {
    while (!events_.empty()) {
      const gaze_msgs_GazeEvent e = events_.front();
      events_.pop_front();
      if (e.client_id != client_id_ || e.goal_seq != seq) continue;
      r.text = e.text;
      r.error_rad = e.error_rad;
      r.reason = static_cast<GoalRejectReason>(e.reason < static_cast<uint32_t>(kGoalRejectReasonCount) ? e.reason : 0);
      switch (static_cast<GazeEventType>(e.type)) {
        case GazeEventType::kGoalRejected: r.outcome = Outcome::kRejected; return r;
        case GazeEventType::kGoalPreempted: r.outcome = Outcome::kPreempted; return r;
        case GazeEventType::kGoalAccepted:
          if (!until_done) {
            r.outcome = Outcome::kAccepted;
            return r;
          }
          break;
        case GazeEventType::kMotionDone: r.outcome = Outcome::kDone; return r;
        default: break;
      }
    }
    const double left = timeout_s - seconds_since(t0);
    if (left <= 0.0) {
      r.outcome = Outcome::kTimeout;
      return r;
    }
    pump(std::min(left, 0.05));
    bool interrupted = false;
    dds_read_guardcondition(guard_, &interrupted);
    if (interrupted) {
      r.outcome = Outcome::kTimeout;
      r.text = "interrupted";
      return r;
    }
  }
}

Client::Result Client::wait_accepted(uint64_t seq, double timeout_s) { return wait_for(seq, timeout_s, false); }
Client::Result Client::wait_motion_done(uint64_t seq, double timeout_s) { return wait_for(seq, timeout_s, true); }

bool Client::status(gaze_msgs_ControllerStatus& out, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  have_status_ = false;
  while (!have_status_ && seconds_since(t0) < timeout_s) pump(0.02);
  if (have_status_) out = last_status_;
  return have_status_;
}

bool Client::next_event(gaze_msgs_GazeEvent& out, double timeout_s) {
  const auto t0 = std::chrono::steady_clock::now();
  while (events_.empty()) {
    const double left = timeout_s - seconds_since(t0);
    if (left <= 0.0) return false;
    pump(std::min(left, 0.05));
    bool interrupted = false;
    dds_read_guardcondition(guard_, &interrupted);
    if (interrupted) return false;
  }
  out = events_.front();
  events_.pop_front();
  return true;
}

}  // namespace gaze
