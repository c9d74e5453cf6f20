// servo_gateway as a process: the test publishes joint commands (good, stale,
// absurd) on DDS and watches the joint state and the apply records. The
// servo gateway must follow good commands, refuse bad ones, clamp absurd
// ones, never leave the joint limits, and stop in a controlled ramp when the
// command stream goes stale. Also its UDP backend against a fake servo board.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"
#include "servo_wire.hpp"
#include "support/process.hpp"
#include "support/wait.hpp"
#include "support/stall_probe.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <random>
#include <thread>
#include <vector>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using dds::now_ns;
using testing::max_abs;

struct Rig {
  explicit Rig(int domain) {
    testing::use_loopback_domain(domain);
    cfg = load_config(testing::source_dir() + "/config/gaze.yaml");
    qos = dds::system_qos(cfg);
    participant = std::make_unique<dds::Participant>("test", domain);
    cmd = std::make_unique<dds::Writer<gaze_msgs_JointCommand>>(*participant, dds::topic::kJointCommand, qos.command);
    js = std::make_unique<dds::Reader<gaze_msgs_JointState>>(*participant, dds::topic::kJointState, qos.joint_state);
    apply = std::make_unique<dds::Reader<gaze_msgs_ServoApply>>(*participant, dds::topic::kServoApply, qos.servo_apply);
  }
  GazeConfig cfg;
  dds::SystemQos qos;
  std::unique_ptr<dds::Participant> participant;
  std::unique_ptr<dds::Writer<gaze_msgs_JointCommand>> cmd;
  std::unique_ptr<dds::Reader<gaze_msgs_JointState>> js;
  std::unique_ptr<dds::Reader<gaze_msgs_ServoApply>> apply;
  uint64_t seq = 0;

  bool wait_joint_state(gaze_msgs_JointState& out, std::chrono::milliseconds timeout) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (std::chrono::steady_clock::now() < end) {
      if (js->take_newest(out)) return true;
      std::this_thread::sleep_for(2ms);
    }
    return false;
  }
  void send(const double* v, uint32_t n, int64_t stamp_offset_ns = 0, uint64_t force_seq = 0) {
    gaze_msgs_JointCommand c{};
    c.seq = force_seq ? force_seq : ++seq;
    c.controller_id = 7;
    c.n_joints = n;
    for (uint32_t i = 0; i < n && i < 8; ++i) c.velocity_rad_s[i] = v[i];
    c.stamp_ns = now_ns() + stamp_offset_ns;
    cmd->write(c);
  }
};

TEST(ServoGateway, FollowsCommandsThenStopsInARampWhenTheyStop) {
  Rig rig(51);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("servo_stop");
  procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime"}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  const int n = rig.cfg.head->dof();
  ASSERT_EQ(st.n_joints, static_cast<uint32_t>(n));
  // Wait for the command writer to be matched and seen alive.
  for (int i = 0; i < 500 && rig.cmd->matched() < 1; ++i) std::this_thread::sleep_for(10ms);
  // 1 s of commands at 30 ms: eye pan at 0.5 rad/s.
  double v[8] = {0, 0, 0, 0, 0, 0.5, 0, 0};
  for (int k = 0; k < 33; ++k) {
    rig.send(v, static_cast<uint32_t>(n));
    std::this_thread::sleep_for(30ms);
  }
  ASSERT_TRUE(rig.wait_joint_state(st, 1s));
  EXPECT_NEAR(st.velocity_rad_s[5], 0.5, 0.05) << "the head follows the command";
  EXPECT_EQ(st.mode, gaze_msgs_SERVO_TRACKING);
  // Stop sending: the head must come to rest within max age + ramp, in a ramp.
  // A stall of this machine (20-145 ms now and then, docs/BENCHMARKS.md)
  // delays the servo loop by as much: a probe measures it.
  testing::StallProbe probe(0.010);
  const int64_t t_fault = now_ns();
  int64_t t_zero = 0;
  double prev_v = st.velocity_rad_s[5];
  int64_t prev_t = st.stamp_ns;
  const double a_max = rig.cfg.services.servo.accel_max_radps2[5];
  while (now_ns() - t_fault < 1000000000LL) {
    if (!rig.js->take_newest(st)) {
      std::this_thread::sleep_for(1ms);
      continue;
    }
    const double dt = static_cast<double>(st.stamp_ns - prev_t) * 1e-9;
    if (dt > 0) {
      EXPECT_LE(std::abs(st.velocity_rad_s[5] - prev_v), a_max * dt * 1.05 + 1e-3) << "ramp within the acceleration limit";
    }
    prev_v = st.velocity_rad_s[5];
    prev_t = st.stamp_ns;
    if (max_abs(st.velocity_rad_s, n) < 1e-3) {
      t_zero = st.stamp_ns;
      break;
    }
  }
  ASSERT_GT(t_zero, 0) << "the head did not stop";
  probe.stop();
  const double stop_ms = static_cast<double>(t_zero - t_fault) * 1e-6;
  // command_max_age_s (60 ms) + 0.5 / 40 rad/s^2 (12.5 ms) + the servo lag,
  // plus the longest stall of the machine meanwhile.
  EXPECT_LT(stop_ms, 150.0 + probe.max_ms()) << probe.stalls() << " stalls, longest " << probe.max_ms() << " ms";
  std::printf("stop time after the last command: %.1f ms (machine stalls > 10 ms: %ld, longest %.1f ms)\n", stop_ms,
              probe.stalls(), probe.max_ms());
  procs.stop_all(3s);
}

