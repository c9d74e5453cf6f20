#include "gaze/dds/client.hpp"

#include "gaze/dds/convert.hpp"
#include "gaze/install.hpp"

#include <dlfcn.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdlib>
#include <cstring>
#include <deque>
#include <filesystem>
#include <stdexcept>
#include <system_error>

#ifndef GAZE_CLIENT_LIB_TO_DATA
#define GAZE_CLIENT_LIB_TO_DATA "../share/gaze"  // from PREFIX/lib to PREFIX/share/gaze
#endif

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

/// PREFIX/share/gaze of the installed SDK: next to the library this code is in.
std::string sdk_data_dir() {
  Dl_info info{};
  if (dladdr(reinterpret_cast<const void*>(&sdk_data_dir), &info) == 0 || !info.dli_fname) return "";
  std::error_code ec;
  const std::filesystem::path lib = std::filesystem::canonical(info.dli_fname, ec);
  if (ec) return "";
  return (lib.parent_path() / GAZE_CLIENT_LIB_TO_DATA).lexically_normal().string();
}

/// The configuration file, by the rule of ClientOptions::config_path; "" and
/// `tried` filled when none exists.
std::string find_config(const std::string& given, std::string& tried) {
  if (!given.empty()) return given;
  if (const char* env = std::getenv("GAZE_CONFIG"); env && *env) return env;
  std::vector<std::string> candidates;
  if (const std::string sdk = sdk_data_dir(); !sdk.empty()) candidates.push_back(sdk + "/config/gaze.yaml");
  candidates.push_back(default_config_path());  // gazectl's: PREFIX/share/gaze of the executable, else the source tree
  for (const std::string& c : candidates) {
    std::error_code ec;
    if (std::filesystem::is_regular_file(c, ec)) return c;
    tried += (tried.empty() ? "" : ", ") + c;
  }
  return "";
}

/// The application's log callback as the DDS layer's sink. Never lets an
/// exception out (it is called from Cyclone's threads too).
class CallbackSink final : public LogSink {
 public:
  CallbackSink(std::function<void(LogLevel, const std::string&)> cb, LogLevel min) : cb_(std::move(cb)), min_(min) {}
  void write(LogLevel level, const char* line) override {
    if (!cb_ || level < min_) return;
    try {
      cb_(level, line);
    } catch (...) {
    }
  }
  bool enabled() const { return static_cast<bool>(cb_); }

 private:
  std::function<void(LogLevel, const std::string&)> cb_;
  LogLevel min_;
};

template <class E>
E enum_or(uint32_t v, int count, E fallback) {
  return v < static_cast<uint32_t>(count) ? static_cast<E>(v) : fallback;
}

/// What the waits need of one of this client's goals: its answer
/// (GOAL_ACCEPTED or GOAL_REJECTED) and its end (MOTION_DONE, GOAL_PREEMPTED
/// or GOAL_REJECTED), each with the event's words and error.
struct GoalRecord {
  uint64_t seq = 0;
  Client::Outcome answer = Client::Outcome::kTimeout, end = Client::Outcome::kTimeout;
  Client::Result answer_result, end_result;
};

}  // namespace

const char* event_name(uint32_t type) {
  return type < static_cast<uint32_t>(kGazeEventTypeCount) ? to_string(static_cast<GazeEventType>(type)) : "UNKNOWN";
}

const char* to_string(Client::Outcome o) {
  switch (o) {
    case Client::Outcome::kAccepted: return "ACCEPTED";
    case Client::Outcome::kDone: return "DONE";
    case Client::Outcome::kRejected: return "REJECTED";
    case Client::Outcome::kPreempted: return "PREEMPTED";
    case Client::Outcome::kTimeout: return "TIMEOUT";
    case Client::Outcome::kError: return "ERROR";
  }
  return "UNKNOWN";
}

