// The whole distributed system on localhost: vision_gateway (simulated
// camera), gaze_controller, servo_gateway (simulated head) and gaze_monitor,
// as separate processes on the loopback Cyclone configuration, on the
// paper's trajectory. Judged from the monitor's recording against the
// in-process simulator on the same trajectory and seed. And the launcher
// (deploy/launch.sh): a run, Ctrl-C, and a service that dies.
#include "gaze/closed_loop.hpp"
#include "gaze/config.hpp"
#include "gaze/make_trajectory.hpp"
#include "support/process.hpp"
#include "support/recording_db.hpp"
#include "support/stall_budget.hpp"
#include "support/stall_probe.hpp"
#include "support/stall_slack.hpp"

#include <dirent.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <pthread.h>
#include <thread>
#include <vector>
#include <filesystem>
#include <fstream>
#include <numeric>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using nlohmann::json;

std::string bin(const std::string& exe) { return std::string(GAZE_BIN_DIR) + "/" + exe; }

using Db = testing::RecordingDb;

/// Deadline misses a reader would rightly report for these publication
/// instants: floor(gap / deadline) for each gap longer than the deadline.
long real_misses(const std::vector<std::vector<double>>& stamps_ns, double deadline_s) {
  long n = 0;
  for (size_t i = 1; i < stamps_ns.size(); ++i) {
    const double gap_s = (stamps_ns[i][0] - stamps_ns[i - 1][0]) * 1e-9;
    if (gap_s > deadline_s) n += static_cast<long>(std::floor(gap_s / deadline_s));
  }
  return n;
}

/// The largest gap between consecutive stamps [ms].
double max_gap_ms(const std::vector<std::vector<double>>& stamps_ns) {
  double g = 0.0;
  for (size_t i = 1; i < stamps_ns.size(); ++i) g = std::max(g, (stamps_ns[i][0] - stamps_ns[i - 1][0]) * 1e-6);
  return g;
}

/// The counter of a service's endpoint in its last health snapshot taken before t_ns.
double health_counter(const Db& db, const std::string& service, const std::string& topic, const std::string& counter,
                      double before_ns) {
  const double v = db.scalar("SELECT " + counter + " FROM health WHERE service = '" + service + "' AND topic = '" + topic +
                             "' AND stamp_ns <= " + std::to_string(static_cast<long long>(before_ns)) +
                             " ORDER BY stamp_ns DESC LIMIT 1");
  return std::isnan(v) ? 0.0 : v;
}

// The stall cap of the paper run [ms]: one stall up to it widens the rms
// bound (tests/support/stall_slack.hpp, 27.2 s) by less than the 80 ms-latency
// variant adds (+0.63 deg with the full controller beyond the paper, gaze_sim;
// asserted below). It was 80 ms while that variant added 0.83 deg: the better
// latency handling (docs/QUALITY.md) left the 80 ms bound unable to tell it.
constexpr double kSystemStallCapMs = 60.0;
// Self-motion progress 2 s after the target stops: full controller 0.94,
// every variant without self-motion 0.02-0.03 (gaze_sim, paper trajectory).
constexpr double kSelfMotionTol = 0.25;