TEST(ServoGateway, RefusesBadCommandsAndClampsAbsurdOnes) {
  Rig rig(52);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("servo_rogue");
  procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime"}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s));
  const int n = rig.cfg.head->dof();
  const HeadModel& m = *rig.cfg.head;
  for (int i = 0; i < 500 && rig.cmd->matched() < 1; ++i) std::this_thread::sleep_for(10ms);
  const double nan = std::numeric_limits<double>::quiet_NaN();
  double absurd[8] = {1e9, -1e9, 1e9, -1e9, 1e9, -1e9, 0, 0};
  double with_nan[8] = {0, 0, 0, 0, 0, nan, 0, 0};
  double inf[8] = {0, 0, std::numeric_limits<double>::infinity(), 0, 0, 0, 0, 0};
  // 3 s of absurd commands, with bad ones interleaved.
  uint64_t n_bad = 0;
  for (int k = 0; k < 100; ++k) {
    rig.send(absurd, static_cast<uint32_t>(n));
    if (k % 10 == 1) { rig.send(with_nan, static_cast<uint32_t>(n)); ++n_bad; }
    if (k % 10 == 3) { rig.send(inf, static_cast<uint32_t>(n)); ++n_bad; }
    if (k % 10 == 5) { rig.send(absurd, 3); ++n_bad; }                             // wrong joint count
    if (k % 10 == 7) { rig.send(absurd, static_cast<uint32_t>(n), 0, 1); ++n_bad; }  // seq going back
    if (k % 10 == 8) { rig.send(absurd, static_cast<uint32_t>(n), 5000000000LL); ++n_bad; }  // 5 s in the future
    if (k % 10 == 9) { rig.send(absurd, static_cast<uint32_t>(n), -500000000LL); ++n_bad; }  // 500 ms old
    for (int r = 0; r < 6; ++r) {
      std::this_thread::sleep_for(5ms);
      while (rig.js->take_newest(st)) {
        for (int i = 0; i < n; ++i) {
          ASSERT_GE(st.position_rad[i], m.joint(i).q_min_rad - 1e-9) << "joint " << i;
          ASSERT_LE(st.position_rad[i], m.joint(i).q_max_rad + 1e-9) << "joint " << i;
          ASSERT_LE(std::abs(st.velocity_rad_s[i]), m.joint(i).qd_max_radps + 1e-9) << "joint " << i;
        }
      }
    }
  }
  // Every bad command is refused, every absurd one clamped.
  gaze_msgs_ServoApply ap[64];
  dds_sample_info_t inf_[64];
  uint64_t refused_invalid = 0, refused_stale = 0, clamped = 0, ok_count = 0;
  for (int i = 0; i < 100; ++i) {
    const int k = rig.apply->take(ap, inf_, 64);
    for (int j = 0; j < k; ++j) {
      refused_invalid += ap[j].result == gaze_msgs_APPLY_REFUSED_INVALID;
      refused_stale += ap[j].result == gaze_msgs_APPLY_REFUSED_STALE;
      clamped += ap[j].result == gaze_msgs_APPLY_CLAMPED;
      ok_count += ap[j].result == gaze_msgs_APPLY_OK;
    }
    if (k == 0) std::this_thread::sleep_for(5ms);
    if (k == 0 && refused_invalid + refused_stale >= n_bad) break;
  }
  EXPECT_EQ(refused_invalid + refused_stale, n_bad);
  EXPECT_EQ(refused_stale, 20u) << "500 ms old and 5 s in the future";
  // Absurd commands are applied clamped, never as sent. Six in ten are
  // followed at once by a bad command that replaces them in the keep-last-1
  // reader (the newest command wins), so about 40 of the 100 are applied.
  EXPECT_EQ(ok_count, 0u);
  EXPECT_GE(clamped, 30u);
  std::printf("applies: ok %llu,", static_cast<unsigned long long>(ok_count)); std::printf(" clamped %llu, refused invalid %llu, refused stale %llu\n", static_cast<unsigned long long>(clamped),
              static_cast<unsigned long long>(refused_invalid), static_cast<unsigned long long>(refused_stale));
  procs.stop_all(3s);
  const std::string log = testing::ProcessGroup::read_file(dir + "/servo.log");
  EXPECT_NE(log.find("refused"), std::string::npos);
}

// A configured hot standby (lower strength, its own controller id) is not an
// intrusion; a second controller with the same strength is: every command
// refused, the head stopped in a ramp, and the gateway exits with status 4.
TEST(ServoGateway, ASecondControllerWithTheSameStrengthIsAnIntrusionAStandbyIsNot) {
  Rig rig(87);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("servo_intrusion");
  procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime"}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  const int n = rig.cfg.head->dof();
  // Each controller in a participant of its own, as in the field.
  auto controller = [&](const char* name, int strength) {
    auto p = std::make_unique<dds::Participant>(name, 87);
    dds::QosSpec q = rig.qos.command;
    q.ownership_strength = strength;
    auto w = std::make_unique<dds::Writer<gaze_msgs_JointCommand>>(*p, dds::topic::kJointCommand, q);
    return std::make_pair(std::move(p), std::move(w));
  };
  auto standby = controller("standby", 50);
  auto rogue = controller("second_primary", rig.cfg.services.controller.ownership_strength);
  uint64_t seq2 = 0, seq3 = 0;
  auto send = [&](dds::Writer<gaze_msgs_JointCommand>& w, uint32_t id, uint64_t& seq, double v5) {
    gaze_msgs_JointCommand c{};
    c.seq = ++seq;
    c.controller_id = id;
    c.n_joints = static_cast<uint32_t>(n);
    c.velocity_rad_s[5] = v5;
    c.stamp_ns = now_ns();
    w.write(c);
  };
  double v[8] = {0, 0, 0, 0, 0, 0.2, 0, 0};  // 0.3 rad in 1.5 s: within the eye's range
  for (int i = 0; i < 500 && (rig.cmd->matched() < 1 || standby.second->matched() < 1); ++i) std::this_thread::sleep_for(10ms);
  // 1.5 s of the primary (id 7) and its standby (id 8): the primary's 0.2 rad/s is followed.
  for (int k = 0; k < 50; ++k) {
    rig.send(v, static_cast<uint32_t>(n));
    std::this_thread::sleep_for(8ms);
    send(*standby.second, 8, seq2, -0.1);
    std::this_thread::sleep_for(22ms);
  }
  ASSERT_TRUE(rig.wait_joint_state(st, 1s));
  EXPECT_NEAR(st.velocity_rad_s[5], 0.2, 0.05) << "the primary owns the head, the standby waits";
  ASSERT_TRUE(procs.alive(0)) << "a hot standby taken for an intrusion\n" << testing::ProcessGroup::read_file(dir + "/servo.log");
  // A second primary (strength 100, id 9): intrusion.
  bool rest = false;
  const auto end = std::chrono::steady_clock::now() + 4s;
  while (std::chrono::steady_clock::now() < end && procs.alive(0)) {
    rig.send(v, static_cast<uint32_t>(n));
    std::this_thread::sleep_for(8ms);
    send(*standby.second, 8, seq2, -0.1);
    std::this_thread::sleep_for(8ms);
    send(*rogue.second, 9, seq3, -0.2);
    for (int r = 0; r < 3; ++r) {
      std::this_thread::sleep_for(5ms);
      while (rig.js->take_newest(st)) rest = rest || max_abs(st.velocity_rad_s, n) < 1e-3;
    }
  }
  const int ws = procs.wait(0, 3s);
  const std::string log = testing::ProcessGroup::read_file(dir + "/servo.log");
  EXPECT_TRUE(ws != -1 && WIFEXITED(ws) && WEXITSTATUS(ws) == 4) << "status " << ws << "\n" << log;
  EXPECT_TRUE(rest) << "the head was not brought to rest";
  EXPECT_NE(log.find("[error] INTRUSION: a second controller commands this head with the same ownership strength 100"),
            std::string::npos) << log;
  EXPECT_EQ(log.find("INTRUSION: a second controller commands this head with the same controller id 8"), std::string::npos);
}