struct Client::Impl {
  uint32_t client_id = 0;
  uint64_t last_seq = 0;
  std::string error, config_path, robot_id;
  int domain_id = -1;
  std::shared_ptr<const HeadModel> head;
  std::unique_ptr<CallbackSink> sink;
  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<dds::Writer<gaze_msgs_GazeGoal>> goal_writer;
  std::unique_ptr<dds::Reader<gaze_msgs_GazeEvent>> event_reader;
  std::unique_ptr<dds::Reader<gaze_msgs_ControllerStatus>> status_reader;
  dds_entity_t waitset = 0, guard = 0;
  std::deque<gaze_msgs_GazeEvent> events;  ///< for next_event (not with a callback)
  uint64_t dropped = 0;
  std::function<void(const Event&)> callback;
  std::deque<GoalRecord> goals;  ///< this client's recent goals (the waits' answers)
  static constexpr size_t kGoalsKept = 256;
  gaze_msgs_ControllerStatus last_status{};
  bool have_status = false;

  ~Impl() {
    // The participant deletes every entity; the endpoints first, before the
    // sink their listeners may still call goes.
    status_reader.reset();
    event_reader.reset();
    goal_writer.reset();
    participant.reset();
  }

  void start(const GazeConfig& config, uint32_t id, int domain, const std::string& robot, bool env_overrides,
             LogSink* log) {
    client_id = id != 0 ? id : default_client_id();
    head = config.head;
    participant = std::make_unique<dds::Participant>("gaze_client", domain, robot, log, env_overrides);
    robot_id = participant->robot_id();
    const dds::SystemQos qos = dds::system_qos(config);
    goal_writer = std::make_unique<dds::Writer<gaze_msgs_GazeGoal>>(*participant, dds::topic::kGoal, qos.goal);
    event_reader = std::make_unique<dds::Reader<gaze_msgs_GazeEvent>>(*participant, dds::topic::kEvent, qos.event);
    dds::QosSpec st = qos.status;
    st.history_depth = 1;
    st.deadline_s = 0.0;  // a client is not a monitor: no deadline alarms of its own
    status_reader = std::make_unique<dds::Reader<gaze_msgs_ControllerStatus>>(*participant, dds::topic::kStatus, st);
    waitset = dds::check(dds_create_waitset(participant->id()), "dds_create_waitset");
    guard = dds::check(dds_create_guardcondition(participant->id()), "dds_create_guardcondition");
    dds::check(dds_waitset_attach(waitset, event_reader->read_condition(), 1), "dds_waitset_attach");
    dds::check(dds_waitset_attach(waitset, status_reader->read_condition(), 2), "dds_waitset_attach");
    dds::check(dds_waitset_attach(waitset, guard, 3), "dds_waitset_attach");
    // Goal sequence numbers from the realtime clock in microseconds: they keep
    // increasing across runs of a client that reuses its id.
    last_seq = static_cast<uint64_t>(dds::now_ns() / 1000);
  }

  bool interrupted() const {
    bool on = false;
    if (guard > 0) dds_read_guardcondition(guard, &on);
    return on;
  }

  Event to_event(const gaze_msgs_GazeEvent& e) const {
    Event out;
    out.type = enum_or(e.type, kGazeEventTypeCount, GazeEventType::kGoalAccepted);
    out.stamp_ns = e.stamp_ns;
    out.event_seq = e.event_seq;
    out.controller_id = e.controller_id;
    out.client_id = e.client_id;
    out.goal_seq = e.goal_seq;
    out.mode = enum_or(e.mode, kGoalModeCount, GoalMode::kTrackTarget);
    out.reason = enum_or(e.reason, kGoalRejectReasonCount, GoalRejectReason::kNone);
    out.text = e.text;
    out.error_rad = e.error_rad;
    out.target_id = e.target_id;
    out.mine = e.client_id == client_id;
    return out;
  }

  GoalRecord* record(uint64_t seq) {
    for (GoalRecord& g : goals) {
      if (g.seq == seq) return &g;
    }
    return nullptr;
  }

