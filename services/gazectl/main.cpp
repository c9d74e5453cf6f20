// gazectl: tell the running gaze controller what to look at, from a shell or a
// script (docs/GOALS.md). Thin front end of gaze::Client.
//
//   gazectl look-at X Y Z [--frame base|world] [--wait [--timeout S]]
//   gazectl look-at-angles PAN_DEG TILT_DEG [--relative]
//   gazectl look-at-pixel U V DEPTH | --stereo UL VL UR VR
//   gazectl track ID | hold | home | relax
//   gazectl status [--json]
//   gazectl events [--count N] [--duration S] [--json]
//   gazectl check-head [--wait S]
//
// Global options (--config, --model, --domain, --connect-timeout,
// --log-level) may come before or after the subcommand.
// Exit status: 0 reached (--wait) or accepted; 1 rejected (or preempted while
// waiting); 2 bad arguments or configuration (the file, the model,
// CYCLONEDDS_URI, GAZE_DDS_DOMAIN, GAZE_ROBOT_ID, a --lock the controller's
// head does not fit); 3 timed out; 4 no controller found; 5 (check-head) the
// head is taken: a live vision source, controller or servo gateway for this
// robot id (deploy/launch.sh checks this before it starts anything).
// Like every executable of the project it refuses to start without
// CYCLONEDDS_URI (the project's loopback or robot configuration).
#include "gaze/dds/client.hpp"
#include "gaze/dds/service.hpp"
#include "gaze/dds/start_check.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>
#include <yaml-cpp/yaml.h>

#include <pthread.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <iostream>
#include <numbers>
#include <sstream>
#include <thread>