TEST(System, PaperTrajectoryEndToEndMatchesTheInProcessSimulator) {
  testing::use_loopback_domain(61);
  const GazeConfig cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
  // The reference: the in-process simulator, same configuration, trajectory and seed.
  GazeControllerParams params = cfg.controller;
  apply_variant(Variant::kFull, params);
  const auto trajectory = make_trajectory("paper", cfg);
  ClosedLoopSim sim(*cfg.head, params, cfg.sim_head, cfg.camera, *trajectory, cfg.sim);
  const SimSummary ref = sim.run("full");
  const double duration_s = ref.duration_s + 0.5;

  const std::string dir = testing::test_dir("system_paper");
  const double T = cfg.control_period_s;
  const double m = cfg.services.dds.deadline_margin;
  // The stall budget: a machine stall up to the deadline margin (15 ms)
  // leaves every bound tight; one stall up to the cap widens the tracking
  // bounds once, by what that stall can add (tests/support/stall_slack.hpp),
  // and excuses the ticks it made the loop skip; a larger stall, or more than
  // one above the margin, makes the try inconclusive (3 tries). The cap keeps
  // the widened rms bound below every variant the test must tell from the
  // full controller (docs/MUTATIONS.md: feedforward-only, adaptive-only,
  // 80 ms vision latency; measured with gaze_sim).
  const double margin_ms = (m - 1.0) * T * 1e3, cap_ms = kSystemStallCapMs;
  const testing::StallSlack stall_model = testing::stall_slack(cfg, *trajectory);
  // What the bounds must tell from the full controller, in-process on the
  // same trajectory and seed: each variant falls outside the rms bound
  // widened by the largest stall the cap allows, or outside the self-motion bound.
  {
    const double rms_tol_cap = 0.10 * ref.pointing_error_deg.rms + stall_model.rms_deg(cap_ms, duration_s);
    for (const char* name : {"feedforward", "adaptive", "latency80"}) {
      const bool lat = std::string(name) == "latency80";
      GazeControllerParams vp = cfg.controller;
      GazeConfig vcfg = cfg;
      apply_variant(lat ? Variant::kFull : parse_variant(name), vp);
      if (lat) vcfg.camera.latency_s = 0.080;
      ClosedLoopSim vsim(*vcfg.head, vp, vcfg.sim_head, vcfg.camera, *trajectory, vcfg.sim);
      const SimSummary vs = vsim.run(name);
      const double d_rms = std::abs(vs.pointing_error_deg.rms - ref.pointing_error_deg.rms);
      const double d_smp = std::abs(vs.self_motion_progress_2s - ref.self_motion_progress_2s);
      std::printf("variant %-11s: rms %.3f (full %.3f; bound at the cap %.3f), p95 %.3f (%.3f), self-motion progress %.3f (%.3f)\n",
                  name, vs.pointing_error_deg.rms, ref.pointing_error_deg.rms, rms_tol_cap, vs.pointing_error_deg.p95,
                  ref.pointing_error_deg.p95, vs.self_motion_progress_2s, ref.self_motion_progress_2s);
      EXPECT_TRUE(d_rms > rms_tol_cap || d_smp > kSelfMotionTol) << name << ": the bounds cannot tell it from the full controller";
    }
  }
  testing::StallBudget budget(margin_ms, cap_ms);
  for (;;) {
    testing::StallProbe probe(margin_ms * 1e-3);
    testing::ProcessGroup procs;
    const size_t servo = procs.start("servo_gateway", {bin("servo_gateway")}, dir + "/servo_gateway.log");
    const size_t ctl = procs.start("gaze_controller", {bin("gaze_controller")}, dir + "/gaze_controller.log");
    const size_t mon = procs.start(
        "gaze_monitor", {bin("gaze_monitor"), "--out", dir, "--prometheus", "", "--web", "off", "--trajectory", "paper", "--quiet", "--overwrite"},
        dir + "/gaze_monitor.log");
    const size_t vis = procs.start("vision_gateway",
                                   {bin("vision_gateway"), "--source", "sim", "--trajectory", "paper", "--min-readers", "2",
                                    "--duration", std::to_string(duration_s)},
                                   dir + "/vision_gateway.log");
    const int vs = procs.wait(vis, std::chrono::milliseconds(static_cast<long>((duration_s + 40.0) * 1000)));
    ASSERT_TRUE(vs != -1 && WIFEXITED(vs) && WEXITSTATUS(vs) == 0) << testing::ProcessGroup::read_file(dir + "/vision_gateway.log");
    ASSERT_TRUE(procs.alive(ctl)) << testing::ProcessGroup::read_file(dir + "/gaze_controller.log");
    ASSERT_TRUE(procs.alive(servo)) << testing::ProcessGroup::read_file(dir + "/servo_gateway.log");
    std::this_thread::sleep_for(300ms);
    const int cs = procs.stop(ctl, 5s);
    const int ss = procs.stop(servo, 5s);
    probe.stop();
    std::this_thread::sleep_for(300ms);
    const int ms = procs.stop(mon, 60s);
    EXPECT_TRUE(WIFEXITED(cs) && WEXITSTATUS(cs) == 0) << "gaze_controller exit status " << cs;
    EXPECT_TRUE(WIFEXITED(ss) && WEXITSTATUS(ss) == 0) << "servo_gateway exit status " << ss;
    ASSERT_TRUE(WIFEXITED(ms) && WEXITSTATUS(ms) == 0) << testing::ProcessGroup::read_file(dir + "/gaze_monitor.log");

    std::ifstream sf(dir + "/summary.json");
    ASSERT_TRUE(sf.good()) << "no summary.json";
    const json d = json::parse(sf);
    Db db(dir + "/recording.sqlite");
    ASSERT_TRUE(db.ok());
    // The machine's stalls while the cycles ran (ticks in [first, last + T)).
    const auto span = db.rows("SELECT MIN(cycle_time_ns), MAX(cycle_time_ns) FROM cycles WHERE owner = 1");
    ASSERT_TRUE(!span.empty() && !std::isnan(span[0][0]));
    const auto [stall_ms, n_stalls] =
        probe.in_window(static_cast<int64_t>(span[0][0]), static_cast<int64_t>(span[0][1] + T * 1e9));
    std::printf("machine: %ld stalls longer than %.0f ms (largest %.1f ms) while the cycles ran\n", n_stalls, margin_ms, stall_ms);
    const testing::StallVerdict v = budget.judge(stall_ms, n_stalls);
    if (!v.conclusive) {
      if (budget.retry()) continue;
      return;
    }
    const bool quiet = !v.widened();

    // The reference at this run's camera phase. The 30 ms cycles and the
    // 50 ms frames repeat their pattern every 150 ms, so an observation's age
    // at the cycles is latency + d + {0, 10, 20, 30, 40} ms, with d in
    // [0, 10) set by where the frames fall between two cycles: random here,
    // fixed in process (camera.phase_s). d alone moves the in-process rms by
    // up to 11 % (1.31 at d = 0 to 1.46 at d = 9 ms, gaze_sim), more than the
    // bound's 10 %: the in-process run is repeated at this run's d, measured
    // on the ages the controller recorded (a circular mean over the 10 ms).
    SimSummary phased = ref;
    // With racing frames: the better of the two sides' runs (the worse is phased).
    double better_rms = std::nan(""), better_p95 = std::nan("");
    {
      const double grid_ms = static_cast<double>(std::gcd(std::lround(T * 1e3), std::lround(cfg.camera.period_s * 1e3)));
      const double lat_ms = cfg.camera.latency_s * 1e3;
      const auto ages = db.rows("SELECT observation_age_s FROM cycles WHERE owner = 1 AND status_name = 'TRACKING' AND "
                                "observation_age_s IS NOT NULL");
      ASSERT_GT(ages.size(), 100u) << "too few tracking cycles with an observation age";
      std::vector<double> d_all;
      double c_sum = 0, s_sum = 0;
      for (const auto& a : ages) {
        const double di = std::fmod(std::fmod(a[0] * 1e3 - lat_ms, grid_ms) + grid_ms, grid_ms);
        d_all.push_back(di);
        c_sum += std::cos(2.0 * M_PI * di / grid_ms);
        s_sum += std::sin(2.0 * M_PI * di / grid_ms);
      }
      const double d_ms = std::fmod(std::atan2(s_sum, c_sum) / (2.0 * M_PI) * grid_ms + grid_ms, grid_ms);
      // In process the frames arrive at phase + latency + 50 k ms and the cycles run at 30 j ms.
      auto run_at = [&](double at_ms) {
        GazeConfig pc = cfg;
        pc.camera.phase_s = std::fmod(std::fmod(-at_ms - lat_ms, grid_ms) + 2.0 * grid_ms, grid_ms) * 1e-3;
        ClosedLoopSim psim(*pc.head, params, pc.sim_head, pc.camera, *trajectory, pc.sim);
        return psim.run("full");
      };
      phased = run_at(d_ms);
      // Frames arriving within a millisecond of a cycle race it: some are
      // taken at that cycle, some one cycle later, which no single phase
      // in process reproduces. When the ages show both sides of the cycle
      // (at least 3 % of them within 1.5 ms after it and 3 % within 1.5 ms
      // before), the distributed figures must lie between the in-process runs
      // at the two sides' median phases (each bound with its tolerance).
      std::vector<double> early, late;
      for (double di : d_all) {
        if (di < 1.5) early.push_back(di);
        if (di > grid_ms - 1.5) late.push_back(di);
      }
      const double n = static_cast<double>(d_all.size());
      if (static_cast<double>(early.size()) >= 0.03 * n && static_cast<double>(late.size()) >= 0.03 * n) {
        std::sort(early.begin(), early.end());
        std::sort(late.begin(), late.end());
        const SimSummary a = run_at(early[early.size() / 2]), b = run_at(late[late.size() / 2]);
        phased = a.pointing_error_deg.rms >= b.pointing_error_deg.rms ? a : b;
        phased.pointing_error_deg.p95 = std::max(a.pointing_error_deg.p95, b.pointing_error_deg.p95);
        better_rms = std::min(a.pointing_error_deg.rms, b.pointing_error_deg.rms);
        better_p95 = std::min(a.pointing_error_deg.p95, b.pointing_error_deg.p95);
        std::printf("camera phase: the frames race the cycle (%zu of %zu ages within 1.5 ms after a cycle, %zu before): "
                    "in process at %.1f ms rms %.3f p95 %.3f, at %.1f ms rms %.3f p95 %.3f; the worse is the reference\n",
                    early.size(), d_all.size(), late.size(), early[early.size() / 2], a.pointing_error_deg.rms,
                    a.pointing_error_deg.p95, late[late.size() / 2], b.pointing_error_deg.rms, b.pointing_error_deg.p95);
      }
      std::printf("camera phase: frames arrived %.1f ms (+ k x %.0f ms) before a cycle (in process %.1f ms with phase %.1f ms); "
                  "the reference: rms %.3f, p95 %.3f deg\n",
                  d_ms, grid_ms, std::fmod(std::fmod(-cfg.camera.phase_s * 1e3 - lat_ms, grid_ms) + grid_ms, grid_ms),
                  cfg.camera.phase_s * 1e3, phased.pointing_error_deg.rms, phased.pointing_error_deg.p95);
    }
    const SimSummary& ref_here = phased;

    // Tracking: within 10 % of the in-process simulator at this phase, plus
    // (after one stall within the cap) what that stall can add.
    const double rms = d["pointing_error_deg"]["rms"], p95 = d["pointing_error_deg"]["p95"];
    const double rms_tol = 0.10 * ref_here.pointing_error_deg.rms + (quiet ? 0.0 : stall_model.rms_deg(v.widen_ms, duration_s));
    const double p95_tol = 0.10 * ref_here.pointing_error_deg.p95 + (quiet ? 0.0 : stall_model.p95_deg(v.widen_ms, duration_s));
    std::printf("pointing error rms %.3f (in-process %.3f, tolerance %.3f), p95 %.3f (%.3f, tolerance %.3f), max %.3f (%.3f), "
                "at reversals %.3f (%.3f) deg\n",
                rms, ref_here.pointing_error_deg.rms, rms_tol, p95, ref_here.pointing_error_deg.p95, p95_tol,
                d["pointing_error_deg"]["max"].get<double>(), ref_here.pointing_error_deg.max, d["reversal_error_deg"].get<double>(),
                ref_here.reversal_error_deg);
    if (std::isnan(better_rms)) {
      EXPECT_LE(std::abs(rms - ref_here.pointing_error_deg.rms), rms_tol);
      EXPECT_LE(std::abs(p95 - ref_here.pointing_error_deg.p95), p95_tol);
    } else {  // racing frames: between the two sides' runs
      std::printf("racing frames: rms must lie in [%.3f, %.3f], p95 in [%.3f, %.3f] (each with its tolerance)\n", better_rms,
                  ref_here.pointing_error_deg.rms, better_p95, ref_here.pointing_error_deg.p95);
      EXPECT_GE(rms, better_rms - 0.10 * better_rms);
      EXPECT_LE(rms, ref_here.pointing_error_deg.rms + rms_tol);
      EXPECT_GE(p95, better_p95 - 0.10 * better_p95);
      EXPECT_LE(p95, ref_here.pointing_error_deg.p95 + p95_tol);
    }
    // Self-motion (the full controller's last stage): the posture's progress
    // 2 s after the target stops, as in-process (within a quarter of its range).
    const double smp = d["self_motion_progress_2s"].is_number() ? d["self_motion_progress_2s"].get<double>() : std::nan("");
    std::printf("self-motion progress 2 s after the stop %.3f (in-process %.3f)\n", smp, ref_here.self_motion_progress_2s);
    EXPECT_NEAR(smp, ref_here.self_motion_progress_2s, kSelfMotionTol);
    EXPECT_EQ(d["joint_limit_violations"].get<long>(), 0);
    EXPECT_EQ(d["velocity_limit_violations"].get<long>(), 0);

    // Cycles: one published every 30 ms over the run; missing ones excused
    // only by the stall (at most floor(stall / T) ticks skipped).
    const auto c = db.rows("SELECT COUNT(*), MIN(cycle_time_ns), MAX(cycle_time_ns) FROM cycles WHERE owner = 1");
    ASSERT_FALSE(c.empty());
    const double n_cycles = c[0][0], span_s = (c[0][2] - c[0][1]) * 1e-9;
    const double expected_cycles = span_s / T + 1.0, excused = std::floor(v.widen_ms / (T * 1e3));
    std::printf("cycles %.0f over %.3f s: expected %.1f at %.0f ms (%.0f excused by the stall)\n", n_cycles, span_s, expected_cycles,
                T * 1e3, excused);
    EXPECT_LE(n_cycles, expected_cycles + 0.5);
    EXPECT_GE(n_cycles, expected_cycles - 0.5 - excused) << "cycles published against ticks scheduled";
    const double traj_cycles = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND trajectory_time_s IS NOT NULL");
    EXPECT_GE(traj_cycles, duration_s / T - 2.0 - excused) << "cycles while the target moved";

    // Every cycle's latency chain complete (the very last ones may be cut by
    // the shutdown). Cycles before the servo gateway's first joint state
    // (NO_JOINT_STATE: a zero command published while its reader may not be
    // matched yet; seen once, the controller's first cycle 13 ms before the
    // servo gateway's DDS was up) are left out, and must all be at the start.
    const double last_ns = c[0][2];
    const std::string before_end = " AND cycle_time_ns < " + std::to_string(static_cast<long long>(last_ns - 0.2e9));
    const double first_served =
        db.scalar("SELECT MIN(cycle) FROM cycles WHERE owner = 1 AND status_name != 'NO_JOINT_STATE'");
    const double late_no_state = db.scalar(
        "SELECT COUNT(*) FROM cycles WHERE owner = 1 AND status_name = 'NO_JOINT_STATE' AND cycle > " +
        std::to_string(static_cast<long long>(first_served)));
    EXPECT_EQ(late_no_state, 0.0) << "the joint state went missing after the start";
    EXPECT_LE(first_served, 10.0) << "cycles before the first joint state";
    const double incomplete = db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND chain_complete = 0 AND "
                                        "status_name != 'NO_JOINT_STATE'" + before_end);
    // A command can only miss the servos when a process stalled (keep-last-1
    // replaced it, or its lifespan ran out): none on a quiet machine.
    if (quiet) {
      EXPECT_EQ(incomplete, 0.0);
    } else {
      EXPECT_LE(incomplete, 0.05 * n_cycles);
    }
    EXPECT_EQ(db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND observation_is_new = 1 AND NOT ("
                        "observation_capture_time_ns > 0 AND observation_capture_time_ns <= observation_publish_time_ns AND "
                        "observation_publish_time_ns <= observation_receive_time_ns AND "
                        "observation_receive_time_ns <= command_publish_time_ns AND "
                        "command_publish_time_ns <= servo_receive_time_ns AND servo_receive_time_ns <= servo_apply_time_ns)" +
                        before_end),
              0.0)
        << "capture <= gateway publish <= controller receive <= command publish <= servo receive <= servo apply";
    EXPECT_GT(db.scalar("SELECT COUNT(*) FROM cycles WHERE owner = 1 AND observation_is_new = 1"), 0.5 * n_cycles);

    // Deadlines and liveliness: no false alarm. A reader rightly reports a
    // miss when its writer did not publish in time, or when the reader itself
    // was not running (a stall of its process): every miss must be one of
    // those, counted from the recorded publication stamps of both sides. On a
    // quiet machine there are none, and none may be reported.
    const auto cmd_stamps = db.rows("SELECT command_publish_time_ns FROM cycles WHERE owner = 1 ORDER BY cycle");
    const auto js_stamps = db.rows("SELECT stamp_ns FROM joint_states ORDER BY seq");
    const auto obs_stamps = db.rows("SELECT publish_time_ns FROM observations ORDER BY seq");
    const auto wake_stamps = db.rows("SELECT wake_time_ns FROM cycles WHERE owner = 1 ORDER BY cycle");
    const double dl_ctl = m * T, dl_obs = m * cfg.camera.period_s, lease = cfg.services.dds.liveliness_lease_s;
    // servo_gateway reads commands (its own activity: its joint-state stamps);
    // gaze_controller reads joint state and observations (its own: its wake-ups).
    // A best-effort command lost on the way (a dropped datagram, or one whose
    // lifespan ran out) is a true miss too: it shows as a gap in the servo
    // gateway's own arrival stamps (Cyclone's receive thread, the instant the
    // reader's deadline restarts), whichever of the two gaps is the larger.
    const auto rx_stamps = db.rows("SELECT servo_receive_time_ns FROM cycles WHERE owner = 1 AND "
                                   "servo_receive_time_ns > 0 ORDER BY cycle");
    const long cmd_expl = std::max(real_misses(cmd_stamps, dl_ctl), real_misses(rx_stamps, dl_ctl)) +
                          real_misses(js_stamps, dl_ctl);
    const long js_expl = real_misses(js_stamps, dl_ctl) + real_misses(wake_stamps, dl_ctl);
    // (The vision gateway stops first, at its --duration: the controller's
    // reader then rightly misses the deadline until the end, counted too.)
    auto obs_then_end = obs_stamps;
    obs_then_end.push_back({cmd_stamps.back()[0]});
    const long obs_expl = real_misses(obs_then_end, dl_obs) + real_misses(wake_stamps, dl_obs);
    const long cmd_lease_expl = real_misses(cmd_stamps, lease) + real_misses(js_stamps, lease);
    const long js_lease_expl = real_misses(js_stamps, lease) + real_misses(wake_stamps, lease);
    const double end_ns = cmd_stamps.back()[0];
    const double cmd_missed = health_counter(db, "servo_gateway", "gaze/joint_command", "deadline_missed", end_ns);
    const double js_missed = health_counter(db, "gaze_controller", "gaze/joint_state", "deadline_missed", end_ns);
    const double obs_missed = health_counter(db, "gaze_controller", "gaze/target_observation", "deadline_missed", end_ns);
    const double cmd_lost = health_counter(db, "servo_gateway", "gaze/joint_command", "liveliness_lost", end_ns);
    const double js_lost = health_counter(db, "gaze_controller", "gaze/joint_state", "liveliness_lost", end_ns);
    std::printf("deadline misses reported / explained by a gap or a stall: command %.0f / %ld, joint state %.0f / %ld, "
                "observation %.0f / %ld; liveliness lost: command %.0f / %ld, joint state %.0f / %ld\n",
                cmd_missed, cmd_expl, js_missed, js_expl, obs_missed, obs_expl, cmd_lost, cmd_lease_expl, js_lost,
                js_lease_expl);
    std::printf("largest gaps: commands published %.1f ms, received by the servo gateway %.1f ms, joint states %.1f ms, "
                "controller wake-ups %.1f ms (deadline %.1f ms)\n",
                max_gap_ms(cmd_stamps), max_gap_ms(rx_stamps), max_gap_ms(js_stamps), max_gap_ms(wake_stamps), dl_ctl * 1e3);
    if (cmd_missed > 0) {
      const double first_ns = db.scalar("SELECT MIN(stamp_ns) FROM health WHERE service = 'servo_gateway' AND "
                                        "topic = 'gaze/joint_command' AND deadline_missed > 0");
      std::printf("the servo gateway's first command deadline miss was reported %.3f s after the first cycle's command "
                  "(%.3f s before the last)\n",
                  (first_ns - cmd_stamps.front()[0]) * 1e-9, (end_ns - first_ns) * 1e-9);
    }
    // On a stalling machine the count is approximate (a stall of a reader's DDS
    // threads alone leaves no stamp in the recording): 50 % + 5 of slack then.
    auto slack = [quiet](long n) { return quiet ? 0.0 : 0.5 * static_cast<double>(n) + 5.0; };
    EXPECT_LE(cmd_missed, static_cast<double>(cmd_expl) + slack(cmd_expl));
    EXPECT_LE(js_missed, static_cast<double>(js_expl) + slack(js_expl));
    EXPECT_LE(obs_missed, static_cast<double>(obs_expl) + slack(obs_expl));
    EXPECT_LE(cmd_lost, static_cast<double>(cmd_lease_expl) + slack(cmd_lease_expl));
    EXPECT_LE(js_lost, static_cast<double>(js_lease_expl) + slack(js_lease_expl));
    EXPECT_EQ(db.scalar("SELECT COALESCE(SUM(incompatible_qos), 0) FROM health"), 0.0);

    // The plots.
    for (const char* png : {"pointing_error.png", "joints.png", "latency.png"}) {
      EXPECT_TRUE(std::filesystem::exists(dir + "/" + png)) << png;
    }
    break;
  }
}

