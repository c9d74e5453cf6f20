#include "controller_service.hpp"

#include "gaze/dds/convert.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/topics.hpp"

#include <atomic>

namespace gaze::controller_service {
namespace {

using dds::now_ns;
using service::monotonic_ns;

// The arrival of the newest joint state on this process's clocks, stamped in
// Cyclone's receive thread (no hand-off).
std::atomic<int64_t> g_js_arrival_mono{0}, g_js_arrival_rt{0};
void on_joint_state(dds_entity_t, void*) {
  g_js_arrival_mono.store(monotonic_ns(), std::memory_order_relaxed);
  g_js_arrival_rt.store(now_ns(), std::memory_order_relaxed);
}

dds::QosSpec command_qos(const dds::SystemQos& q, int strength) {
  dds::QosSpec c = q.command;
  c.ownership_strength = strength;
  return c;
}

}  // namespace

namespace topic = dds::topic;

ControllerDds::ControllerDds(const GazeConfig& cfg, int strength)
    : id_(static_cast<uint32_t>(cfg.services.controller.controller_id)),
      qos_(dds::system_qos(cfg)),
      participant_("gaze_controller", cfg.services.dds.domain_id, cfg.robot_id),
      obs_reader_(participant_, topic::kObservation, qos_.observation),
      js_reader_(participant_, topic::kJointState, qos_.joint_state, on_joint_state, nullptr),
      cmd_writer_(participant_, topic::kJointCommand, command_qos(qos_, strength)),
      status_writer_(participant_, topic::kStatus, qos_.status),
      health_writer_(participant_, topic::kHealth, qos_.health),
      goal_reader_(participant_, topic::kGoal, qos_.goal),
      event_writer_(participant_, topic::kEvent, qos_.event),
      bm_reader_(participant_, topic::kBaseMotion, qos_.base_motion),
      // The servo's apply records of this controller's commands: their wait
      // for the servo tick steers this cycle's phase (ServoPhaseAligner).
      apply_reader_(participant_, topic::kServoApply, qos_.servo_apply),
      shutdown_(participant_),
      endpoints_{&obs_reader_.counters(),  &js_reader_.counters(),   &cmd_writer_.counters(), &status_writer_.counters(),
                 &goal_reader_.counters(), &event_writer_.counters(), &bm_reader_.counters()} {}

void ControllerDds::write_event(const GazeEvent& e, int64_t stamp_rt_ns) {
  dds::event_to_idl(e, stamp_rt_ns, ++event_seq_, id_, event_);
  event_writer_.write(event_);
}

namespace {
// Every sample of a reader, a batch of `batch` at a time (taken at rx on
// both clocks); offer(sample, info, rx_rt, rx_mono) false counts it rejected.
template <class T, class Offer>
void take_all(dds::Reader<T>& reader, T* buf, dds_sample_info_t* info, int batch, Offer&& offer) {
  for (;;) {
    const int k = reader.take(buf, info, batch);
    const int64_t rx = now_ns();
    const int64_t rx_mono = monotonic_ns();
    for (int i = 0; i < k; ++i) {
      if (!offer(buf[i], info[i], rx, rx_mono)) reader.counters().rejected.fetch_add(1);
    }
    if (k < batch) break;
  }
}
}  // namespace

void ControllerDds::take_observations(ControllerNode& node) {
  take_all(obs_reader_, obs_, info_, 16, [&](const auto& o, const dds_sample_info_t& in, int64_t rx, int64_t rx_mono) {
    return node.offer_observation(dds::observation_from_idl(o, in.publication_handle, rx, rx_mono));
  });
}

void ControllerDds::take_joint_states(ControllerNode& node) {
  // Every sample checked; the newest valid one is used, fresh by its arrival
  // on the monotonic clock (stamped by the listener).
  const int64_t arrival = g_js_arrival_mono.load(std::memory_order_relaxed);
  const int64_t arrival_rt = g_js_arrival_rt.load(std::memory_order_relaxed);
  take_all(js_reader_, js_, info_, 8, [&](const auto& j, const dds_sample_info_t& in, int64_t, int64_t) {
    return node.offer_joint_state(dds::joint_state_from_idl(j, in.publication_handle), arrival, arrival_rt);
  });
  node.set_joint_state_writers_alive(js_reader_.counters().alive_writers.load());
}

void ControllerDds::take_base_motion(ControllerNode& node) {
  take_all(bm_reader_, bm_, info_, 16, [&](const auto& b, const dds_sample_info_t&, int64_t rx, int64_t rx_mono) {
    return node.offer_base_motion(dds::base_motion_from_idl(b, rx, rx_mono));
  });
}

void ControllerDds::take_goals(ControllerNode& node) {
  // At most one history's worth (16) a cycle, each answered by an event.
  const int k = goal_reader_.take(goals_, info_, 16);
  for (int i = 0; i < k; ++i) {
    if (!node.offer_goal(dds::goal_from_idl(goals_[i]))) goal_reader_.counters().rejected.fetch_add(1);
  }
}

void ControllerDds::take_inputs(ControllerNode& node) {
  take_observations(node);
  take_joint_states(node);
  take_base_motion(node);
  GazeEvent e;
  int64_t stamp = 0;
  while (node.pop_intrusion_event(e, stamp)) write_event(e, stamp);
  take_goals(node);
}

void ControllerDds::publish_command(ControllerNode& node) {
  const int64_t s0 = monotonic_ns();
  const int64_t rt = now_ns();
  const int64_t s1 = monotonic_ns();
  dds::command_to_idl(node.stamp_command(s0, rt, s1), cmd_);
  cmd_writer_.write(cmd_);
}

void ControllerDds::take_applies(ControllerNode& node) {
  for (int k; (k = apply_reader_.take(applies_, info_, 16)) > 0;) {
    for (int i = 0; i < k; ++i) node.offer_servo_apply(dds::servo_apply_from_idl(applies_[i]));
    if (k < 16) break;
  }
}

void ControllerDds::publish_cycle(ControllerNode& node, const CycleReport& r) {
  dds::status_to_idl(r.status, status_);
  status_writer_.write(status_);
  GazeEvent e;
  int64_t stamp = 0;
  while (node.pop_event(e, stamp)) write_event(e, stamp);
  if (r.health_due) {
    dds::fill_health(health_, "gaze_controller", id_, r.health_text, endpoints_);
    health_writer_.write(health_);
  }
}

void ControllerDds::publish_final(ControllerNode& node) {
  // Last word: a zero command, so that the servos stop at once (they would
  // also stop on the lease/lifespan), and the final health.
  dds::command_to_idl(node.final_command(now_ns()), cmd_);
  cmd_writer_.write(cmd_);
  cmd_writer_.close();  // gone, not a lost lease, for the servo gateway and a standby's ownership
  dds::fill_health(health_, "gaze_controller", id_, node.intrusion() ? "stopped: INTRUSION" : "stopped", endpoints_);
  health_writer_.write(health_);
}

}  // namespace gaze::controller_service
