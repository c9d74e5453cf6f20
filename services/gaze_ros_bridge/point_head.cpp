#include "point_head.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <random>

namespace gaze::ros_bridge {

namespace {

// A service endpoint as rmw_cyclonedds makes one (rmw_qos_profile_services_default:
// reliable, volatile, keep last 10; XCDR1; no partition), with the
// "serviceid=<hex>;" USER_DATA that pairs a request reader with its reply
// writer for a client's rmw_service_server_is_available.
dds_entity_t service_endpoint(dds::Participant& p, const dds_topic_descriptor_t* desc, const std::string& topic,
                              bool writer, const std::string& serviceid) {
  dds::QosSpec spec;
  spec.reliable = true;
  spec.history_depth = 10;
  dds_qos_t* qos = dds::make_qos(spec);
  const dds_data_representation_id_t xcdr1[] = {DDS_DATA_REPRESENTATION_XCDR1};
  dds_qset_data_representation(qos, 1, xcdr1);
  const std::string ud = "serviceid=" + serviceid + ";";
  dds_qset_userdata(qos, ud.data(), ud.size());
  const dds_entity_t t = p.topic(desc, topic.c_str());
  const dds_entity_t e = writer ? dds_create_writer(p.id(), t, qos, nullptr) : dds_create_reader(p.id(), t, qos, nullptr);
  dds_delete_qos(qos);
  return dds::check(e, ((writer ? "dds_create_writer " : "dds_create_reader ") + topic).c_str());
}

std::string random_hex16() {
  std::random_device rd;
  char buf[33];
  for (int i = 0; i < 16; ++i) std::snprintf(buf + 2 * i, 3, "%02x", static_cast<unsigned>(rd() & 0xff));
  return std::string(buf, 32);
}

std::string uuid_text(const uint8_t* u) {
  char buf[40];
  std::snprintf(buf, sizeof buf, "%02x%02x%02x%02x-%02x%02x-%02x%02x-%02x%02x-%02x%02x%02x%02x%02x%02x", u[0], u[1], u[2], u[3],
                u[4], u[5], u[6], u[7], u[8], u[9], u[10], u[11], u[12], u[13], u[14], u[15]);
  return buf;
}

const char* status_text(uint8_t s) {
  static const char* const kText[] = {"UNKNOWN", "ACCEPTED", "EXECUTING", "CANCELING", "SUCCEEDED", "CANCELED", "ABORTED"};
  return s < 7 ? kText[s] : "?";
}

template <typename T, typename F>
void take_each(dds_entity_t reader, F&& f) {
  for (;;) {
    void* ptrs[1] = {nullptr};
    dds_sample_info_t si;
    if (dds_take(reader, ptrs, &si, 1, 1) <= 0) return;
    if (si.valid_data) f(*static_cast<const T*>(ptrs[0]));
    dds_return_loan(reader, ptrs, 1);
  }
}

}  // namespace

std::string check_pointing_axis(const std::string& pointing_frame, const Eigen::Vector3d& axis,
                                const std::string& camera_link) {
  if (!axis.allFinite()) return "pointing_axis is not finite";
  const double n = axis.norm();
  if (n < 1e-9) return "";  // unset: the camera's optical axis
  const Eigen::Vector3d a = axis / n;
  if ((pointing_frame.empty() || pointing_frame == camera_link) && (a - Eigen::Vector3d::UnitX()).norm() < 1e-3) return "";
  if (pointing_frame == camera_link + "_optical_frame" && (a - Eigen::Vector3d::UnitZ()).norm() < 1e-3) return "";
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "pointing_axis (%.3f, %.3f, %.3f) in '%s': this head points its camera's optical axis: '%s' (1, 0, 0) "
                "or '%s_optical_frame' (0, 0, 1)",
                axis.x(), axis.y(), axis.z(), pointing_frame.c_str(), camera_link.c_str(), camera_link.c_str());
  return buf;
}

