// Faults injected for real into the running system (the real executables on
// the loopback configuration): kill -9 and SIGSTOP of each service, a hot
// standby taking over, judged from what the servo gateway applied and
// published (gaze/servo_apply, gaze/joint_state) and what the controller
// said (gaze/controller_status), collected by this process. Each fault is
// repeated at moments drawn from a fixed seed (GAZE_FAULT_SEED, default
// 20261215); the controller faults are injected only while the head moves
// fast (the target runs a figure-eight that never stops; the speed at the
// fault is asserted). GAZE_FAULT_TRIALS sets how many (default 3;
// scripts/run-fault-trials.sh runs 20 and writes the figures for
// docs/FAULTS.md). Results per trial go to build/test-output/faults/<test>.csv.
//
// Stalls of this machine: a trial's bound may be widened once, by the
// largest stall the probe measured during it, up to kStallCapMs; a trial
// with a bigger stall is inconclusive (recorded in
// build/test-output/inconclusive.txt) and repeated, at most kMaxRetries
// times; more is a failure.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "gaze/gaze_controller.hpp"
#include "support/process.hpp"
#include "support/stop_analysis.hpp"
#include "support/stall_budget.hpp"
#include "support/stall_probe.hpp"

#include <fcntl.h>
#include <gtest/gtest.h>
#include <sys/mman.h>
#include <unistd.h>
#include <sqlite3.h>

#include <algorithm>
#include <filesystem>
#include <atomic>
#include <cmath>
#include <cstdio>
#include <mutex>
#include <optional>
#include <random>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using dds::now_ns;

std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }

int trials() {
  const char* e = std::getenv("GAZE_FAULT_TRIALS");
  const int n = e ? std::atoi(e) : 3;
  return std::clamp(n, 1, 1000);
}

uint64_t seed() {
  const char* e = std::getenv("GAZE_FAULT_SEED");
  return e ? std::strtoull(e, nullptr, 10) : 20261215ULL;
}

// Goals and limits of the stop (docs/FAULTS.md).
constexpr double kDetectGoalMs = 50.0;     // fault -> first decelerating command applied
constexpr double kRampSlackMs = 10.0;      // the ramp: max_j |v_j| / a_j + this
constexpr double kHandoverGoalMs = 60.0;   // primary's last command -> standby's first applied
constexpr double kFastRadPerS = 0.5;       // "moving fast": max joint speed at the fault
constexpr double kStallCapMs = 20.0;       // a stall widens a bound at most this much; bigger: inconclusive
constexpr int kMaxRetries = 3;

/// The one widening a stall allows (tests/support/stall_budget.hpp): the
/// measured stall if above the probe's threshold, never more than the cap;
/// nullopt when the try is inconclusive (recorded; the caller repeats it).
std::optional<double> stall_widening(testing::StallBudget& budget, const testing::StallProbe& probe) {
  const testing::StallVerdict v = budget.judge(probe);
  if (!v.conclusive) return std::nullopt;
  return v.widen_ms;
}

struct JsSample {
  int64_t rx_ns;
  gaze_msgs_JointState s;
};
struct ApplySample {
  int64_t rx_ns;
  gaze_msgs_ServoApply a;
};
struct StatusSample {
  int64_t rx_ns;
  gaze_msgs_ControllerStatus s;
};
struct ObsSample {
  int64_t rx_ns;
  gaze_msgs_TargetObservation o;
};
struct CmdSample {
  int64_t rx_ns;
  gaze_msgs_JointCommand c;
};

/// This process's view of the system: every joint state, apply, status and
/// observation, with the instant it was taken (1 ms polling thread).
class Observer {
 public:
  Observer(int domain, const GazeConfig& cfg) {
    const dds::SystemQos q = dds::system_qos(cfg);
    p_ = std::make_unique<dds::Participant>("fault_test", domain);
    js_ = std::make_unique<dds::Reader<gaze_msgs_JointState>>(*p_, dds::topic::kJointState, q.joint_state);
    ap_ = std::make_unique<dds::Reader<gaze_msgs_ServoApply>>(*p_, dds::topic::kServoApply, q.servo_apply);
    st_ = std::make_unique<dds::Reader<gaze_msgs_ControllerStatus>>(*p_, dds::topic::kStatus, q.status);
    ob_ = std::make_unique<dds::Reader<gaze_msgs_TargetObservation>>(*p_, dds::topic::kObservation, q.observation);
    cm_ = std::make_unique<dds::Reader<gaze_msgs_JointCommand>>(*p_, dds::topic::kJointCommand, q.command);
    thread_ = std::thread([this] { loop(); });
  }
  ~Observer() {
    run_ = false;
    thread_.join();
  }
  template <class F>
  auto with(F f) {
    std::lock_guard<std::mutex> l(m_);
    return f(*this);
  }
  std::vector<JsSample> js;
  std::vector<ApplySample> applies;
  std::vector<StatusSample> status;
  std::vector<ObsSample> obs;
  std::vector<CmdSample> cmds;  ///< every controller's commands as this process received them

  /// Waits until pred(*this) holds (checked every 5 ms); false on timeout.
  template <class P>
  bool wait_for(P pred, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (with(pred)) return true;
      std::this_thread::sleep_for(5ms);
    }
    return with(pred);
  }

 private:
  void loop() {
    gaze_msgs_JointState j[16];
    gaze_msgs_ServoApply a[16];
    gaze_msgs_ControllerStatus s[16];
    gaze_msgs_TargetObservation o[16];
    gaze_msgs_JointCommand c[16];
    dds_sample_info_t inf[16];
    while (run_) {
      const int nj = js_->take(j, inf, 16);
      const int na = ap_->take(a, inf, 16);
      const int ns = st_->take(s, inf, 16);
      const int no = ob_->take(o, inf, 16);
      const int nc = cm_->take(c, inf, 16);
      const int64_t t = now_ns();
      {
        std::lock_guard<std::mutex> l(m_);
        for (int i = 0; i < nj; ++i) js.push_back({t, j[i]});
        for (int i = 0; i < na; ++i) applies.push_back({t, a[i]});
        for (int i = 0; i < ns; ++i) status.push_back({t, s[i]});
        for (int i = 0; i < no; ++i) obs.push_back({t, o[i]});
        for (int i = 0; i < nc; ++i) cmds.push_back({t, c[i]});
      }
      if (nj + na + ns + no + nc == 0) std::this_thread::sleep_for(1ms);
    }
  }
  std::unique_ptr<dds::Participant> p_;
  std::unique_ptr<dds::Reader<gaze_msgs_JointState>> js_;
  std::unique_ptr<dds::Reader<gaze_msgs_ServoApply>> ap_;
  std::unique_ptr<dds::Reader<gaze_msgs_ControllerStatus>> st_;
  std::unique_ptr<dds::Reader<gaze_msgs_TargetObservation>> ob_;
  std::unique_ptr<dds::Reader<gaze_msgs_JointCommand>> cm_;
  std::mutex m_;
  std::atomic<bool> run_{true};
  std::thread thread_;
};

