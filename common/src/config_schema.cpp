// The configuration's keys, declared once (gaze/config_schema.hpp): one
// function per section lists its keys with their range, unit, meaning and
// field; the few keys whose default or range depends on others say so
// beside their entry, and the rules between keys follow each section's
// table. The loader (config.cpp) and docs/CONFIG.md's tables
// (scripts/config-doc.sh) are derived from this file.
//
// A new key: one entry in its section's table (the field and its default in
// the header's struct), then scripts/config-doc.sh.
#include "gaze/config_schema.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <utility>

namespace gaze::config_schema {

void Context::fail(const std::string& key, const std::string& what) const {
  throw ConfigError(file + ": " + section + "." + key + ": " + what);
}

Bounds bounds_of(const Key& key, const GazeConfig& config) {
  return key.bounds ? key.bounds(config) : Bounds{key.lo, key.hi};
}

namespace {

Key make_key(const char* name, Kind kind, double lo, double hi, const char* unit, const char* doc) {
  Key k;
  k.name = name;
  k.kind = kind;
  k.lo = lo;
  k.hi = hi;
  k.unit = unit;
  k.doc = doc;
  return k;
}

std::vector<double> to_list(const VecJ& v) { return {v.data(), v.data() + v.size()}; }

VecJ to_vecj(const std::vector<double>& v) {
  VecJ out(static_cast<Eigen::Index>(v.size()));
  for (size_t i = 0; i < v.size(); ++i) out[static_cast<Eigen::Index>(i)] = v[i];
  return out;
}

Value number_value(double x) {
  Value v;
  v.number = x;
  return v;
}

Value list_value(std::vector<double> x) {
  Value v;
  v.list = std::move(x);
  return v;
}

/// The keys of one struct S of GazeConfig, reached by `of` (a generic lambda
/// from GazeConfig& to S&, for const and mutable access): each key is a
/// field of S, and its name is the field's name (GAZE_KEY).
template <class S, class Of>
class In {
 public:
  explicit In(Of of) : of_(of) {}

  Key number(const char* name, double S::*m, double lo, double hi, const char* unit, const char* doc) const {
    Key k = make_key(name, Kind::kNumber, lo, hi, unit, doc);
    k.get = [of = of_, m](const GazeConfig& c) { return number_value(of(c).*m); };
    k.set = [of = of_, m](GazeConfig& c, const Value& v) { of(c).*m = v.number; };
    return k;
  }
  template <class I>
  Key integer(const char* name, I S::*m, double lo, double hi, const char* doc) const {
    Key k = make_key(name, Kind::kInteger, lo, hi, "", doc);
    k.get = [of = of_, m](const GazeConfig& c) { return number_value(static_cast<double>(of(c).*m)); };
    k.set = [of = of_, m](GazeConfig& c, const Value& v) { of(c).*m = static_cast<I>(v.number); };
    return k;
  }
  Key boolean(const char* name, bool S::*m, const char* doc) const {
    Key k = make_key(name, Kind::kBool, 0.0, 0.0, "", doc);
    k.get = [of = of_, m](const GazeConfig& c) {
      Value v;
      v.flag = of(c).*m;
      return v;
    };
    k.set = [of = of_, m](GazeConfig& c, const Value& v) { of(c).*m = v.flag; };
    return k;
  }
  Key text(const char* name, std::string S::*m, const char* doc) const { return text(name, m, {}, doc); }
  Key text(const char* name, std::string S::*m, std::vector<std::string> allowed, const char* doc) const {
    Key k = make_key(name, Kind::kText, 0.0, 0.0, "", doc);
    k.allowed = std::move(allowed);
    k.get = [of = of_, m](const GazeConfig& c) {
      Value v;
      v.text = of(c).*m;
      return v;
    };
    k.set = [of = of_, m](GazeConfig& c, const Value& v) { of(c).*m = v.text; };
    return k;
  }
  /// A string naming one value of the enum E.
  template <class E>
  Key choice(const char* name, E S::*m, std::vector<std::pair<std::string, E>> options, const char* doc) const {
    Key k = make_key(name, Kind::kText, 0.0, 0.0, "", doc);
    for (const auto& o : options) k.allowed.push_back(o.first);
    k.get = [of = of_, m, options](const GazeConfig& c) {
      Value v;
      for (const auto& o : options) {
        if (o.second == of(c).*m) v.text = o.first;
      }
      return v;
    };
    k.set = [of = of_, m, options](GazeConfig& c, const Value& v) {
      for (const auto& o : options) {
        if (o.first == v.text) of(c).*m = o.second;
      }
    };
    return k;
  }
  /// Three numbers (x, y, z).
  Key vec3(const char* name, Eigen::Vector3d S::*m, double lo, double hi, const char* unit, const char* doc) const {
    Key k = make_key(name, Kind::kList, lo, hi, unit, doc);
    k.size = 3;
    k.get = [of = of_, m](const GazeConfig& c) {
      const Eigen::Vector3d& p = of(c).*m;
      return list_value({p[0], p[1], p[2]});
    };
    k.set = [of = of_, m](GazeConfig& c, const Value& v) { of(c).*m = Eigen::Vector3d(v.list[0], v.list[1], v.list[2]); };
    return k;
  }

 private:
  Of of_;
};

template <class S, class Of>
In<S, Of> in(Of of) {
  return In<S, Of>(of);
}

/// A list of one number per joint of the head model (loaded by then).
Key joint_list(const char* name, double lo, double hi, const char* unit, const char* doc,
               std::function<Value(const GazeConfig&)> get, std::function<void(GazeConfig&, const Value&)> set) {
  Key k = make_key(name, Kind::kList, lo, hi, unit, doc);
  k.size = kPerJoint;
  k.get = std::move(get);
  k.set = std::move(set);
  return k;
}

Value joints_at(const GazeConfig& c, double x) {
  return list_value(std::vector<double>(static_cast<size_t>(c.head->dof()), x));
}

// The key's name and its field's, written once.
#define GAZE_KEY(field) #field, &S::field

Section timing_keys() {
  using S = GazeConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c; });
  Section s{"timing", {
      b.number(GAZE_KEY(control_period_s), 0.001, 1.0, "s", "T, the period of the control loop; paper: 30 ms")
          .after([](const Context& x) {
            GazeConfig& c = x.config;
            c.controller.estimator.period_s = c.control_period_s;
            c.controller.control.period_s = c.control_period_s;
            c.controller.ik.period_s = c.control_period_s;
          })
  }, {}};
  return s;
}

/// The URDF, loaded once its links are known: the per-joint lists after it need its joint count.
void load_head(const Context& x) {
  ModelConfig& m = x.config.model;
  if (m.second_camera_link.empty()) {
    x.config.head = std::make_shared<const HeadModel>(HeadModel::from_urdf_file(m.urdf_path, m.base_link, m.camera_link));
    return;
  }
  try {
    x.config.head = std::make_shared<const HeadModel>(
        HeadModel::from_urdf_file_two_eyes(m.urdf_path, m.base_link, m.camera_link, m.second_camera_link));
  } catch (const ModelError& e) {
    x.fail("second_camera_link", "'" + m.second_camera_link +
                                     "': expected a camera whose pan joint branches off the chain to '" + m.camera_link +
                                     "' (a two-eye head): " + e.what());
  }
}