  /// An event about one of this client's goals: what the waits will see.
  void note(const gaze_msgs_GazeEvent& e) {
    if (e.client_id != client_id) return;
    GoalRecord* g = record(e.goal_seq);
    if (!g) return;  // not sent by this instance (an earlier run with the same id)
    Result r;
    r.text = e.text;
    r.error_rad = e.error_rad;
    r.reason = enum_or(e.reason, kGoalRejectReasonCount, GoalRejectReason::kNone);
    switch (static_cast<GazeEventType>(e.type)) {
      case GazeEventType::kGoalAccepted: r.outcome = Outcome::kAccepted; break;
      case GazeEventType::kGoalRejected: r.outcome = Outcome::kRejected; break;
      case GazeEventType::kGoalPreempted: r.outcome = Outcome::kPreempted; break;
      case GazeEventType::kMotionDone: r.outcome = Outcome::kDone; break;
      default: return;
    }
    if (g->answer == Outcome::kTimeout && (r.outcome == Outcome::kAccepted || r.outcome == Outcome::kRejected)) {
      g->answer = r.outcome;
      g->answer_result = r;
    }
    if (g->end == Outcome::kTimeout && r.outcome != Outcome::kAccepted) {
      g->end = r.outcome;
      g->end_result = r;
    }
  }

  /// Waits for data up to timeout_s, takes it: events into the queue (or to
  /// the callback), the newest status. Returns the events taken.
  size_t pump(double timeout_s) {
    dds_attach_t hits[4];
    dds_waitset_wait(waitset, hits, 4, timeout_s > 0.0 ? dds::seconds_to_ns(timeout_s) : 0);
    gaze_msgs_GazeEvent ev[16];
    dds_sample_info_t info[16];
    size_t taken = 0;
    std::vector<gaze_msgs_GazeEvent> fresh;
    for (;;) {
      const int k = event_reader->take(ev, info, 16);
      for (int i = 0; i < k; ++i) {
        if (!info[i].valid_data) continue;
        note(ev[i]);
        fresh.push_back(ev[i]);
      }
      if (k < 16) break;
    }
    if (status_reader->take_newest(last_status)) have_status = true;
    for (size_t i = 0; i < fresh.size(); ++i) {
      ++taken;
      if (!callback) {
        queue(fresh[i]);
        continue;
      }
      try {
        callback(to_event(fresh[i]));
      } catch (...) {
        // The application's exception goes to it; the events after this one stay queued.
        for (size_t j = i + 1; j < fresh.size(); ++j) queue(fresh[j]);
        throw;
      }
    }
    return taken;
  }

  void queue(const gaze_msgs_GazeEvent& e) {
    if (events.size() >= kMaxQueuedEvents) {
      events.pop_front();
      ++dropped;
    }
    events.push_back(e);
  }

  uint64_t send(GazeGoal g) {
    if (!participant) return 0;
    g.client_id = client_id;
    last_seq = std::max(last_seq + 1, static_cast<uint64_t>(dds::now_ns() / 1000));
    g.goal_seq = last_seq;
    gaze_msgs_GazeGoal s;
    dds::goal_to_idl(g, s);
    s.stamp_ns = dds::now_ns();
    // Recorded before the write: its answer can come before write() returns.
    if (goals.size() >= kGoalsKept) goals.pop_front();
    GoalRecord rec;
    rec.seq = g.goal_seq;
    goals.push_back(rec);
    if (!goal_writer->write(s)) {
      goals.pop_back();
      error = "writing the goal failed (gaze/gaze_goal)";
      logf(sink.get(), LogLevel::kError, "%s", error.c_str());
      return 0;
    }
    return g.goal_seq;
  }

  Result wait_for(uint64_t seq, double timeout_s, bool until_done) {
    Result r;
    if (!participant) {
      r.outcome = Outcome::kError;
      r.text = error;
      return r;
    }
    const auto t0 = std::chrono::steady_clock::now();
    for (;;) {
      if (const GoalRecord* g = record(seq)) {
        if (!until_done && g->answer != Outcome::kTimeout) return g->answer_result;
        if (until_done && g->end != Outcome::kTimeout) return g->end_result;
      }
      r = Result{};
      const double left = timeout_s - seconds_since(t0);
      if (left <= 0.0) return r;
      if (interrupted()) {
        r.text = "interrupted";
        return r;
      }
      pump(std::min(left, 0.05));
    }
  }
};

