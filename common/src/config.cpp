#include "gaze/config.hpp"

#include <yaml-cpp/yaml.h>

#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <set>
#include <sstream>

namespace gaze {
namespace {

std::string fmt_range(double lo, double hi) {
  std::ostringstream o;
  o << '[' << lo << ", " << hi << ']';
  return o.str();
}

// a.b.c.d, each 0..255 (no host names: the servo link must not depend on a resolver).
bool is_ipv4(const std::string& s) {
  unsigned a[4];
  char tail = 0;
  if (std::sscanf(s.c_str(), "%3u.%3u.%3u.%3u%c", &a[0], &a[1], &a[2], &a[3], &tail) != 4) return false;
  for (unsigned x : a) {
    if (x > 255) return false;
  }
  return s.find_first_not_of("0123456789.") == std::string::npos;
}

std::string shown(const YAML::Node& n) {
  if (n.IsScalar()) return "'" + n.Scalar() + "'";
  if (n.IsSequence()) return "a list";
  if (n.IsMap()) return "a map";
  return "nothing";
}

// One YAML map, read key by key; remembers what was read so that unknown keys
// (typos) are reported instead of silently ignored.
class Section {
 public:
  Section(YAML::Node node, std::string path, const std::string& file)
      : node_(std::move(node)), path_(std::move(path)), file_(file) {
    if (node_ && !node_.IsNull() && !node_.IsMap()) fail_key("", "expected a map of keys, got " + shown(node_));
  }

  [[noreturn]] void fail_key(const std::string& key, const std::string& what) const {
    throw ConfigError(file_ + ": " + full(key) + ": " + what);
  }

  double number(const std::string& key, double def, double lo, double hi, const char* unit) {
    const YAML::Node v = get(key);
    if (!v) return def;
    double x = 0.0;
    if (!v.IsScalar() || !YAML::convert<double>::decode(v, x) || !std::isfinite(x) || x < lo || x > hi) {
      fail_key(key, "expected a number in " + fmt_range(lo, hi) + " " + unit + ", got " + shown(v));
    }
    return x;
  }

  int integer(const std::string& key, int def, int lo, int hi) {
    const double x = number(key, def, lo, hi, "(integer)");
    if (x != std::floor(x)) fail_key(key, "expected an integer in " + fmt_range(lo, hi) + ", got " + std::to_string(x));
    return static_cast<int>(x);
  }

  bool boolean(const std::string& key, bool def) {
    const YAML::Node v = get(key);
    if (!v) return def;
    bool b = false;
    if (!v.IsScalar() || !YAML::convert<bool>::decode(v, b)) fail_key(key, "expected true or false, got " + shown(v));
    return b;
  }

  std::string text(const std::string& key, const std::string& def, const std::vector<std::string>& allowed = {}) {
    const YAML::Node v = get(key);
    if (!v) return def;
    if (!v.IsScalar()) fail_key(key, "expected a string, got " + shown(v));
    const std::string s = v.Scalar();
    if (!allowed.empty()) {
      bool ok = false;
      std::string list;
      for (const std::string& a : allowed) {
        ok = ok || a == s;
        list += (list.empty() ? "" : "|") + a;
      }
      if (!ok) fail_key(key, "expected one of " + list + ", got '" + s + "'");
    }
    return s;
  }

  /// A list of numbers in [lo, hi]; size must be `size` if size > 0.
  std::vector<double> numbers(const std::string& key, const std::vector<double>& def, double lo, double hi,
                              const char* unit, int size = 0) {
    const YAML::Node v = get(key);
    if (!v) return def;
    if (!v.IsSequence()) fail_key(key, "expected a list of numbers in " + fmt_range(lo, hi) + " " + unit + ", got " + shown(v));
    if (size > 0 && static_cast<int>(v.size()) != size) {
      fail_key(key, "expected " + std::to_string(size) + " values, got " + std::to_string(v.size()));
    }
    std::vector<double> out;
    for (size_t i = 0; i < v.size(); ++i) {
      double x = 0.0;
      if (!v[i].IsScalar() || !YAML::convert<double>::decode(v[i], x) || !std::isfinite(x) || x < lo || x > hi) {
        fail_key(key, "element " + std::to_string(i) + ": expected a number in " + fmt_range(lo, hi) + " " + unit +
                          ", got " + shown(v[i]));
      }
      out.push_back(x);
    }
    return out;
  }

  Section child(const std::string& key) { return Section(get(key), full(key), file_); }
  /// Marks a key as known without reading it (read elsewhere).
  void skip(const std::string& key) { used_.insert(key); }

  /// Reports the first key that was never read.
  void finish() const {
    if (!node_ || !node_.IsMap()) return;
    for (const auto& kv : node_) {
      const std::string k = kv.first.as<std::string>();
      if (!used_.count(k)) fail_key(k, "unknown key (check the spelling; see config/gaze.yaml for the keys)");
    }
  }