Section model_keys() {
  using S = ModelConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.model; });
  Section s{"model", {
      b.text("urdf", &S::urdf_path, "path, relative to this file")
          .defaults([](const GazeConfig&) {
            Value v;
            v.text = "armar3_head_6dof.urdf";
            return v;
          })
          .default_is("`armar3_head_6dof.urdf`")
          .after([](const Context& x) {
            std::string& p = x.config.model.urdf_path;
            if (!std::filesystem::path(p).is_absolute()) p = (std::filesystem::path(x.base_dir) / p).string();
          }),
      b.text(GAZE_KEY(base_link), "frame B of the paper"),
      b.text(GAZE_KEY(camera_link), "frame E; its x axis is the pointing direction n"),
      b.text(GAZE_KEY(second_camera_link),
             "two-eye head (docs/CORE.md \"Two eyes\"): the second eye's pan becomes the last joint and the task "
             "gains the vergence row; a link that is not such a camera fails start-up naming this key and the URDF "
             "joint")
          .range_is("a camera link whose pan joint branches off the chain to `camera_link` just before its last joint")
          .default_is("`\"\"` (one camera)")
          .after(load_head),
      joint_list("priority", 1.0, 1000.0, "(-)", "f_i^W of eq. (22), chain order; paper Sect. IV with the f3 -> f4 erratum",
                 [](const GazeConfig& c) { return list_value(to_list(c.controller.ik.priority)); },
                 [](GazeConfig& c, const Value& v) { c.controller.ik.priority = to_vecj(v.list); })
          .defaults([](const GazeConfig& c) { return joints_at(c, 1.0); })
          .default_is("1 for every joint"),
      joint_list("accel_max_radps2", 0.1, 1000.0, "rad/s^2",
                 "acceleration limits: the simulated head, the servo gateway, the stopping-distance guard",
                 [](const GazeConfig& c) { return list_value(to_list(c.controller.ik.accel_max)); },
                 [](GazeConfig& c, const Value& v) {
                   c.controller.ik.accel_max = to_vecj(v.list);
                   c.sim_head.accel_max_radps2 = to_vecj(v.list);
                 })
          .defaults([](const GazeConfig& c) { return joints_at(c, 10.0); })
          .default_is("10 for every joint"),
      joint_list("q_initial_rad", -3.2, 3.2, "rad", "simulated start posture",
                 [](const GazeConfig& c) { return list_value(to_list(c.sim_head.q_initial_rad)); },
                 [](GazeConfig& c, const Value& v) { c.sim_head.q_initial_rad = to_vecj(v.list); })
          .defaults([](const GazeConfig& c) { return list_value(to_list(c.head->centre())); })
          .default_is("the range centres"),
  }, {}};
  return s;
}

Section estimator_keys() {
  using S = EstimatorParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.estimator; });
  Section s{"estimator", {
      b.vec3(GAZE_KEY(sigma_r_m), 1e-5, 1.0, "m", "sigma_R per axis x, y, z; paper values"),
      b.boolean(GAZE_KEY(adaptive), "eq. (10) on; false: sigma_Q = b_sigma_q"),
      b.number(GAZE_KEY(a_sigma_q), 0.0, 1e6, "1/s^2.5",
               "eq. (10) slope: sigma_Q,i = a |dp_i| + b (dp: the new estimate minus its prediction)"),
      b.number(GAZE_KEY(b_sigma_q), 1e-3, 1e4, "m/s^2.5", "eq. (10) offset: the floor of sigma_Q"),
      b.number(GAZE_KEY(deadband_m), 0.0, 1.0, "m",
               "corrections below this do not raise sigma_Q (beyond the paper; 0 = paper)"),
      b.number(GAZE_KEY(rest_b_sigma_q), 0.0, 1e4, "m/s^2.5",
               "the floor of sigma_Q while the estimated target speed is below `rest_speed_mps` (beyond the paper); "
               "0 = off (the paper's law)"),
      b.number(GAZE_KEY(rest_speed_mps), 0.0, 10.0, "m/s",
               "below this estimated speed the target is at rest for `rest_b_sigma_q` (the speed estimate of a "
               "resting target is noisy: ~0.1-0.4 m/s)"),
      b.number(GAZE_KEY(sigma_q_max), 1e-3, 1e5, "m/s^2.5",
               "upper bound on sigma_Q (beyond the paper: bounds one outlier's effect)")
          .rule(">= `b_sigma_q`"),
      b.boolean(GAZE_KEY(imm), "true: IMM; false: the paper's single adaptive filter"),
      b.number(GAZE_KEY(imm_steady_sigma_q), 1e-4, 10.0, "m/sqrt(s)", "random walk of the resting target"),
      b.number(GAZE_KEY(imm_stay_steady), 0.5, 0.9999, "", "P(steady -> steady) per fusion"),
      b.number(GAZE_KEY(imm_stay_manoeuvre), 0.5, 0.9999, "", "P(manoeuvring -> manoeuvring) per fusion"),
      b.boolean(GAZE_KEY(fuse_at_capture), "fuse at the capture time (true) or at arrival (false, the paper)"),
      b.number(GAZE_KEY(max_age_s), 0.01, 10.0, "s", "older observations are rejected"),
      b.number(GAZE_KEY(max_future_s), 0.0, 1.0, "s", "capture times later than now + this are rejected"),
      b.number(GAZE_KEY(init_sigma_v_mps), 1e-3, 100.0, "m/s", "initial velocity std-dev"),
      b.number(GAZE_KEY(init_sigma_a_mps2), 1e-3, 1000.0, "m/s^2", "initial acceleration std-dev")
  }, {}};
  s.check = [](const Context& x) {
    const S& e = x.config.controller.estimator;
    if (e.sigma_q_max < e.b_sigma_q) {
      x.fail("sigma_q_max", "expected >= estimator.b_sigma_q (" + std::to_string(e.b_sigma_q) + ")");
    }
  };
  return s;
}

/// T from timing.control_period_s: K_p T below 0.9 keeps the discrete loop stable.
Bounds gain_cap(const GazeConfig& c) { return {0.01, 0.9 / c.control_period_s}; }

Section control_keys() {
  using S = ControlParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.control; });
  Section s{"control", {
      b.choice(GAZE_KEY(gain_mode), {{"constant", GainMode::kConstant}, {"adaptive", GainMode::kAdaptive}},
               "constant: K_p = `kp_constant`; adaptive: eq. (13)"),
      b.number(GAZE_KEY(kp_constant), 0.01, 100.0, "1/s", "K_p in constant mode; paper baseline 5"),
      b.number(GAZE_KEY(a_kp), 0.0, 1e4, "1/(s rad^2)",
               "eq. (13), with |dtheta| (erratum): K_p = a dtheta^2 + b |dtheta| + c, capped at `kp_max`"),
      b.number(GAZE_KEY(b_kp), 0.0, 1e4, "1/(s rad)", "eq. (13): the linear term"),
      b.number(GAZE_KEY(c_kp), 0.01, 100.0, "1/s", "eq. (13): the gain at zero error"),
      b.number(GAZE_KEY(kp_max), 0.01, 0.9 / 0.030, "1/s", "cap of eq. (13)")
          .bounded(gain_cap)
          .why("below 0.9/T for a stable discrete loop")
          .range_is("[0.01, 0.9/T]"),
      b.choice(GAZE_KEY(ff_mode),
               {{"off", FeedforwardMode::kOff}, {"unit", FeedforwardMode::kUnit}, {"adaptive", FeedforwardMode::kAdaptive}},
               "off; unit: K_ff = 1; adaptive: Fig. 8"),
      b.number(GAZE_KEY(ff_slow_speed_lo_radps), 0.0, 10.0, "rad/s",
               "Fig. 8: below this predicted task speed the target is slow"),
      b.number(GAZE_KEY(ff_slow_speed_hi_radps), 0.0, 10.0, "rad/s",
               "Fig. 8: above this the target is no longer slow")
          .rule(">= `ff_slow_speed_lo_radps`"),
      b.number(GAZE_KEY(ff_small_err_lo_rad), 0.0, 1.0, "rad", "Fig. 8: below this the error is small (0.3 deg)"),
      b.number(GAZE_KEY(ff_small_err_hi_rad), 0.0, 1.0, "rad",
               "Fig. 8: above this the error is no longer small (0.9 deg)")
          .rule(">= `ff_small_err_lo_rad`"),
      b.number(GAZE_KEY(ff_max_speed_lo_radps), 0.0, 100.0, "rad/s",
               "Fig. 8: above this predicted task speed K_ff fades out as inadmissible")
          .rule(">= `ff_slow_speed_hi_radps`"),
      b.number(GAZE_KEY(ff_max_speed_hi_radps), 0.0, 100.0, "rad/s", "Fig. 8: above this K_ff is off")
          .rule(">= `ff_max_speed_lo_radps`")
  }, {}};
  s.check = [](const Context& x) {
    const S& k = x.config.controller.control;
    auto ordered = [&x](const char* lo_key, double lo, const char* hi_key, double hi) {
      if (!(lo <= hi)) {
        x.fail(hi_key,
               std::string("expected >= control.") + lo_key + " (" + std::to_string(lo) + "), got " + std::to_string(hi));
      }
    };
    ordered("ff_slow_speed_lo_radps", k.ff_slow_speed_lo_radps, "ff_slow_speed_hi_radps", k.ff_slow_speed_hi_radps);
    ordered("ff_small_err_lo_rad", k.ff_small_err_lo_rad, "ff_small_err_hi_rad", k.ff_small_err_hi_rad);
    ordered("ff_slow_speed_hi_radps", k.ff_slow_speed_hi_radps, "ff_max_speed_lo_radps", k.ff_max_speed_lo_radps);
    ordered("ff_max_speed_lo_radps", k.ff_max_speed_lo_radps, "ff_max_speed_hi_radps", k.ff_max_speed_hi_radps);
  };
  return s;
}