class FaultRig {
 public:
  FaultRig(const std::string& name, int domain) : dir(testing::test_dir("faults/" + name)), name_(name) {
    testing::use_loopback_domain(domain);
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
    obs = std::make_unique<Observer>(domain, cfg);
    csv_ = std::fopen((std::string(GAZE_BINARY_DIR) + "/test-output/faults/" + name + ".csv").c_str(), "w");
  }
  ~FaultRig() {
    procs.stop_all(5s);
    if (csv_) std::fclose(csv_);
  }
  /// Prepended to the servo gateway's and the controllers' command lines
  /// (e.g. /usr/bin/env LD_PRELOAD=... for the clock-step test).
  std::vector<std::string> servo_prefix, controller_prefix;
  size_t servo(bool realtime = true) {
    std::vector<std::string> a = servo_prefix;
    a.push_back(bin("servo_gateway"));
    if (!realtime) a.push_back("--no-realtime");
    return procs.start("servo_gateway", a, log("servo_gateway"));
  }
  size_t controller(int id = 1, int strength = 100, bool realtime = true) {
    std::vector<std::string> a = controller_prefix;
    for (const std::string& x : {bin("gaze_controller"), std::string("--controller-id"), std::to_string(id),
                                 std::string("--ownership-strength"), std::to_string(strength)}) {
      a.push_back(x);
    }
    if (!realtime) a.push_back("--no-realtime");
    return procs.start("gaze_controller", a, log("gaze_controller_" + std::to_string(id)));
  }
  size_t vision(const std::string& trajectory = "paper") {
    return procs.start("vision_gateway",
                       {bin("vision_gateway"), "--source", "sim", "--trajectory", trajectory, "--min-readers", "1"},
                       log("vision_gateway"));
  }
  size_t monitor() {
    return procs.start("gaze_monitor", {bin("gaze_monitor"), "--out", dir + "/monitor", "--prometheus", "", "--web", "off", "--quiet", "--overwrite"},
                       log("gaze_monitor"));
  }
  std::string log(const std::string& svc) { return dir + "/" + svc + "." + std::to_string(++logs_) + ".log"; }
  void record(const std::string& line) {
    if (csv_) {
      std::fprintf(csv_, "%s\n", line.c_str());
      std::fflush(csv_);
    }
    std::printf("%s: %s\n", name_.c_str(), line.c_str());
  }
  /// Waits until the servo gateway applies commands of controller `id`.
  bool wait_applied_from(uint32_t id, std::chrono::milliseconds timeout, int64_t after_ns = 0) {
    return obs->wait_for(
        [&](Observer& o) {
          for (auto it = o.applies.rbegin(); it != o.applies.rend() && it->rx_ns > after_ns; ++it) {
            if (it->a.controller_id == id && it->a.result <= gaze_msgs_APPLY_CLAMPED) return true;
          }
          return false;
        },
        timeout);
  }
  bool wait_status(uint32_t id, GazeStatus s, std::chrono::milliseconds timeout, int64_t after_ns, int64_t* when = nullptr) {
    return obs->wait_for(
        [&](Observer& o) {
          for (const StatusSample& x : o.status) {
            if (x.rx_ns > after_ns && x.s.controller_id == id && x.s.status == static_cast<uint32_t>(s)) {
              if (when) *when = x.s.wake_time_ns;
              return true;
            }
          }
          return false;
        },
        timeout);
  }
  /// Waits until the head moves faster than min_radps (max joint speed of
  /// the newest joint state); returns the speed, 0 if not within timeout.
  double wait_moving(double min_radps, std::chrono::milliseconds timeout) {
    double v = 0;
    obs->wait_for(
        [&](Observer& o) {
          if (o.js.empty()) return false;
          v = 0;
          for (uint32_t i = 0; i < o.js.back().s.n_joints && i < 8; ++i) v = std::max(v, std::abs(o.js.back().s.velocity_rad_s[i]));
          return v >= min_radps;
        },
        timeout);
    return v >= min_radps ? v : 0.0;
  }
  /// Random moment in [lo, hi] seconds (from the fixed seed).
  std::chrono::milliseconds random_wait(double lo, double hi) {
    std::uniform_real_distribution<double> u(lo, hi);
    return std::chrono::milliseconds(static_cast<long>(u(rng_) * 1000));
  }

  std::string dir;
  GazeConfig cfg;
  testing::ProcessGroup procs;
  std::unique_ptr<Observer> obs;

 private:
  std::string name_;
  FILE* csv_ = nullptr;
  int logs_ = 0;
  std::mt19937_64 rng_{seed()};
};

double max_abs_v(const gaze_msgs_JointState& s) {
  double m = 0;
  for (uint32_t i = 0; i < s.n_joints && i < 8; ++i) m = std::max(m, std::abs(s.velocity_rad_s[i]));
  return m;
}