PointHeadServer::PointHeadServer(dds::Participant& p, const std::string& ns, const GazeConfig& cfg,
                                 const std::vector<UrdfTreeJoint>& tree, Client& client)
    : cfg_(cfg),
      ns_(ns),
      tree_(tree),
      client_(client),
      feedback_(p, &control_msgs_action_dds__PointHead_FeedbackMessage__desc,
                "rt/" + ns + "/point_head/_action/feedback", RosQosKind::kDefault),
      status_(p, &action_msgs_msg_dds__GoalStatusArray__desc, "rt/" + ns + "/point_head/_action/status",
              RosQosKind::kLatchedLatest) {
  for (const Joint& j : cfg.head->joints()) names_.push_back(j.name);
  const std::string base = ns + "/point_head/_action/";
  struct Svc {
    const char* name;
    const dds_topic_descriptor_t *rq, *rr;
    dds_entity_t *reader, *writer;
  };
  const Svc svcs[] = {
      {"send_goal", &control_msgs_action_dds__PointHead_SendGoal_Request__desc,
       &control_msgs_action_dds__PointHead_SendGoal_Response__desc, &send_rq_, &send_rr_},
      {"cancel_goal", &action_msgs_srv_dds__CancelGoal_Request__desc, &action_msgs_srv_dds__CancelGoal_Response__desc,
       &cancel_rq_, &cancel_rr_},
      {"get_result", &control_msgs_action_dds__PointHead_GetResult_Request__desc,
       &control_msgs_action_dds__PointHead_GetResult_Response__desc, &result_rq_, &result_rr_}};
  for (const Svc& s : svcs) {
    const std::string id = random_hex16();
    *s.reader = service_endpoint(p, s.rq, "rq/" + base + s.name + "Request", false, id);
    *s.writer = service_endpoint(p, s.rr, "rr/" + base + s.name + "Reply", true, id);
  }
  goals_.reserve(kMaxGoals + 1);
  publish_status();
}

PointHeadServer::~PointHeadServer() {
  for (dds_entity_t e : {send_rq_, send_rr_, cancel_rq_, cancel_rr_, result_rq_, result_rr_}) {
    if (e > 0) dds_delete(e);
  }
}

void PointHeadServer::attach(dds_entity_t waitset) {
  for (dds_entity_t r : {send_rq_, cancel_rq_, result_rq_}) {
    dds::check(dds_waitset_attach(waitset, dds_create_readcondition(r, DDS_ANY_STATE), 0), "dds_waitset_attach");
  }
}

PointHeadServer::Goal* PointHeadServer::find(const uint8_t uuid[16]) {
  for (Goal& g : goals_) {
    if (std::memcmp(g.uuid.data(), uuid, 16) == 0) return &g;
  }
  return nullptr;
}

PointHeadServer::Goal* PointHeadServer::find_seq(uint64_t seq) {
  for (Goal& g : goals_) {
    if (seq != 0 && g.seq == seq) return &g;
  }
  return nullptr;
}

void PointHeadServer::poll(const std::vector<double>& q_rad, int64_t now_mono_ns) {
  take_send_goal(q_rad, now_mono_ns);
  take_cancel(now_mono_ns);
  take_get_result();
  for (Goal& g : goals_) {
    if (!g.answered && now_mono_ns - g.sent_mono_ns > 1'000'000'000) {
      spdlog::warn("point_head goal {}: no answer from the controller within 1 s: not accepted", uuid_text(g.uuid.data()));
      ++c_.refused;
      answer_send_goal(g, false);
      finish(g, kAborted);
    }
  }
}