/// full_controller.imm_smooth_sigma_q: up to three densities, the unused
/// slots of the array 0 (and [] all of them: the two-model IMM).
Key smooth_models() {
  using S = FullControllerParams;
  Key k = make_key("imm_smooth_sigma_q", Kind::kList, 1e-3, 1e4, "m/s^2.5",
                   "with `estimator.imm`: smooth IMM models between the steady and the manoeuvring one, constant "
                   "acceleration at these fixed white-jerk densities (no eq. 10), for slow steady motion (drift 0.58 "
                   "-> 0.33, elevation 1.30 -> 1.07, depth 1.04 -> 0.82 deg rms; docs/QUALITY.md); `[]` = the "
                   "two-model IMM");
  k.max_size = static_cast<int>(std::tuple_size_v<decltype(S::imm_smooth_sigma_q)>);
  k.empty_means = "no smooth model";
  k.get = [](const GazeConfig& c) {
    std::vector<double> qs;
    for (double q : c.controller.full.imm_smooth_sigma_q) {
      if (q > 0.0) qs.push_back(q);
    }
    return list_value(qs);
  };
  k.set = [](GazeConfig& c, const Value& v) {
    auto& qs = c.controller.full.imm_smooth_sigma_q;
    qs = {};
    std::copy(v.list.begin(), v.list.end(), qs.begin());
  };
  return k;
}

Section full_controller_keys() {
  using S = FullControllerParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.full; });
  Section s{"full_controller", {
      b.boolean(GAZE_KEY(beyond_paper),
                "the switch: false gives the paper's full controller (`gaze_sim --beyond-paper off`); a "
                "configuration without the key gets false"),
      b.number(GAZE_KEY(extrapolation_fraction), 0.05, 1.0, "(-)",
               "the estimate handed to the control law is extrapolated from the last fusion over this fraction of "
               "the time since it; 1 = the paper"),
      b.number(GAZE_KEY(a_kp), 0.0, 1e4, "1/(s rad^2)", "eq. (13) for tracking a target"),
      b.number(GAZE_KEY(b_kp), 0.0, 1e4, "1/(s rad)", "eq. (13) for tracking a target"),
      b.number(GAZE_KEY(c_kp), 0.01, 100.0, "1/s", "eq. (13): the gain on target"),
      b.number(GAZE_KEY(kp_max), 0.01, 0.9 / 0.030, "1/s", "cap of eq. (13)")
          .bounded(gain_cap)
          .why("below 0.9/T for a stable discrete loop")
          .range_is("[0.01, 0.9/T]"),
      b.number(GAZE_KEY(kp_delay_margin_rad), 0.0, 1.5, "rad",
               "K_p <= this / (T/2 + ik.stop_lag_s + the network delay the controller measures); 0 = off"),
      b.boolean(GAZE_KEY(feedforward_at_low_speed),
                "K_ff stays on for a slow target on target (Fig. 8 turns it off)"),
      b.number(GAZE_KEY(jump_reset_nis), 0.0, 1e6, "(-)",
               "an observation with a normalised innovation squared above this, at least 0.15 m from the "
               "prediction, is a jump: the filter starts afresh at it (counted); 0 = off"),
      smooth_models(),
      b.number(GAZE_KEY(imm_stay_smooth), 0.5, 0.9999, "(-)", "P(a smooth model -> itself) per fusion"),
      b.number(GAZE_KEY(imm_enter_smooth), 0.0, 0.1, "(-)",
               "P(steady -> a smooth model) = P(manoeuvring -> a smooth model) per fusion; 0 = entered only when "
               "its likelihood lifts it from its floor of 1e-6 (a prior of 0.001-0.02 helps the depth class and "
               "costs the fast ones)")
          .rule("times the number of smooth models, below 1 - `estimator.imm_stay_steady` and 1 - "
                "`estimator.imm_stay_manoeuvre`")
  }, {}};
  s.check = [](const Context& x) {
    S& fc = x.config.controller.full;
    const EstimatorParams& e = x.config.controller.estimator;
    const double n_smooth = static_cast<double>(
        std::count_if(fc.imm_smooth_sigma_q.begin(), fc.imm_smooth_sigma_q.end(), [](double q) { return q > 0.0; }));
    const double room = std::min(1.0 - e.imm_stay_steady, 1.0 - e.imm_stay_manoeuvre);
    if (fc.imm_enter_smooth > 0.0 && n_smooth * fc.imm_enter_smooth >= room) {
      x.fail("imm_enter_smooth", "expected, times the " + std::to_string(static_cast<int>(n_smooth)) +
                                     " smooth models, below 1 - estimator.imm_stay_steady and 1 - "
                                     "estimator.imm_stay_manoeuvre (" +
                                     std::to_string(room) + "), got " + std::to_string(fc.imm_enter_smooth));
    }
    // The services run the full controller; gaze_sim --variant picks a rung (apply_variant).
    fc.enabled = fc.beyond_paper;
  };
  return s;
}

Section ik_keys() {
  using S = IkParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.ik; });
  Section s{"ik", {
      b.number(GAZE_KEY(damping), 0.0, 10.0, "(-)", "lambda of the damped SVD; paper 0.1"),
      b.number(GAZE_KEY(singular_region), 0.0, 10.0, "(-)", "singular values below this are damped"),
      b.boolean(GAZE_KEY(weighted), "weighted pseudoinverse eqs. (17)-(22); false: W = I"),
      b.number(GAZE_KEY(limit_margin_rad), 0.0, 0.5, "rad", "kept from each position limit"),
      b.number(GAZE_KEY(velocity_margin), 0.5, 0.999, "(-)", "eq. (20) evaluated at most at this fraction of qd_max"),
      b.number(GAZE_KEY(stop_lag_s), 0.0, 0.2, "s",
               "the servos' velocity lag (as `servo_gateway.servo_lag_s`), added to the period in the stopping-distance "
               "check"),
      b.number(GAZE_KEY(velocity_weight_smoothing), 0.01, 1.0, "(-)",
               "s: eq. (21) low-pass filtered, W_vel += s (eq. 21 - W_vel) per cycle (beyond the paper); 1 = eq. "
               "(21) as printed"),
      b.boolean(GAZE_KEY(self_motion), "eq. (24) on"),
      b.boolean(GAZE_KEY(self_motion_metric_w), "true: W^-1 grad H0 (beyond the paper); false: eq. (24) as printed"),
      b.number(GAZE_KEY(k0_at_rest), 0.0, 1000.0, "rad^2/s", "d of eq. (25): k0 when the head is still"),
      b.number(GAZE_KEY(k0_zero_speed_radps), 1e-3, 100.0, "rad/s",
               "v0 of eq. (25): above this ||qd_W|| there is no self-motion")
  }, {}};
  return s;
}