/// From the joint states after t_fault: when every joint was at rest, the
/// largest velocity at the fault, and checks that the stop was a ramp within
/// the acceleration limits and inside the position limits.
struct StopResult {
  bool stopped = false;
  double stop_ms = 0;
  double v_at_fault = 0;
  double ramp_bound_ms = 0;  ///< max_i |v_i| / a_i at the fault
  bool within_limits = true;
  bool within_accel = true;
  std::string accel_violation;  ///< the first one, in words
  double servo_gap_ms = 0;  ///< longest gap between the servo's joint states from the fault to the stop (its loop stalled)
};
StopResult analyse_stop(const std::vector<JsSample>& js, int64_t t_fault, const GazeConfig& cfg) {
  StopResult r;
  const HeadModel& m = *cfg.head;
  std::vector<testing::JointSample> samples(js.size());
  for (size_t k = 0; k < js.size(); ++k) {
    samples[k].stamp_ns = js[k].s.stamp_ns;
    samples[k].n_speed = static_cast<int>(std::min<uint32_t>(js[k].s.n_joints, 8));
    std::copy(js[k].s.position_rad, js[k].s.position_rad + 8, samples[k].q_rad.begin());
    std::copy(js[k].s.velocity_rad_s, js[k].s.velocity_rad_s + 8, samples[k].qd_radps.begin());
  }
  const testing::StopScan scan = testing::scan_stop(samples, t_fault, m);
  r.stopped = scan.stopped;
  r.stop_ms = scan.stopped ? scan.stop_ms : 0;
  r.within_limits = scan.within_limits;
  if (scan.first > 0 && scan.first < js.size()) {
    const gaze_msgs_JointState& before = js[scan.first - 1].s;
    r.v_at_fault = scan.v_at_fault;
    for (int i = 0; i < m.dof(); ++i) {
      r.ramp_bound_ms = std::max(r.ramp_bound_ms, 1e3 * std::abs(before.velocity_rad_s[i]) / cfg.services.servo.accel_max_radps2[i]);
    }
  }
  // The servo's gaps and the measured accelerations, from the fault to the stop.
  for (size_t k = std::max<size_t>(scan.first, 1); k < scan.end; ++k) {
    const gaze_msgs_JointState& x = js[k].s;
    const gaze_msgs_JointState& prev = js[k - 1].s;
    r.servo_gap_ms = std::max(r.servo_gap_ms, static_cast<double>(x.stamp_ns - prev.stamp_ns) * 1e-6);
    const double dt = static_cast<double>(x.stamp_ns - prev.stamp_ns) * 1e-9;
    for (int i = 0; i < m.dof(); ++i) {
      // The simulated head adds its 10 ms lag on top of the ramp: allow 5 %.
      if (dt > 0 && std::abs(x.velocity_rad_s[i] - prev.velocity_rad_s[i]) > cfg.services.servo.accel_max_radps2[i] * dt * 1.05 + 1e-3) {
        if (r.within_accel) {  // the first violation, for the failure message
          char buf[200];
          std::snprintf(buf, sizeof buf, "joint %d at %+.1f ms from the fault: %.4f -> %.4f rad/s in %.1f ms (limit %.1f rad/s^2), mode %d, command %.4f",
                        i + 1, static_cast<double>(x.stamp_ns - t_fault) * 1e-6, prev.velocity_rad_s[i], x.velocity_rad_s[i],
                        dt * 1e3, cfg.services.servo.accel_max_radps2[i], static_cast<int>(x.mode), x.command_rad_s[i]);
          r.accel_violation = buf;
        }
        r.within_accel = false;
      }
    }
  }
  return r;
}

std::vector<JsSample> copy_js(Observer& o) {
  return o.with([](Observer& x) { return x.js; });
}

/// The stop split in its two parts, judged on what the servo loop applied
/// (gaze/joint_state command_rad_s: the velocity sent to the servos after
/// the safety layer) and what the head did (measured velocity):
///  detection: the fault -> the first decelerating tick applied;
///  ramp: that tick -> the applied command at zero, against max_j |v_j| / a_j;
///  rest: the fault -> every measured velocity below 1e-3 rad/s (the servo lag on top).
struct StopSplit {
  bool stopped = false, at_rest = false;
  double v_at_fault = 0;      ///< max joint speed measured just before the fault [rad/s]
  double detect_ms = 0, ramp_ms = 0, ramp_bound_ms = 0, rest_ms = 0;
};
double linf(const double* v, uint32_t n) {
  double m = 0;
  for (uint32_t i = 0; i < n && i < 8; ++i) m = std::max(m, std::abs(v[i]));
  return m;
}
StopSplit split_stop(const std::vector<JsSample>& all, int64_t t_fault, const GazeConfig& cfg) {
  StopSplit r;
  std::vector<const gaze_msgs_JointState*> js;
  for (const JsSample& x : all) {
    if (x.s.stamp_ns < t_fault) {
      r.v_at_fault = max_abs_v(x.s);
      continue;
    }
    js.push_back(&x.s);
  }
  size_t z = 0;
  for (; z < js.size() && linf(js[z]->command_rad_s, js[z]->n_joints) > 0.0; ++z) {
  }
  if (z >= js.size() || z == 0) return r;
  r.stopped = true;
  size_t k = z;  // walk back over the strictly decreasing commands: the ramp
  while (k > 0 && linf(js[k - 1]->command_rad_s, js[k - 1]->n_joints) > linf(js[k]->command_rad_s, js[k]->n_joints)) --k;
  // js[k] is the last command before the ramp (held, or still tracking);
  // the ramp's first tick lies after it: count the ticks it took by then.
  const auto& a = cfg.services.servo.accel_max_radps2;  // the servo gateway's ramp (servo_gateway.accel_max_radps2)
  const double dt = cfg.sim_head.servo_period_s;
  const gaze_msgs_JointState& held = *js[k];
  const gaze_msgs_JointState& first = *js[std::min(k + 1, z)];
  int jm = 0;
  for (int j = 0; j < static_cast<int>(held.n_joints); ++j) {
    r.ramp_bound_ms = std::max(r.ramp_bound_ms, 1e3 * std::abs(held.command_rad_s[j]) / a[j]);
    if (std::abs(held.command_rad_s[j]) / a[j] > std::abs(held.command_rad_s[jm]) / a[jm]) jm = j;
  }
  const double ticks = std::round((std::abs(held.command_rad_s[jm]) - std::abs(first.command_rad_s[jm])) / (a[jm] * dt));
  const int64_t t_first = std::max(held.stamp_ns + 1, first.stamp_ns - static_cast<int64_t>((std::max(ticks, 1.0) - 1.0) * dt * 1e9));
  r.detect_ms = static_cast<double>(t_first - t_fault) * 1e-6;
  r.ramp_ms = static_cast<double>(js[z]->stamp_ns - t_first) * 1e-6;
  for (size_t i = z; i < js.size(); ++i) {
    if (max_abs_v(*js[i]) < 1e-3) {
      r.at_rest = true;
      r.rest_ms = static_cast<double>(js[i]->stamp_ns - t_fault) * 1e-6;
      break;
    }
  }
  return r;
}