Client::Client(const ClientOptions& o) : impl_(std::make_unique<Impl>()) {
  Impl& m = *impl_;
  m.sink = std::make_unique<CallbackSink>(o.log, o.log_level);
  LogSink* log = m.sink->enabled() ? m.sink.get() : nullptr;
  try {
    std::string tried;
    m.config_path = find_config(o.config_path, tried);
    if (m.config_path.empty()) {
      throw std::runtime_error("no configuration found (ClientOptions::config_path, $GAZE_CONFIG, then " + tried + ")");
    }
    std::string model = o.model;
    if (model.empty()) {
      if (const char* env = std::getenv("GAZE_MODEL"); env) model = env;
    }
    const GazeConfig cfg = load_config(m.config_path, model);
    dds::require_cyclone_config(cfg.services.dds, log);
    int domain = cfg.services.dds.domain_id;
    if (o.domain_id >= 0) {
      if (o.domain_id > 230) throw std::runtime_error("domain_id: expected an integer in [0, 230], got " + std::to_string(o.domain_id));
      domain = o.domain_id;
    } else if (const char* env = std::getenv("GAZE_DDS_DOMAIN"); env && *env) {
      char* end = nullptr;
      const long d = std::strtol(env, &end, 10);
      if (*end != '\0' || d < 0 || d > 230) {
        throw std::runtime_error(std::string("GAZE_DDS_DOMAIN: expected an integer in [0, 230], got '") + env + "'");
      }
      domain = static_cast<int>(d);
    }
    const std::string robot = o.robot_id.empty() ? dds::effective_robot_id(cfg.robot_id) : o.robot_id;
    m.start(cfg, o.client_id, domain, robot, false, log);
    m.domain_id = m.participant->domain_id();
    logf(log, LogLevel::kInfo, "gaze client %u: configuration %s, DDS domain %d, robot id %s", m.client_id,
         m.config_path.c_str(), domain, m.robot_id.c_str());
  } catch (const std::exception& e) {
    m.error = e.what();
    m.status_reader.reset();
    m.event_reader.reset();
    m.goal_writer.reset();
    m.participant.reset();
    m.waitset = m.guard = 0;
    logf(log, LogLevel::kError, "gaze client: %s", m.error.c_str());
  }
}

Client::Client(const GazeConfig& config, uint32_t client_id) : impl_(std::make_unique<Impl>()) {
  impl_->start(config, client_id, config.services.dds.domain_id, config.robot_id, true, dds::default_log_sink());
  impl_->domain_id = impl_->participant->domain_id();
}

Client::~Client() = default;
Client::Client(Client&&) noexcept = default;
Client& Client::operator=(Client&&) noexcept = default;

bool Client::ok() const { return impl_ && impl_->participant != nullptr; }
const std::string& Client::error() const { return impl_->error; }
uint32_t Client::client_id() const { return impl_->client_id; }
const std::string& Client::config_path() const { return impl_->config_path; }
int Client::domain_id() const { return impl_->domain_id; }
const std::string& Client::robot_id() const { return impl_->robot_id; }

std::vector<std::string> Client::joint_names() const {
  std::vector<std::string> names;
  if (!impl_->head) return names;
  for (int i = 0; i < impl_->head->dof(); ++i) names.push_back(impl_->head->joint(i).name);
  return names;
}

uint32_t Client::lock_mask(const std::vector<std::string>& items, std::string* why) const {
  if (!impl_->head) {
    if (why) *why = "no head model (the client did not start)";
    return 0;
  }
  try {
    return lock_mask_from_names(*impl_->head, items);
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return 0;
  }
}

void Client::interrupt() {
  if (impl_->guard > 0) dds_set_guardcondition(impl_->guard, true);
}

bool Client::wait_for_controller(double timeout_s) {
  Impl& m = *impl_;
  if (!m.participant) return false;
  const auto t0 = std::chrono::steady_clock::now();
  while (seconds_since(t0) < timeout_s) {
    if (m.goal_writer->matched() > 0 && m.have_status) return true;
    m.pump(0.02);
    if (m.interrupted()) return false;
  }
  return m.goal_writer->matched() > 0 && m.have_status;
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
  return impl_->send(g);
}

uint64_t Client::look_at_angles(double pan, double tilt, bool relative, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtAngles, o);
  g.angles_rad = Eigen::Vector2d(pan, tilt);
  g.relative = relative;
  return impl_->send(g);
}

uint64_t Client::look_at_pixel(double u, double v, double depth, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtPixel, o);
  g.pixel_px = {u, v, 0.0, 0.0};
  g.depth_m = depth;
  return impl_->send(g);
}

