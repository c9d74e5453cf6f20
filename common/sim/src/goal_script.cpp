// The goal script of gaze_sim --goals (docs/GOALS.md).
#include "gaze/closed_loop.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <numbers>
#include <set>
#include <stdexcept>

namespace gaze {
namespace {

constexpr double kRad = std::numbers::pi / 180.0;

struct Ctx {
  const std::string& file;
  size_t index;
  [[noreturn]] void fail(const std::string& key, const std::string& what) const {
    throw std::runtime_error(file + ": goals[" + std::to_string(index) + "]" + (key.empty() ? "" : "." + key) + ": " + what);
  }
  double number(const YAML::Node& n, const std::string& key, double lo, double hi, const char* unit) const {
    double x = 0.0;
    if (!n.IsScalar() || !YAML::convert<double>::decode(n, x) || !std::isfinite(x) || x < lo || x > hi) {
      fail(key, "expected a number in [" + std::to_string(lo) + ", " + std::to_string(hi) + "] " + unit);
    }
    return x;
  }
  std::vector<double> numbers(const YAML::Node& n, const std::string& key, size_t count, const char* unit) const {
    if (!n.IsSequence() || n.size() != count) fail(key, "expected a list of " + std::to_string(count) + " numbers " + unit);
    std::vector<double> v;
    for (size_t i = 0; i < count; ++i) v.push_back(number(n[i], key, -1e6, 1e6, unit));
    return v;
  }
};

uint32_t locks(const Ctx& c, const YAML::Node& n, const HeadModel& model) {
  if (!n.IsSequence()) c.fail("lock", "expected a list of joints: neck, eyes, joint numbers or names");
  std::vector<std::string> items;
  for (const YAML::Node& item : n) items.push_back(item.Scalar());
  try {
    return lock_mask_from_names(model, items);
  } catch (const std::invalid_argument& e) {
    c.fail("lock", e.what());
  }
}

}  // namespace

GoalScript load_goal_script(const std::string& path, const HeadModel& model) {
  YAML::Node root;
  try {
    root = YAML::LoadFile(path);
  } catch (const YAML::Exception& e) {
    throw std::runtime_error(path + ": cannot read the goal script: " + e.what());
  }
  GoalScript script;
  if (!root.IsMap()) throw std::runtime_error(path + ": expected a map with 'goals:' (and optionally 'targets:')");
  for (const auto& kv : root) {
    const std::string k = kv.first.Scalar();
    if (k != "goals" && k != "targets") throw std::runtime_error(path + ": " + k + ": unknown key, expected goals or targets");
  }
  if (const YAML::Node t = root["targets"]) {
    if (!t.IsSequence()) throw std::runtime_error(path + ": targets: expected a list of trajectory specs (targets 1, 2, ...)");
    for (const YAML::Node& x : t) script.targets.push_back(x.Scalar());
  }
  const YAML::Node goals = root["goals"];
  if (!goals || !goals.IsSequence()) throw std::runtime_error(path + ": goals: expected a list of timed goals");
  const std::set<std::string> modes = {"track", "look_at", "look_at_angles", "look_at_pixel", "hold", "home", "relax"};
  const std::set<std::string> options = {"at_s", "client", "tolerance_deg", "dwell_s", "speed_deg_s", "time_s",
                                         "saccades", "lock", "relative", "frame"};
  uint64_t seq = 0;
  double last_t = -1.0;
  for (size_t i = 0; i < goals.size(); ++i) {
    const Ctx c{path, i};
    const YAML::Node e = goals[i];
    if (!e.IsMap()) c.fail("", "expected a map with at_s and one mode");
    TimedGoal tg;
    GazeGoal& g = tg.goal;
    std::string mode;
    for (const auto& kv : e) {
      const std::string k = kv.first.Scalar();
      if (modes.count(k) != 0) {
        if (!mode.empty()) c.fail(k, "a second mode (already " + mode + ")");
        mode = k;
      } else if (options.count(k) == 0) {
        c.fail(k, "unknown key; modes: track, look_at, look_at_angles, look_at_pixel, hold, home, relax; options: at_s, "
                  "client, tolerance_deg, dwell_s, speed_deg_s, time_s, saccades, lock, relative, frame");
      }
    }
    if (mode.empty()) c.fail("", "no mode: expected one of track, look_at, look_at_angles, look_at_pixel, hold, home, relax");
    if (!e["at_s"]) c.fail("at_s", "missing: the time of the goal [s]");
    tg.t_s = c.number(e["at_s"], "at_s", 0.0, 1e6, "s");
    if (tg.t_s < last_t) c.fail("at_s", "goals must be in time order");
    last_t = tg.t_s;
    g.client_id = e["client"] ? static_cast<uint32_t>(c.number(e["client"], "client", 1, 4e9, "")) : 1U;
    g.goal_seq = ++seq;
    const YAML::Node v = e[mode];
    if (mode == "track") {
      g.mode = GoalMode::kTrackTarget;
      g.target_id = static_cast<uint32_t>(c.number(v, mode, 0, 4e9, "(target id)"));
    } else if (mode == "look_at") {
      g.mode = GoalMode::kLookAtPoint;
      const auto p = c.numbers(v, mode, 3, "[m]");
      g.point_m = Eigen::Vector3d(p[0], p[1], p[2]);
      if (e["frame"]) g.frame = e["frame"].Scalar() == "world" ? GoalFrame::kWorld : GoalFrame::kHeadBase;
    } else if (mode == "look_at_angles") {
      g.mode = GoalMode::kLookAtAngles;
      const auto a = c.numbers(v, mode, 2, "[deg]");
      g.angles_rad = Eigen::Vector2d(a[0] * kRad, a[1] * kRad);
      g.relative = e["relative"] && e["relative"].as<bool>();
    } else if (mode == "look_at_pixel") {
      g.mode = GoalMode::kLookAtPixel;
      if (!v.IsSequence() || (v.size() != 3 && v.size() != 4)) c.fail(mode, "expected [u, v, depth_m] or [uL, vL, uR, vR]");
      const auto p = c.numbers(v, mode, v.size(), "[px]");
      if (p.size() == 3) {
        g.pixel_px = {p[0], p[1], 0.0, 0.0};
        g.depth_m = p[2];
      } else {
        g.stereo = true;
        g.pixel_px = {p[0], p[1], p[2], p[3]};
      }
    } else if (mode == "hold") {
      g.mode = GoalMode::kHold;
    } else if (mode == "home") {
      g.mode = GoalMode::kHome;
    } else {
      g.mode = GoalMode::kRelax;
    }
    if (e["tolerance_deg"]) g.tolerance_rad = c.number(e["tolerance_deg"], "tolerance_deg", 0.0, 11.0, "deg") * kRad;
    if (e["dwell_s"]) g.dwell_s = c.number(e["dwell_s"], "dwell_s", 0.0, 10.0, "s");
    if (e["speed_deg_s"]) g.max_speed_radps = c.number(e["speed_deg_s"], "speed_deg_s", 0.0, 1e4, "deg/s") * kRad;
    if (e["time_s"]) g.movement_time_s = c.number(e["time_s"], "time_s", 0.0, 10.0, "s");
    if (e["saccades"]) {
      const std::string s = e["saccades"].Scalar();
      if (s != "on" && s != "off" && s != "true" && s != "false") c.fail("saccades", "expected on or off");
      g.saccades = s == "on" || s == "true" ? SaccadeOption::kOn : SaccadeOption::kOff;
    }
    if (e["lock"]) g.lock_mask = locks(c, e["lock"], model);
    script.goals.push_back(tg);
  }
  return script;
}

}  // namespace gaze