using testing::processes_in_domain;
using testing::wait_none_left;

std::string launcher() { return testing::source_dir() + "/deploy/launch.sh"; }

TEST(System, LauncherRunsTheSystemAndStopsEverything) {
  testing::use_loopback_domain(62);
  const std::string dir = testing::test_dir("launcher_run");
  testing::ProcessGroup procs;
  const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "6", "--trajectory", "static",
                                             "--out", dir + "/out", "--domain", "62", "--no-realtime"},
                               dir + "/launch.log");
  const int st = procs.wait(l, 90s);
  const std::string log = testing::ProcessGroup::read_file(dir + "/launch.log");
  ASSERT_TRUE(st != -1 && WIFEXITED(st) && WEXITSTATUS(st) == 0) << log;
  EXPECT_NE(log.find("cycles"), std::string::npos) << "live status printed";
  EXPECT_NE(log.find("pointing error rms"), std::string::npos) << "summary printed";
  for (const char* f : {"summary.json", "sim_summary.json", "recording.sqlite", "pointing_error.png", "observations.csv"}) {
    EXPECT_TRUE(std::filesystem::exists(dir + "/out/" + f)) << f;
  }
  EXPECT_TRUE(wait_none_left(62, 3s).empty()) << "the launcher left processes behind";
}

