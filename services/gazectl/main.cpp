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

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"gazectl: tell the running gaze controller what to look at (docs/GOALS.md).\n"
               "Exit status: 0 reached (--wait) or accepted, 1 rejected or preempted, 2 bad arguments, 3 timed out, "
               "4 no controller found."};
  app.set_version_flag("--version", gaze::version_line("gazectl"));
  app.require_subcommand(1);
  std::string config_path = default_config(), log_level = "warn";
  double connect_timeout_s = 3.0, timeout_s = 10.0;
  bool wait = false, json = false;
  std::string locks, saccades = "default";
  double speed_dps = 0.0, movement_time_s = 0.0, tolerance_deg = 0.0, dwell_s = 0.0;
  app.add_option("--config", config_path, "configuration file (DDS domain, QoS, the head model for --lock)")
      ->check(CLI::ExistingFile)
      ->capture_default_str();
  std::string model;
  gaze::service::add_model_option(app, model);
  app.add_option("--connect-timeout", connect_timeout_s, "seconds to wait for a controller (exit 4 after)")
      ->check(CLI::Range(0.1, 60.0));
  app.add_option("--log-level", log_level, "trace|debug|info|warn|error");

  auto goal_options = [&](CLI::App* c) {
    c->add_flag("--wait", wait, "wait for MOTION_DONE (exit 0), a rejection or preemption (1) or the timeout (3)");
    c->add_option("--timeout", timeout_s, "seconds to wait with --wait")->check(CLI::Range(0.0, 3600.0));
    c->add_option("--lock", locks, "joints held where they are: neck, eyes, joint numbers or names, comma separated");
    c->add_option("--speed", speed_dps, "gaze speed limit [deg/s] (0: none)")->check(CLI::Range(0.0, 10000.0));
    c->add_option("--time", movement_time_s, "minimum-jerk movement time [s] (0: the controller's gains)")
        ->check(CLI::Range(0.0, 10.0));
    c->add_option("--tolerance", tolerance_deg, "reached tolerance [deg] (0: the configured default)")
        ->check(CLI::Range(0.0, 11.0));
    c->add_option("--dwell", dwell_s, "time within tolerance before MOTION_DONE [s] (0: default)")->check(CLI::Range(0.0, 10.0));
    c->add_option("--saccades", saccades, "on|off|default")->check(CLI::IsMember({"on", "off", "default"}));
  };

  std::vector<double> xyz;
  std::string frame = "base";
  auto* look_at = app.add_subcommand("look-at", "look at a 3-D point X Y Z [m] (head base frame: x forward, y left, z up)");
  look_at->add_option("point", xyz, "X Y Z [m]")->expected(3)->required();
  look_at->add_option("--frame", frame, "base (head base frame) or world (refused until a world frame exists)")
      ->check(CLI::IsMember({"base", "world"}));
  goal_options(look_at);

  std::vector<double> angles;
  bool relative = false;
  auto* look_angles = app.add_subcommand("look-at-angles", "point the camera axis at PAN TILT [deg] (pan left +, tilt up +)");
  look_angles->add_option("angles", angles, "PAN TILT [deg]")->expected(2)->required();
  look_angles->add_flag("--relative", relative, "relative to the current pointing angles");
  goal_options(look_angles);

  std::vector<double> pixel, stereo;
  auto* look_pixel = app.add_subcommand("look-at-pixel", "look at what the camera sees at pixel U V at DEPTH [m], or at a stereo pair");
  look_pixel->add_option("pixel", pixel, "U V DEPTH ([px], [px], [m]; u to the right, v down)")->expected(3);
  look_pixel->add_option("--stereo", stereo, "UL VL UR VR [px] of a rectified stereo pair (depth from the disparity)")
      ->expected(4);
  goal_options(look_pixel);

  uint32_t target_id = 0;
  auto* track = app.add_subcommand("track", "track target ID as vision reports it");
  track->add_option("id", target_id, "target id")->required();
  goal_options(track);
  auto* hold = app.add_subcommand("hold", "keep the current fixation point");
  goal_options(hold);
  auto* home = app.add_subcommand("home", "go to the most comfortable posture looking straight ahead");
  goal_options(home);
  auto* relax = app.add_subcommand("relax", "zero command: the head stays where it is");
  auto* status = app.add_subcommand("status", "print the controller's status once");
  status->add_flag("--json", json, "as a JSON object");
  int count = 0;
  double duration_s = 0.0;
  auto* events = app.add_subcommand("events", "print events as they come (the recent history first) until Ctrl-C");
  events->add_option("--count", count, "stop after N events")->check(CLI::Range(1, 1000000));
  events->add_option("--duration", duration_s, "stop after S seconds")->check(CLI::Range(0.0, 1e6));
  events->add_flag("--json", json, "one JSON object a line");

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
  if (look_pixel->parsed() && pixel.empty() == stereo.empty()) {
    std::cerr << "gazectl look-at-pixel: give either U V DEPTH or --stereo UL VL UR VR\n";
    return kExitUsage;
  }

  gaze::service::setup_logging("gazectl", log_level);
  gaze::GazeConfig cfg;
  try {
    cfg = gaze::load_config(config_path, gaze::service::effective_model(model));
    gaze::dds::require_cyclone_config(cfg.services.dds.require_config_uri);
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return kExitUsage;
  }
  gaze::Client::Options opt;
  try {
    opt.lock_mask = locks.empty() ? 0U : gaze::lock_mask_from_names(*cfg.head, split_commas(locks));
  } catch (const std::invalid_argument& e) {
    std::cerr << "gazectl: --lock: " << e.what() << "\n";
    return kExitUsage;
  }
  opt.max_speed_radps = speed_dps * kDeg;
  opt.movement_time_s = movement_time_s;
  opt.tolerance_rad = tolerance_deg * kDeg;
  opt.dwell_s = dwell_s;
  opt.saccades = saccades == "on" ? gaze::SaccadeOption::kOn : saccades == "off" ? gaze::SaccadeOption::kOff
                                                                                  : gaze::SaccadeOption::kDefault;
  try {
    block_stop_signals();
    gaze::Client client(cfg);
    const StopSignalThread stop_signals(client);
    if (!client.wait_for_controller(connect_timeout_s)) {
      std::cerr << "gazectl: no gaze controller found on DDS domain within " << connect_timeout_s
                << " s (is the system running, with the same CYCLONEDDS_URI and GAZE_DDS_DOMAIN?)\n";
      return kExitNoController;
    }
    if (status->parsed()) {
      gaze_msgs_ControllerStatus s;
      if (!client.status(s, connect_timeout_s)) {
        std::cerr << "gazectl: no status from the controller\n";
        return kExitNoController;
      }
      std::cout << (json ? status_json(s).dump() : status_line(s)) << std::endl;
      return kExitOk;
    }
    if (events->parsed()) {
      const auto t0 = std::chrono::steady_clock::now();
      int seen = 0;
      for (;;) {
        double left = 3600.0;
        if (duration_s > 0.0) {
          left = duration_s - std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
          if (left <= 0.0) break;
        }
        gaze_msgs_GazeEvent e;
        if (!client.next_event(e, std::min(left, 0.5))) {
          if (g_interrupted) break;  // Ctrl-C
          continue;
        }
        std::cout << (json ? event_json(e).dump() : event_line(e)) << std::endl;
        if (count > 0 && ++seen >= count) break;
      }
      return kExitOk;
    }
    uint64_t seq = 0;
    if (look_at->parsed()) {
      seq = client.look_at({xyz[0], xyz[1], xyz[2]}, opt, frame == "world" ? gaze::GoalFrame::kWorld : gaze::GoalFrame::kHeadBase);
    } else if (look_angles->parsed()) {
      seq = client.look_at_angles(angles[0] * kDeg, angles[1] * kDeg, relative, opt);
    } else if (look_pixel->parsed()) {
      seq = stereo.empty() ? client.look_at_pixel(pixel[0], pixel[1], pixel[2], opt)
                           : client.look_at_stereo_pixels(stereo[0], stereo[1], stereo[2], stereo[3], opt);
    } else if (track->parsed()) {
      seq = client.track(target_id, opt);
    } else if (hold->parsed()) {
      seq = client.hold(opt);
    } else if (home->parsed()) {
      seq = client.home(opt);
    } else if (relax->parsed()) {
      seq = client.relax();
    }
    const gaze::Client::Result acc = client.wait_accepted(seq, connect_timeout_s);
    if (acc.outcome == gaze::Client::Outcome::kRejected) {
      std::cerr << "gazectl: goal " << seq << " rejected: " << acc.text << "\n";
      return kExitRejected;
    }
    if (acc.outcome != gaze::Client::Outcome::kAccepted) {
      std::cerr << "gazectl: no answer to goal " << seq << " within " << connect_timeout_s << " s\n";
      return kExitTimeout;
    }
    std::printf("goal %llu of client %u accepted\n", static_cast<unsigned long long>(seq), client.client_id());
    if (!wait) return kExitOk;
    const gaze::Client::Result done = client.wait_motion_done(seq, timeout_s);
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
        std::cerr << "gazectl: goal " << seq << " not reached within " << timeout_s << " s";
        if (client.status(s, 0.5)) std::cerr << " (" << status_line(s) << ")";
        std::cerr << "\n";
        return kExitTimeout;
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "gazectl: " << e.what() << "\n";
    return kExitNoController;
  }
}