Section supervisor_keys() {
  using S = SupervisorParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.supervisor; });
  Section s{"supervisor", {
      b.number(GAZE_KEY(stale_after_s), 0.0, 10.0, "s", "observation age beyond which the status is COASTING"),
      b.number(GAZE_KEY(coast_s), 0.0, 10.0, "s",
               "observation age beyond which the target is lost and the gaze held")
          .rule(">= `stale_after_s`")
  }, {}};
  s.check = [](const Context& x) {
    const S& sup = x.config.controller.supervisor;
    if (sup.coast_s < sup.stale_after_s) {
      x.fail("coast_s", "expected >= supervisor.stale_after_s (" + std::to_string(sup.stale_after_s) + ")");
    }
  };
  return s;
}

Section goals_keys() {
  using S = GoalParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.goals; });
  Section s{"goals", {
      b.number(GAZE_KEY(tolerance_rad), 1e-4, 0.2, "rad",
               "default reached tolerance (0.57 deg: a quarter of the paper's rest error budget)"),
      b.number(GAZE_KEY(dwell_s), 0.0, 10.0, "s", "error within tolerance this long -> MOTION_DONE (5 cycles)"),
      b.number(GAZE_KEY(min_distance_m), 0.01, 10.0, "m", "goal points closer to the camera are refused"),
      b.number(GAZE_KEY(max_distance_m), 0.1, 100.0, "m",
               "goal points farther from the camera are refused (the vision gateway's max range)")
          .rule("> `min_distance_m`"),
      b.number(GAZE_KEY(default_depth_m), 0.05, 100.0, "m", "fixation depth of angle goals and HOLD without a point"),
      b.number(GAZE_KEY(home_distance_m), 0.1, 100.0, "m", "HOME looks straight ahead at this distance"),
      b.number(GAZE_KEY(home_gain_per_s), 0.1, 30.0, "1/s", "HOME joint-space gain"),
      b.number(GAZE_KEY(home_speed_fraction), 0.01, 1.0, "(-)", "HOME joint speeds <= this x their limits"),
      b.number(GAZE_KEY(home_joint_tolerance_rad), 1e-4, 0.2, "rad",
               "HOME reached when every unlocked joint is this close"),
      b.number(GAZE_KEY(route_handover_rad), 0.001, 0.5, "rad",
               "a goal the gaze law would not reach from here (stuck at a joint limit) goes in joint space to the "
               "posture found at validation until this close"),
      b.number(GAZE_KEY(onset_error_rad), 0.0, 0.2, "rad",
               "a goal starting with more error than this sends MOTION_ONSET"),
      b.integer(GAZE_KEY(max_targets), 1, 8, "estimators, one per recently seen target id, fixed at start-up"),
      b.number(GAZE_KEY(target_memory_s), 0.1, 600.0, "s",
               "an id unseen this long is forgotten (TRACK_TARGET refused)"),
      b.boolean(GAZE_KEY(saccades), "default for goals that do not say (the default goal, no application: never)"),
      b.number(GAZE_KEY(saccade_threshold_rad), 0.005, 1.5, "rad",
               "gaze errors above this are closed by a saccade (5 deg)"),
      b.number(GAZE_KEY(saccade_peak_speed_radps), 0.1, 20.0, "rad/s", "peak gaze speed of the planned saccade"),
      b.number(GAZE_KEY(saccade_peak_accel_radps2), 0.1, 1000.0, "rad/s^2",
               "peak gaze acceleration of the planned saccade"),
      b.number(GAZE_KEY(saccade_inhibition_s), 0.0, 10.0, "s", "no new saccade this soon after one"),
      b.number(GAZE_KEY(saccade_gain_per_s), 0.0, 30.0, "1/s", "feedback on the planned profile"),
      b.number(GAZE_KEY(saccade_lead_s), 0.0, 0.2, "s",
               "feed-forward asks for the profile's speed at t + lead: the eyes reach a new speed only at 40 "
               "rad/s^2 within the 30 ms period (docs/GOALS.md)"),
      b.number(GAZE_KEY(saccade_settle_s), 0.0, 2.0, "s", "that feedback goes on this long after the profile's end"),
      joint_list("saccade_priority", 1.0, 1000.0, "(-)", "f_i^W during a saccade (the neck heavy: the eyes lead)",
                 [](const GazeConfig& c) { return list_value(to_list(c.controller.goals.saccade_priority)); },
                 [](GazeConfig& c, const Value& v) { c.controller.goals.saccade_priority = to_vecj(v.list); })
          .default_is("`model.priority`")
  }, {}};
  s.check = [](const Context& x) {
    const S& gl = x.config.controller.goals;
    if (gl.max_distance_m <= gl.min_distance_m) {
      x.fail("max_distance_m", "expected > goals.min_distance_m (" + std::to_string(gl.min_distance_m) + ")");
    }
  };
  return s;
}

/// A list of 0 to max_size numbers, each in [lo, hi], whose count must be a
/// multiple of `group` (checked by the section).
template <class S, class Of>
Key number_list(Of of, const char* name, std::vector<double> S::*m, double lo, double hi, int max_size, const char* unit,
                const char* doc) {
  Key k = make_key(name, Kind::kList, lo, hi, unit, doc);
  k.size = 0;
  k.max_size = max_size;
  k.get = [of, m](const GazeConfig& c) { return list_value(of(c).*m); };
  k.set = [of, m](GazeConfig& c, const Value& v) { of(c).*m = v.list; };
  return k;
}

/// A path of the file, relative to its folder, made absolute ("" stays "").
void resolve_path(const Context& x, std::string& p) {
  if (!p.empty() && !std::filesystem::path(p).is_absolute()) p = (std::filesystem::path(x.base_dir) / p).string();
}