// 2. Controller killed (kill -9) or stalled (SIGSTOP) while the head moves
// fast: the servo gateway detects it within 50 ms and ramps the head to rest
// at its acceleration limits; a restarted controller resumes; a stalled one
// that wakes up does not get stale commands applied.
TEST(Faults, ControllerKilledOrStalledStopsTheHeadInARamp) {
  FaultRig rig("controller", 64);
  rig.servo();
  size_t ctl = rig.controller();
  rig.vision("figure8");
  ASSERT_TRUE(rig.wait_applied_from(1, 15s)) << "the system did not start";
  const double max_age_ms = rig.cfg.services.servo.command_max_age_s * 1e3;
  rig.record("trial,fault,v_at_fault_radps,detect_ms,ramp_ms,ramp_bound_ms,rest_ms,machine_stall_ms,within_limits,within_accel,"
             "resume_ms,stale_applied,inconclusive_before");
  testing::StallProbe probe(0.005);
  for (int k = 0; k < 2 * trials(); ++k) {
    const bool stall = k % 2 == 1;
    testing::StallBudget budget(5.0, kStallCapMs, kMaxRetries);
    for (;;) {
      std::this_thread::sleep_for(rig.random_wait(1.0, 2.5));
      ASSERT_GT(rig.wait_moving(1.2 * kFastRadPerS, 10s), 0.0) << "trial " << k << ": the head never moved fast";
      probe.reset();
      const int64_t t_fault = now_ns();
      rig.procs.signal(ctl, stall ? SIGSTOP : SIGKILL);
      std::this_thread::sleep_for(stall ? 600ms : 400ms);
      const std::vector<JsSample> js = copy_js(*rig.obs);
      const StopSplit r = split_stop(js, t_fault, rig.cfg);
      const StopResult lim = analyse_stop(js, t_fault, rig.cfg);  // limits and measured accelerations
      const double stall_ms = probe.max_ms();
      const std::optional<double> widen = stall_widening(budget, probe);
      const int64_t t_resume = now_ns();
      if (stall) {
        rig.procs.signal(ctl, SIGCONT);
      } else {
        rig.procs.wait(ctl, 2s);
        ctl = rig.controller();
      }
      const bool resumed = rig.wait_applied_from(1, 10s, t_resume);
      ASSERT_TRUE(resumed) << "trial " << k << ": no command applied after the " << (stall ? "SIGCONT" : "restart");
      const double resume_ms = static_cast<double>(now_ns() - t_resume) * 1e-6;
      if (!widen) {
        if (!budget.retry()) return;
        continue;
      }
      EXPECT_GE(r.v_at_fault, kFastRadPerS) << "trial " << k << ": the head was not moving fast at the fault";
      EXPECT_TRUE(r.stopped) << "trial " << k << ": the applied command never reached zero";
      EXPECT_TRUE(r.at_rest) << "trial " << k;
      EXPECT_LE(r.detect_ms, kDetectGoalMs + *widen) << "trial " << k << ", machine stall " << stall_ms << " ms";
      EXPECT_GT(r.detect_ms, 0.0) << "trial " << k << ": a ramp before the fault";
      EXPECT_LE(r.ramp_ms, r.ramp_bound_ms + kRampSlackMs + *widen) << "trial " << k;
      EXPECT_TRUE(lim.within_limits) << "trial " << k;
      EXPECT_TRUE(lim.within_accel) << "trial " << k << ": " << lim.accel_violation;
      // Nothing applied that was older than the servo's max age when it arrived
      // (the commands a stalled controller had queued die on lifespan or age).
      const long stale_applied = rig.obs->with([&](Observer& o) {
        long n = 0;
        for (const ApplySample& a : o.applies) {
          if (a.a.result <= gaze_msgs_APPLY_CLAMPED && static_cast<double>(a.a.receive_time_ns - a.a.command_stamp_ns) > max_age_ms * 1e6) ++n;
        }
        return n;
      });
      EXPECT_EQ(stale_applied, 0) << "trial " << k;
      char line[256];
      std::snprintf(line, sizeof line, "%d,%s,%.3f,%.1f,%.1f,%.1f,%.1f,%.1f,%d,%d,%.0f,%ld,%d", k, stall ? "SIGSTOP" : "kill -9",
                    r.v_at_fault, r.detect_ms, r.ramp_ms, r.ramp_bound_ms, r.rest_ms, stall_ms, lim.within_limits,
                    lim.within_accel, resume_ms, stale_applied, budget.tries() - 1);
      rig.record(line);
      break;
    }
  }
}