namespace {

constexpr int kExitOk = 0, kExitRejected = 1, kExitUsage = 2, kExitTimeout = 3, kExitNoController = 4;
constexpr double kDeg = std::numbers::pi / 180.0;

std::string default_config() {
  return gaze::default_config_path();
}

const char* mode_name(uint32_t m) {
  return m < static_cast<uint32_t>(gaze::kGoalModeCount) ? gaze::to_string(static_cast<gaze::GoalMode>(m)) : "UNKNOWN";
}
const char* state_name(uint32_t s) {
  return s <= static_cast<uint32_t>(gaze::GoalState::kSuspended) ? gaze::to_string(static_cast<gaze::GoalState>(s))
                                                                    : "UNKNOWN";
}

/// "neck,eyes,3,eye_pan" -> its items.
std::vector<std::string> split_commas(const std::string& spec) {
  std::vector<std::string> items;
  std::stringstream ss(spec);
  for (std::string item; std::getline(ss, item, ',');) {
    if (!item.empty()) items.push_back(item);
  }
  return items;
}

nlohmann::json status_json(const gaze_msgs_ControllerStatus& s) {
  nlohmann::json j;
  j["cycle"] = s.cycle;
  j["controller_id"] = s.controller_id;
  j["status"] = s.status_text;
  j["goal"] = {{"client_id", s.goal_client_id}, {"goal_seq", s.goal_seq}, {"mode", mode_name(s.goal_mode)},
               {"state", state_name(s.goal_state)}, {"error_deg", s.goal_error_rad / kDeg},
               {"tracked_target_id", s.tracked_target_id}, {"saccade", static_cast<bool>(s.saccade_active)}};
  j["fixation_point_m"] = {s.fixation_point_m[0], s.fixation_point_m[1], s.fixation_point_m[2]};
  std::vector<double> q(s.q_rad, s.q_rad + std::min<uint32_t>(s.n_joints, 8));
  j["q_rad"] = q;
  j["goals"] = {{"accepted", s.goals_accepted}, {"rejected", s.goals_rejected}};
  return j;
}

std::string status_line(const gaze_msgs_ControllerStatus& s) {
  char buf[320];
  std::snprintf(buf, sizeof buf,
                "%s  goal %s %s (client %u seq %llu)  error %.2f deg  fixation (%.3f, %.3f, %.3f) m  target %u%s  cycle %llu",
                s.status_text, mode_name(s.goal_mode), state_name(s.goal_state), s.goal_client_id,
                static_cast<unsigned long long>(s.goal_seq), s.goal_error_rad / kDeg, s.fixation_point_m[0],
                s.fixation_point_m[1], s.fixation_point_m[2], s.tracked_target_id, s.saccade_active ? "  SACCADE" : "",
                static_cast<unsigned long long>(s.cycle));
  return buf;
}

std::string event_line(const gaze_msgs_GazeEvent& e) {
  char buf[320];
  std::snprintf(buf, sizeof buf, "%lld.%03lld %-16s client %u seq %llu %s error %.2f deg: %s",
                static_cast<long long>(e.stamp_ns / 1000000000LL), static_cast<long long>((e.stamp_ns / 1000000LL) % 1000),
                gaze::event_name(e.type), e.client_id, static_cast<unsigned long long>(e.goal_seq), mode_name(e.mode),
                e.error_rad / kDeg, e.text);
  return buf;
}

nlohmann::json event_json(const gaze_msgs_GazeEvent& e) {
  return {{"stamp_ns", e.stamp_ns}, {"event_seq", e.event_seq}, {"type", gaze::event_name(e.type)},
          {"client_id", e.client_id}, {"goal_seq", e.goal_seq}, {"mode", mode_name(e.mode)}, {"reason", e.reason},
          {"text", e.text}, {"error_deg", e.error_rad / kDeg}, {"target_id", e.target_id}};
}

/// SIGINT/SIGTERM: blocked in every thread (call before DDS starts its
/// threads) and taken by a thread of their own, which ends the client's
/// blocking waits (not async-signal-safe work, so not in a handler).
std::atomic<bool> g_interrupted{false};
void block_stop_signals() {
  sigset_t set;
  sigemptyset(&set);
  sigaddset(&set, SIGINT);
  sigaddset(&set, SIGTERM);
  pthread_sigmask(SIG_BLOCK, &set, nullptr);
}
/// Owns the signal thread; declared after the client, so that it is joined
/// (woken by a SIGTERM of its own) while the client still exists.
class StopSignalThread {
 public:
  explicit StopSignalThread(gaze::Client& client)
      : thread_([&client] {
          sigset_t set;
          sigemptyset(&set);
          sigaddset(&set, SIGINT);
          sigaddset(&set, SIGTERM);
          int sig = 0;
          if (sigwait(&set, &sig) == 0) {
            g_interrupted = true;
            client.interrupt();
          }
        }) {}
  ~StopSignalThread() {
    pthread_kill(thread_.native_handle(), SIGTERM);  // wake it if no signal came
    thread_.join();
  }
  StopSignalThread(const StopSignalThread&) = delete;
  StopSignalThread& operator=(const StopSignalThread&) = delete;