Section stereo_keys() {
  using S = StereoParams;
  const auto of = [](auto& c) -> auto& { return c.stereo; };
  const auto b = in<S>(of);
  Section s{"stereo", {
      b.text(GAZE_KEY(calibration),
             "the cameras' calibration, relative to this file: one OpenCV FileStorage YAML (M1 D1 M2 D2 R T, as "
             "`gaze_calibrate` writes it), OpenCV's `intrinsics.yml` with `calibration_second: extrinsics.yml`, or "
             "ROS camera_info YAML of the left camera with the right one's as `calibration_second` (docs/VISION.md); "
             "used by the vision gateway and by the controller's LOOK_AT_PIXEL")
          .default_is("`\"\"`: built in, 640x480, f 500 px, no distortion, baseline 0.093 m")
          .after([](const Context& x) { resolve_path(x, x.config.stereo.calibration); }),
      b.text(GAZE_KEY(calibration_second), "the second file of a pair (see `calibration`); \"\": none")
          .after([](const Context& x) { resolve_path(x, x.config.stereo.calibration_second); }),
      b.boolean(GAZE_KEY(wide),
                "a second, wide-angle pair (ARMAR-III: each eye's peripheral camera): a target the narrow pair does "
                "not see is acquired in it, then tracked in the narrow pair (docs/VISION.md \"The wide-angle pair\")"),
      b.text(GAZE_KEY(wide_calibration), "the wide pair's calibration, the same formats as `calibration`")
          .default_is("`\"\"`: built in, 640x480, f 260 px, k1 -0.15, k2 0.02 (118 x 94 deg), baseline 0.093 m")
          .after([](const Context& x) { resolve_path(x, x.config.stereo.wide_calibration); }),
      b.text(GAZE_KEY(wide_calibration_second), "the wide pair's second file (see `calibration_second`)")
          .after([](const Context& x) { resolve_path(x, x.config.stereo.wide_calibration_second); }),
      b.vec3(GAZE_KEY(wide_offset_m), -0.2, 0.2, "m",
             "the wide left camera's projection centre from the narrow left camera's, in the camera frame E (x "
             "forward, y left, z up); the right cameras are mounted alike on their eye"),
      number_list<S>(of, "target_hsv", &S::target_hsv, 0.0, 255.0, 48, "(-)",
                     "six numbers per target id (id = position / 6): h_lo h_hi s_lo s_hi v_lo v_hi, OpenCV's ranges "
                     "(H 0..179, S and V 0..255); h_lo > h_hi wraps through 0 (red)")
          .default_is("red (id 0) `170 10 120 255 70 255`, green (id 1) `45 75 120 255 70 255`"),
      b.integer(GAZE_KEY(open_px), 0, 10, "morphological opening radius (removes specks) [px]; 0: none"),
      b.integer(GAZE_KEY(close_px), 0, 10, "closing radius (fills highlights) [px]; 0: none"),
      b.number(GAZE_KEY(min_area_px), 1.0, 1e6, "px^2", "smallest accepted blob"),
      b.number(GAZE_KEY(max_area_px), 1.0, 1e7, "px^2", "largest accepted blob"),
      b.number(GAZE_KEY(min_circularity), 0.0, 1.0, "(-)", "4 pi A / P^2 of an accepted blob (1: a disc)"),
      b.number(GAZE_KEY(max_epipolar_px), 0.1, 100.0, "px", "largest distance of the right blob from the epipolar line"),
      b.number(GAZE_KEY(min_disparity_px), 0.0, 2000.0, "px", "smallest disparity (farthest target)"),
      b.number(GAZE_KEY(max_disparity_px), 1.0, 4000.0, "px", "largest disparity (nearest target)"),
      b.number(GAZE_KEY(pixel_sigma_px), 0.01, 20.0, "px",
               "centroid noise per image axis, propagated to each point's covariance"),
      b.integer(GAZE_KEY(roi_half_px), 8, 1000, "half-size of the region of interest around the predicted blob [px]"),
      b.integer(GAZE_KEY(lost_after_frames), 1, 1000, "frames without the target before the full-frame search"),
      b.number(GAZE_KEY(ball_radius_m), 0.005, 0.5, "m", "render: the balls' radius"),
      number_list<S>(of, "ball_bgr", &S::ball_bgr, 0.0, 255.0, 24, "(-)",
                     "render: three numbers per target id, the ball's B G R colour")
          .default_is("`30 30 220` (red), `40 190 40` (green)"),
      b.number(GAZE_KEY(exposure_s), 0.0, 0.05, "s", "render: exposure (motion blur over it)"),
      b.integer(GAZE_KEY(blur_samples), 1, 8, "render: instants sampled over the exposure"),
      b.number(GAZE_KEY(noise_sigma_dn), 0.0, 50.0, "(-)", "render: pixel noise, grey levels of 0..255"),
      b.number(GAZE_KEY(wall_distance_m), 0.5, 100.0, "m", "render: the textured background plane x = this in B"),
      b.text(GAZE_KEY(left_source),
             "camera: the left camera, /dev/videoN, a video file or a folder of images (sorted by name)"),
      b.text(GAZE_KEY(right_source), "camera: the right camera, the same kinds; \"\" with `side_by_side`"),
      b.boolean(GAZE_KEY(side_by_side), "camera: one source whose frames hold the left | right images side by side"),
      b.text(GAZE_KEY(wide_left_source), "camera, with `wide`: the wide pair's left camera, the same kinds"),
      b.text(GAZE_KEY(wide_right_source), "camera, with `wide`: its right camera; \"\" with `wide_side_by_side`"),
      b.boolean(GAZE_KEY(wide_side_by_side), "camera, with `wide`: the wide pair's one side-by-side source"),
      b.number(GAZE_KEY(frame_rate_hz), 0.1, 240.0, "Hz", "camera: folders and video files are played at this rate; "
                                                          "devices are asked for it"),
      b.number(GAZE_KEY(exposure_offset_s), -1.0, 1.0, "s",
               "camera, devices: exposure midpoint = the driver's frame stamp - this (docs/VISION.md \"Stamps\")"),
      b.number(GAZE_KEY(joint_state_max_gap_s), 0.001, 1.0, "s",
               "camera, render: the joint state must bracket the exposure midpoint within this; else the frame is "
               "refused (counted)")
  }, {}};
  s.check = [](const Context& x) {
    StereoParams& st = x.config.stereo;
    if (st.target_hsv.empty() || st.target_hsv.size() % 6 != 0) {
      x.fail("target_hsv", "expected six numbers per target id (h_lo h_hi s_lo s_hi v_lo v_hi), got " +
                               std::to_string(st.target_hsv.size()));
    }
    for (size_t k = 0; k < st.target_hsv.size(); k += 6) {
      const double* h = &st.target_hsv[k];
      for (int i = 0; i < 6; ++i) {
        if (h[i] != std::floor(h[i])) x.fail("target_hsv", "expected whole numbers, got " + std::to_string(h[i]));
      }
      if (h[0] > 179 || h[1] > 179) x.fail("target_hsv", "target " + std::to_string(k / 6) + ": hue expected in [0, 179]");
      if (h[2] > h[3] || h[4] > h[5]) {
        x.fail("target_hsv", "target " + std::to_string(k / 6) + ": expected s_lo <= s_hi and v_lo <= v_hi");
      }
    }
    if (st.ball_bgr.size() % 3 != 0) {
      x.fail("ball_bgr", "expected three numbers (B G R) per target id, got " + std::to_string(st.ball_bgr.size()));
    }
    if (st.max_area_px <= st.min_area_px) x.fail("max_area_px", "expected > stereo.min_area_px");
    if (st.max_disparity_px <= st.min_disparity_px) x.fail("max_disparity_px", "expected > stereo.min_disparity_px");
    if (st.calibration.empty() && !st.calibration_second.empty()) {
      x.fail("calibration_second", "given without stereo.calibration");
    }
    if (!st.calibration.empty()) {
      try {
        st.cal = load_stereo_calibration(st.calibration, st.calibration_second);
      } catch (const CalibrationError& e) {
        x.fail("calibration", e.what());
      }
    }
    if (st.wide_calibration.empty() && !st.wide_calibration_second.empty()) {
      x.fail("wide_calibration_second", "given without stereo.wide_calibration");
    }
    if (!st.wide_calibration.empty()) {
      try {
        st.wide_cal = load_stereo_calibration(st.wide_calibration, st.wide_calibration_second);
      } catch (const CalibrationError& e) {
        x.fail("wide_calibration", e.what());
      }
    }
    // LOOK_AT_PIXEL's rectified pinhole: the left camera of this calibration.
    GoalParams& g = x.config.controller.goals;
    g.image_width_px = st.cal.left.width_px;
    g.image_height_px = st.cal.left.height_px;
    g.focal_length_px = st.cal.left.fx_px;
    g.principal_u_px = st.cal.left.cx_px;
    g.principal_v_px = st.cal.left.cy_px;
    g.stereo_baseline_m = st.cal.baseline_m();
    g.lens_distortion = st.cal.left.dist;
    g.focal_length_v_px = st.cal.left.fy_px;
  };
  return s;
}