TEST(System, LauncherStopsEverythingOnCtrlCAndWhenAServiceDies) {
  testing::use_loopback_domain(63);
  const std::string dir = testing::test_dir("launcher_faults");
  {
    testing::ProcessGroup procs;
    const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "60", "--trajectory", "static",
                                               "--out", dir + "/int", "--domain", "63", "--no-realtime"},
                                 dir + "/int.log");
    std::this_thread::sleep_for(5s);
    procs.signal(l, SIGINT);
    const int st = procs.wait(l, 40s);
    ASSERT_NE(st, -1) << "the launcher did not stop on SIGINT";
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 130);
    EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left after SIGINT";
    EXPECT_TRUE(std::filesystem::exists(dir + "/int/summary.json")) << "the monitor wrote its summary";
  }
  {
    testing::ProcessGroup procs;
    const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", "60", "--trajectory", "static",
                                               "--out", dir + "/die", "--domain", "63", "--no-realtime"},
                                 dir + "/die.log");
    std::this_thread::sleep_for(5s);
    std::vector<int> pids = processes_in_domain(63);
    int servo_pid = 0;
    for (int pid : pids) {
      std::ifstream cmd("/proc/" + std::to_string(pid) + "/cmdline");
      std::string s((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
      if (s.find("servo_gateway") != std::string::npos && s.find("launch.sh") == std::string::npos) servo_pid = pid;
    }
    ASSERT_GT(servo_pid, 0) << "servo_gateway not found";
    ::kill(servo_pid, SIGKILL);
    const int st = procs.wait(l, 40s);
    ASSERT_NE(st, -1) << "the launcher did not stop after a service died";
    EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 1);
    const std::string log = testing::ProcessGroup::read_file(dir + "/die.log");
    EXPECT_NE(log.find("servo_gateway"), std::string::npos);
    EXPECT_NE(log.find("died"), std::string::npos) << log;
    EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left after a service died";
  }
}