// A primary in phase with its standby: both write in the same servo tick
// (the standby right after the primary, every 30 ms). The topic has no key,
// so both land in one instance; with keep last 1 the standby's command
// replaced the primary's before the servo loop read it, and the standby drove
// the head for as long as the phases stayed together (Faults.HotStandby saw
// it: a restarted primary not applied for 1.8 s). Every primary command must
// be applied, none of the standby's.
TEST(ServoGateway, APrimaryInPhaseWithItsStandbyKeepsTheHead) {
  Rig rig(88);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("servo_in_phase");
  procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime"}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  const int n = rig.cfg.head->dof();
  auto p = std::make_unique<dds::Participant>("standby", 88);
  dds::QosSpec q = rig.qos.command;
  q.ownership_strength = 50;
  dds::Writer<gaze_msgs_JointCommand> standby(*p, dds::topic::kJointCommand, q);
  for (int i = 0; i < 500 && (rig.cmd->matched() < 1 || standby.matched() < 1); ++i) std::this_thread::sleep_for(10ms);
  const double v[8] = {0, 0, 0, 0, 0, 0.2, 0, 0};  // 0.3 rad in 1.5 s: within the eye's range
  uint64_t seq2 = 0;
  // The servo gateway must have discovered both writers' strengths first.
  for (int k = 0; k < 10; ++k) {
    rig.send(v, static_cast<uint32_t>(n));
    std::this_thread::sleep_for(30ms);
  }
  gaze_msgs_ServoApply a[64];
  dds_sample_info_t ai[64];
  const int kCycles = 50;
  long primary = 0, by_standby = 0;
  // The primary silent for the hand-over time (36 ms) hands the head over,
  // by design: a stall of this machine between the two writes of one cycle
  // does exactly that. Such a try is inconclusive and runs again (at most 3).
  for (int attempt = 0; attempt < 3; ++attempt) {
    while (rig.apply->take(a, ai, 64) > 0) {
    }
    testing::StallProbe probe(0.020);
    for (int k = 0; k < kCycles; ++k) {
      rig.send(v, static_cast<uint32_t>(n));
      gaze_msgs_JointCommand c{};
      c.seq = ++seq2;
      c.controller_id = 8;
      c.n_joints = static_cast<uint32_t>(n);
      c.velocity_rad_s[5] = -0.1;
      c.stamp_ns = now_ns();
      standby.write(c);
      std::this_thread::sleep_for(30ms);
      if (k == kCycles - 1) {
        ASSERT_TRUE(rig.wait_joint_state(st, 1s));  // still commanded
      }
    }
    // The standby stops first. Were both to stop at once, the standby's last
    // command, sent just after the primary's, may be taken one servo tick
    // later (a tick between the two arrivals): it then looks 1 ms fresher
    // when the primary's hand-over time runs out and takes the head for its
    // last few ms before the stale stop. That is the hand-over by design,
    // not the standby driving the head while the primary commands.
    for (int k = 0; k < 3; ++k) {
      rig.send(v, static_cast<uint32_t>(n));
      std::this_thread::sleep_for(30ms);
    }
    std::this_thread::sleep_for(100ms);
    probe.stop();
    primary = 0;
    by_standby = 0;
    for (int k; (k = rig.apply->take(a, ai, 64)) > 0;) {
      for (int i = 0; i < k; ++i) {
        if (!ai[i].valid_data || a[i].result > gaze_msgs_APPLY_CLAMPED) continue;
        ++(a[i].controller_id == 7 ? primary : by_standby);
      }
    }
    const bool clean = by_standby == 0 && primary >= kCycles - 2;
    if (clean || probe.stalls() == 0) break;
    std::printf("try %d inconclusive: %ld machine stalls above 20 ms (primary %ld, standby %ld applied): again\n", attempt,
                probe.stalls(), primary, by_standby);
    // The standby may own the head now: the primary's next commands take it back (it is stronger).
    for (int k = 0; k < 5; ++k) {
      rig.send(v, static_cast<uint32_t>(n));
      std::this_thread::sleep_for(30ms);
    }
  }
  const std::string log = testing::ProcessGroup::read_file(dir + "/servo.log");
  EXPECT_GE(primary, kCycles + 3 - 2) << "primary commands lost (of " << kCycles + 3 << ")\n" << log;
  EXPECT_EQ(by_standby, 0) << "the standby drove the head while the primary commanded\n" << log;
  EXPECT_NEAR(st.velocity_rad_s[5], 0.2, 0.05) << "the primary owns the head";
}