Section sim_head_keys() {
  using S = SimHeadParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.sim_head; });
  Section s{"sim_head", {
      b.number(GAZE_KEY(servo_period_s), 1e-4, 0.01, "s",
               "the simulated head's servo period in the in-process simulator (`gaze_sim`); the servo gateway's loop "
               "is `servo_gateway.period_s`"),
      b.number(GAZE_KEY(time_constant_s), 0.0, 1.0, "s",
               "first-order velocity lag of the simulated servos (also the servo gateway's simulated backend); the "
               "real loop's safety layer uses `servo_gateway.servo_lag_s`")
  }, {}};
  return s;
}

Section camera_keys() {
  using S = SimCameraParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.camera; });
  Section s{"camera", {
      b.number(GAZE_KEY(period_s), 0.001, 1.0, "s", "frame period; paper: 50 ms"),
      b.number(GAZE_KEY(phase_s), 0.0, 1.0, "s", "first capture: not locked to the 30 ms control"),
      b.number(GAZE_KEY(latency_s), 0.0, 0.4, "s", "capture -> delivery"),
      b.vec3(GAZE_KEY(sigma_m), 0.0, 1.0, "m", "noise per axis")
          .defaults([](const GazeConfig& c) {
            const Eigen::Vector3d& r = c.controller.estimator.sigma_r_m;
            return list_value({r[0], r[1], r[2]});
          })
          .default_is("`estimator.sigma_r_m`"),
      b.number(GAZE_KEY(dropout_probability), 0.0, 0.99, "(-)", "chance of a lost frame"),
      b.integer(GAZE_KEY(seed), 0, 2000000000, "noise seed")
  }, {}};
  return s;
}

Section paper_trajectory_keys() {
  using S = PaperTrajectoryParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.paper_trajectory; });
  Section s{"paper_trajectory", {
      b.number(GAZE_KEY(plane_x_m), 0.3, 5.0, "m", "distance of the motion plane"),
      b.number(GAZE_KEY(centre_y_m), -2.0, 2.0, "m", "centre of the figure in y_B"),
      b.number(GAZE_KEY(centre_z_m), -2.0, 2.0, "m", "centre of the figure in z_B (about the camera height)"),
      b.number(GAZE_KEY(ellipse_a_m), 0.01, 2.0, "m", "major half-axis, along y"),
      b.number(GAZE_KEY(ellipse_b_m), 0.01, 2.0, "m", "minor half-axis, along z"),
      b.integer(GAZE_KEY(ellipse_turns), 0, 20, "rotations on the ellipse"),
      b.number(GAZE_KEY(segment_length_m), 0.0, 4.0, "m", "length of the back-and-forth segment"),
      b.number(GAZE_KEY(segment_angle_rad), -3.2, 3.2, "rad", "inclination of the segment in the (y, z) plane"),
      b.integer(GAZE_KEY(segment_passes), 0, 40, "single passes"),
      b.number(GAZE_KEY(peak_speed_mps), 0.01, 10.0, "m/s", "highest target speed reached"),
      b.number(GAZE_KEY(rest_s), 0.0, 60.0, "s", "at rest at the end")
  }, {}};
  return s;
}

Section egomotion_keys() {
  using S = EgomotionParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.controller.egomotion; });
  Section s{"egomotion", {
      b.boolean(GAZE_KEY(compensation),
                "use base-motion samples when they come (`gaze_sim --egomotion-compensation on|off`); false: they "
                "are ignored (`add_base_motion` returns `kDisabled`)"),
      b.number(GAZE_KEY(max_age_s), 0.002, 1.0, "s",
               "no sample accepted for this long (since its arrival): status STALE, event EGOMOTION_LOST, no "
               "compensation (the base held where last seen)"),
      b.number(GAZE_KEY(max_rate_rad_s), 0.1, 100.0, "rad/s",
               "a sample with |omega| above this is absurd: rejected and counted"),
      b.number(GAZE_KEY(max_speed_mps), 0.01, 100.0, "m/s",
               "a sample with a base speed |v| above this is absurd: rejected and counted"),
      b.number(GAZE_KEY(max_future_s), 0.0, 1.0, "s", "a sample stamped later than its arrival plus this: rejected"),
      b.number(GAZE_KEY(orthonormal_tolerance), 1e-12, 0.1, "(-)",
               "largest |R^T R - I| of an accepted orientation (and det R > 0)"),
      b.boolean(GAZE_KEY(lead_loop_delay),
                "the base's part of the feedforward is taken T/2 + `ik.stop_lag_s` + the network delay ahead (its "
                "angular and linear acceleration from the last 20 ms); false: the base's velocity at t_k (static "
                "target, torso-yaw: 0.71 instead of 0.39 deg rms)")
  }, {}};
  return s;
}

Section sim_imu_keys() {
  using S = SimImuParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.sim_imu; });
  Section s{"sim_imu", {
      b.number(GAZE_KEY(period_s), 0.001, 0.1, "s", "sample period (200 Hz)"),
      b.number(GAZE_KEY(delay_s), 0.0, 0.5, "s", "sampling -> delivery to the controller (`gaze_sim --imu-delay`)"),
      b.number(GAZE_KEY(gyro_noise_radps), 0.0, 1.0, "rad/s",
               "white noise on the angular velocity, per axis (`--imu-gyro-noise`)"),
      b.number(GAZE_KEY(orientation_noise_rad), 0.0, 0.1, "rad",
               "white noise on the orientation, per axis, a small rotation (`--imu-orientation-noise`)"),
      b.number(GAZE_KEY(velocity_noise_mps), 0.0, 1.0, "m/s", "white noise on the base velocity, per axis"),
      b.number(GAZE_KEY(position_noise_m), 0.0, 0.1, "m", "white noise on the base position, per axis"),
      b.integer(GAZE_KEY(seed), 0, 2000000000, "noise seed")
  }, {}};
  return s;
}

Section sim_keys() {
  using S = SimParams;
  const auto b = in<S>([](auto& c) -> auto& { return c.sim; });
  Section s{"sim", {
      b.number(GAZE_KEY(start_s), 0.0, 10.0, "s", "first control instant"),
      b.number(GAZE_KEY(settle_s), 0.0, 60.0, "s",
               "target held at its start for this long first; errors counted after it"),
      b.number(GAZE_KEY(command_delay_s), 0.0, 0.2, "s",
               "commands reach the simulated servos this much later (a network in the loop; `gaze_sim "
               "--command-delay`)")
  }, {}};
  return s;
}

Section system_keys() {
  using S = GazeConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c; });
  Section s{"system", {
      b.text(GAZE_KEY(robot_id),
             "this head's identity: the DDS partition `gaze.<robot_id>` of every service; `GAZE_ROBOT_ID` "
             "(deploy/gaze.env, `launch.sh --robot-id`) overrides it")
          .range_is("1-31 of [A-Za-z0-9_-]")
          .after([](const Context& x) {
            if (!valid_robot_id(x.config.robot_id)) {
              x.fail("robot_id", "expected 1 to 31 letters, digits, '_' or '-', got '" + x.config.robot_id + "'");
            }
          })
  }, {}};
  return s;
}