void PointHeadServer::take_send_goal(const std::vector<double>& q_rad, int64_t now_mono_ns) {
  take_each<control_msgs_action_dds__PointHead_SendGoal_Request_>(send_rq_, [&](const auto& rq) {
    ++c_.goals;
    if (goals_.size() >= kMaxGoals) {  // forget the oldest finished one
      const auto it = std::find_if(goals_.begin(), goals_.end(), [this](const Goal& g) { return terminal(g); });
      if (it != goals_.end()) goals_.erase(it);
    }
    Goal& g = goals_.emplace_back();
    std::memcpy(g.uuid.data(), rq.goal_id.uuid, 16);
    g.send_goal = {rq.request_guid, rq.request_seq};
    g.sent_mono_ns = now_mono_ns;
    to_ros_time(dds::now_ns(), g.stamp);
    const auto& goal = rq.goal;
    const std::string pointing_frame = goal.pointing_frame != nullptr ? goal.pointing_frame : "";
    std::string why = check_pointing_axis(
        pointing_frame, Eigen::Vector3d(goal.pointing_axis.x, goal.pointing_axis.y, goal.pointing_axis.z), cfg_.model.camera_link);
    const LookAtGoal target = look_at_goal(goal.target, tree_, cfg_.model.base_link, names_, q_rad);
    const double min_duration_s = goal.min_duration.sec + goal.min_duration.nanosec * 1e-9;
    if (why.empty() && !target.ok) why = target.why;
    if (why.empty() && !(std::isfinite(goal.max_velocity) && goal.max_velocity >= 0.0)) {
      why = "max_velocity " + std::to_string(goal.max_velocity) + " rad/s: expected >= 0 (0: the controller's limit)";
    }
    if (why.empty() && !(goal.min_duration.sec >= 0 && min_duration_s <= 60.0)) {
      why = "min_duration " + std::to_string(min_duration_s) + " s: expected 0 to 60 s";
    }
    GoalOptions o;
    o.max_speed_radps = goal.max_velocity;
    o.movement_time_s = min_duration_s;
    if (why.empty()) g.seq = client_.look_at(target.point_m, o, target.frame);
    if (why.empty() && g.seq == 0) why = client_.error();
    if (!why.empty()) {
      ++c_.refused;
      spdlog::warn("point_head goal {} refused: {} (the head does not move)", uuid_text(g.uuid.data()), why);
      answer_send_goal(g, false);
      g.status = kAborted;
      return;
    }
    spdlog::info("point_head goal {}: gaze goal {} LOOK_AT_POINT ({:.3f}, {:.3f}, {:.3f}) m, max {:.2f} rad/s, {:.2f} s",
                 uuid_text(g.uuid.data()), g.seq, target.point_m.x(), target.point_m.y(), target.point_m.z(),
                 goal.max_velocity, min_duration_s);
  });
}

void PointHeadServer::answer_send_goal(Goal& g, bool accepted) {
  if (g.answered) return;
  g.answered = true;
  g.accepted = accepted;
  control_msgs_action_dds__PointHead_SendGoal_Response_ r{};
  r.request_guid = g.send_goal.guid;
  r.request_seq = g.send_goal.seq;
  r.accepted = accepted;
  r.stamp = g.stamp;
  dds_write(send_rr_, &r);
}

void PointHeadServer::on_event(const Event& e, int64_t now_mono_ns) {
  (void)now_mono_ns;
  // A goal of another application took the head: ours in force ends.
  if (e.type == GazeEventType::kGoalAccepted && !e.is_mine() && active_seq_ != 0) {
    if (Goal* g = find_seq(active_seq_)) finish(*g, kAborted);
    active_seq_ = 0;
    return;
  }
  if (!e.is_mine()) return;
  Goal* g = find_seq(e.goal_seq);
  if (g == nullptr) return;  // a look_at topic goal, not an action's
  switch (e.type) {
    case GazeEventType::kGoalAccepted:
      if (active_seq_ != 0 && active_seq_ != g->seq) {
        if (Goal* old = find_seq(active_seq_)) finish(*old, kAborted);  // preempted by the newer goal
      }
      active_seq_ = g->seq;
      ++c_.accepted;
      answer_send_goal(*g, true);
      g->status = kExecuting;
      publish_status();
      break;
    case GazeEventType::kGoalRejected:
      ++c_.refused;
      spdlog::warn("point_head goal {} refused by the controller: {} (the head does not move)", uuid_text(g->uuid.data()),
                   e.text);
      answer_send_goal(*g, false);
      finish(*g, kAborted);
      break;
    case GazeEventType::kMotionDone:
      if (g->status == kExecuting) finish(*g, kSucceeded);
      if (active_seq_ == g->seq) active_seq_ = 0;
      break;
    case GazeEventType::kGoalPreempted:
      finish(*g, kAborted);
      if (active_seq_ == g->seq) active_seq_ = 0;
      break;
    default: break;
  }
}

void PointHeadServer::finish(Goal& g, Status s) {
  if (terminal(g)) return;
  g.status = s;
  if (s == kSucceeded) ++c_.succeeded;
  if (s == kAborted) ++c_.aborted;
  if (s == kCanceled) ++c_.canceled;
  spdlog::info("point_head goal {}: {}", uuid_text(g.uuid.data()), status_text(s));
  for (const Header& h : g.results) reply_result(h, s);
  g.results.clear();
  publish_status();
}