uint64_t Client::look_at_stereo_pixels(double ul, double vl, double ur, double vr, const Options& o) {
  GazeGoal g = with(GoalMode::kLookAtPixel, o);
  g.stereo = true;
  g.pixel_px = {ul, vl, ur, vr};
  return impl_->send(g);
}

uint64_t Client::track(uint32_t id, const Options& o) {
  GazeGoal g = with(GoalMode::kTrackTarget, o);
  g.target_id = id;
  return impl_->send(g);
}

uint64_t Client::hold(const Options& o) { return impl_->send(with(GoalMode::kHold, o)); }
uint64_t Client::home(const Options& o) { return impl_->send(with(GoalMode::kHome, o)); }
uint64_t Client::relax() { return impl_->send(with(GoalMode::kRelax, Options{})); }

Client::Result Client::wait_accepted(uint64_t seq, double timeout_s) { return impl_->wait_for(seq, timeout_s, false); }
Client::Result Client::wait_motion_done(uint64_t seq, double timeout_s) { return impl_->wait_for(seq, timeout_s, true); }

bool Client::status(gaze_msgs_ControllerStatus& out, double timeout_s) {
  Impl& m = *impl_;
  if (!m.participant) return false;
  const auto t0 = std::chrono::steady_clock::now();
  m.have_status = false;
  while (!m.have_status && seconds_since(t0) < timeout_s) m.pump(0.02);
  if (m.have_status) out = m.last_status;
  return m.have_status;
}

bool Client::status(Status& out, double timeout_s) {
  gaze_msgs_ControllerStatus s{};
  if (!status(s, timeout_s)) return false;
  out = Status{};
  out.stamp_ns = s.cycle_time_ns;
  out.cycle = s.cycle;
  out.controller_id = s.controller_id;
  out.code = s.status;
  out.text = s.status_text;
  out.goal_client_id = s.goal_client_id;
  out.goal_seq = s.goal_seq;
  out.goal_mode = enum_or(s.goal_mode, kGoalModeCount, GoalMode::kTrackTarget);
  out.goal_state = enum_or(s.goal_state, static_cast<int>(GoalState::kSuspended) + 1, GoalState::kMoving);
  out.goal_is_mine = s.goal_client_id == impl_->client_id;
  out.goal_error_rad = s.goal_error_rad;
  out.tracked_target_id = s.tracked_target_id;
  out.saccade_active = s.saccade_active;
  for (int i = 0; i < 3; ++i) out.fixation_point_m[static_cast<size_t>(i)] = s.fixation_point_m[i];
  out.q_rad.assign(s.q_rad, s.q_rad + std::min<uint32_t>(s.n_joints, gaze_msgs_MAX_JOINTS));
  out.goals_accepted = s.goals_accepted;
  out.goals_rejected = s.goals_rejected;
  return true;
}

bool Client::next_event(gaze_msgs_GazeEvent& out, double timeout_s) {
  Impl& m = *impl_;
  if (!m.participant) return false;
  const auto t0 = std::chrono::steady_clock::now();
  while (m.events.empty()) {
    const double left = timeout_s - seconds_since(t0);
    if (left <= 0.0 || m.interrupted() || m.callback) return false;
    m.pump(std::min(left, 0.05));
  }
  out = m.events.front();
  m.events.pop_front();
  return true;
}

bool Client::next_event(Event& out, double timeout_s) {
  gaze_msgs_GazeEvent e{};
  if (!next_event(e, timeout_s)) return false;
  out = impl_->to_event(e);
  return true;
}

void Client::on_event(std::function<void(const Event&)> callback) {
  Impl& m = *impl_;
  m.callback = std::move(callback);
  while (m.callback && !m.events.empty()) {
    const gaze_msgs_GazeEvent e = m.events.front();
    m.events.pop_front();
    m.callback(m.to_event(e));
  }
}

size_t Client::poll(double timeout_s) { return impl_->participant ? impl_->pump(timeout_s) : 0; }
size_t Client::queued_events() const { return impl_->events.size(); }
uint64_t Client::dropped_events() const { return impl_->dropped; }

}  // namespace gaze