 private:
  YAML::Node get(const std::string& key) {
    used_.insert(key);
    if (!node_ || !node_.IsMap()) return YAML::Node(YAML::NodeType::Undefined);
    YAML::Node v = node_[key];
    if (v && v.IsNull()) return YAML::Node(YAML::NodeType::Undefined);
    return v;
  }
  std::string full(const std::string& key) const {
    if (key.empty()) return path_.empty() ? "(top level)" : path_;
    return path_.empty() ? key : path_ + "." + key;
  }

  YAML::Node node_;
  std::string path_;
  const std::string& file_;
  std::set<std::string> used_;
};

Eigen::Vector3d vec3(const std::vector<double>& v) { return {v[0], v[1], v[2]}; }

VecJ vecj(const std::vector<double>& v) {
  VecJ out(static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) out[static_cast<Eigen::Index>(i)] = v[i];
  return out;
}

std::vector<double> to_vector(const Eigen::Vector3d& v) { return {v[0], v[1], v[2]}; }

}  // namespace

GazeConfig load_config_string(const std::string& yaml, const std::string& source, const std::string& base_dir,
                              const std::string& model_variant) {
  YAML::Node root;
  try {
    root = YAML::Load(yaml);
  } catch (const YAML::Exception& e) {
    throw ConfigError(source + ": invalid YAML at line " + std::to_string(e.mark.line + 1) + ", column " +
                      std::to_string(e.mark.column + 1) + ": " + e.msg);
  }
  // models: named overlays (section -> key -> value) over the sections.
  const YAML::Node models = root.IsMap() ? root["models"] : YAML::Node(YAML::NodeType::Undefined);
  std::string variants;
  if (models && !models.IsNull()) {
    if (!models.IsMap()) throw ConfigError(source + ": models: expected a map of model variants, got " + shown(models));
    for (const auto& v : models) {
      const std::string name = v.first.as<std::string>();
      variants += (variants.empty() ? "" : "|") + name;
      if (!(v.second.IsMap() || v.second.IsNull())) {
        throw ConfigError(source + ": models." + name + ": expected a map of sections, got " + shown(v.second));
      }
      for (const auto& sec : v.second) {
        if (!sec.second.IsMap()) {
          throw ConfigError(source + ": models." + name + "." + sec.first.as<std::string>() +
                            ": expected a map of keys of that section, got " + shown(sec.second));
        }
      }
    }
  }
  if (!model_variant.empty()) {
    if (!models || !models.IsMap() || !models[model_variant]) {
      throw ConfigError(source + ": models." + model_variant + ": no such model variant (expected one of " +
                        (variants.empty() ? std::string("none: the file has no models section") : variants) + ")");
    }
    for (const auto& sec : models[model_variant]) {
      const std::string name = sec.first.as<std::string>();
      if (name == "models") throw ConfigError(source + ": models." + model_variant + ".models: a variant cannot hold variants");
      for (const auto& kv : sec.second) root[name][kv.first.as<std::string>()] = kv.second;
    }
  }
  GazeConfig c;
  c.source = source;
  c.model.variant = model_variant;
  Section top(root, "", source);
  top.skip("models");

  Section timing = top.child("timing");
  const double T = timing.number("control_period_s", 0.030, 0.001, 1.0, "s");
  timing.finish();
  c.control_period_s = T;

  Section model = top.child("model");
  const std::string urdf = model.text("urdf", "armar3_head_6dof.urdf");
  c.model.urdf_path = std::filesystem::path(urdf).is_absolute() ? urdf : (std::filesystem::path(base_dir) / urdf).string();
  c.model.base_link = model.text("base_link", c.model.base_link);
  c.model.camera_link = model.text("camera_link", c.model.camera_link);
  c.model.second_camera_link = model.text("second_camera_link", "");
  // Load the URDF now: the per-joint lists below must have its joint count.
  if (c.model.second_camera_link.empty()) {
    c.head = std::make_shared<const HeadModel>(HeadModel::from_urdf_file(c.model.urdf_path, c.model.base_link, c.model.camera_link));
  } else {
    try {
      c.head = std::make_shared<const HeadModel>(HeadModel::from_urdf_file_two_eyes(
          c.model.urdf_path, c.model.base_link, c.model.camera_link, c.model.second_camera_link));
    } catch (const ModelError& e) {
      model.fail_key("second_camera_link", "'" + c.model.second_camera_link +
                                               "': expected a camera whose pan joint branches off the chain to '" +
                                               c.model.camera_link + "' (a two-eye head): " + e.what());
    }
  }
  const int n = c.head->dof();
  const std::vector<double> priority = model.numbers("priority", std::vector<double>(static_cast<size_t>(n), 1.0), 1.0, 1000.0, "(-)", n);
  const std::vector<double> accel = model.numbers("accel_max_radps2", std::vector<double>(static_cast<size_t>(n), 10.0), 0.1, 1000.0, "rad/s^2", n);
  const std::vector<double> q0 = model.numbers("q_initial_rad", {}, -3.2, 3.2, "rad", n);
  model.finish();

  auto& e = c.controller.estimator;
  Section est = top.child("estimator");
  e.period_s = T;
  e.sigma_r_m = vec3(est.numbers("sigma_r_m", to_vector(e.sigma_r_m), 1e-5, 1.0, "m", 3));
  e.adaptive = est.boolean("adaptive", e.adaptive);
  e.a_sigma_q = est.number("a_sigma_q", e.a_sigma_q, 0.0, 1e6, "1/s^2.5");
  e.b_sigma_q = est.number("b_sigma_q", e.b_sigma_q, 1e-3, 1e4, "m/s^2.5");
  e.deadband_m = est.number("deadband_m", e.deadband_m, 0.0, 1.0, "m");
  e.rest_b_sigma_q = est.number("rest_b_sigma_q", e.rest_b_sigma_q, 0.0, 1e4, "m/s^2.5");
  e.rest_speed_mps = est.number("rest_speed_mps", e.rest_speed_mps, 0.0, 10.0, "m/s");
  e.sigma_q_max = est.number("sigma_q_max", e.sigma_q_max, 1e-3, 1e5, "m/s^2.5");
  e.imm = est.boolean("imm", e.imm);
  e.imm_steady_sigma_q = est.number("imm_steady_sigma_q", e.imm_steady_sigma_q, 1e-4, 10.0, "m/sqrt(s)");
  e.imm_stay_steady = est.number("imm_stay_steady", e.imm_stay_steady, 0.5, 0.9999, "");
  e.imm_stay_manoeuvre = est.number("imm_stay_manoeuvre", e.imm_stay_manoeuvre, 0.5, 0.9999, "");
  e.fuse_at_capture = est.boolean("fuse_at_capture", e.fuse_at_capture);
  e.max_age_s = est.number("max_age_s", e.max_age_s, 0.01, 10.0, "s");
  e.max_future_s = est.number("max_future_s", e.max_future_s, 0.0, 1.0, "s");
  e.init_sigma_v_mps = est.number("init_sigma_v_mps", e.init_sigma_v_mps, 1e-3, 100.0, "m/s");
  e.init_sigma_a_mps2 = est.number("init_sigma_a_mps2", e.init_sigma_a_mps2, 1e-3, 1000.0, "m/s^2");
  est.finish();
  if (e.sigma_q_max < e.b_sigma_q) {
    throw ConfigError(source + ": estimator.sigma_q_max: expected >= estimator.b_sigma_q (" + std::to_string(e.b_sigma_q) + ")");
  }

  auto& k = c.controller.control;
  Section ctl = top.child("control");
  k.period_s = T;
  k.gain_mode = ctl.text("gain_mode", "adaptive", {"constant", "adaptive"}) == "constant" ? GainMode::kConstant : GainMode::kAdaptive;
  k.kp_constant = ctl.number("kp_constant", k.kp_constant, 0.01, 100.0, "1/s");
  k.a_kp = ctl.number("a_kp", k.a_kp, 0.0, 1e4, "1/(s rad^2)");
  k.b_kp = ctl.number("b_kp", k.b_kp, 0.0, 1e4, "1/(s rad)");
  k.c_kp = ctl.number("c_kp", k.c_kp, 0.01, 100.0, "1/s");
  k.kp_max = ctl.number("kp_max", k.kp_max, 0.01, 0.9 / T, "1/s (below 0.9/T for a stable discrete loop)");
  const std::string ff = ctl.text("ff_mode", "adaptive", {"off", "unit", "adaptive"});
  k.ff_mode = ff == "off" ? FeedforwardMode::kOff : ff == "unit" ? FeedforwardMode::kUnit : FeedforwardMode::kAdaptive;
  k.ff_slow_speed_lo_radps = ctl.number("ff_slow_speed_lo_radps", k.ff_slow_speed_lo_radps, 0.0, 10.0, "rad/s");
  k.ff_slow_speed_hi_radps = ctl.number("ff_slow_speed_hi_radps", k.ff_slow_speed_hi_radps, 0.0, 10.0, "rad/s");
  k.ff_small_err_lo_rad = ctl.number("ff_small_err_lo_rad", k.ff_small_err_lo_rad, 0.0, 1.0, "rad");
  k.ff_small_err_hi_rad = ctl.number("ff_small_err_hi_rad", k.ff_small_err_hi_rad, 0.0, 1.0, "rad");
  k.ff_max_speed_lo_radps = ctl.number("ff_max_speed_lo_radps", k.ff_max_speed_lo_radps, 0.0, 100.0, "rad/s");
  k.ff_max_speed_hi_radps = ctl.number("ff_max_speed_hi_radps", k.ff_max_speed_hi_radps, 0.0, 100.0, "rad/s");
  ctl.finish();
  auto ordered = [&](const char* lo_key, double lo, const char* hi_key, double hi) {
    if (!(lo <= hi)) {
      throw ConfigError(source + ": control." + hi_key + ": expected >= control." + lo_key + " (" + std::to_string(lo) +
                        "), got " + std::to_string(hi));
    }
  };
  ordered("ff_slow_speed_lo_radps", k.ff_slow_speed_lo_radps, "ff_slow_speed_hi_radps", k.ff_slow_speed_hi_radps);
  ordered("ff_small_err_lo_rad", k.ff_small_err_lo_rad, "ff_small_err_hi_rad", k.ff_small_err_hi_rad);
  ordered("ff_slow_speed_hi_radps", k.ff_slow_speed_hi_radps, "ff_max_speed_lo_radps", k.ff_max_speed_lo_radps);
  ordered("ff_max_speed_lo_radps", k.ff_max_speed_lo_radps, "ff_max_speed_hi_radps", k.ff_max_speed_hi_radps);

  auto& fc = c.controller.full;
  Section fcs = top.child("full_controller");
  fc.beyond_paper = fcs.boolean("beyond_paper", fc.beyond_paper);
  fc.extrapolation_fraction = fcs.number("extrapolation_fraction", fc.extrapolation_fraction, 0.05, 1.0, "(-)");
  fc.a_kp = fcs.number("a_kp", fc.a_kp, 0.0, 1e4, "1/(s rad^2)");
  fc.b_kp = fcs.number("b_kp", fc.b_kp, 0.0, 1e4, "1/(s rad)");
  fc.c_kp = fcs.number("c_kp", fc.c_kp, 0.01, 100.0, "1/s");
  fc.kp_max = fcs.number("kp_max", fc.kp_max, 0.01, 0.9 / T, "1/s (below 0.9/T for a stable discrete loop)");
  fc.kp_delay_margin_rad = fcs.number("kp_delay_margin_rad", fc.kp_delay_margin_rad, 0.0, 1.5, "rad");
  fc.feedforward_at_low_speed = fcs.boolean("feedforward_at_low_speed", fc.feedforward_at_low_speed);
  fc.jump_reset_nis = fcs.number("jump_reset_nis", fc.jump_reset_nis, 0.0, 1e6, "(-)");
  {
    std::vector<double> def;
    for (double q : fc.imm_smooth_sigma_q) {
      if (q > 0.0) def.push_back(q);
    }
    const std::vector<double> qs = fcs.numbers("imm_smooth_sigma_q", def, 1e-3, 1e4, "m/s^2.5");
    if (qs.size() > fc.imm_smooth_sigma_q.size()) {
      throw ConfigError(source + ": full_controller.imm_smooth_sigma_q: expected at most " +
                        std::to_string(fc.imm_smooth_sigma_q.size()) + " values ([] = no smooth model), got " +
                        std::to_string(qs.size()));
    }
    fc.imm_smooth_sigma_q = {};
    std::copy(qs.begin(), qs.end(), fc.imm_smooth_sigma_q.begin());
  }
  fc.imm_stay_smooth = fcs.number("imm_stay_smooth", fc.imm_stay_smooth, 0.5, 0.9999, "(-)");
  fc.imm_enter_smooth = fcs.number("imm_enter_smooth", fc.imm_enter_smooth, 0.0, 0.1, "(-)");
  fcs.finish();
  {
    const double n_smooth = static_cast<double>(
        std::count_if(fc.imm_smooth_sigma_q.begin(), fc.imm_smooth_sigma_q.end(), [](double q) { return q > 0.0; }));
    const double room = std::min(1.0 - e.imm_stay_steady, 1.0 - e.imm_stay_manoeuvre);
    if (fc.imm_enter_smooth > 0.0 && n_smooth * fc.imm_enter_smooth >= room) {
      throw ConfigError(source + ": full_controller.imm_enter_smooth: expected, times the " +
                        std::to_string(static_cast<int>(n_smooth)) +
                        " smooth models, below 1 - estimator.imm_stay_steady and 1 - estimator.imm_stay_manoeuvre (" +
                        std::to_string(room) + "), got " + std::to_string(fc.imm_enter_smooth));
    }
  }
  // The services run the full controller; gaze_sim --variant picks a rung (apply_variant).
  fc.enabled = fc.beyond_paper;

  auto& ik = c.controller.ik;
  Section iks = top.child("ik");
  ik.period_s = T;
  ik.damping = iks.number("damping", ik.damping, 0.0, 10.0, "(-)");
  ik.singular_region = iks.number("singular_region", ik.singular_region, 0.0, 10.0, "(-)");
  ik.weighted = iks.boolean("weighted", ik.weighted);
  ik.limit_margin_rad = iks.number("limit_margin_rad", ik.limit_margin_rad, 0.0, 0.5, "rad");
  ik.velocity_margin = iks.number("velocity_margin", ik.velocity_margin, 0.5, 0.999, "(-)");
  ik.stop_lag_s = iks.number("stop_lag_s", ik.stop_lag_s, 0.0, 0.2, "s");
  ik.velocity_weight_smoothing = iks.number("velocity_weight_smoothing", ik.velocity_weight_smoothing, 0.01, 1.0, "(-)");
  ik.self_motion = iks.boolean("self_motion", ik.self_motion);
  ik.self_motion_metric_w = iks.boolean("self_motion_metric_w", ik.self_motion_metric_w);
  ik.k0_at_rest = iks.number("k0_at_rest", ik.k0_at_rest, 0.0, 1000.0, "rad^2/s");
  ik.k0_zero_speed_radps = iks.number("k0_zero_speed_radps", ik.k0_zero_speed_radps, 1e-3, 100.0, "rad/s");
  iks.finish();
  ik.priority = vecj(priority);
  ik.accel_max = vecj(accel);

  auto& sup = c.controller.supervisor;
  Section sups = top.child("supervisor");
  sup.stale_after_s = sups.number("stale_after_s", sup.stale_after_s, 0.0, 10.0, "s");
  sup.coast_s = sups.number("coast_s", sup.coast_s, 0.0, 10.0, "s");
  sups.finish();
  if (sup.coast_s < sup.stale_after_s) {
    throw ConfigError(source + ": supervisor.coast_s: expected >= supervisor.stale_after_s (" + std::to_string(sup.stale_after_s) + ")");
  }

  auto& gl = c.controller.goals;
  Section gs = top.child("goals");
  gl.tolerance_rad = gs.number("tolerance_rad", gl.tolerance_rad, 1e-4, 0.2, "rad");
  gl.dwell_s = gs.number("dwell_s", gl.dwell_s, 0.0, 10.0, "s");
  gl.min_distance_m = gs.number("min_distance_m", gl.min_distance_m, 0.01, 10.0, "m");
  gl.max_distance_m = gs.number("max_distance_m", gl.max_distance_m, 0.1, 100.0, "m");
  gl.default_depth_m = gs.number("default_depth_m", gl.default_depth_m, 0.05, 100.0, "m");
  gl.home_distance_m = gs.number("home_distance_m", gl.home_distance_m, 0.1, 100.0, "m");
  gl.home_gain_per_s = gs.number("home_gain_per_s", gl.home_gain_per_s, 0.1, 30.0, "1/s");
  gl.home_speed_fraction = gs.number("home_speed_fraction", gl.home_speed_fraction, 0.01, 1.0, "(-)");
  gl.home_joint_tolerance_rad = gs.number("home_joint_tolerance_rad", gl.home_joint_tolerance_rad, 1e-4, 0.2, "rad");
  gl.route_handover_rad = gs.number("route_handover_rad", gl.route_handover_rad, 0.001, 0.5, "rad");
  gl.onset_error_rad = gs.number("onset_error_rad", gl.onset_error_rad, 0.0, 0.2, "rad");
  gl.max_targets = gs.integer("max_targets", gl.max_targets, 1, 8);
  gl.target_memory_s = gs.number("target_memory_s", gl.target_memory_s, 0.1, 600.0, "s");
  gl.saccades = gs.boolean("saccades", gl.saccades);
  gl.saccade_threshold_rad = gs.number("saccade_threshold_rad", gl.saccade_threshold_rad, 0.005, 1.5, "rad");
  gl.saccade_peak_speed_radps = gs.number("saccade_peak_speed_radps", gl.saccade_peak_speed_radps, 0.1, 20.0, "rad/s");
  gl.saccade_peak_accel_radps2 = gs.number("saccade_peak_accel_radps2", gl.saccade_peak_accel_radps2, 0.1, 1000.0, "rad/s^2");
  gl.saccade_inhibition_s = gs.number("saccade_inhibition_s", gl.saccade_inhibition_s, 0.0, 10.0, "s");
  gl.saccade_gain_per_s = gs.number("saccade_gain_per_s", gl.saccade_gain_per_s, 0.0, 30.0, "1/s");
  gl.saccade_lead_s = gs.number("saccade_lead_s", gl.saccade_lead_s, 0.0, 0.2, "s");
  gl.saccade_settle_s = gs.number("saccade_settle_s", gl.saccade_settle_s, 0.0, 2.0, "s");
  const std::vector<double> sacc_priority = gs.numbers("saccade_priority", {}, 1.0, 1000.0, "(-)", n);
  if (!sacc_priority.empty()) gl.saccade_priority = vecj(sacc_priority);
  gl.image_width_px = gs.number("image_width_px", gl.image_width_px, 1.0, 100000.0, "px");
  gl.image_height_px = gs.number("image_height_px", gl.image_height_px, 1.0, 100000.0, "px");
  gl.focal_length_px = gs.number("focal_length_px", gl.focal_length_px, 1.0, 100000.0, "px");
  gl.principal_u_px = gs.number("principal_u_px", gl.image_width_px / 2.0, 0.0, gl.image_width_px, "px");
  gl.principal_v_px = gs.number("principal_v_px", gl.image_height_px / 2.0, 0.0, gl.image_height_px, "px");
  gl.stereo_baseline_m = gs.number("stereo_baseline_m", gl.stereo_baseline_m, 0.001, 10.0, "m");
  gs.finish();
  if (gl.max_distance_m <= gl.min_distance_m) {
    throw ConfigError(source + ": goals.max_distance_m: expected > goals.min_distance_m (" + std::to_string(gl.min_distance_m) + ")");
  }

  Section head = top.child("sim_head");
  c.sim_head.servo_period_s = head.number("servo_period_s", c.sim_head.servo_period_s, 1e-4, 0.01, "s");
  c.sim_head.time_constant_s = head.number("time_constant_s", c.sim_head.time_constant_s, 0.0, 1.0, "s");
  head.finish();
  c.sim_head.accel_max_radps2 = vecj(accel);
  c.sim_head.q_initial_rad = q0.empty() ? c.head->centre() : vecj(q0);

  Section cam = top.child("camera");
  c.camera.period_s = cam.number("period_s", c.camera.period_s, 0.001, 1.0, "s");
  c.camera.phase_s = cam.number("phase_s", c.camera.phase_s, 0.0, 1.0, "s");
  c.camera.latency_s = cam.number("latency_s", c.camera.latency_s, 0.0, 0.4, "s");
  c.camera.sigma_m = vec3(cam.numbers("sigma_m", to_vector(e.sigma_r_m), 0.0, 1.0, "m", 3));
  c.camera.dropout_probability = cam.number("dropout_probability", c.camera.dropout_probability, 0.0, 0.99, "(-)");
  c.camera.seed = static_cast<uint64_t>(cam.integer("seed", 1, 0, 2000000000));
  cam.finish();

  auto& pt = c.paper_trajectory;
  Section tr = top.child("paper_trajectory");
  pt.plane_x_m = tr.number("plane_x_m", pt.plane_x_m, 0.3, 5.0, "m");
  pt.centre_y_m = tr.number("centre_y_m", pt.centre_y_m, -2.0, 2.0, "m");
  pt.centre_z_m = tr.number("centre_z_m", pt.centre_z_m, -2.0, 2.0, "m");
  pt.ellipse_a_m = tr.number("ellipse_a_m", pt.ellipse_a_m, 0.01, 2.0, "m");
  pt.ellipse_b_m = tr.number("ellipse_b_m", pt.ellipse_b_m, 0.01, 2.0, "m");
  pt.ellipse_turns = tr.integer("ellipse_turns", pt.ellipse_turns, 0, 20);
  pt.segment_length_m = tr.number("segment_length_m", pt.segment_length_m, 0.0, 4.0, "m");
  pt.segment_angle_rad = tr.number("segment_angle_rad", pt.segment_angle_rad, -3.2, 3.2, "rad");
  pt.segment_passes = tr.integer("segment_passes", pt.segment_passes, 0, 40);
  pt.peak_speed_mps = tr.number("peak_speed_mps", pt.peak_speed_mps, 0.01, 10.0, "m/s");
  pt.rest_s = tr.number("rest_s", pt.rest_s, 0.0, 60.0, "s");
  tr.finish();

  auto& eg = c.controller.egomotion;
  Section egs = top.child("egomotion");
  eg.compensation = egs.boolean("compensation", eg.compensation);
  eg.max_age_s = egs.number("max_age_s", eg.max_age_s, 0.002, 1.0, "s");
  eg.max_rate_rad_s = egs.number("max_rate_rad_s", eg.max_rate_rad_s, 0.1, 100.0, "rad/s");
  eg.max_speed_mps = egs.number("max_speed_mps", eg.max_speed_mps, 0.01, 100.0, "m/s");
  eg.max_future_s = egs.number("max_future_s", eg.max_future_s, 0.0, 1.0, "s");
  eg.orthonormal_tolerance = egs.number("orthonormal_tolerance", eg.orthonormal_tolerance, 1e-12, 0.1, "(-)");
  eg.lead_loop_delay = egs.boolean("lead_loop_delay", eg.lead_loop_delay);
  egs.finish();

  auto& imu = c.sim_imu;
  Section imus = top.child("sim_imu");
  imu.period_s = imus.number("period_s", imu.period_s, 0.001, 0.1, "s");
  imu.delay_s = imus.number("delay_s", imu.delay_s, 0.0, 0.5, "s");
  imu.gyro_noise_radps = imus.number("gyro_noise_radps", imu.gyro_noise_radps, 0.0, 1.0, "rad/s");
  imu.orientation_noise_rad = imus.number("orientation_noise_rad", imu.orientation_noise_rad, 0.0, 0.1, "rad");
  imu.velocity_noise_mps = imus.number("velocity_noise_mps", imu.velocity_noise_mps, 0.0, 1.0, "m/s");
  imu.position_noise_m = imus.number("position_noise_m", imu.position_noise_m, 0.0, 0.1, "m");
  imu.seed = static_cast<uint64_t>(imus.integer("seed", static_cast<int>(imu.seed), 0, 2000000000));
  imus.finish();

  Section sim = top.child("sim");
  c.sim.start_s = sim.number("start_s", c.sim.start_s, 0.0, 10.0, "s");
  c.sim.settle_s = sim.number("settle_s", c.sim.settle_s, 0.0, 60.0, "s");
  c.sim.command_delay_s = sim.number("command_delay_s", c.sim.command_delay_s, 0.0, 0.2, "s");
  sim.finish();

  Section sys = top.child("system");
  c.robot_id = sys.text("robot_id", c.robot_id);
  if (!valid_robot_id(c.robot_id)) {
    sys.fail_key("robot_id", "expected 1 to 31 letters, digits, '_' or '-', got '" + c.robot_id + "'");
  }
  sys.finish();

  ServicesConfig& sv = c.services;
  Section dds = top.child("dds");
  sv.dds.domain_id = dds.integer("domain_id", sv.dds.domain_id, 0, 230);
  sv.dds.deadline_margin = dds.number("deadline_margin", sv.dds.deadline_margin, 1.05, 10.0, "(x period)");
  sv.dds.liveliness_lease_s = dds.number("liveliness_lease_s", sv.dds.liveliness_lease_s, 0.01, 10.0, "s");
  sv.dds.command_lifespan_s = dds.number("command_lifespan_s", sv.dds.command_lifespan_s, T * 1.05, 1.0, "s");
  sv.dds.joint_state_period_s = dds.number("joint_state_period_s", sv.dds.joint_state_period_s, 0.001, T, "s");
  sv.dds.truth_period_s = dds.number("truth_period_s", sv.dds.truth_period_s, 0.001, 1.0, "s");
  sv.dds.require_config_uri = dds.boolean("require_config_uri", sv.dds.require_config_uri);
  dds.finish();

  Section vg = top.child("vision_gateway");
  sv.vision.source = vg.text("source", sv.vision.source, {"sim", "udp", "replay"});
  sv.vision.udp_address = vg.text("udp_address", sv.vision.udp_address);
  sv.vision.udp_port = vg.integer("udp_port", sv.vision.udp_port, 1, 65535);
  sv.vision.replay_file = vg.text("replay_file", sv.vision.replay_file);
  sv.vision.max_range_m = vg.number("max_range_m", sv.vision.max_range_m, 0.1, 100.0, "m");
  sv.vision.max_clock_skew_s = vg.number("max_clock_skew_s", sv.vision.max_clock_skew_s, 0.001, 60.0, "s");
  sv.vision.wait_for_readers_s = vg.number("wait_for_readers_s", sv.vision.wait_for_readers_s, 0.0, 600.0, "s");
  vg.finish();

  Section cs = top.child("controller_service");
  sv.controller.controller_id = cs.integer("controller_id", sv.controller.controller_id, 1, 1000000);
  sv.controller.ownership_strength = cs.integer("ownership_strength", sv.controller.ownership_strength, 0, 1000000);
  sv.controller.sched_fifo_priority = cs.integer("sched_fifo_priority", sv.controller.sched_fifo_priority, 0, 99);
  sv.controller.lock_memory = cs.boolean("lock_memory", sv.controller.lock_memory);
  sv.controller.joint_state_max_age_s = cs.number("joint_state_max_age_s", sv.controller.joint_state_max_age_s, 0.001, 1.0, "s");
  sv.controller.servo_phase_target_s = cs.number("servo_phase_target_s", sv.controller.servo_phase_target_s, 0.0, 0.001, "s");
  cs.finish();

  Section sg = top.child("servo_gateway");
  sv.servo.backend = sg.text("backend", sv.servo.backend, {"sim", "udp"});
  sv.servo.board_address = sg.text("board_address", sv.servo.board_address);
  if (!is_ipv4(sv.servo.board_address)) {
    sg.fail_key("board_address", "expected an IPv4 address a.b.c.d, got '" + sv.servo.board_address + "'");
  }
  sv.servo.board_port = sg.integer("board_port", sv.servo.board_port, 1, 65535);
  sv.servo.local_address = sg.text("local_address", sv.servo.local_address);
  if (sv.servo.local_address != "auto" && !is_ipv4(sv.servo.local_address)) {
    sg.fail_key("local_address", "expected auto (the interface toward board_address) or an IPv4 address a.b.c.d, got '" +
                                     sv.servo.local_address + "'");
  }
  sv.servo.local_port = sg.integer("local_port", sv.servo.local_port, 1, 65535);
  sv.servo.command_max_age_s = sg.number("command_max_age_s", sv.servo.command_max_age_s, 0.001, 1.0, "s");
  sv.servo.handover_after_s = sg.number("handover_after_s", sv.servo.handover_after_s, 0.001, 1.0, "s");
  if (sv.servo.handover_after_s >= sv.servo.command_max_age_s) {
    sg.fail_key("handover_after_s", "must be below servo_gateway.command_max_age_s (" + std::to_string(sv.servo.command_max_age_s) +
                                    " s): a standby must take over before the head is stopped");
  }
  sv.servo.command_max_transit_excess_s =
      sg.number("command_max_transit_excess_s", sv.servo.command_max_transit_excess_s, 0.001, 1.0, "s");
  sv.servo.apply_on_arrival = sg.boolean("apply_on_arrival", sv.servo.apply_on_arrival);
  sv.servo.apply_on_arrival_min_wait_s =
      sg.number("apply_on_arrival_min_wait_s", sv.servo.apply_on_arrival_min_wait_s, 0.0, 0.0009, "s");
  sv.servo.sched_fifo_priority = sg.integer("sched_fifo_priority", sv.servo.sched_fifo_priority, 0, 99);
  sv.servo.lock_memory = sg.boolean("lock_memory", sv.servo.lock_memory);
  sg.finish();

  Section mo = top.child("monitor");
  // HOST:PORT (port 0: a free one), "" or "off": the Prometheus exporter and the web view alike.
  auto address_key = [&mo](const char* key, std::string& a, const char* off_means) {
    a = mo.text(key, a);
    if (a.empty() || a == "off") return;
    const size_t colon = a.rfind(':');
    const std::string port = colon == std::string::npos ? std::string() : a.substr(colon + 1);
    const bool digits = !port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos;
    if (colon == 0 || colon == std::string::npos || !digits || std::stol(port) > 65535) {
      mo.fail_key(key, std::string("expected HOST:PORT with a port in [0, 65535] (0: a free one), \"\" or \"off\" (") +
                           off_means + "), got '" + a + "'");
    }
  };
  address_key("prometheus_address", sv.monitor.prometheus_address, "no exporter");
  address_key("web_address", sv.monitor.web_address, "no web view");
  sv.monitor.web_history_s = mo.number("web_history_s", sv.monitor.web_history_s, 5.0, 600.0, "s");
  sv.monitor.batch_cycles = mo.integer("batch_cycles", sv.monitor.batch_cycles, 1, 100000);
  sv.monitor.status_period_s = mo.number("status_period_s", sv.monitor.status_period_s, 0.1, 60.0, "s");
  sv.monitor.recording_max_mb = mo.number("recording_max_mb", sv.monitor.recording_max_mb, 0.0, 1e7, "MB");
  if (sv.monitor.recording_max_mb > 0.0 && sv.monitor.recording_max_mb < 1.0) {
    mo.fail_key("recording_max_mb", "expected 0 (no size limit) or a number in [1, 1e+07] MB, got " +
                                        std::to_string(sv.monitor.recording_max_mb));
  }
  sv.monitor.recording_max_age_s = mo.number("recording_max_age_s", sv.monitor.recording_max_age_s, 0.0, 1e8, "s");
  if (sv.monitor.recording_max_age_s > 0.0 && sv.monitor.recording_max_age_s < 60.0) {
    mo.fail_key("recording_max_age_s", "expected 0 (no age limit) or a number in [60, 1e+08] s, got " +
                                           std::to_string(sv.monitor.recording_max_age_s));
  }
  sv.monitor.recording_joint_state_every_n =
      mo.integer("recording_joint_state_every_n", sv.monitor.recording_joint_state_every_n, 1, 1000);
  mo.finish();

  top.finish();
  // Constructing the stages validates the per-joint sizes once more.
  InverseKinematics check(*c.head, ik);
  (void)check;
  return c;
}

bool valid_robot_id(const std::string& id) {
  if (id.empty() || id.size() > 31) return false;
  return id.find_first_not_of("ABCDEFGHIJKLMNOPQRSTUVWXYZabcdefghijklmnopqrstuvwxyz0123456789_-") == std::string::npos;
}

GazeConfig load_config(const std::string& path, const std::string& model_variant) {
  std::ifstream in(path);
  if (!in) throw ConfigError(path + ": cannot open the configuration file");
  std::stringstream ss;
  ss << in.rdbuf();
  return load_config_string(ss.str(), path, std::filesystem::path(path).parent_path().string(), model_variant);
}

}  // namespace gaze
