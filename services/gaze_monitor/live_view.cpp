#include "live_view.hpp"

#include "recorder.hpp"
#include "report.hpp"
#include "gaze/dds/net_security.hpp"
#include "gaze/gaze_controller.hpp"
#include "sqlite.hpp"

#include <nlohmann/json.hpp>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <filesystem>
#include <map>
#include <stdexcept>

namespace gaze::monitor {
namespace {

constexpr double kDeg = 180.0 / 3.14159265358979323846;

template <size_t N>
void copy_text(char (&dst)[N], const char* src, size_t max_len) {
  const size_t n = std::min(strnlen(src, max_len), N - 1);
  std::memcpy(dst, src, n);
  dst[n] = '\0';
}

// The value whose name(value) is `name` (0 if none): the recording keeps names.
uint32_t index_named(const char* (*name)(uint32_t), int n, const std::string& text) {
  for (int k = 0; k < n; ++k) {
    if (text == name(static_cast<uint32_t>(k))) return static_cast<uint32_t>(k);
  }
  return 0;
}

// NaN and infinities are no JSON numbers: null.
nlohmann::json num(double v) { return std::isfinite(v) ? nlohmann::json(v) : nlohmann::json(nullptr); }

}  // namespace

LiveView::LiveView(size_t capacity, std::vector<ViewJoint> joints, std::string mode)
    : ring_(std::max<size_t>(capacity, 1)), joints_(std::move(joints)), mode_(std::move(mode)) {}

void LiveView::add_cycle(const ViewCycle& c) {
  std::lock_guard lock(mutex_);
  ViewCycle& slot = ring_[(next_seq_ - 1) % ring_.size()];
  slot = c;
  slot.seq = next_seq_++;
}

void LiveView::health(const gaze_msgs_ServiceHealth& h, int64_t receive_ns, int64_t receive_mono_ns) {
  std::lock_guard lock(mutex_);
  auto same = [&h](const Service& s) {
    return s.used && s.instance == h.instance_id && std::strncmp(s.name, h.service, sizeof s.name) == 0;
  };
  auto it = std::find_if(services_.begin(), services_.end(), same);
  if (it == services_.end()) it = std::find_if(services_.begin(), services_.end(), [](const Service& s) { return !s.used; });
  // A new (service, instance) with every slot taken: the one silent longest gives way.
  if (it == services_.end()) {
    it = std::min_element(services_.begin(), services_.end(),
                          [](const Service& a, const Service& b) { return a.receive_mono_ns < b.receive_mono_ns; });
  }
  Service* slot = &*it;
  if (!same(*slot)) {
    *slot = Service{};
    slot->used = true;
    copy_text(slot->name, h.service, sizeof h.service);
    slot->instance = h.instance_id;
  }
  copy_text(slot->state, h.state, sizeof h.state);
  slot->stamp_ns = h.stamp_ns;
  slot->receive_ns = receive_ns;
  slot->receive_mono_ns = receive_mono_ns;
  ++slot->samples;
  slot->n_topics = std::min<uint32_t>(h.n_topics, gaze_msgs_MAX_HEALTH_TOPICS);
  for (uint32_t i = 0; i < slot->n_topics; ++i) slot->topics[i] = h.topics[i];
}

void LiveView::qos_event(int64_t time_ns, const std::string& service, uint32_t instance, const std::string& topic,
                         const char* counter, int64_t old_value, int64_t new_value) {
  std::lock_guard lock(mutex_);
  Event& e = events_[events_total_ % events_.size()];
  ++events_total_;
  e.time_ns = time_ns;
  copy_text(e.service, service.c_str(), service.size());
  e.instance = instance;
  copy_text(e.topic, topic.c_str(), topic.size());
  copy_text(e.counter, counter, std::strlen(counter));
  e.old_value = old_value;
  e.new_value = new_value;
}

void LiveView::gaze_event(const gaze_msgs_GazeEvent& e) {
  std::lock_guard lock(mutex_);
  GoalEvent& g = goal_events_[goal_events_total_ % goal_events_.size()];
  ++goal_events_total_;
  g.stamp_ns = e.stamp_ns;
  g.controller_id = e.controller_id;
  g.type = static_cast<uint32_t>(e.type);
  g.client_id = e.client_id;
  g.goal_seq = e.goal_seq;
  g.mode = static_cast<uint32_t>(e.mode);
  g.reason = e.reason;
  g.target_id = e.target_id;
  g.error_deg = e.error_rad * kDeg;
  copy_text(g.text, e.text, sizeof e.text);
}

void LiveView::totals(uint64_t cycles, uint64_t incomplete, uint64_t deadline_missed, uint64_t liveliness_lost) {
  std::lock_guard lock(mutex_);
  cycles_ = cycles;
  incomplete_ = incomplete;
  deadline_missed_ = deadline_missed;
  liveliness_lost_ = liveliness_lost;
}

std::string LiveView::info_json() const {
  nlohmann::json j;
  j["mode"] = mode_;
  j["capacity"] = ring_.size();
  j["down_after_s"] = kDownAfterS;
  nlohmann::json joints = nlohmann::json::array();
  for (const ViewJoint& v : joints_) joints.push_back({{"name", v.name}, {"min_deg", v.q_min_deg}, {"max_deg", v.q_max_deg}});
  j["joints"] = joints;
  nlohmann::json names = nlohmann::json::array();
  for (int k = 0; k < kGazeStatusCount; ++k) names.push_back(to_string(static_cast<GazeStatus>(k)));
  j["status_names"] = names;
  j["latency_stages"] = {"capture->publish", "publish->controller", "controller->command", "command->servo receive",
                         "servo receive->apply"};
  return j.dump();
}

std::string LiveView::state_json(uint64_t since, int64_t now_ns, int64_t now_mono_ns) const {
  // The copy under the lock; the serialisation (allocating) outside it.
  thread_local std::vector<ViewCycle> cycles;
  thread_local std::vector<Service> services;
  std::vector<Event> events;
  std::vector<GoalEvent> goal_events;
  uint64_t goal_events_total = 0;
  ViewCycle newest;  // the goal in force: the newest cycle's, whatever `since`
  bool have_newest = false;
  uint64_t totals[4];
  uint64_t events_total = 0;
  {
    std::lock_guard lock(mutex_);
    cycles.clear();
    const uint64_t last = next_seq_ - 1;
    const uint64_t first = std::max<uint64_t>({since + 1, last >= ring_.size() ? last - ring_.size() + 1 : 1});
    for (uint64_t s = first; s <= last; ++s) cycles.push_back(ring_[(s - 1) % ring_.size()]);
    services.assign(services_.begin(), services_.end());
    events_total = events_total_;
    const uint64_t n = std::min<uint64_t>(events_total_, events_.size());
    for (uint64_t k = events_total_ - n; k < events_total_; ++k) events.push_back(events_[k % events_.size()]);
    have_newest = next_seq_ > 1;
    if (have_newest) newest = ring_[(next_seq_ - 2) % ring_.size()];
    goal_events_total = goal_events_total_;
    const uint64_t ng = std::min<uint64_t>(goal_events_total_, goal_events_.size());
    for (uint64_t k = goal_events_total_ - ng; k < goal_events_total_; ++k) {
      goal_events.push_back(goal_events_[k % goal_events_.size()]);
    }
    totals[0] = cycles_;
    totals[1] = incomplete_;
    totals[2] = deadline_missed_;
    totals[3] = liveliness_lost_;
  }
  nlohmann::json j;
  j["mode"] = mode_;
  j["now_ns"] = now_ns;
  j["cycles_total"] = totals[0];
  j["cycles_incomplete"] = totals[1];
  j["deadline_missed"] = totals[2];
  j["liveliness_lost"] = totals[3];
  j["last_seq"] = cycles.empty() ? since : cycles.back().seq;
  // Columns, as uPlot takes them.
  nlohmann::json c;
  auto col = [&](const char* name, auto get) {
    nlohmann::json a = nlohmann::json::array();
    for (const ViewCycle& v : cycles) a.push_back(get(v));
    c[name] = std::move(a);
  };
  col("seq", [](const ViewCycle& v) { return nlohmann::json(v.seq); });
  col("t", [](const ViewCycle& v) { return nlohmann::json(static_cast<double>(v.time_ns) * 1e-9); });
  col("cycle", [](const ViewCycle& v) { return nlohmann::json(v.cycle); });
  col("controller", [](const ViewCycle& v) { return nlohmann::json(v.controller_id); });
  col("status", [](const ViewCycle& v) { return nlohmann::json(v.status); });
  col("error_deg", [](const ViewCycle& v) { return num(v.pointing_error_deg); });
  col("target0_error_deg", [](const ViewCycle& v) { return num(v.target0_error_deg); });
  col("goal_error_deg", [](const ViewCycle& v) { return num(v.goal_error_deg); });
  col("pan_deg", [](const ViewCycle& v) { return num(v.theta_deg[0]); });
  col("tilt_deg", [](const ViewCycle& v) { return num(v.theta_deg[1]); });
  col("target_pan_deg", [](const ViewCycle& v) { return num(v.theta_f_deg[0]); });
  col("target_tilt_deg", [](const ViewCycle& v) { return num(v.theta_f_deg[1]); });
  nlohmann::json q = nlohmann::json::array();
  for (size_t i = 0; i < joints_.size() && i < gaze_msgs_MAX_JOINTS; ++i) {
    nlohmann::json a = nlohmann::json::array();
    for (const ViewCycle& v : cycles) a.push_back(i < v.n_joints ? num(v.q_deg[i]) : nlohmann::json(nullptr));
    q.push_back(std::move(a));
  }
  c["q_deg"] = std::move(q);
  nlohmann::json lat = nlohmann::json::array();
  for (size_t k = 0; k < 5; ++k) {
    nlohmann::json a = nlohmann::json::array();
    // capture->... stages only where the cycle fused a new observation (else they repeat an old one).
    for (const ViewCycle& v : cycles) a.push_back(k < 3 && !v.observation_is_new ? nlohmann::json(nullptr) : num(v.latency_ms[k]));
    lat.push_back(std::move(a));
  }
  c["latency_ms"] = std::move(lat);
  j["cycles"] = std::move(c);

  std::sort(services.begin(), services.end(), [](const Service& a, const Service& b) {
    const int order = std::strcmp(a.name, b.name);
    return order != 0 ? order < 0 : a.instance < b.instance;
  });
  nlohmann::json sv = nlohmann::json::array();
  for (const Service& s : services) {
    if (!s.used) continue;
    const double age_s = static_cast<double>(now_mono_ns - s.receive_mono_ns) * 1e-9;
    const std::string state(s.state);
    const std::string_view said = dds::without_security_notice(state);  // after "PLAIN NETWORK; " etc.
    const bool stopped = said.ends_with("stopped") || said.starts_with("stopped");
    nlohmann::json topics = nlohmann::json::array();
    for (uint32_t i = 0; i < s.n_topics; ++i) {
      const gaze_msgs_TopicHealth& t = s.topics[i];
      topics.push_back({{"topic", std::string(t.topic, strnlen(t.topic, sizeof t.topic))},
                        {"deadline_missed", t.deadline_missed},
                        {"liveliness_lost", t.liveliness_lost},
                        {"sample_lost", t.sample_lost},
                        {"incompatible_qos", t.incompatible_qos},
                        {"rejected", t.rejected},
                        {"samples", t.samples},
                        {"alive_writers", t.alive_writers}});
    }
    sv.push_back({{"service", std::string(s.name)},
                  {"instance", s.instance},
                  {"state", state},
                  {"up", !stopped && age_s <= kDownAfterS},
                  {"health", stopped ? "stopped" : age_s <= kDownAfterS ? "up" : "down"},
                  {"last_seen_ns", s.receive_ns},
                  {"last_seen_age_s", age_s},
                  {"health_samples", s.samples},
                  {"topics", std::move(topics)}});
  }
  j["services"] = std::move(sv);
  nlohmann::json ev = nlohmann::json::array();
  for (auto it = events.rbegin(); it != events.rend(); ++it) {  // newest first
    ev.push_back({{"time_ns", it->time_ns},
                  {"service", std::string(it->service)},
                  {"instance", it->instance},
                  {"topic", std::string(it->topic)},
                  {"counter", std::string(it->counter)},
                  {"old", it->old_value < 0 ? nlohmann::json(nullptr) : nlohmann::json(it->old_value)},
                  {"new", it->new_value}});
  }
  j["qos_events"] = std::move(ev);
  j["qos_events_total"] = events_total;
  // The goal in force (the newest cycle's) and the controllers' events, newest first.
  if (have_newest) {
    const ViewCycle& v = newest;
    j["goal"] = {{"client_id", v.goal_client_id}, {"goal_seq", v.goal_seq}, {"mode", goal_mode_name(v.goal_mode)},
                 {"state", goal_state_name(v.goal_state)}, {"error_deg", num(v.pointing_error_deg)},
                 {"controller_error_deg", num(v.goal_error_deg)}, {"target0_error_deg", num(v.target0_error_deg)}};
  }
  nlohmann::json ge = nlohmann::json::array();
  for (auto it = goal_events.rbegin(); it != goal_events.rend(); ++it) {
    ge.push_back({{"time_ns", it->stamp_ns}, {"controller_id", it->controller_id},
                  {"type", gaze_event_type_name(it->type)}, {"client_id", it->client_id}, {"goal_seq", it->goal_seq},
                  {"mode", goal_mode_name(it->mode)}, {"reason", it->reason}, {"target_id", it->target_id},
                  {"error_deg", num(it->error_deg)}, {"text", std::string(it->text)}});
  }
  j["gaze_events"] = std::move(ge);
  j["gaze_events_total"] = goal_events_total;
  return j.dump();
}

std::unique_ptr<LiveView> load_recording_view(const std::string& db_path, size_t max_cycles) {
  if (!std::filesystem::exists(db_path)) throw std::runtime_error(db_path + ": no such recording");
  const auto meta = read_meta(db_path);
  std::vector<ViewJoint> joints;
  if (auto it = meta.find("joints"); it != meta.end()) {
    for (const nlohmann::json& j : nlohmann::json::parse(it->second)) {
      joints.push_back({j.at("name").get<std::string>(), j.at("q_min_rad").get<double>() * kDeg,
                        j.at("q_max_rad").get<double>() * kDeg});
    }
  }
  Database db(db_path, Database::Mode::kRead);
  attach_segments(db, db_path);
  int64_t n_owner = 0;
  {
    Statement st = db.prepare("SELECT COUNT(*) FROM cycles WHERE owner = 1");
    if (st.step()) n_owner = st.column_i64(0);
  }
  const int64_t every = std::max<int64_t>(1, (n_owner + static_cast<int64_t>(max_cycles) - 1) / static_cast<int64_t>(max_cycles));
  auto view = std::make_unique<LiveView>(static_cast<size_t>(std::max<int64_t>(1, n_owner / every + 1)), joints, "recording");

  std::string sql =
      "SELECT cycle_time_ns, cycle, controller_id, status, observation_is_new, pointing_error_deg, theta_pan_rad, "
      "theta_tilt_rad, theta_f_pan_rad, theta_f_tilt_rad, n_joints, "
      "capture_to_publish_ms, publish_to_receive_ms, receive_to_command_ms, command_to_servo_receive_ms, "
      "command_to_servo_ms";
  for (int i = 1; i <= gaze_msgs_MAX_JOINTS; ++i) sql += ", q" + std::to_string(i) + "_rad";
  // The goal in force (recordings from before the goal columns: the default goal).
  const bool goal_columns = has_column(db, "cycles", "goal_mode");
  sql += goal_columns ? ", target0_pointing_error_deg, goal_client_id, goal_seq, goal_mode, goal_state, goal_error_deg"
                      : ", pointing_error_deg, 0, 0, 'TRACK_TARGET', 'TRACKING', NULL";
  sql += " FROM cycles WHERE owner = 1 ORDER BY cycle_time_ns, id";
  Statement st = db.prepare(sql);
  int64_t row = 0, last_cycle_ns = 0;
  while (st.step()) {
    last_cycle_ns = st.column_i64(0);
    if (row++ % every != 0) continue;
    ViewCycle c;
    c.time_ns = st.column_i64(0);
    c.cycle = static_cast<uint64_t>(st.column_i64(1));
    c.controller_id = static_cast<uint32_t>(st.column_i64(2));
    c.status = static_cast<uint32_t>(st.column_i64(3));
    c.observation_is_new = st.column_i64(4) != 0;
    c.pointing_error_deg = st.column_f64(5);
    for (int k = 0; k < 2; ++k) {
      c.theta_deg[k] = st.column_f64(6 + k) * kDeg;
      c.theta_f_deg[k] = st.column_f64(8 + k) * kDeg;
    }
    c.n_joints = static_cast<uint32_t>(std::clamp<int64_t>(st.column_i64(10), 0, gaze_msgs_MAX_JOINTS));
    const double command_to_servo_receive = st.column_f64(14), command_to_servo = st.column_f64(15);
    c.latency_ms[0] = st.column_f64(11);
    c.latency_ms[1] = st.column_f64(12);
    c.latency_ms[2] = st.column_f64(13);
    c.latency_ms[3] = command_to_servo_receive;
    c.latency_ms[4] = command_to_servo - command_to_servo_receive;
    for (uint32_t i = 0; i < c.n_joints; ++i) c.q_deg[i] = st.column_f64(16 + static_cast<int>(i)) * kDeg;
    constexpr int kGoal0 = 16 + gaze_msgs_MAX_JOINTS;
    c.target0_error_deg = st.column_f64(kGoal0);
    c.goal_client_id = static_cast<uint32_t>(st.column_i64(kGoal0 + 1));
    c.goal_seq = static_cast<uint64_t>(st.column_i64(kGoal0 + 2));
    c.goal_mode = index_named(goal_mode_name, kGoalModeCount, st.column_text(kGoal0 + 3));
    c.goal_state = index_named(goal_state_name, 6, st.column_text(kGoal0 + 4));
    c.goal_error_deg = st.column_f64(kGoal0 + 5);
    view->add_cycle(c);
  }

  // Every service's last health sample, judged at the end of the recording.
  int64_t end_ns = last_cycle_ns;
  if (auto it = meta.find("end_time_ns"); it != meta.end()) end_ns = std::max<int64_t>(end_ns, std::stoll(it->second));
  {
    Statement h = db.prepare(
        "SELECT snapshot_id, stamp_ns, monitor_receive_time_ns, service, instance_id, state, topic, deadline_missed, "
        "liveliness_lost, sample_lost, incompatible_qos, rejected, samples, alive_writers FROM health "
        "WHERE snapshot_id IN (SELECT MAX(snapshot_id) FROM health GROUP BY service, instance_id) ORDER BY snapshot_id, id");
    std::map<int64_t, gaze_msgs_ServiceHealth> snapshots;
    std::map<int64_t, int64_t> received;
    while (h.step()) {
      gaze_msgs_ServiceHealth& s = snapshots[h.column_i64(0)];
      received[h.column_i64(0)] = h.column_i64(2);
      s.stamp_ns = h.column_i64(1);
      copy_text(s.service, h.column_text(3).c_str(), sizeof s.service - 1);
      s.instance_id = static_cast<uint32_t>(h.column_i64(4));
      copy_text(s.state, h.column_text(5).c_str(), sizeof s.state - 1);
      if (s.n_topics < gaze_msgs_MAX_HEALTH_TOPICS) {
        gaze_msgs_TopicHealth& t = s.topics[s.n_topics++];
        copy_text(t.topic, h.column_text(6).c_str(), sizeof t.topic - 1);
        t.deadline_missed = static_cast<uint64_t>(h.column_i64(7));
        t.liveliness_lost = static_cast<uint64_t>(h.column_i64(8));
        t.sample_lost = static_cast<uint64_t>(h.column_i64(9));
        t.incompatible_qos = static_cast<uint64_t>(h.column_i64(10));
        t.rejected = static_cast<uint64_t>(h.column_i64(11));
        t.samples = static_cast<uint64_t>(h.column_i64(12));
        t.alive_writers = static_cast<int32_t>(h.column_i64(13));
      }
      // Once per row: the snapshot's topics so far (the last row of a snapshot has them all).
      view->health(s, received[h.column_i64(0)], received[h.column_i64(0)]);
    }
  }
  {
    Statement e = db.prepare(
        "SELECT time_ns, service, instance_id, topic, counter, old_value, new_value FROM qos_events "
        "ORDER BY time_ns DESC, id DESC LIMIT " + std::to_string(LiveView::kEvents));
    std::vector<std::tuple<int64_t, std::string, uint32_t, std::string, std::string, int64_t, int64_t>> rows;
    while (e.step()) {
      rows.emplace_back(e.column_i64(0), e.column_text(1), static_cast<uint32_t>(e.column_i64(2)), e.column_text(3),
                        e.column_text(4), e.is_null(5) ? -1 : e.column_i64(5), e.column_i64(6));
    }
    for (auto it = rows.rbegin(); it != rows.rend(); ++it) {
      view->qos_event(std::get<0>(*it), std::get<1>(*it), std::get<2>(*it), std::get<3>(*it), std::get<4>(*it).c_str(),
                      std::get<5>(*it), std::get<6>(*it));
    }
  }
  if (has_table(db, "gaze_events")) {
    Statement e = db.prepare(
        "SELECT stamp_ns, controller_id, type, client_id, goal_seq, mode, reason, text, error_deg, target_id FROM gaze_events "
        "ORDER BY stamp_ns DESC, id DESC LIMIT " + std::to_string(LiveView::kEvents));
    std::vector<gaze_msgs_GazeEvent> rows;
    while (e.step()) {
      gaze_msgs_GazeEvent g{};
      g.stamp_ns = e.column_i64(0);
      g.controller_id = static_cast<uint32_t>(e.column_i64(1));
      g.type = static_cast<gaze_msgs_GazeEventType>(index_named(gaze_event_type_name, 13, e.column_text(2)));
      g.client_id = static_cast<uint32_t>(e.column_i64(3));
      g.goal_seq = static_cast<uint64_t>(e.column_i64(4));
      g.mode = static_cast<gaze_msgs_GoalMode>(index_named(goal_mode_name, kGoalModeCount, e.column_text(5)));
      g.reason = static_cast<uint32_t>(e.column_i64(6));
      copy_text(g.text, e.column_text(7).c_str(), sizeof g.text - 1);
      g.error_rad = e.column_f64(8) / kDeg;
      g.target_id = static_cast<uint32_t>(e.column_i64(9));
      rows.push_back(g);
    }
    for (auto it = rows.rbegin(); it != rows.rend(); ++it) view->gaze_event(*it);
  }
  {
    Statement t = db.prepare(
        "SELECT COUNT(*), SUM(CASE WHEN chain_complete = 0 THEN 1 ELSE 0 END) FROM cycles WHERE owner = 1");
    uint64_t dl = 0, ll = 0;
    // As the live status counts them: up to the end of the run (meta run_end_ns, launcher runs), not the shutdown.
    const auto end = meta.find("run_end_ns");
    Statement q = db.prepare(
        "SELECT counter, SUM(new_value - COALESCE(old_value, 0)) FROM qos_events WHERE counter IN "
        "('deadline_missed', 'liveliness_lost') AND time_ns <= " +
        (end != meta.end() ? std::to_string(std::stoll(end->second)) : std::string("9223372036854775807")) +
        " AND (old_value IS NULL OR new_value >= old_value) GROUP BY counter");
    while (q.step()) (q.column_text(0) == "deadline_missed" ? dl : ll) = static_cast<uint64_t>(q.column_i64(1));
    if (t.step()) view->totals(static_cast<uint64_t>(t.column_i64(0)), static_cast<uint64_t>(t.column_i64(1)), dl, ll);
  }
  view->set_reference(end_ns);
  return view;
}

}  // namespace gaze::monitor