Section dds_keys() {
  using S = DdsConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.services.dds; });
  Section s{"dds", {
      b.integer(GAZE_KEY(domain_id), 0, 230, "the environment variable GAZE_DDS_DOMAIN overrides it"),
      b.number(GAZE_KEY(deadline_margin), 1.05, 10.0, "(x period)",
               "deadline of every periodic topic = this x its period (1.0 gives false alarms on a loaded machine)"),
      b.number(GAZE_KEY(liveliness_lease_s), 0.01, 10.0, "s", "command and joint-state writers, MANUAL_BY_TOPIC"),
      // Longer than a period: a command lives until the next one.
      b.number(GAZE_KEY(command_lifespan_s), 0.030 * 1.05, 1.0, "s", "a command older than this is never delivered")
          .bounded([](const GazeConfig& c) { return Bounds{c.control_period_s * 1.05, 1.0}; })
          .range_is("[1.05 T, 1]"),
      b.number(GAZE_KEY(joint_state_period_s), 0.001, 0.030, "s", "servo_gateway joint-state period")
          .bounded([](const GazeConfig& c) { return Bounds{0.001, c.control_period_s}; })
          .range_is("[0.001, T]"),
      b.number(GAZE_KEY(truth_period_s), 0.001, 1.0, "s", "simulated source: true-target period for the monitor"),
      b.boolean(GAZE_KEY(require_config_uri), "refuse to start without CYCLONEDDS_URI (never the default multicast)"),
      b.number(GAZE_KEY(start_check_s), 0.05, 5.0, "s",
               "start-up check of the vision source, controller and servo gateway: discovery is given this long to "
               "find a live writer of the same role for this robot id (then exit status 5, nothing written); what it "
               "adds to each one's start-up (docs/FAULTS.md)"),
      b.number(GAZE_KEY(start_check_secure_s), 0.05, 10.0, "s",
               "the same wait on a Cyclone configuration with DDS Security (the handshakes and key exchanges come "
               "first), when longer than start_check_s"),
      b.boolean(GAZE_KEY(allow_plain_network),
                "accept a Cyclone configuration without <Security> on an interface other than loopback (loud: a "
                "warning every minute and PLAIN NETWORK in the health state; also GAZE_ALLOW_PLAIN_NETWORK=1; "
                "docs/SECURITY.md)"),
      b.integer(GAZE_KEY(cert_warn_days), 0, 3650,
                "days before its end the identity certificate is reported (log every minute, CERT EXPIRES in N days "
                "in the health state)")
  }, {}};
  return s;
}

Section vision_gateway_keys() {
  using S = VisionGatewayConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.services.vision; });
  Section s{"vision_gateway", {
      b.text(GAZE_KEY(source), {"sim", "udp", "replay", "camera", "render"},
             "sim: the 3-D simulated camera (the true point plus noise, `camera.sigma_m`); udp: observations from the "
             "vision computer (docs/WIRE_FORMATS.md); replay: `replay_file`; camera: the stereo front end on two "
             "cameras, videos or image folders (`stereo.*`, docs/VISION.md); render: the stereo front end on the "
             "simulator's rendered stereo camera"),
      b.text(GAZE_KEY(udp_address), "udp source: bind address (docs/WIRE_FORMATS.md)"),
      b.integer(GAZE_KEY(udp_port), 1, 65535, "udp source: bind port"),
      b.text(GAZE_KEY(replay_file), "replay source: CSV of observations (docs/WIRE_FORMATS.md)"),
      b.number(GAZE_KEY(max_range_m), 0.1, 100.0, "m", "observations farther from B are rejected"),
      b.number(GAZE_KEY(max_clock_skew_s), 0.001, 60.0, "s", "capture time this far from now is rejected"),
      b.number(GAZE_KEY(wait_for_readers_s), 0.0, 600.0, "s", "sim/replay: wait for the controller before starting")
  }, {}};
  return s;
}

Section controller_service_keys() {
  using S = ControllerServiceConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.services.controller; });
  Section s{"controller_service", {
      b.integer(GAZE_KEY(controller_id), 1, 1000000, "in every command and status"),
      b.integer(GAZE_KEY(ownership_strength), 0, 1000000,
                "strength of the gaze/joint_command writer; standby: lower (the servo gateway lets the strongest "
                "own the head)"),
      b.integer(GAZE_KEY(sched_fifo_priority), 0, 99, "SCHED_FIFO priority of the control loop; 0: stay SCHED_OTHER"),
      b.boolean(GAZE_KEY(lock_memory), "mlockall"),
      b.number(GAZE_KEY(joint_state_max_age_s), 0.001, 1.0, "s", "older joint state: no motion"),
      b.number(GAZE_KEY(servo_phase_target_s), 0.0, 0.001, "s",
               "the cycle is steered so that its command waits this long at the servo for the next regular tick "
               "(from the servo's apply records, `tick_wait_ns`: also for a command the servo applied on arrival); "
               "0 = off"),
      b.number(GAZE_KEY(joint_state_carry_max_s), 0.0, 0.1, "s",
               "the newest joint state is carried to the cycle instant with its measured velocity, over at most "
               "this long"),
      b.number(GAZE_KEY(observation_max_capture_to_publish_s), 0.001, 10.0, "s",
               "an observation's capture instant is its arrival minus the vision computer's capture -> publish time "
               "(refused outside [0, this]) minus its network transit"),
      b.number(GAZE_KEY(observation_max_transit_s), 0.0, 1.0, "s",
               "the network transit of an observation above its floor is counted at most this long (unsynchronised "
               "clocks)"),
      b.number(GAZE_KEY(observation_transit_excess_max_s), 0.001, 1.0, "s",
               "an observation arriving this much later than its writer's transit floor is refused (observations "
               "are taken once a cycle: wider than the servo gateway's)"),
      b.number(GAZE_KEY(observation_transit_step_min_s), 0.001, 1.0, "s",
               "a transit floor lower by less than this is a new floor, not a clock step"),
      b.number(GAZE_KEY(observation_transit_agree_s), 0.001, 1.0, "s",
               "two off-floor observations within this of each other confirm a clock step (the floor re-based)"),
      b.number(GAZE_KEY(intrusion_exit_after_s), 0.0, 10.0, "s",
               "a second servo gateway or vision source for this head: zero commands, then exit with status 4 this "
               "long after")
  }, {}};
  return s;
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