void PointHeadServer::on_status(const gaze_msgs_ControllerStatus& s) {
  if (active_seq_ == 0 || s.goal_client_id != client_.client_id() || s.goal_seq != active_seq_) return;
  const Goal* g = find_seq(active_seq_);
  if (g == nullptr || g->status != kExecuting) return;
  control_msgs_action_dds__PointHead_FeedbackMessage_ f{};
  std::memcpy(f.goal_id.uuid, g->uuid.data(), 16);
  f.feedback.pointing_angle_error = s.goal_error_rad;
  if (feedback_.write(&f)) ++c_.feedback;
}

void PointHeadServer::take_cancel(int64_t now_mono_ns) {
  (void)now_mono_ns;
  take_each<action_msgs_srv_dds__CancelGoal_Request_>(cancel_rq_, [&](const auto& rq) {
    static const uint8_t kZero[16] = {};
    const bool all = std::memcmp(rq.goal_info.goal_id.uuid, kZero, 16) == 0;
    std::vector<action_msgs_msg_dds__GoalInfo_> canceling;
    uint8_t code = 0;  // ERROR_NONE
    Goal* one = all ? nullptr : find(rq.goal_info.goal_id.uuid);
    if (!all && one == nullptr) code = 2;                  // ERROR_UNKNOWN_GOAL_ID
    if (!all && one != nullptr && terminal(*one)) code = 3;  // ERROR_GOAL_TERMINATED
    for (Goal& g : goals_) {
      if (terminal(g) || !g.answered || (!all && &g != one)) continue;
      action_msgs_msg_dds__GoalInfo_ info{};
      std::memcpy(info.goal_id.uuid, g.uuid.data(), 16);
      info.stamp = g.stamp;
      canceling.push_back(info);
      if (g.seq == active_seq_) {
        client_.hold();  // the head stays where it is
        active_seq_ = 0;
      }
      finish(g, kCanceled);
    }
    action_msgs_srv_dds__CancelGoal_Response_ r{};
    r.request_guid = rq.request_guid;
    r.request_seq = rq.request_seq;
    r.return_code = code;
    r.goals_canceling._buffer = canceling.empty() ? nullptr : canceling.data();
    r.goals_canceling._length = r.goals_canceling._maximum = static_cast<uint32_t>(canceling.size());
    dds_write(cancel_rr_, &r);
    spdlog::info("point_head cancel ({}): {} goal(s) canceled, return code {}",
                 all ? "all" : uuid_text(rq.goal_info.goal_id.uuid), canceling.size(), code);
  });
}

void PointHeadServer::take_get_result() {
  take_each<control_msgs_action_dds__PointHead_GetResult_Request_>(result_rq_, [&](const auto& rq) {
    Goal* g = find(rq.goal_id.uuid);
    const Header h{rq.request_guid, rq.request_seq};
    if (g == nullptr) {
      reply_result(h, kUnknown);
    } else if (terminal(*g)) {
      reply_result(h, g->status);
    } else {
      g->results.push_back(h);  // answered when it ends
    }
  });
}

void PointHeadServer::reply_result(const Header& h, Status s) {
  control_msgs_action_dds__PointHead_GetResult_Response_ r{};
  r.request_guid = h.guid;
  r.request_seq = h.seq;
  r.status = s;
  dds_write(result_rr_, &r);
}

void PointHeadServer::publish_status() {
  std::vector<action_msgs_msg_dds__GoalStatus_> list;
  for (const Goal& g : goals_) {
    if (!g.accepted) continue;  // refused, or not answered yet: never in the array (rcl_action's way)
    action_msgs_msg_dds__GoalStatus_ st{};
    std::memcpy(st.goal_info.goal_id.uuid, g.uuid.data(), 16);
    st.goal_info.stamp = g.stamp;
    st.status = g.status;
    list.push_back(st);
  }
  action_msgs_msg_dds__GoalStatusArray_ a{};
  a.status_list._buffer = list.empty() ? nullptr : list.data();
  a.status_list._length = a.status_list._maximum = static_cast<uint32_t>(list.size());
  status_.write(&a);
}

}  // namespace gaze::ros_bridge
