// gazectl: tell the running gaze controller what to look at, from a shell or a
// script (docs/GOALS.md). Thin front end of gaze::Client.
//
//   gazectl look-at X Y Z [--frame base|world] [--wait [--timeout S]]
//   gazectl look-at-angles PAN_DEG TILT_DEG [--relative]
//   gazectl look-at-pixel U V DEPTH | --stereo UL VL UR VR
//   gazectl track ID | hold | home | relax
//   gazectl status [--json]
//   gazectl events [--count N] [--duration S] [--json]
//
// Exit status: 0 reached (--wait) or accepted; 1 rejected (or preempted while
// waiting); 2 bad arguments or configuration; 3 timed out; 4 no controller found.
// Like every executable of the project it refuses to start without
// CYCLONEDDS_URI (the project's loopback or robot configuration).
#include "gaze/dds/client.hpp"
#include "gaze/dds/service.hpp"

#include "gaze/install.hpp"
#include "gaze/version.hpp"

#include <CLI/CLI.hpp>
#include <nlohmann/json.hpp>
#include <spdlog/spdlog.h>

#include <pthread.h>

#include <atomic>
#include <csignal>
#include <cstdio>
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
           *home = nullptr, *relax = nullptr, *status = nullptr, *events = nullptr;
};

void add_goal_options(CLI::App* c, Cli& o) {
  c->add_flag("--wait", o.wait, "wait for MOTION_DONE (exit 0), a rejection or preemption (1) or the timeout (3)");
  c->add_option("--timeout", o.timeout_s, "seconds to wait with --wait")->check(CLI::Range(0.0, 3600.0));
  c->add_option("--lock", o.locks, "joints held where they are: neck, eyes, joint numbers or names, comma separated");
  c->add_option("--speed", o.speed_dps, "gaze speed limit [deg/s] (0: none)")->check(CLI::Range(0.0, 10000.0));
  c->add_option("--time", o.movement_time_s, "minimum-jerk movement time [s] (0: the controller's gains)")
      ->check(CLI::Range(0.0, 10.0));
  c->add_option("--tolerance", o.tolerance_deg, "reached tolerance [deg] (0: the configured default)")
      ->check(CLI::Range(0.0, 11.0));
  c->add_option("--dwell", o.dwell_s, "time within tolerance before MOTION_DONE [s] (0: default)")->check(CLI::Range(0.0, 10.0));
  c->add_option("--saccades", o.saccades, "on|off|default")->check(CLI::IsMember({"on", "off", "default"}));
}

void add_commands(CLI::App& app, Cli& o) {
  app.add_option("--config", o.config_path, "configuration file (DDS domain, QoS, the head model for --lock)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  gaze::service::add_model_option(app, o.model);
  app.add_option("--connect-timeout", o.connect_timeout_s, "seconds to wait for a controller (exit 4 after)")
      ->check(CLI::Range(0.1, 60.0));
  app.add_option("--log-level", o.log_level, "trace|debug|info|warn|error");

  o.look_at = app.add_subcommand("look-at", "look at a 3-D point X Y Z [m] (head base frame: x forward, y left, z up)");
  o.look_at->add_option("point", o.xyz, "X Y Z [m]")->expected(3)->required();
  o.look_at->add_option("--frame", o.frame, "base (head base frame) or world (refused until a world frame exists)")
      ->check(CLI::IsMember({"base", "world"}));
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
  o.status = app.add_subcommand("status", "print the controller's status once");
  o.status->add_flag("--json", o.json, "as a JSON object");
  o.events = app.add_subcommand("events", "print events as they come (the recent history first) until Ctrl-C");
  o.events->add_option("--count", o.count, "stop after N events")->check(CLI::Range(1, 1000000));
  o.events->add_option("--duration", o.duration_s, "stop after S seconds")->check(CLI::Range(0.0, 1e6));
  o.events->add_flag("--json", o.json, "one JSON object a line");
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

/// Its acceptance, then (--wait) its MOTION_DONE, a rejection or preemption, or the timeout.
int await_goal(gaze::Client& client, const Cli& o, uint64_t seq) {
  const gaze::Client::Result acc = client.wait_accepted(seq, o.connect_timeout_s);
  if (acc.outcome == gaze::Client::Outcome::kRejected) {
    std::cerr << "gazectl: goal " << seq << " rejected: " << acc.text << "\n";
    return kExitRejected;
  }
  if (acc.outcome != gaze::Client::Outcome::kAccepted) {
    std::cerr << "gazectl: no answer to goal " << seq << " within " << o.connect_timeout_s << " s\n";
    return kExitTimeout;
  }
  std::printf("goal %llu of client %u accepted\n", static_cast<unsigned long long>(seq), client.client_id());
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

int main(int argc, char** argv) {
  CLI::App app{"gazectl: tell the running gaze controller what to look at (docs/GOALS.md).\n"
               "Exit status: 0 reached (--wait) or accepted, 1 rejected or preempted, 2 bad arguments, 3 timed out, "
               "4 no controller found."};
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
  try {
    cfg = gaze::load_config(o.config_path, gaze::service::effective_model(o.model));
    gaze::dds::require_cyclone_config(cfg.services.dds.require_config_uri);
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return kExitUsage;
  }
  gaze::Client::Options opt;
  try {
    opt.lock_mask = o.locks.empty() ? 0U : gaze::lock_mask_from_names(*cfg.head, split_commas(o.locks));
  } catch (const std::invalid_argument& e) {
    std::cerr << "gazectl: --lock: " << e.what() << "\n";
    return kExitUsage;
  }
  opt.max_speed_radps = o.speed_dps * kDeg;
  opt.movement_time_s = o.movement_time_s;
  opt.tolerance_rad = o.tolerance_deg * kDeg;
  opt.dwell_s = o.dwell_s;
  opt.saccades = o.saccades == "on"    ? gaze::SaccadeOption::kOn
                 : o.saccades == "off" ? gaze::SaccadeOption::kOff
                                       : gaze::SaccadeOption::kDefault;
  try {
    block_stop_signals();
    gaze::Client client(cfg);
    const StopSignalThread stop_signals(client);
    if (!client.wait_for_controller(o.connect_timeout_s)) {
      std::cerr << "gazectl: no gaze controller found on DDS domain within " << o.connect_timeout_s
                << " s (is the system running, with the same CYCLONEDDS_URI and GAZE_DDS_DOMAIN?)\n";
      return kExitNoController;
    }
    if (o.status->parsed()) return print_status(client, o);
    if (o.events->parsed()) return print_events(client, o);
    return await_goal(client, o, send_goal(client, o, opt));
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return kExitNoController;
  }
}