Section servo_gateway_keys() {
  using S = ServoGatewayConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.services.servo; });
  Section s{"servo_gateway", {
      b.text(GAZE_KEY(backend), {"sim", "udp"},
             "sim: the core's simulated head; udp: servo boards (docs/WIRE_FORMATS.md)"),
      // The real servo loop's timing and limits (sim_head configures only the simulated head).
      b.number(GAZE_KEY(period_s), 1e-4, 0.01, "s",
               "the real servo loop's tick (the simulated backend is stepped on it); `sim_head.servo_period_s` is the "
               "in-process simulator's only"),
      b.number(GAZE_KEY(servo_lag_s), 0.0, 1.0, "s",
               "the servos' velocity lag, kept as extra room before each position limit by the safety layer"),
      joint_list("accel_max_radps2", 0.1, 1000.0, "rad/s^2",
                 "the safety layer's acceleration ramp, one per joint (commented out in config/gaze.yaml: a 6-value "
                 "list would not fit the 7-joint variant)",
                 [](const GazeConfig& c) { return list_value(to_list(c.services.servo.accel_max_radps2)); },
                 [](GazeConfig& c, const Value& v) { c.services.servo.accel_max_radps2 = to_vecj(v.list); })
          .defaults([](const GazeConfig& c) { return list_value(to_list(c.controller.ik.accel_max)); })
          .default_is("`model.accel_max_radps2` (of the model variant run)"),
      b.text(GAZE_KEY(board_address), "udp backend: the servo board")
          .range_is("an IPv4 address a.b.c.d")
          .after([](const Context& x) {
            const std::string& a = x.config.services.servo.board_address;
            if (!is_ipv4(a)) x.fail("board_address", "expected an IPv4 address a.b.c.d, got '" + a + "'");
          }),
      b.integer(GAZE_KEY(board_port), 1, 65535, "udp backend: the servo board's port"),
      b.text(GAZE_KEY(local_address),
             "udp backend: the state socket's address: auto (the interface toward board_address) or an IPv4 "
             "address; never all interfaces")
          .range_is("auto or IPv4")
          .after([](const Context& x) {
            const std::string& a = x.config.services.servo.local_address;
            if (a != "auto" && !is_ipv4(a)) {
              x.fail("local_address",
                     "expected auto (the interface toward board_address) or an IPv4 address a.b.c.d, got '" + a + "'");
            }
          }),
      b.integer(GAZE_KEY(local_port), 1, 65535, "udp backend: joint state from the board arrives here"),
      b.number(GAZE_KEY(command_max_age_s), 0.001, 1.0, "s",
               "no newer command for this long (monotonic, from receipt): controlled stop"),
      b.number(GAZE_KEY(handover_after_s), 0.001, 1.0, "s",
               "the owner silent this long: a standby's newest command is applied")
          .rule("< `command_max_age_s`")
          .after([](const Context& x) {
            const S& sv = x.config.services.servo;
            if (sv.handover_after_s >= sv.command_max_age_s) {
              x.fail("handover_after_s", "must be below servo_gateway.command_max_age_s (" +
                                             std::to_string(sv.command_max_age_s) +
                                             " s): a standby must take over before the head is stopped");
            }
          }),
      b.number(GAZE_KEY(command_max_transit_excess_s), 0.001, 1.0, "s",
               "a command arriving this much later than its writer's transit floor is stale"),
      b.boolean(GAZE_KEY(apply_on_arrival),
                "a command that would wait longer than `apply_on_arrival_min_wait_s` for the next 1 ms tick is "
                "applied at its arrival, between two ticks, within the same limits (the acceleration ramp scales "
                "with the part of the period); false: every command waits for the tick"),
      b.number(GAZE_KEY(apply_on_arrival_min_wait_s), 0.0, 0.0009, "s",
               "shorter waits for the tick are left to the tick"),
      b.number(GAZE_KEY(intrusion_exit_after_s), 0.0, 10.0, "s",
               "a second controller for this head (INTRUSION): every command refused, controlled stop, then exit "
               "with status 4 once at rest and this long after"),
      b.integer(GAZE_KEY(sched_fifo_priority), 0, 99, "SCHED_FIFO priority of the servo loop; 0: stay SCHED_OTHER"),
      b.boolean(GAZE_KEY(lock_memory), "mlockall")
  }, {}};
  return s;
}

/// HOST:PORT (port 0: a free one), "" or "off": the Prometheus exporter and the web view alike.
void check_address(const Context& x, const char* key, const std::string& a, const char* off_means) {
  if (a.empty() || a == "off") return;
  const size_t colon = a.rfind(':');
  const std::string port = colon == std::string::npos ? std::string() : a.substr(colon + 1);
  const bool digits = !port.empty() && port.size() <= 5 && port.find_first_not_of("0123456789") == std::string::npos;
  if (colon == 0 || colon == std::string::npos || !digits || std::stol(port) > 65535) {
    x.fail(key, std::string("expected HOST:PORT with a port in [0, 65535] (0: a free one), \"\" or \"off\" (") +
                    off_means + "), got '" + a + "'");
  }
}

Section monitor_keys() {
  using S = MonitorConfig;
  const auto b = in<S>([](auto& c) -> auto& { return c.services.monitor; });
  Section s{"monitor", {
      b.text(GAZE_KEY(prometheus_address), "the Prometheus exporter")
          .range_is("HOST:PORT, port in [0, 65535] (0: a free one); `\"\"` or `off`: no exporter")
          .after([](const Context& x) {
            check_address(x, "prometheus_address", x.config.services.monitor.prometheus_address, "no exporter");
          }),
      b.text(GAZE_KEY(web_address),
             "the live web view (docs/RECORDING.md, \"Live web view\"); `gaze_monitor --web` and `deploy/launch.sh "
             "--web` override it; the URL is printed at start")
          .range_is("HOST:PORT, port in [0, 65535] (0: a free one); `\"\"` or `off`: no web view")
          .after([](const Context& x) {
            check_address(x, "web_address", x.config.services.monitor.web_address, "no web view");
          }),
      b.number(GAZE_KEY(web_history_s), 5.0, 600.0, "s",
               "the web view keeps and plots the owner's cycles of the last this many seconds (a ring allocated "
               "once: `web_history_s / T` cycles)"),
      b.integer(GAZE_KEY(batch_cycles), 1, 100000, "cycles per SQLite transaction (~1 s)"),
      b.number(GAZE_KEY(status_period_s), 0.1, 60.0, "s", "live status line"),
      b.number(GAZE_KEY(recording_max_mb), 0.0, 1e7, "MB",
               "disk use of all segments of one recording (10⁶ bytes); 0: no size limit. Segments of a quarter of "
               "it; the oldest deleted (docs/RECORDING.md, Retention)")
          .range_is("0, or [1, 1e7]")
          .after([](const Context& x) {
            const double mb = x.config.services.monitor.recording_max_mb;
            if (mb > 0.0 && mb < 1.0) {
              x.fail("recording_max_mb",
                     "expected 0 (no size limit) or a number in [1, 1e+07] MB, got " + std::to_string(mb));
            }
          }),
      b.number(GAZE_KEY(recording_max_age_s), 0.0, 1e8, "s",
               "no data older than this is kept; 0: no age limit. Segments of a quarter of it")
          .range_is("0, or [60, 1e8]")
          .after([](const Context& x) {
            const double s_age = x.config.services.monitor.recording_max_age_s;
            if (s_age > 0.0 && s_age < 60.0) {
              x.fail("recording_max_age_s",
                     "expected 0 (no age limit) or a number in [60, 1e+08] s, got " + std::to_string(s_age));
            }
          }),
      b.number(GAZE_KEY(recording_low_free_mb), 0.0, 1e7, "MB",
               "free space under the recording below this: the monitor's health state says `disk LOW`, the log "
               "warns, `gaze_recording_free_bytes` shows it (alert GazeRecordingDiskLow); 0: never. At 4 MB free "
               "or a failed write the recording pauses (docs/RECORDING.md, \"A full disk\")"),
      b.integer(GAZE_KEY(recording_joint_state_every_n), 1, 1000,
                "record 1 in N `gaze/joint_state` and `gaze/base_motion` samples (1: all, 200 Hz); the cycles' "
                "joint columns are unaffected"),
      b.boolean(GAZE_KEY(mcap),
                "also write `DIR/recording.mcap` beside the SQLite recording, the same samples, segments and "
                "retention (docs/MONITORING.md, \"MCAP recordings\"); Foxglove / Lichtblick open it"),
      b.integer(GAZE_KEY(mcap_chunk_bytes), 4096, 64 << 20,
                "an MCAP chunk is finished (compressed, written, indexed) once its records reach this many bytes"),
      b.number(GAZE_KEY(mcap_chunk_s), 0.05, 60.0, "s",
               "... or once its first message is this old: what a crash (kill -9) of the monitor loses at most")
  }, {}};
  return s;
}

#undef GAZE_KEY

}  // namespace

const std::vector<Section>& sections() {
  static const std::vector<Section> all = {
      timing_keys(),    model_keys(),          estimator_keys(), control_keys(),        full_controller_keys(),
      ik_keys(),        supervisor_keys(),     stereo_keys(),    goals_keys(),     sim_head_keys(),       camera_keys(),
      paper_trajectory_keys(), egomotion_keys(), sim_imu_keys(), sim_keys(),          system_keys(),
      dds_keys(),       vision_gateway_keys(), controller_service_keys(), servo_gateway_keys(), monitor_keys(),
  };
  return all;
}

}  // namespace gaze::config_schema