// The controller steers its cycle so that its commands reach the servo just
// before a tick (controller_service.servo_phase_target_s, 0.1 ms): judged on
// the servo's own apply records (tick minus arrival), from a controller
// started at a random phase. A start that is near the tick already tells
// nothing: the controller is restarted (up to 6 times) until its first waits
// are far from the target. (Without the steering the wait stays where the
// start put it: the check below fails for every start it judges.)
TEST(ServoGateway, TheControllerSteersItsCommandsToJustBeforeTheServoTick) {
  Rig rig(89);
  testing::ProcessGroup procs;
  const std::string dir = testing::test_dir("servo_phase");
  // As deployed (SCHED_FIFO): a loop that wakes late applies late, which
  // the controller cannot undo and the servo's records would put in the wait.
  procs.start("servo_gateway", {SERVO_GATEWAY}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  const double target_ms = rig.cfg.services.controller.servo_phase_target_s * 1e3;
  ASSERT_GT(target_ms, 0.0);
  gaze_msgs_ServoApply a[64];
  dds_sample_info_t ai[64];
  auto waits_ms = [&](std::vector<double>& out) {
    for (int k; (k = rig.apply->take(a, ai, 64)) > 0;) {
      for (int i = 0; i < k; ++i) {
        // The wait for the next regular tick (what the controller steers; a
        // command applied on arrival says what it would have waited).
        if (ai[i].valid_data && a[i].controller_id == 1 && a[i].result <= gaze_msgs_APPLY_CLAMPED) {
          out.push_back(static_cast<double>(a[i].tick_wait_ns) * 1e-6);
        }
      }
    }
  };
  auto median = [](std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? std::nan("") : v[v.size() / 2];
  };
  bool judged = false;
  for (int attempt = 0; attempt < 6 && !judged; ++attempt) {
    const size_t ctl = procs.start("gaze_controller", {GAZE_CONTROLLER}, dir + "/controller." + std::to_string(attempt) + ".log");
    std::vector<double> w;
    const auto end = std::chrono::steady_clock::now() + 4s;
    while (std::chrono::steady_clock::now() < end && w.size() < 5) {
      waits_ms(w);
      std::this_thread::sleep_for(5ms);
    }
    ASSERT_GE(w.size(), 5u) << "no apply records of the controller\n" << testing::ProcessGroup::read_file(dir + "/servo.log");
    const double first = median(std::vector<double>(w.begin(), w.begin() + 5));
    std::this_thread::sleep_for(3500ms);  // converging: at most 4 steps of 0.25 ms, 5 commands each (0.6 s)
    std::vector<double> settled;
    waits_ms(settled);  // drops what came meanwhile
    settled.clear();
    std::this_thread::sleep_for(1500ms);
    waits_ms(settled);
    procs.stop(ctl, 5s);
    std::printf("start %d: first waits' median %.3f ms, after 3.5 s %.3f ms over %zu commands (target %.2f ms)\n", attempt, first,
                median(settled), settled.size(), target_ms);
    if (first > target_ms - 0.05 && first < target_ms + 0.25) continue;  // started near the target: tells nothing
    judged = true;
    ASSERT_GE(settled.size(), 40u);
    EXPECT_NEAR(median(settled), target_ms, 0.1) << "first waits' median " << first << " ms";
    const auto near = std::count_if(settled.begin(), settled.end(), [&](double x) { return x < target_ms + 0.3; });
    EXPECT_GE(static_cast<double>(near), 0.8 * static_cast<double>(settled.size()));
    const std::string log = testing::ProcessGroup::read_file(dir + "/controller." + std::to_string(attempt) + ".log");
    EXPECT_NE(log.find("servo phase: commands wait"), std::string::npos) << log;
  }
  EXPECT_TRUE(judged) << "every start was near the target already (6 starts): not judged";
}

// servo_gateway.apply_on_arrival: commands that land at every phase of the
// 1 ms tick (sent 30 ms + a random 0-1 ms apart, not steered) are applied
// when they arrive, not at the next tick: the wait from arrival to apply is
// the loop's wake-up, whatever the phase. The same servo with the key off
// (every command waits for its tick, as before) is the broken build this
// test catches: its waits spread over the whole millisecond.
TEST(ServoGateway, ACommandIsAppliedOnItsArrivalNotAtTheNextTick) {
  Rig rig(97);
  const std::string dir = testing::test_dir("servo_on_arrival");
  const std::string off_cfg = testing::config_copy(dir + "/off", {{"apply_on_arrival: true", "apply_on_arrival: false"}});
  const double min_wait_ms = rig.cfg.services.servo.apply_on_arrival_min_wait_s * 1e3;
  ASSERT_TRUE(rig.cfg.services.servo.apply_on_arrival) << "shipped on";
  struct Run {
    std::vector<double> wait_ms, tick_wait_ms;
    long on_arrival = 0;
    std::string log;
  };
  auto run = [&](const std::vector<std::string>& argv, const std::string& name) {
    Run r;
    testing::ProcessGroup procs;
    const std::string log = dir + "/" + name + ".log";
    // As deployed (SCHED_FIFO when allowed): the loop's wake-up is part of the wait.
    procs.start("servo_gateway", argv, log);
    gaze_msgs_JointState st{};
    if (!rig.wait_joint_state(st, 10s)) {
      ADD_FAILURE() << "no joint state\n" << testing::ProcessGroup::read_file(log);
      return r;
    }
    for (int i = 0; i < 500 && rig.cmd->matched() < 1; ++i) std::this_thread::sleep_for(10ms);
    const int n = rig.cfg.head->dof();
    std::mt19937 rng(11);
    std::uniform_int_distribution<int> phase_us(0, 999);
    gaze_msgs_ServoApply a[64];
    dds_sample_info_t ai[64];
    auto drain = [&] {
      for (int k; (k = rig.apply->take(a, ai, 64)) > 0;) {
        for (int i = 0; i < k; ++i) {
          if (!ai[i].valid_data || a[i].controller_id != 7 || a[i].result > gaze_msgs_APPLY_CLAMPED) continue;
          const double w = static_cast<double>(a[i].apply_time_ns - a[i].receive_time_ns) * 1e-6;
          const double tw = static_cast<double>(a[i].tick_wait_ns) * 1e-6;
          r.wait_ms.push_back(w);
          r.tick_wait_ms.push_back(tw);
          if (w < tw) ++r.on_arrival;
        }
      }
    };
    for (int k = 0; k < 120; ++k) {
      const double v[8] = {0, 0, 0, 0, 0, (k / 20) % 2 ? -0.05 : 0.05, 0, 0};
      rig.send(v, static_cast<uint32_t>(n));
      std::this_thread::sleep_for(std::chrono::microseconds(30000 + phase_us(rng)));
      drain();
    }
    std::this_thread::sleep_for(50ms);
    drain();
    procs.stop_all(5s);
    r.log = testing::ProcessGroup::read_file(log);
    return r;
  };
  auto quantile = [](std::vector<double> v, double q) {
    if (v.empty()) return std::nan("");
    std::sort(v.begin(), v.end());
    return v[static_cast<size_t>(q * static_cast<double>(v.size() - 1))];
  };
  const Run on = run({SERVO_GATEWAY}, "on");
  const Run off = run({SERVO_GATEWAY, "--config", off_cfg}, "off");
  std::printf("apply on arrival: %zu commands, arrival -> apply p50 %.3f ms, p90 %.3f ms, max %.3f ms; %ld applied between "
              "ticks; their wait for the tick would have been p50 %.3f ms\n",
              on.wait_ms.size(), quantile(on.wait_ms, 0.5), quantile(on.wait_ms, 0.9), quantile(on.wait_ms, 1.0),
              on.on_arrival, quantile(on.tick_wait_ms, 0.5));
  std::printf("at the tick only: %zu commands, arrival -> apply p50 %.3f ms, p90 %.3f ms, max %.3f ms\n", off.wait_ms.size(),
              quantile(off.wait_ms, 0.5), quantile(off.wait_ms, 0.9), quantile(off.wait_ms, 1.0));
  ASSERT_GE(on.wait_ms.size(), 100u) << on.log;
  ASSERT_GE(off.wait_ms.size(), 100u) << off.log;
  // At a random phase, 85 % of the commands are more than 0.15 ms before
  // their tick: those are applied on arrival.
  EXPECT_GE(static_cast<double>(on.on_arrival), 0.6 * static_cast<double>(on.wait_ms.size()));
  EXPECT_LE(quantile(on.wait_ms, 0.5), 0.2);
  EXPECT_LE(quantile(on.wait_ms, 0.9), min_wait_ms + 0.3);
  EXPECT_EQ(on.log.find("applied on arrival, between ticks: 0 commands"), std::string::npos) << on.log;
  // The servo that waits for its tick: the waits spread over the period.
  EXPECT_EQ(off.on_arrival, 0);
  EXPECT_GE(quantile(off.wait_ms, 0.5), 0.3);
  EXPECT_NE(off.log.find("applied on arrival, between ticks: 0 commands"), std::string::npos) << off.log;
  // The records agree with themselves: the tick wait of one applied at its tick is its wait.
  for (size_t i = 0; i < off.wait_ms.size(); ++i) EXPECT_LE(off.tick_wait_ms[i], off.wait_ms[i] + 1e-6) << i;
}

// A controller gone wild (a command every 0.2 ms) gets at most one tick
// between two regular ones: the loop does not spin on the flood and a board
// gets at most two datagrams per millisecond.
TEST(ServoGateway, AFloodOfCommandsGetsAtMostOneTickBetweenTwoRegularOnes) {
  Rig rig(98);
  const std::string dir = testing::test_dir("servo_on_arrival_flood");
  testing::ProcessGroup procs;
  procs.start("servo_gateway", {SERVO_GATEWAY}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  for (int i = 0; i < 500 && rig.cmd->matched() < 1; ++i) std::this_thread::sleep_for(10ms);
  const int n = rig.cfg.head->dof();
  gaze_msgs_ServoApply a[64];
  dds_sample_info_t ai[64];
  std::vector<int64_t> next_tick_of_between;  // the regular tick each command applied between ticks preceded [ns]
  long applied = 0;
  auto drain = [&] {
    for (int k; (k = rig.apply->take(a, ai, 64)) > 0;) {
      for (int i = 0; i < k; ++i) {
        if (!ai[i].valid_data || a[i].controller_id != 7 || a[i].result > gaze_msgs_APPLY_CLAMPED) continue;
        ++applied;
        if (a[i].apply_time_ns - a[i].receive_time_ns < a[i].tick_wait_ns) {
          next_tick_of_between.push_back(a[i].receive_time_ns + a[i].tick_wait_ns);
        }
      }
    }
  };
  const double v[8] = {0, 0, 0, 0, 0, 0.05, 0, 0};
  const auto end = std::chrono::steady_clock::now() + 1s;
  long sent = 0;
  while (std::chrono::steady_clock::now() < end) {
    rig.send(v, static_cast<uint32_t>(n));
    ++sent;
    std::this_thread::sleep_for(200us);
    if (sent % 50 == 0) drain();
  }
  std::this_thread::sleep_for(50ms);
  drain();
  procs.stop_all(5s);
  // Ticks are 1 ms apart: next-tick instants within 0.3 ms of each other are the same tick.
  std::sort(next_tick_of_between.begin(), next_tick_of_between.end());
  int worst = 0, run = 0;
  for (size_t i = 0; i < next_tick_of_between.size(); ++i) {
    run = i > 0 && next_tick_of_between[i] - next_tick_of_between[i - 1] < 300000 ? run + 1 : 1;
    worst = std::max(worst, run);
  }
  std::printf("flood: %ld commands sent in 1 s, %ld applied, %zu applied between ticks, at most %d before one regular tick\n",
              sent, applied, next_tick_of_between.size(), worst);
  ASSERT_GT(applied, 300) << "the flood was not applied";
  EXPECT_GT(next_tick_of_between.size(), 0u) << "no command applied between ticks at all";
  EXPECT_LE(worst, 1) << "more than one tick between two regular ones";
}

// The real servo loop's period is servo_gateway.period_s, not the simulated
// head's sim_head.servo_period_s: with 2 ms there (and 0.5 ms in sim_head),
// commands sent at random phases and applied at their tick
// (apply_on_arrival off) wait up to 2 ms for it, 1 ms on average, and the
// joint state comes every lround(5 ms / 2 ms) = 3 ticks: 6 ms apart on the
// backend's stamps. Judged from outside, over DDS.
TEST(ServoGateway, TheServoPeriodIsTheServoGatewaySectionsNotTheSimulatedHeads) {
  Rig rig(96);
  const std::string dir = testing::test_dir("servo_period");
  const std::string cfg_path = testing::config_copy(dir, {{"\n  period_s: 0.001 ", "\n  period_s: 0.002 "},
                                                          {"servo_period_s: 0.001", "servo_period_s: 0.0005"},
                                                          {"apply_on_arrival: true", "apply_on_arrival: false"}});
  const GazeConfig edited = load_config(cfg_path);
  ASSERT_DOUBLE_EQ(edited.services.servo.period_s, 0.002);
  ASSERT_DOUBLE_EQ(edited.sim_head.servo_period_s, 0.0005);
  ASSERT_FALSE(edited.services.servo.apply_on_arrival);
  testing::ProcessGroup procs;
  procs.start("servo_gateway", {SERVO_GATEWAY, "--config", cfg_path}, dir + "/servo.log");
  gaze_msgs_JointState st{};
  ASSERT_TRUE(rig.wait_joint_state(st, 10s)) << testing::ProcessGroup::read_file(dir + "/servo.log");
  for (int i = 0; i < 500 && rig.cmd->matched() < 1; ++i) std::this_thread::sleep_for(10ms);
  const int n = rig.cfg.head->dof();
  std::mt19937 rng(5);
  std::uniform_int_distribution<int> phase_us(0, 1999);
  std::vector<double> wait_ms;
  gaze_msgs_ServoApply a[64];
  dds_sample_info_t ai[64];
  auto drain = [&] {
    for (int k; (k = rig.apply->take(a, ai, 64)) > 0;) {
      for (int i = 0; i < k; ++i) {
        if (a[i].controller_id != 7 || a[i].result > gaze_msgs_APPLY_CLAMPED) continue;
        wait_ms.push_back(static_cast<double>(a[i].apply_time_ns - a[i].receive_time_ns) * 1e-6);
      }
    }
  };
  for (int k = 0; k < 100; ++k) {
    const double v[8] = {0, 0, 0, 0, 0, (k / 20) % 2 ? -0.05 : 0.05, 0, 0};
    rig.send(v, static_cast<uint32_t>(n));
    std::this_thread::sleep_for(std::chrono::microseconds(30000 + phase_us(rng)));
    drain();
  }
  drain();
  // Joint-state spacing on the backend's stamps (the simulated head is
  // stepped on the loop's period), between samples of consecutive seq (the
  // reader keeps the newest only: polled every 0.5 ms for 1 s).
  std::vector<double> gaps_ms;
  uint64_t prev_seq = 0;
  int64_t prev_stamp = 0;
  for (const auto end = std::chrono::steady_clock::now() + 1s; std::chrono::steady_clock::now() < end;) {
    if (rig.js->take_newest(st)) {
      if (prev_seq != 0 && st.seq == prev_seq + 1) gaps_ms.push_back(static_cast<double>(st.stamp_ns - prev_stamp) * 1e-6);
      prev_seq = st.seq;
      prev_stamp = st.stamp_ns;
    }
    std::this_thread::sleep_for(500us);
  }
  procs.stop_all(5s);
  const std::string log = testing::ProcessGroup::read_file(dir + "/servo.log");
  EXPECT_NE(log.find("servo period 2 ms"), std::string::npos) << log;
  ASSERT_GE(wait_ms.size(), 80u) << log;
  std::sort(wait_ms.begin(), wait_ms.end());
  const double p50 = wait_ms[wait_ms.size() / 2], p90 = wait_ms[wait_ms.size() * 9 / 10];
  const long over_1ms = std::count_if(wait_ms.begin(), wait_ms.end(), [](double w) { return w > 1.1; });
  ASSERT_GE(gaps_ms.size(), 50u);
  std::sort(gaps_ms.begin(), gaps_ms.end());
  const double gap_p50 = gaps_ms[gaps_ms.size() / 2];
  std::printf("servo period 2 ms: %zu commands wait for the tick p50 %.3f ms, p90 %.3f ms, %ld over 1.1 ms; joint state "
              "every %.3f ms (median of %zu)\n",
              wait_ms.size(), p50, p90, over_1ms, gap_p50, gaps_ms.size());
  EXPECT_GT(p50, 0.6) << "a 1 ms loop waits 0.5 ms on average";
  EXPECT_LT(p50, 1.4);
  EXPECT_GT(p90, 1.4) << "waits spread over the 2 ms period";
  EXPECT_GE(over_1ms, static_cast<long>(wait_ms.size() / 4)) << "a 1 ms loop never waits over 1 ms but for stalls";
  EXPECT_NEAR(gap_p50, 6.0, 1e-3) << "3 ticks of 2 ms";
}

// ---- The UDP backend against a fake servo board run by the test ----

sockaddr_in loopback(int port, uint32_t host = INADDR_LOOPBACK) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  a.sin_addr.s_addr = htonl(host);
  return a;
}

// A servo board on 127.0.0.1:port: takes the gateway's commands, answers with
// its state (wire format v2) to the gateway's local port.
struct FakeBoard {
  FakeBoard(int port, int gateway_port, int n_joints) : gw(loopback(gateway_port)) {
    fd = ::socket(AF_INET, SOCK_DGRAM, 0);
    const sockaddr_in a = loopback(port);
    bound = ::bind(fd, reinterpret_cast<const sockaddr*>(&a), sizeof a) == 0;
    timeval tv{0, 1000};
    setsockopt(fd, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
    state.n_joints = static_cast<uint32_t>(n_joints);
  }
  ~FakeBoard() { ::close(fd); }
  /// One command datagram (waits up to 1 ms): its velocities, false if none came.
  bool command(double (&v)[8]) {
    uint8_t buf[512];
    const ssize_t r = ::recv(fd, buf, sizeof buf, 0);
    if (r != static_cast<ssize_t>(servo::kServoCommandSize)) return false;
    std::memcpy(v, buf + 24, sizeof v);
    ++commands;
    return true;
  }
  /// Sends m (from this board's socket, or from `via`), stamped now.
  void send(servo::ServoStateMsg m, int via = -1) {
    uint8_t buf[servo::kServoStateSize];
    m.stamp_ns = now_ns();
    servo::encode_servo_state(buf, m);
    ::sendto(via >= 0 ? via : fd, buf, sizeof buf, 0, reinterpret_cast<const sockaddr*>(&gw), sizeof gw);
  }
  /// The board's own state, with the next seq.
  void answer() {
    ++state.seq;
    send(state);
  }
  sockaddr_in gw;
  int fd = -1;
  bool bound = false;
  servo::ServoStateMsg state;
  int commands = 0;
};

// The servo gateway's newest health sample and its board entry ("board ADDR:PORT").
struct BoardHealth {
  std::string state;
  gaze_msgs_TopicHealth board{};
  bool has_board = false;
};
bool take_servo_health(dds::Reader<gaze_msgs_ServiceHealth>& r, BoardHealth& out) {
  gaze_msgs_ServiceHealth h[8];
  dds_sample_info_t info[8];
  bool got = false;
  for (int k; (k = r.take(h, info, 8)) > 0;) {
    for (int i = 0; i < k; ++i) {
      if (std::string(h[i].service) != "servo_gateway") continue;
      got = true;
      out.state = h[i].state;
      out.has_board = false;
      for (uint32_t t = 0; t < h[i].n_topics && t < gaze_msgs_MAX_HEALTH_TOPICS; ++t) {
        if (std::string(h[i].topics[t].topic).rfind("board ", 0) == 0) {
          out.board = h[i].topics[t];
          out.has_board = true;
        }
      }
    }
  }
  return got;
}

size_t count(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

// The servo gateway on the udp backend, pointed at a fake board on
// 127.0.0.1:board_port that answers only when the test says so.
struct UdpRig {
  UdpRig(int domain, const std::string& name, int board_port, int local_port)
      : rig(domain),
        n(rig.cfg.head->dof()),
        board(board_port, local_port, n),
        dir(testing::test_dir(name)),
        health(*rig.participant, dds::topic::kHealth, rig.qos.health) {
    const std::string cfg = testing::config_copy(dir, {{"board_port: 47200", "board_port: " + std::to_string(board_port)},
                                                       {"local_port: 47201", "local_port: " + std::to_string(local_port)}});
    procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime", "--backend", "udp", "--config", cfg}, dir + "/servo.log");
  }
  std::string log() const { return testing::ProcessGroup::read_file(dir + "/servo.log"); }
  Rig rig;
  int n;
  FakeBoard board;
  std::string dir;
  dds::Reader<gaze_msgs_ServiceHealth> health;
  testing::ProcessGroup procs;  // last: the gateway stops first
};

// Commands arrive as v2 datagrams, the board's joint state comes back onto DDS.
TEST(ServoGateway, UdpBackendTalksToTheServoBoard) {
  UdpRig u(53, "servo_udp", 47290, 47291);
  Rig& rig = u.rig;
  FakeBoard& board = u.board;
  const int n = u.n;
  ASSERT_TRUE(board.bound);
  board.state.position_rad[5] = 0.1;
  gaze_msgs_JointState st{};
  bool seen = false;
  double last_cmd_v5 = 0;
  const auto end = std::chrono::steady_clock::now() + 5s;
  double v[8] = {0, 0, 0, 0, 0, 0.3, 0, 0};
  int64_t next_cmd = 0;
  while (std::chrono::steady_clock::now() < end) {
    double c[8];
    if (board.command(c)) last_cmd_v5 = c[5];
    board.answer();  // the board answers with its state (every datagram)
    if (rig.js->take_newest(st)) seen = seen || std::abs(st.position_rad[5] - 0.1) < 1e-12;
    if (now_ns() > next_cmd) {
      rig.send(v, static_cast<uint32_t>(n));
      next_cmd = now_ns() + 30000000;
    }
    if (seen && board.commands > 500 && std::abs(last_cmd_v5 - 0.3) < 1e-9) break;
  }
  u.procs.stop_all(3s);
  EXPECT_TRUE(seen) << "the board's joint state reaches DDS";
  EXPECT_GT(board.commands, 500) << "the board gets a command every millisecond";
  EXPECT_NEAR(last_cmd_v5, 0.3, 1e-9) << "the DDS command reaches the board (after the ramp)";
}

// Another sender, another protocol version, a wrong joint count or an old
// seq: never reaches the joint state, each refused, counted by reason (log
// and health), and the state socket is bound on the loopback only (the
// interface toward the board), not on every interface.
TEST(ServoGateway, UdpBackendRefusesStateFromAnotherSenderVersionOrJointCount) {
  UdpRig u(58, "servo_udp_refusals", 47293, 47294);
  Rig& rig = u.rig;
  FakeBoard& board = u.board;
  ASSERT_TRUE(board.bound);
  const int intruder = ::socket(AF_INET, SOCK_DGRAM, 0);  // 127.0.0.1, another port
  board.state.position_rad[5] = 0.1;
  servo::ServoStateMsg bad = board.state;
  bad.position_rad[5] = 0.7;  // what no refused datagram may bring into the joint state
  uint64_t sent_sender = 0, sent_version = 0, sent_joints = 0, sent_order = 0;
  bool seen_good = false;
  gaze_msgs_JointState st{};
  const auto until = std::chrono::steady_clock::now() + 8s;
  for (int i = 0; std::chrono::steady_clock::now() < until; ++i) {
    double c[8];
    board.command(c);
    board.answer();
    if (board.commands > 200 && i % 10 == 0 && sent_sender < 50) {
      bad.seq = board.state.seq + 1000000;  // in order, but from elsewhere
      board.send(bad, intruder);
      ++sent_sender;
      servo::ServoStateMsg v1 = bad;
      v1.version = 1;
      board.send(v1);
      ++sent_version;
      servo::ServoStateMsg three = bad;
      three.n_joints = 3;
      board.send(three);
      ++sent_joints;
      servo::ServoStateMsg old = bad;
      old.seq = board.state.seq - 3;
      board.send(old);
      ++sent_order;
    }
    while (rig.js->take_newest(st)) {
      ASSERT_NE(st.position_rad[5], 0.7) << "a refused datagram reached the joint state";
      seen_good = seen_good || st.position_rad[5] == 0.1;
    }
    if (sent_sender >= 50 && std::chrono::steady_clock::now() > until - 6s) break;
  }
  ASSERT_EQ(sent_sender, 50u) << "the gateway never commanded the board\n" << u.log();
  EXPECT_TRUE(seen_good);
  // Bound on 127.0.0.1 only: another loopback address may take the same port.
  {
    const int other = ::socket(AF_INET, SOCK_DGRAM, 0);
    const sockaddr_in a = loopback(47294, 0x7F000002);  // 127.0.0.2
    EXPECT_EQ(::bind(other, reinterpret_cast<const sockaddr*>(&a), sizeof a), 0)
        << "the state socket is bound on every interface: " << std::strerror(errno);
    ::close(other);
  }
  // The health counts every refusal (once a second: keep the board answering).
  BoardHealth bh;
  const uint64_t total = sent_sender + sent_version + sent_joints + sent_order;
  const auto hend = std::chrono::steady_clock::now() + 3s;
  while (std::chrono::steady_clock::now() < hend && !(bh.has_board && bh.board.rejected == total)) {
    double c[8];
    board.command(c);
    board.answer();
    take_servo_health(u.health, bh);
  }
  EXPECT_TRUE(bh.has_board) << "the health has the board's entry";
  EXPECT_EQ(bh.board.rejected, total) << bh.state;
  EXPECT_EQ(std::string(bh.board.topic), "board 127.0.0.1:47293");
  EXPECT_EQ(bh.board.alive_writers, 1);
  ::close(intruder);
  u.procs.stop_all(3s);
  const std::string log = u.log();
  EXPECT_NE(log.find("taken on 127.0.0.1:47294 (the interface toward the board) from 127.0.0.1:47293 only"),
            std::string::npos) << log;
  EXPECT_NE(log.find("refused: not the board (127.0.0.1:47293)"), std::string::npos) << log;
  EXPECT_NE(log.find("refused: protocol version (got 1, expected 2)"), std::string::npos) << log;
  EXPECT_NE(log.find("refused: joint count (got 3, expected 6)"), std::string::npos) << log;
  EXPECT_NE(log.find("refused: seq not above the last one"), std::string::npos) << log;
  EXPECT_NE(log.find("refused: wrong sender 50, wrong version 50, wrong joint count 50, out of order 50, malformed 0"),
            std::string::npos) << log;
  EXPECT_LE(count(log, "refused: protocol version"), 12u) << "one line per second per reason";
}

// Nobody answers: the gateway says which board, for how long, once a second,
// in the log and in the health; it publishes no joint state.
TEST(ServoGateway, UdpBackendSaysSoWhenNoBoardAnswers) {
  const auto t0 = std::chrono::steady_clock::now();
  UdpRig u(59, "servo_udp_silent", 47295, 47296);  // its board never answers
  BoardHealth bh;
  bool said = false;
  gaze_msgs_JointState st{};
  bool js = false;
  while (std::chrono::steady_clock::now() < t0 + 6s && !said) {
    if (take_servo_health(u.health, bh)) said = bh.state.rfind("NO_BOARD_REPLY", 0) == 0;
    js = js || u.rig.js->take_newest(st);
    std::this_thread::sleep_for(10ms);
  }
  EXPECT_TRUE(said) << bh.state;
  EXPECT_NE(bh.state.find("127.0.0.1:47295"), std::string::npos) << bh.state;
  EXPECT_TRUE(bh.has_board);
  EXPECT_EQ(bh.board.alive_writers, 0);
  EXPECT_GE(bh.board.liveliness_lost, 1u) << "the silence is counted";
  std::this_thread::sleep_for(1500ms);
  js = js || u.rig.js->take_newest(st);
  u.procs.stop_all(3s);
  const double ran_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  EXPECT_FALSE(js) << "no joint state without a board";
  const std::string log = u.log();
  EXPECT_NE(log.find("no reply from board at 127.0.0.1:47295 for "), std::string::npos) << log;
  const size_t lines = count(log, "no reply from board at");
  EXPECT_GE(lines, 2u) << log;
  EXPECT_LE(static_cast<double>(lines), ran_s + 1.0) << "rate-limited: one line per second\n" << log;
}

// The board reports its emergency stop: zero velocity at once, FAULT in the
// joint state and the health, an error in the log; the controller's commands
// go on and move nothing until the board clears it, then the head starts again.
TEST(ServoGateway, UdpBackendStopsOnABoardEstopAndWaitsForTheBoardToClearIt) {
  UdpRig u(60, "servo_udp_estop", 47297, 47298);
  Rig& rig = u.rig;
  FakeBoard& board = u.board;
  const int n = u.n;
  ASSERT_TRUE(board.bound);
  const double v[8] = {0, 0, 0, 0, 0, 0.3, 0, 0};
  int64_t next_cmd = 0;
  double c[8] = {};
  // Runs the board (and the controller's commands) for `d`; calls f on each command datagram.
  auto run = [&](std::chrono::milliseconds d, auto&& f) {
    const auto end = std::chrono::steady_clock::now() + d;
    while (std::chrono::steady_clock::now() < end) {
      if (board.command(c) && f()) return true;
      board.answer();
      if (now_ns() > next_cmd) {
        rig.send(v, static_cast<uint32_t>(n));
        next_cmd = now_ns() + 30000000;
      }
    }
    return false;
  };
  ASSERT_TRUE(run(8000ms, [&] { return std::abs(c[5] - 0.3) < 1e-9; })) << "the head never moved\n" << u.log();
  // E-stop.
  board.state.fault_flags = servo::kBoardEstop;
  board.state.fault_code = 7;
  const auto t_estop = std::chrono::steady_clock::now();
  ASSERT_TRUE(run(500ms, [&] { return c[5] == 0.0; }));
  const double zero_after_ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t_estop).count();
  // From then on, nothing but zero, whatever the controller sends, for 1.5 s.
  int nonzero = 0, during = 0;
  bool fault_mode = false;
  gaze_msgs_JointState st{};
  BoardHealth bh;
  run(1500ms, [&] {
    ++during;
    for (double x : c) nonzero += x != 0.0;
    while (rig.js->take_newest(st)) fault_mode = fault_mode || st.mode == gaze_msgs_SERVO_FAULT;
    take_servo_health(u.health, bh);
    return false;
  });
  EXPECT_LT(zero_after_ms, 50.0);
  EXPECT_GT(during, 500);
  EXPECT_EQ(nonzero, 0) << "commanded while the board reports its emergency stop";
  EXPECT_TRUE(fault_mode) << "the joint state says FAULT";
  EXPECT_EQ(bh.state, "FAULT board E-STOP code 7 rej 0");
  // Cleared: the controller's next command moves the head again (in a ramp).
  board.state.fault_flags = 0;
  board.state.fault_code = 0;
  EXPECT_TRUE(run(2000ms, [&] { return std::abs(c[5] - 0.3) < 1e-9; })) << "the head did not start again after the clear";
  u.procs.stop_all(3s);
  const std::string log = u.log();
  EXPECT_NE(log.find("[error] udp backend: the board at 127.0.0.1:47297 reports E-STOP (flags 0x2, code 7)"),
            std::string::npos) << log;
  EXPECT_NE(log.find("cleared its E-STOP"), std::string::npos) << log;
  EXPECT_NE(log.find("faults reported 1"), std::string::npos) << log;
}

// The decoder names each refusal (the fuzzer and the backend rely on it).
TEST(ServoWire, DecoderNamesEveryRefusal) {
  servo::ServoStateMsg m;
  m.n_joints = 6;
  m.fault_flags = servo::kBoardFault | servo::kBoardEstop;
  m.fault_code = 42;
  uint8_t buf[servo::kServoStateSize];
  servo::encode_servo_state(buf, m);
  servo::ServoStateMsg out;
  ASSERT_EQ(servo::decode_servo_state(buf, sizeof buf, out), servo::StateDecode::kOk);
  EXPECT_EQ(out.fault_flags, 3u);
  EXPECT_EQ(out.fault_code, 42u);
  EXPECT_EQ(servo::decode_servo_state(buf, sizeof buf - 1, out), servo::StateDecode::kWrongSize);
  m.version = 1;
  servo::encode_servo_state(buf, m);
  EXPECT_EQ(servo::decode_servo_state(buf, sizeof buf, out), servo::StateDecode::kWrongVersion);
  EXPECT_EQ(out.version, 1);
  m.version = servo::kServoWireVersion;
  m.n_joints = 9;
  servo::encode_servo_state(buf, m);
  EXPECT_EQ(servo::decode_servo_state(buf, sizeof buf, out), servo::StateDecode::kTooManyJoints);
  m.n_joints = 6;
  m.velocity_rad_s[2] = std::numeric_limits<double>::infinity();
  servo::encode_servo_state(buf, m);
  EXPECT_EQ(servo::decode_servo_state(buf, sizeof buf, out), servo::StateDecode::kNotFinite);
  buf[0] ^= 0xFF;
  EXPECT_EQ(servo::decode_servo_state(buf, sizeof buf, out), servo::StateDecode::kWrongMagic);
}

}  // namespace
}  // namespace gaze