// 3. Hot standby, while the head moves fast: the primary (strength 100) is
// killed; the standby's (strength 50) commands are applied within two control
// periods (60 ms) of the primary's last one and the head never comes to
// rest in between; the primary restarted takes over again.
TEST(Faults, HotStandbyTakesOverWhenThePrimaryDies) {
  FaultRig rig("standby", 65);
  rig.servo();
  size_t primary = rig.controller(1, 100);
  rig.controller(2, 50);
  rig.vision("figure8");
  ASSERT_TRUE(rig.wait_applied_from(1, 15s)) << "the primary is not applied";
  rig.record("trial,v_at_fault_radps,handover_ms,min_speed_radps,machine_stall_ms,back_to_primary_ms,owner_changes,inconclusive_before");
  // At start-up, before the servo gateway has discovered the primary's
  // writer, the standby may be the strongest writer it knows: the trials
  // judge ownership from a settled state on.
  std::this_thread::sleep_for(1s);
  testing::StallProbe probe(0.005);
  for (int k = 0; k < trials(); ++k) {
    testing::StallBudget budget(5.0, kStallCapMs, kMaxRetries);
    for (;;) {
      rig.obs->with([](Observer& o) {
        o.applies.clear();
        return 0;
      });
      std::this_thread::sleep_for(rig.random_wait(1.0, 2.5));
      ASSERT_GT(rig.wait_moving(1.2 * kFastRadPerS, 10s), 0.0) << "trial " << k << ": the head never moved fast";
      probe.reset();
      const int64_t t_fault = now_ns();
      rig.procs.signal(primary, SIGKILL);
      int64_t t_take = 0, t_last_primary = 0;
      const bool took = rig.obs->wait_for(
          [&](Observer& o) {
            for (const ApplySample& a : o.applies) {
              if (a.a.result > gaze_msgs_APPLY_CLAMPED) continue;
              if (a.a.controller_id == 1 && a.a.apply_time_ns <= t_fault + 30000000) t_last_primary = std::max(t_last_primary, a.a.apply_time_ns);
              if (a.a.controller_id == 2 && a.a.apply_time_ns > t_fault) {
                t_take = a.a.apply_time_ns;
                return true;
              }
            }
            return false;
          },
          3s);
      ASSERT_TRUE(took) << "trial " << k << ": the standby never took over";
      std::this_thread::sleep_for(300ms);
      const std::vector<JsSample> js = copy_js(*rig.obs);
      double v_fault = 0, v_min = 1e9;
      // Joint states between the primary's last applied command and the
      // standby's first in which the servo loop was stopping: none (no slack:
      // a servo that hands over only after its stop timeout shows them).
      long stopping = 0;
      for (const JsSample& x : js) {
        if (x.s.stamp_ns < t_fault) {
          v_fault = max_abs_v(x.s);
        } else if (x.s.stamp_ns <= t_take + 100000000) {
          v_min = std::min(v_min, max_abs_v(x.s));
        }
        if (x.s.stamp_ns > t_last_primary && x.s.stamp_ns < t_take && x.s.mode != gaze_msgs_SERVO_TRACKING) ++stopping;
      }
      const StopResult lim = analyse_stop(js, t_fault, rig.cfg);
      const double stall_ms = probe.max_ms();
      const std::optional<double> widen = stall_widening(budget, probe);
      rig.procs.wait(primary, 2s);
      const int64_t t_restart = now_ns();
      primary = rig.controller(1, 100);
      int64_t t_back = 0;
      const bool back = rig.obs->wait_for(
          [&](Observer& o) {
            for (const ApplySample& a : o.applies) {
              if (a.a.controller_id == 1 && a.a.apply_time_ns > t_restart && a.a.result <= gaze_msgs_APPLY_CLAMPED) {
                t_back = a.a.apply_time_ns;
                return true;
              }
            }
            return false;
          },
          10s);
      EXPECT_TRUE(back) << "trial " << k << ": the restarted primary did not take over again";
      if (!widen) {
        if (!budget.retry()) return;
        std::this_thread::sleep_for(500ms);
        continue;
      }
      const double handover_ms = static_cast<double>(t_take - t_last_primary) * 1e-6;
      EXPECT_GT(t_last_primary, 0) << "trial " << k;
      EXPECT_GE(v_fault, kFastRadPerS) << "trial " << k << ": the head was not moving fast at the fault";
      EXPECT_LE(handover_ms, kHandoverGoalMs + *widen) << "trial " << k << ", machine stall " << stall_ms << " ms";
      EXPECT_GT(v_min, 0.05) << "trial " << k << ": the head slowed to rest during the hand-over";
      EXPECT_EQ(stopping, 0) << "trial " << k << ": the servo loop began a stop before the standby took over";
      EXPECT_TRUE(lim.within_limits) << "trial " << k;
      EXPECT_TRUE(lim.within_accel) << "trial " << k << ": " << lim.accel_violation;
      // Once back, the primary keeps the head: in the next 500 ms no command
      // of the standby's is applied (a primary in phase with its standby lost
      // its commands to the standby's on a keep-last-1 topic and the standby
      // drove the head for seconds). A machine stall beyond the hand-over
      // margin rightly hands over: then this is not judged.
      probe.reset();
      const int64_t t_judged = std::max(t_back, now_ns());
      std::this_thread::sleep_for(500ms);
      const long standby_after_back = rig.obs->with([&](Observer& o) {
        long nb = 0;
        for (const ApplySample& a : o.applies) {
          if (a.a.result <= gaze_msgs_APPLY_CLAMPED && a.a.controller_id == 2 && a.a.apply_time_ns > t_judged) ++nb;
        }
        return nb;
      });
      const double back_stall_ms = probe.max_ms();
      if (back_stall_ms < (rig.cfg.services.servo.handover_after_s - rig.cfg.control_period_s) * 1e3) {
        EXPECT_EQ(standby_after_back, 0) << "trial " << k << ": the standby was applied after the primary took back";
      } else {
        std::printf("trial %d: a %.1f ms machine stall after the primary took back: its keeping the head is not judged\n", k,
                    back_stall_ms);
      }
      long changes = 0;
      rig.obs->with([&](Observer& o) {
        uint32_t owner = 0;
        for (const ApplySample& a : o.applies) {
          if (a.a.result > gaze_msgs_APPLY_CLAMPED) continue;
          if (owner != 0 && a.a.controller_id != owner) ++changes;
          owner = a.a.controller_id;
        }
        return 0;
      });
      // Primary -> standby -> primary; a primary stalled by the machine beyond
      // the hand-over time rightly hands over too, so at least two.
      EXPECT_GE(changes, 2) << "trial " << k;
      char line[200];
      std::snprintf(line, sizeof line, "%d,%.3f,%.1f,%.3f,%.1f,%.0f,%ld,%d", k, v_fault, handover_ms, v_min, stall_ms,
                    static_cast<double>(t_back - t_restart) * 1e-6, changes, budget.tries() - 1);
      rig.record(line);
      break;
    }
  }
}