// With a hot standby the launcher keeps the system running when the primary
// controller dies: the standby's commands are applied to the end, the
// launcher says so and exits 3 (degraded), and nothing is left running.
// (Caught when the launcher stops everything on the primary's death: exit 1,
// and no standby command applied after the kill.)
TEST(System, LauncherKeepsTheStandbyGoingWhenThePrimaryDies) {
  testing::use_loopback_domain(63);
  const std::string dir = testing::test_dir("launcher_standby");
  testing::ProcessGroup procs;
  const double duration_s = 10.0;
  const size_t l = procs.start("launch.sh", {"/bin/bash", launcher(), "--duration", std::to_string(duration_s), "--trajectory",
                                             "figure8", "--out", dir + "/run", "--domain", "63", "--no-realtime", "--standby"},
                               dir + "/launch.log");
  std::this_thread::sleep_for(5s);
  int primary = 0;
  for (int pid : processes_in_domain(63)) {
    std::ifstream cmd("/proc/" + std::to_string(pid) + "/cmdline");
    std::string c((std::istreambuf_iterator<char>(cmd)), std::istreambuf_iterator<char>());
    std::replace(c.begin(), c.end(), '\0', ' ');
    if (c.find("gaze_controller") != std::string::npos && c.find("--controller-id 2") == std::string::npos &&
        c.find("launch.sh") == std::string::npos) {
      primary = pid;
    }
  }
  ASSERT_GT(primary, 0) << "the primary controller was not found";
  const int64_t t_kill = std::chrono::duration_cast<std::chrono::nanoseconds>(
                             std::chrono::system_clock::now().time_since_epoch()).count();  // the services' realtime stamps
  ::kill(primary, SIGKILL);
  const int st = procs.wait(l, 60s);
  ASSERT_NE(st, -1) << "the launcher did not finish";
  const std::string log = testing::ProcessGroup::read_file(dir + "/launch.log");
  EXPECT_TRUE(WIFEXITED(st) && WEXITSTATUS(st) == 3) << "exit status " << st << "\n" << log;
  EXPECT_NE(log.find("the other controller keeps the head going"), std::string::npos) << log;
  EXPECT_TRUE(wait_none_left(63, 3s).empty()) << "processes left";
  Db db(dir + "/run/recording.sqlite");
  ASSERT_TRUE(db.ok());
  const auto r = db.rows("SELECT COUNT(*), MAX(apply_time_ns) FROM servo_applies WHERE controller_id = 2 AND result IN (0, 1) "
                         "AND apply_time_ns > " + std::to_string(t_kill));
  ASSERT_FALSE(r.empty());
  const double T = load_config(testing::source_dir() + "/config/gaze.yaml").control_period_s;
  const double after_s = (r[0][1] - static_cast<double>(t_kill)) * 1e-9;
  std::printf("standby commands applied after the kill: %.0f over %.2f s\n", r[0][0], after_s);
  EXPECT_GT(after_s, 3.0) << "the standby ran on to the end";
  EXPECT_GE(r[0][0], 0.9 * after_s / T) << "the standby's commands were applied every cycle";
}

}  // namespace
}  // namespace gaze