 private:
  std::thread thread_;
};

/// Every option and subcommand of the command line.
struct Cli {
  std::string config_path = default_config(), log_level = "warn", model;
  int domain = -1;  ///< --domain (-1: not given)
  double connect_timeout_s = 3.0, timeout_s = 10.0;
  bool wait = false, json = false;
  std::string locks, saccades = "default";
  double speed_dps = 0.0, movement_time_s = 0.0, tolerance_deg = 0.0, dwell_s = 0.0;
  std::vector<double> xyz, angles, pixel, stereo;
  std::string frame = "base";
  bool relative = false;
  uint32_t target_id = 0;
  int count = 0;
  double duration_s = 0.0;
  CLI::App *look_at = nullptr, *look_angles = nullptr, *look_pixel = nullptr, *track = nullptr, *hold = nullptr,
           *home = nullptr, *relax = nullptr, *status = nullptr, *events = nullptr, *check_head = nullptr;
  double check_wait_s = -1.0;  ///< check-head --wait (-1: dds.start_check_s)
};

constexpr const char* kGlobalFooter =
    "Global options (--config, --model, --domain, --connect-timeout, --log-level: gazectl --help) may come before or "
    "after the subcommand.";

void add_goal_options(CLI::App* c, Cli& o) {
  c->footer(kGlobalFooter);
  c->add_flag("--wait", o.wait, "wait for MOTION_DONE (exit 0), a rejection or preemption (1) or the timeout (3)");
  c->add_option("--timeout", o.timeout_s, "seconds to wait with --wait")->check(CLI::Range(0.0, 3600.0))->capture_default_str();
  c->add_option("--lock", o.locks,
                "joints held where they are: neck, eyes, joint numbers or names, comma separated (default: none); "
                "resolved on the controller's head, the joints named in the reply");
  c->add_option("--speed", o.speed_dps, "gaze speed limit [deg/s] (0: none)")
      ->check(CLI::Range(0.0, 10000.0))
      ->capture_default_str();
  c->add_option("--time", o.movement_time_s, "minimum-jerk movement time [s] (0: the controller's gains)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  c->add_option("--tolerance", o.tolerance_deg, "reached tolerance [deg] (0: the configured goals.tolerance_rad)")
      ->check(CLI::Range(0.0, 11.0))
      ->capture_default_str();
  c->add_option("--dwell", o.dwell_s, "time within tolerance before MOTION_DONE [s] (0: the configured goals.dwell_s)")
      ->check(CLI::Range(0.0, 10.0))
      ->capture_default_str();
  c->add_option("--saccades", o.saccades, "on|off|default (default: the configured goals.saccades)")
      ->check(CLI::IsMember({"on", "off", "default"}))
      ->capture_default_str();
}

void add_global_options(CLI::App& app, Cli& o) {
  // Global: matched wherever they come, also after the subcommand (fallthrough).
  app.fallthrough();
  app.add_option("--config", o.config_path, "configuration file (DDS domain, QoS, the head model for --lock)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  gaze::service::add_model_option(app, o.model);
  app.add_option("--domain", o.domain,
                 "DDS domain of the system [0, 230] (default: $GAZE_DDS_DOMAIN, else the configuration's "
                 "services.dds.domain_id)")
      ->check(CLI::Range(0, 230));
  app.add_option("--connect-timeout", o.connect_timeout_s,
                 "seconds to wait for a controller (exit 4 after), and for its answer to a goal (exit 3 after)")
      ->check(CLI::Range(0.1, 60.0))
      ->capture_default_str();
  app.add_option("--log-level", o.log_level, "trace|debug|info|warn|error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}))
      ->capture_default_str();
}

void add_commands(CLI::App& app, Cli& o) {
  add_global_options(app, o);
  o.look_at = app.add_subcommand("look-at", "look at a 3-D point X Y Z [m] (head base frame: x forward, y left, z up)");
  o.look_at->add_option("point", o.xyz, "X Y Z [m]")->expected(3)->required();
  o.look_at->add_option("--frame", o.frame,
                        "base (the head base frame) or world (the odometry frame of gaze/base_motion: the point is "
                        "held while the base moves; refused without a fresh base-motion stream)")
      ->check(CLI::IsMember({"base", "world"}))
      ->capture_default_str();
  add_goal_options(o.look_at, o);

  o.look_angles = app.add_subcommand("look-at-angles", "point the camera axis at PAN TILT [deg] (pan left +, tilt up +)");
  o.look_angles->add_option("angles", o.angles, "PAN TILT [deg]")->expected(2)->required();
  o.look_angles->add_flag("--relative", o.relative, "relative to the current pointing angles");
  add_goal_options(o.look_angles, o);

  o.look_pixel = app.add_subcommand("look-at-pixel", "look at what the camera sees at pixel U V at DEPTH [m], or at a stereo pair");
  o.look_pixel->add_option("pixel", o.pixel, "U V DEPTH ([px], [px], [m]; u to the right, v down)")->expected(3);
  o.look_pixel->add_option("--stereo", o.stereo, "UL VL UR VR [px] of a rectified stereo pair (depth from the disparity)")
      ->expected(4);
  add_goal_options(o.look_pixel, o);

  o.track = app.add_subcommand("track", "track target ID as vision reports it");
  o.track->add_option("id", o.target_id, "target id")->required();
  add_goal_options(o.track, o);
  o.hold = app.add_subcommand("hold", "keep the current fixation point");
  add_goal_options(o.hold, o);
  o.home = app.add_subcommand("home", "go to the most comfortable posture looking straight ahead");
  add_goal_options(o.home, o);
  o.relax = app.add_subcommand("relax", "zero command: the head stays where it is");
  o.relax->footer(kGlobalFooter);
  o.status = app.add_subcommand("status", "print the controller's status once");
  o.status->add_flag("--json", o.json, "as a JSON object");
  o.status->footer(kGlobalFooter);
  o.events = app.add_subcommand("events", "print events as they come (the recent history first) until Ctrl-C");
  o.events->add_option("--count", o.count, "stop after N events (0: no limit)")->check(CLI::Range(0, 1000000))->capture_default_str();
  o.events->add_option("--duration", o.duration_s, "stop after S seconds (0: until Ctrl-C)")
      ->check(CLI::Range(0.0, 1e6))
      ->capture_default_str();
  o.events->add_flag("--json", o.json, "one JSON object a line");
  o.events->footer(kGlobalFooter);
  o.check_head = app.add_subcommand(
      "check-head", "look for a live vision source, controller or servo gateway for this robot id (GAZE_ROBOT_ID, "
                    "system.robot_id) on the domain, as each one's start-up check does: exit 0 free, 5 taken");
  o.check_head->add_option("--wait", o.check_wait_s, "seconds discovery is given (default: dds.start_check_s; on DDS Security dds.start_check_secure_s)")
      ->check(CLI::Range(0.05, 10.0));
  o.check_head->footer(kGlobalFooter);
}

/// check-head: the three roles' writers for this robot id, each service's
/// own start-up check at once (discovery waited for once, on one participant).
int check_head(const Cli& o, const gaze::GazeConfig& cfg, int domain) {
  const auto t0 = std::chrono::steady_clock::now();
  gaze::dds::Participant p("gazectl", domain, cfg.robot_id, nullptr);
  std::vector<std::string> taken;
  gaze::dds::StartCheckOptions sc;
  sc.wait_s = o.check_wait_s > 0 ? o.check_wait_s : gaze::dds::start_check_wait_s(cfg.services.dds);
  const auto found = gaze::dds::find_head_writers(
      p, {gaze::dds::HeadRole::kServoGateway, gaze::dds::HeadRole::kController, gaze::dds::HeadRole::kVisionSource}, sc);
  for (const auto role : {gaze::dds::HeadRole::kServoGateway, gaze::dds::HeadRole::kController,
                          gaze::dds::HeadRole::kVisionSource}) {
    std::vector<gaze::dds::HeadWriter> of_role;
    for (const auto& w : found) {
      if (w.role == role) of_role.push_back(w);
    }
    if (!of_role.empty()) taken.push_back(gaze::dds::head_taken_message("gazectl check-head", role, p, of_role));
  }
  const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
  for (const std::string& t : taken) std::cout << t << "\n";
  if (taken.empty()) {
    std::cout << "gazectl check-head: robot id " << p.robot_id() << " on DDS domain " << p.domain_id()
              << ": no live vision source, controller or servo gateway (looked " << std::lround(ms) << " ms)\n";
  }
  return taken.empty() ? kExitOk : gaze::dds::kExitHeadTaken;
}

int print_status(gaze::Client& client, const Cli& o) {
  gaze_msgs_ControllerStatus s;
  if (!client.status(s, o.connect_timeout_s)) {
    std::cerr << "gazectl: no status from the controller\n";
    return kExitNoController;
  }
  std::cout << (o.json ? status_json(s).dump() : status_line(s)) << std::endl;
  return kExitOk;
}

int print_events(gaze::Client& client, const Cli& o) {
  const auto t0 = std::chrono::steady_clock::now();
  int seen = 0;
  for (;;) {
    double left = 3600.0;
    if (o.duration_s > 0.0) {
      left = o.duration_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
      if (left <= 0.0) break;
    }
    gaze_msgs_GazeEvent e;
    if (!client.next_event(e, std::min(left, 0.5))) {
      if (g_interrupted) break;  // Ctrl-C
      continue;
    }
    std::cout << (o.json ? event_json(e).dump() : event_line(e)) << std::endl;
    if (o.count > 0 && ++seen >= o.count) break;
  }
  return kExitOk;
}

/// Sends the goal of the subcommand given; returns its sequence number.
uint64_t send_goal(gaze::Client& client, const Cli& o, const gaze::Client::Options& opt) {
  if (o.look_at->parsed()) {
    return client.look_at({o.xyz[0], o.xyz[1], o.xyz[2]}, opt,
                          o.frame == "world" ? gaze::GoalFrame::kWorld : gaze::GoalFrame::kHeadBase);
  }
  if (o.look_angles->parsed()) return client.look_at_angles(o.angles[0] * kDeg, o.angles[1] * kDeg, o.relative, opt);
  if (o.look_pixel->parsed()) {
    return o.stereo.empty() ? client.look_at_pixel(o.pixel[0], o.pixel[1], o.pixel[2], opt)
                            : client.look_at_stereo_pixels(o.stereo[0], o.stereo[1], o.stereo[2], o.stereo[3], opt);
  }
  if (o.track->parsed()) return client.track(o.target_id, opt);
  if (o.hold->parsed()) return client.hold(opt);
  if (o.home->parsed()) return client.home(opt);
  if (o.relax->parsed()) return client.relax();
  return 0;
}

/// "neck_pitch, neck_roll" for the joints of mask on model.
std::string joint_names(const gaze::HeadModel& model, uint32_t mask) {
  std::string names;
  for (int i = 0; i < model.dof(); ++i) {
    if (((mask >> i) & 1U) == 0U) continue;
    names += (names.empty() ? "" : ", ") + model.joint(i).name + " (" + std::to_string(i) + ")";
  }
  return names;
}

/// The model variants (models.NAME) of the configuration file, empty if none.
std::vector<std::string> model_variants(const std::string& path) {
  std::vector<std::string> names;
  try {
    const YAML::Node models = YAML::LoadFile(path)["models"];
    if (models.IsMap()) {
      for (const auto& kv : models) names.push_back(kv.first.as<std::string>());
    }
  } catch (const YAML::Exception&) {
    // load_config has read the file already: nothing to add here
  }
  return names;
}

/// Without --model and GAZE_MODEL: do the --lock names fit one of the file's model variants?
bool lock_names_fit_a_variant(const Cli& o) {
  if (!gaze::service::effective_model(o.model).empty()) return false;
  for (const std::string& v : model_variants(o.config_path)) {
    try {
      (void)gaze::lock_mask_from_names(*gaze::load_config(o.config_path, v).head, split_commas(o.locks));
      return true;
    } catch (const std::exception&) {
      // not this variant
    }
  }
  return false;
}

/// --lock, resolved on the controller's head: the configuration's model when
/// it has the controller's joint count (status n_joints); without --model
/// and GAZE_MODEL, the one model variant that has it. The mask, and in
/// `note` the joints locked; false with the reason in `note` (exit 2).
bool resolve_locks(const Cli& o, const gaze::GazeConfig& cfg, uint32_t controller_joints, uint32_t& mask,
                   std::string& note) {
  const std::vector<std::string> items = split_commas(o.locks);
  const std::string chosen = gaze::service::effective_model(o.model);
  std::shared_ptr<const gaze::HeadModel> head = cfg.head;
  std::string source = chosen.empty() ? "the configuration's model" : "models." + chosen;
  if (controller_joints != 0 && static_cast<int>(controller_joints) != head->dof()) {
    std::vector<std::string> fits;
    if (chosen.empty()) {
      for (const std::string& v : model_variants(o.config_path)) {
        try {
          const gaze::GazeConfig c = gaze::load_config(o.config_path, v);
          if (c.head->dof() == static_cast<int>(controller_joints)) {
            fits.push_back(v);
            head = c.head;
          }
        } catch (const std::exception&) {
          // a variant that does not load is not the controller's
        }
      }
    }
    if (fits.size() != 1) {
      note = "the controller's head has " + std::to_string(controller_joints) + " joints, " + source + " " +
             std::to_string(cfg.head->dof()) + (chosen.empty() ? "" : " (give the controller's --model)") +
             (fits.empty() ? "" : ": several variants fit, give --model");
      return false;
    }
    source = "models." + fits.front() + ", the controller's " + std::to_string(controller_joints) + " joints";
  }
  try {
    mask = gaze::lock_mask_from_names(*head, items);
  } catch (const std::invalid_argument& e) {
    note = e.what();
    return false;
  }
  note = "locked " + joint_names(*head, mask) + " (" + source + ")";
  return true;
}

/// Its acceptance, then (--wait) its MOTION_DONE, a rejection or preemption, or the timeout.
int await_goal(gaze::Client& client, const Cli& o, uint64_t seq, const std::string& lock_note) {
  const gaze::Client::Result acc = client.wait_accepted(seq, o.connect_timeout_s);
  if (acc.outcome == gaze::Client::Outcome::kRejected) {
    std::cerr << "gazectl: goal " << seq << " rejected: " << acc.text << (lock_note.empty() ? "" : "; ") << lock_note
              << "\n";
    return kExitRejected;
  }
  if (acc.outcome != gaze::Client::Outcome::kAccepted) {
    std::cerr << "gazectl: no answer to goal " << seq << " within " << o.connect_timeout_s << " s\n";
    return kExitTimeout;
  }
  std::printf("goal %llu of client %u accepted%s%s\n", static_cast<unsigned long long>(seq), client.client_id(),
              lock_note.empty() ? "" : "; ", lock_note.c_str());
  if (!o.wait) return kExitOk;
  const gaze::Client::Result done = client.wait_motion_done(seq, o.timeout_s);
  switch (done.outcome) {
    case gaze::Client::Outcome::kDone:
      std::printf("motion done: error %.2f deg\n", done.error_rad / kDeg);
      return kExitOk;
    case gaze::Client::Outcome::kPreempted:
      std::cerr << "gazectl: goal " << seq << " preempted: " << done.text << "\n";
      return kExitRejected;
    case gaze::Client::Outcome::kRejected:
      std::cerr << "gazectl: goal " << seq << " rejected: " << done.text << "\n";
      return kExitRejected;
    default: {
      gaze_msgs_ControllerStatus s;
      std::cerr << "gazectl: goal " << seq << " not reached within " << o.timeout_s << " s";
      if (client.status(s, 0.5)) std::cerr << " (" << status_line(s) << ")";
      std::cerr << "\n";
      return kExitTimeout;
    }
  }
}

}  // namespace

/// The goal's options from the command line (the lock mask comes later, on the controller's head).
gaze::Client::Options goal_options(const Cli& o) {
  gaze::Client::Options opt;
  opt.max_speed_radps = o.speed_dps * kDeg;
  opt.movement_time_s = o.movement_time_s;
  opt.tolerance_rad = o.tolerance_deg * kDeg;
  opt.dwell_s = o.dwell_s;
  opt.saccades = o.saccades == "on"    ? gaze::SaccadeOption::kOn
                 : o.saccades == "off" ? gaze::SaccadeOption::kOff
                                       : gaze::SaccadeOption::kDefault;
  return opt;
}

/// The configuration, checked as the services check theirs (the file and
/// model, CYCLONEDDS_URI, GAZE_DDS_DOMAIN or --domain, GAZE_ROBOT_ID, the
/// --lock names on this model); false with the message printed (exit 2).
bool load_checked(const Cli& o, gaze::GazeConfig& cfg, int& domain) {
  try {
    // --domain over GAZE_DDS_DOMAIN over the file: the client's participant reads the variable.
    if (o.domain >= 0) setenv("GAZE_DDS_DOMAIN", std::to_string(o.domain).c_str(), 1);
    cfg = gaze::load_config(o.config_path, gaze::service::effective_model(o.model));
    gaze::dds::require_cyclone_config(cfg.services.dds.require_config_uri);
    domain = gaze::dds::effective_domain_id(cfg.services.dds.domain_id);
    cfg.robot_id = gaze::dds::effective_robot_id(cfg.robot_id);
    if (!o.locks.empty()) {
      // Names of this model, or (without --model and GAZE_MODEL) of another
      // variant the controller may run: resolved on its head once connected.
      try {
        (void)gaze::lock_mask_from_names(*cfg.head, split_commas(o.locks));
      } catch (const std::invalid_argument&) {
        if (!lock_names_fit_a_variant(o)) throw;
      }
    }
  } catch (const std::invalid_argument& e) {
    std::cerr << "gazectl: --lock: " << e.what() << "\n";
    return false;
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return false;
  }
  return true;
}

/// Connected to the controller: the subcommand.
int run(gaze::Client& client, const Cli& o, const gaze::GazeConfig& cfg) {
  if (o.status->parsed()) return print_status(client, o);
  if (o.events->parsed()) return print_events(client, o);
  gaze::Client::Options opt = goal_options(o);
  std::string lock_note;
  if (!o.locks.empty()) {
    gaze_msgs_ControllerStatus s{};
    const uint32_t joints = client.status(s, o.connect_timeout_s) ? s.n_joints : 0U;
    if (!resolve_locks(o, cfg, joints, opt.lock_mask, lock_note)) {
      std::cerr << "gazectl: --lock " << o.locks << ": " << lock_note << "\n";
      return kExitUsage;
    }
  }
  return await_goal(client, o, send_goal(client, o, opt), lock_note);
}

int main(int argc, char** argv) {
  CLI::App app{"gazectl: tell the running gaze controller what to look at (docs/GOALS.md).\n"
               "Exit status: 0 reached (--wait) or accepted, 1 rejected or preempted, 2 bad arguments or configuration, "
               "3 timed out, 4 no controller found, 5 (check-head) the head is taken."};
  app.set_version_flag("--version", gaze::version_line("gazectl"));
  app.require_subcommand(1);
  Cli o;
  add_commands(app, o);
  try {
    app.parse(argc, argv);
  } catch (const CLI::CallForHelp& e) {
    return app.exit(e);
  } catch (const CLI::CallForVersion& e) {
    return app.exit(e);
  } catch (const CLI::ParseError& e) {
    app.exit(e);
    return kExitUsage;
  }
  if (o.look_pixel->parsed() && o.pixel.empty() == o.stereo.empty()) {
    std::cerr << "gazectl look-at-pixel: give either U V DEPTH or --stereo UL VL UR VR\n";
    return kExitUsage;
  }

  gaze::service::setup_logging("gazectl", o.log_level);
  gaze::GazeConfig cfg;
  int domain = 0;
  if (!load_checked(o, cfg, domain)) return kExitUsage;
  if (o.check_head->parsed()) {
    try {
      return check_head(o, cfg, domain);
    } catch (const std::exception& e) {
      std::cerr << "gazectl: DDS did not start on domain " << domain << ": " << e.what() << "\n";
      return kExitUsage;
    }
  }
  block_stop_signals();
  std::unique_ptr<gaze::Client> client;
  try {
    client = std::make_unique<gaze::Client>(cfg);
  } catch (const std::exception& e) {
    // DDS refused to start: its configuration (CYCLONEDDS_URI's file).
    std::cerr << "gazectl: DDS did not start on domain " << domain << ": " << e.what() << "\n";
    return kExitUsage;
  }
  try {
    const StopSignalThread stop_signals(*client);
    if (!client->wait_for_controller(o.connect_timeout_s)) {
      std::cerr << "gazectl: no gaze controller found on DDS domain " << domain << " within " << o.connect_timeout_s
                << " s (is the system running, with the same CYCLONEDDS_URI and DDS domain: --domain or "
                   "GAZE_DDS_DOMAIN?)\n";
      return kExitNoController;
    }
    return run(*client, o, cfg);
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return kExitNoController;
  }
}