// 7. Clock steps: the servo computer's and the controller's realtime clocks
// are stepped by +1 s and -1 s (and back) while the head tracks a fast
// target (an LD_PRELOAD shim offsets every CLOCK_REALTIME reading of that
// process; CLOCK_MONOTONIC is untouched, as on a computer stepped by NTP).
// The head must keep tracking or stop safely, and never hold a stale
// velocity: every nonzero command the servo applies is one that this process
// saw the controller publish less than command_max_age (+15 ms) before.
// (Caught by scripts/mutation-checks.sh REALTIME_AGES, the servo judging command
// ages on realtime stamps as it did before: the controller's clock 1 s
// behind makes every command look 1 s old, the head stops and never tracks
// again.)
class ShiftFile {
 public:
  explicit ShiftFile(const std::string& path) : path_(path) {
    const int fd = ::open(path.c_str(), O_RDWR | O_CREAT | O_TRUNC, 0644);
    const int64_t zero = 0;
    if (fd >= 0 && ::write(fd, &zero, sizeof zero) == static_cast<ssize_t>(sizeof zero)) {
      void* p = ::mmap(nullptr, sizeof(int64_t), PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
      if (p != MAP_FAILED) shift_ = static_cast<int64_t*>(p);
    }
    if (fd >= 0) ::close(fd);
  }
  ~ShiftFile() {
    if (shift_) ::munmap(shift_, sizeof(int64_t));
  }
  bool ok() const { return shift_ != nullptr; }
  void set(int64_t ns) { __atomic_store_n(shift_, ns, __ATOMIC_RELAXED); }
  const std::string& path() const { return path_; }

 private:
  std::string path_;
  int64_t* shift_ = nullptr;
};

TEST(Faults, ClockStepsOfTheServoAndControllerComputersNeverHoldAVelocity) {
  FaultRig rig("clock_steps", 88);
  ShiftFile servo_clock(rig.dir + "/servo.shift"), controller_clock(rig.dir + "/controller.shift");
  ASSERT_TRUE(servo_clock.ok() && controller_clock.ok());
  const std::string preload = std::string("LD_PRELOAD=") + GAZE_CLOCK_SHIFT_LIB;
  rig.servo_prefix = {"/usr/bin/env", preload, "GAZE_CLOCK_SHIFT_FILE=" + servo_clock.path()};
  rig.controller_prefix = {"/usr/bin/env", preload, "GAZE_CLOCK_SHIFT_FILE=" + controller_clock.path()};
  const size_t servo = rig.servo();
  const size_t ctl = rig.controller();
  rig.vision("figure8");
  ASSERT_TRUE(rig.wait_applied_from(1, 15s)) << "the system did not start";
  std::this_thread::sleep_for(1s);
  const double max_age_ms = rig.cfg.services.servo.command_max_age_s * 1e3;
  rig.record("step,computer,clock_ms,stops_begun,refused_stale,held_too_long,longest_gap_between_applied_ms,tracking_after");
  struct Step {
    ShiftFile* file;
    const char* computer;
    int64_t to_ns;
  };
  const Step steps[] = {{&servo_clock, "servo", 1000000000LL},       {&servo_clock, "servo", 0},
                        {&servo_clock, "servo", -1000000000LL},      {&servo_clock, "servo", 0},
                        {&controller_clock, "controller", 1000000000LL}, {&controller_clock, "controller", 0},
                        {&controller_clock, "controller", -1000000000LL}, {&controller_clock, "controller", 0}};
  int k = 0;
  for (const Step& st : steps) {
    ASSERT_GT(rig.wait_moving(1.2 * kFastRadPerS, 10s), 0.0) << "step " << k << ": the head is not moving fast";
    const int64_t t0 = now_ns();
    st.file->set(st.to_ns);
    std::this_thread::sleep_for(2s);
    const int64_t t1 = now_ns();
    long stops = 0, stale = 0, held = 0, tracking = 0;
    double gap_ms = 0;
    rig.obs->with([&](Observer& o) {
      // When this process received each of controller 1's commands.
      std::vector<std::pair<uint64_t, int64_t>> rx;
      for (const CmdSample& c : o.cmds) {
        if (c.c.controller_id == 1) rx.emplace_back(c.c.seq, c.rx_ns);
      }
      std::sort(rx.begin(), rx.end());
      uint32_t prev_mode = gaze_msgs_SERVO_TRACKING;
      for (const JsSample& x : o.js) {
        if (x.rx_ns < t0 || x.rx_ns > t1) continue;
        if (x.s.mode == gaze_msgs_SERVO_STOPPING && prev_mode == gaze_msgs_SERVO_TRACKING) ++stops;
        prev_mode = x.s.mode;
        if (x.s.applied_command_seq == 0 || linf(x.s.command_rad_s, x.s.n_joints) == 0.0) continue;
        const auto it = std::lower_bound(rx.begin(), rx.end(), std::make_pair(x.s.applied_command_seq, int64_t{0}));
        if (it == rx.end() || it->first != x.s.applied_command_seq) continue;  // a command this process missed (best effort)
        if (static_cast<double>(x.rx_ns - it->second) * 1e-6 > max_age_ms + 15.0) ++held;
      }
      int64_t prev = 0;
      for (const ApplySample& a : o.applies) {
        if (a.rx_ns < t0 - 100000000 || a.rx_ns > t1) continue;  // from before the step: the gap it causes
        if (a.a.result == gaze_msgs_APPLY_REFUSED_STALE) ++stale;
        if (a.a.controller_id != 1 || a.a.result > gaze_msgs_APPLY_CLAMPED) continue;
        if (prev) gap_ms = std::max(gap_ms, static_cast<double>(a.rx_ns - prev) * 1e-6);
        prev = a.rx_ns;
        if (a.rx_ns > t0 + 1000000000LL) ++tracking;
      }
      return 0;
    });
    EXPECT_EQ(held, 0) << "step " << k << " (" << st.computer << " clock to " << static_cast<double>(st.to_ns) * 1e-6 << " ms): a stale velocity held";
    EXPECT_GT(tracking, 20) << "step " << k << ": the head does not track again within 1 s";
    EXPECT_EQ(stale, 0) << "step " << k << ": a clock step (said in the stamps) refuses nothing";
    char line[200];
    std::snprintf(line, sizeof line, "%d,%s,%.0f,%ld,%ld,%ld,%.1f,%ld", k, st.computer, static_cast<double>(st.to_ns) * 1e-6,
                  stops, stale, held, gap_ms, tracking);
    rig.record(line);
    ++k;
  }
  // Every step was seen and said.
  rig.procs.stop(ctl, 5s);
  rig.procs.stop(servo, 5s);
  std::string logs;
  for (const auto& e : std::filesystem::directory_iterator(rig.dir)) {
    if (e.path().extension() == ".log") logs += testing::ProcessGroup::read_file(e.path().string());
  }
  EXPECT_NE(logs.find("this computer's realtime clock stepped by +1000"), std::string::npos) << "the servo's own step logged";
  EXPECT_NE(logs.find("its computer's realtime clock stepped by -"), std::string::npos)
      << "the controller's step seen by the servo gateway";
}

// 1. Vision gateway killed or stalled: the controller coasts on its prediction,
// then holds the gaze (TARGET_LOST, zero command); when observations return
// it tracks again within two observation periods.
TEST(Faults, VisionGatewayKilledOrStalledCoastsThenHoldsThenTracksAgain) {
  FaultRig rig("vision", 66);
  rig.servo();
  rig.controller();
  size_t vis = rig.vision();
  ASSERT_TRUE(rig.wait_status(1, GazeStatus::kTracking, 15s, 0));
  const auto& sup = rig.cfg.controller.supervisor;
  const double T_ms = rig.cfg.control_period_s * 1e3;
  rig.record("trial,fault,coasting_ms,lost_ms,zero_command_when_lost,retrack_ms_after_first_observation");
  testing::StallProbe probe(0.005);
  testing::StallBudget budget(5.0, kStallCapMs, 2 * trials() * kMaxRetries);
  for (int k = 0; k < 2 * trials(); ++k) {
    const bool stall = k % 2 == 1;
    std::this_thread::sleep_for(rig.random_wait(1.5, 3.0));
    // The fault's instant: the last observation the controller got.
    probe.reset();
    const int64_t t_fault = now_ns();
    rig.procs.signal(vis, stall ? SIGSTOP : SIGKILL);
    int64_t t_coast = 0, t_lost = 0;
    EXPECT_TRUE(rig.wait_status(1, GazeStatus::kCoasting, 2s, t_fault, &t_coast)) << "trial " << k;
    EXPECT_TRUE(rig.wait_status(1, GazeStatus::kTargetLost, 2s, t_fault, &t_lost)) << "trial " << k;
    const double coast_ms = static_cast<double>(t_coast - t_fault) * 1e-6, lost_ms = static_cast<double>(t_lost - t_fault) * 1e-6;
    std::this_thread::sleep_for(200ms);
    // Judged on what the servo loop applied (not on the controller's own
    // status): from one ramp time after TARGET_LOST, every applied command is
    // zero. The ramp from the paper trajectory's speeds takes < 100 ms.
    const int64_t t_lost_rx = t_fault + static_cast<int64_t>(lost_ms * 1e6);
    long applied_after = 0;
    const bool zero_when_lost = rig.obs->with([&](Observer& o) {
      for (const JsSample& x : o.js) {
        if (x.rx_ns < t_lost_rx + 100000000) continue;
        ++applied_after;
        if (linf(x.s.command_rad_s, x.s.n_joints) != 0.0) return false;
      }
      return true;
    });
    EXPECT_GT(applied_after, 10) << "trial " << k << ": joint states after TARGET_LOST";
    EXPECT_TRUE(zero_when_lost) << "trial " << k << ": the servo still applied motion after TARGET_LOST";
    const int64_t t_back = now_ns();
    if (stall) {
      rig.procs.signal(vis, SIGCONT);
    } else {
      rig.procs.wait(vis, 2s);
      vis = rig.vision();
    }
    int64_t t_first_obs = 0;
    EXPECT_TRUE(rig.obs->wait_for(
        [&](Observer& o) {
          for (const ObsSample& x : o.obs) {
            if (x.rx_ns > t_back) {
              t_first_obs = x.rx_ns;
              return true;
            }
          }
          return false;
        },
        10s));
    int64_t t_track = 0;
    EXPECT_TRUE(rig.wait_status(1, GazeStatus::kTracking, 5s, t_back, &t_track)) << "trial " << k;
    const double retrack_ms = static_cast<double>(t_track - t_first_obs) * 1e-6;
    // The whole trial judged once by its largest stall (a stall delays the
    // controller's cycle by as much): one capped widening, or the trial is
    // inconclusive and repeated.
    const std::optional<double> widen = stall_widening(budget, probe);
    if (!widen) {
      if (!budget.retry()) return;
      --k;  // the same fault again
      continue;
    }
    EXPECT_LE(coast_ms, sup.stale_after_s * 1e3 + 2 * T_ms + *widen) << "trial " << k << ", machine stall " << *widen << " ms";
    EXPECT_LE(lost_ms, sup.coast_s * 1e3 + 2 * T_ms + *widen) << "trial " << k << ", machine stall " << *widen << " ms";
    // Two observation periods (100 ms) after the first observation that came back.
    EXPECT_LE(retrack_ms, 2 * rig.cfg.camera.period_s * 1e3 + *widen) << "trial " << k << ", machine stall " << *widen << " ms";
    char line[160];
    std::snprintf(line, sizeof line, "%d,%s,%.0f,%.0f,%d,%.0f", k, stall ? "SIGSTOP" : "kill -9", coast_ms, lost_ms,
                  zero_when_lost, retrack_ms);
    rig.record(line);
  }
}

// 4. Servo gateway killed: the controller sees the joint state vanish and
// sends no motion (NO_JOINT_STATE); resumes when the gateway returns.
TEST(Faults, ServoGatewayKilledControllerSendsNoMotion) {
  FaultRig rig("servo", 67);
  size_t servo = rig.servo();
  rig.controller();
  rig.vision();
  ASSERT_TRUE(rig.wait_status(1, GazeStatus::kTracking, 15s, 0));
  rig.record("trial,no_joint_state_ms,zero_command,resume_tracking_ms");
  testing::StallProbe probe(0.005);
  testing::StallBudget budget(5.0, kStallCapMs, trials() * kMaxRetries);
  for (int k = 0; k < trials(); ++k) {
    std::this_thread::sleep_for(rig.random_wait(1.5, 3.0));
    probe.reset();
    const int64_t t_fault = now_ns();
    rig.procs.signal(servo, SIGKILL);
    int64_t t_njs = 0;
    EXPECT_TRUE(rig.wait_status(1, GazeStatus::kNoJointState, 2s, t_fault, &t_njs)) << "trial " << k;
    const double njs_ms = static_cast<double>(t_njs - t_fault) * 1e-6;
    std::this_thread::sleep_for(200ms);
    // Judged on the commands the controller published (this process's own
    // reader of gaze/joint_command), not on its status: from the cycle after
    // NO_JOINT_STATE on, every command is zero.
    long cmds_after = 0;
    const bool zero = rig.obs->with([&](Observer& o) {
      for (const CmdSample& c : o.cmds) {
        if (c.rx_ns < t_fault + static_cast<int64_t>(njs_ms * 1e6) + 35000000) continue;
        ++cmds_after;
        if (linf(c.c.velocity_rad_s, c.c.n_joints) != 0.0) return false;
      }
      return true;
    });
    EXPECT_GT(cmds_after, 3) << "trial " << k << ": the controller kept commanding (zero) without joint state";
    EXPECT_TRUE(zero) << "trial " << k << ": motion commanded without joint state";
    rig.procs.wait(servo, 2s);
    const int64_t t_restart = now_ns();
    servo = rig.servo();
    int64_t t_track = 0;
    EXPECT_TRUE(rig.wait_status(1, GazeStatus::kTracking, 10s, t_restart, &t_track)) << "trial " << k;
    const std::optional<double> widen = stall_widening(budget, probe);
    if (!widen) {
      if (!budget.retry()) return;
      --k;  // the same fault again
      continue;
    }
    EXPECT_LE(njs_ms, rig.cfg.services.controller.joint_state_max_age_s * 1e3 + 2 * rig.cfg.control_period_s * 1e3 + *widen)
        << "trial " << k << ", machine stall " << *widen << " ms";
    char line[128];
    std::snprintf(line, sizeof line, "%d,%.0f,%d,%.0f", k, njs_ms, zero, static_cast<double>(t_track - t_restart) * 1e-6);
    rig.record(line);
  }
}

// 5. Monitor killed: control goes on (commands keep being applied, no gap
// beyond the deadline that the control processes did not also show
// without it), and the recording is intact up to the last batch.
TEST(Faults, MonitorKilledControlUnaffectedRecordingIntact) {
  FaultRig rig("monitor", 68);
  rig.servo();
  rig.controller();
  rig.vision();
  const size_t mon = rig.monitor();
  ASSERT_TRUE(rig.wait_applied_from(1, 15s));
  std::this_thread::sleep_for(4s);
  const int64_t t_fault = now_ns();
  rig.procs.signal(mon, SIGKILL);
  rig.procs.wait(mon, 2s);
  std::this_thread::sleep_for(3s);
  // Commands applied on after the kill, every cycle.
  const auto applies = rig.obs->with([](Observer& o) { return o.applies; });
  long after = 0;
  double max_gap_ms = 0;
  int64_t prev = 0;
  for (const ApplySample& a : applies) {
    if (a.a.apply_time_ns <= t_fault || a.a.result > gaze_msgs_APPLY_CLAMPED) continue;
    ++after;
    if (prev) max_gap_ms = std::max(max_gap_ms, static_cast<double>(a.a.apply_time_ns - prev) * 1e-6);
    prev = a.a.apply_time_ns;
  }
  EXPECT_GE(after, static_cast<long>(0.9 * 3.0 / rig.cfg.control_period_s)) << "control went on after the monitor died";
  // The recording: opens, passes integrity_check, and holds cycles up to the last batch before the kill.
  sqlite3* db = nullptr;
  ASSERT_EQ(sqlite3_open_v2((rig.dir + "/monitor/recording.sqlite").c_str(), &db, SQLITE_OPEN_READONLY, nullptr), SQLITE_OK);
  sqlite3_stmt* st = nullptr;
  sqlite3_prepare_v2(db, "PRAGMA integrity_check", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  EXPECT_STREQ(reinterpret_cast<const char*>(sqlite3_column_text(st, 0)), "ok");
  sqlite3_finalize(st);
  sqlite3_prepare_v2(db, "SELECT COUNT(*), MAX(cycle_time_ns) FROM cycles", -1, &st, nullptr);
  ASSERT_EQ(sqlite3_step(st), SQLITE_ROW);
  const long cycles = sqlite3_column_int64(st, 0);
  const double last_ns = sqlite3_column_double(st, 1);
  sqlite3_finalize(st);
  sqlite3_close(db);
  const double lost_s = (static_cast<double>(t_fault) - last_ns) * 1e-9;
  // A batch is batch_cycles x T (1 s) or at most max(1 s, 2 x batch x T): what may be lost.
  EXPECT_GT(cycles, 50);
  EXPECT_LE(lost_s, std::max(1.0, 2.0 * rig.cfg.services.monitor.batch_cycles * rig.cfg.control_period_s) + 0.5);
  char line[160];
  std::snprintf(line, sizeof line, "applied after the kill %ld in 3 s, largest gap %.1f ms; recording %ld cycles, last %.2f s before the kill",
                after, max_gap_ms, cycles, lost_s);
  rig.record(line);
}

// 6. CPU overload: both cores loaded by stress-ng. Deadline misses are
// counted and reported, the head stays within its limits, tracking degrades
// gracefully (the task error under load is compared with the error before).
// Once with SCHED_FIFO (the default) and once without.
TEST(Faults, CpuOverloadIsCountedAndDegradesGracefully) {
  if (std::system("command -v stress-ng >/dev/null 2>&1") != 0) GTEST_SKIP() << "stress-ng not installed";
  for (const bool realtime : {true, false}) {
    FaultRig rig(realtime ? "overload_fifo" : "overload_other", 69);
    rig.servo(realtime);
    rig.controller(1, 100, realtime);
    rig.controller(2, 50, realtime);  // a hot standby: false hand-overs under load are counted
    rig.vision();
    ASSERT_TRUE(rig.wait_status(1, GazeStatus::kTracking, 15s, 0));
    std::this_thread::sleep_for(4s);
    const int64_t t_load = now_ns();
    const size_t stress = rig.procs.start("stress-ng", {"/usr/bin/stress-ng", "--cpu", "2", "--timeout", "8s"}, rig.log("stress"));
    std::this_thread::sleep_for(8s);
    rig.procs.stop(stress, 3s);
    const int64_t t_end = now_ns();
    // |dtheta| rms and deadline-relevant gaps, before and under load.
    struct Window {
      double sq = 0;
      long n = 0;
      double max_gap_ms = 0;
      long late = 0;  // cycles woken later than the deadline margin
    } before, under;
    rig.obs->with([&](Observer& o) {
      int64_t prev_wake = 0;
      for (const StatusSample& x : o.status) {
        if (x.s.controller_id != 1 || x.s.status != static_cast<uint32_t>(GazeStatus::kTracking)) continue;
        Window& w = x.s.wake_time_ns < t_load ? before : under;
        if (x.s.wake_time_ns > t_end) continue;
        const double e = std::hypot(x.s.dtheta_rad[0], x.s.dtheta_rad[1]) * 180.0 / M_PI;
        w.sq += e * e;
        ++w.n;
        if (x.s.wake_time_ns - x.s.cycle_time_ns > static_cast<int64_t>((rig.cfg.services.dds.deadline_margin - 1.0) * rig.cfg.control_period_s * 1e9)) ++w.late;
        if (prev_wake) w.max_gap_ms = std::max(w.max_gap_ms, static_cast<double>(x.s.wake_time_ns - prev_wake) * 1e-6);
        prev_wake = x.s.wake_time_ns;
      }
      return 0;
    });
    // Hand-overs (owner changes in the applied commands) before and under
    // load: the price of a 36 ms hand-over time on a loaded machine.
    long handovers_before = 0, handovers_under = 0;
    rig.obs->with([&](Observer& o) {
      uint32_t owner = 0;
      for (const ApplySample& a : o.applies) {
        if (a.a.result > gaze_msgs_APPLY_CLAMPED || a.a.apply_time_ns > t_end) continue;
        if (owner != 0 && a.a.controller_id != owner) ++(a.a.apply_time_ns < t_load ? handovers_before : handovers_under);
        owner = a.a.controller_id;
      }
      return 0;
    });
    const auto js = copy_js(*rig.obs);
    bool within = true;
    for (const JsSample& x : js) {
      for (int i = 0; i < rig.cfg.head->dof(); ++i) {
        within = within && x.s.position_rad[i] >= rig.cfg.head->joint(i).q_min_rad - 1e-9 &&
                 x.s.position_rad[i] <= rig.cfg.head->joint(i).q_max_rad + 1e-9;
      }
    }
    EXPECT_TRUE(within) << "a joint left its limits under load";
    ASSERT_GT(before.n, 50);
    ASSERT_GT(under.n, 100) << "the controller kept tracking under load";
    const double rms_before = std::sqrt(before.sq / static_cast<double>(before.n));
    const double rms_under = std::sqrt(under.sq / static_cast<double>(under.n));
    // Graceful: the task error under load stays within a few degrees of the error before.
    EXPECT_LT(rms_under, rms_before + 3.0);
    // Reported: the cycles that woke later than the deadline margin (the ones the
    // DDS deadline listeners count as missed) and the largest gap.
    char line[260];
    std::snprintf(line, sizeof line,
                  "%s: |dtheta| rms before %.2f deg, under load %.2f deg; late wake-ups before %ld, under %ld; largest gap under load "
                  "%.1f ms; hand-overs to the standby and back: before %ld, under load %ld",
                  realtime ? "SCHED_FIFO" : "SCHED_OTHER", rms_before, rms_under, before.late, under.late, under.max_gap_ms,
                  handovers_before, handovers_under);
    rig.record(line);
  }
}

}  // namespace
}  // namespace gaze
