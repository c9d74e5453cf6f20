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
#include "support/stall_probe.hpp"

#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>

#include <cmath>
#include <cstring>
#include <thread>

namespace gaze {
namespace {

using namespace std::chrono_literals;
using dds::now_ns;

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

double max_abs(const double* v, int n) {
  double m = 0;
  for (int i = 0; i < n; ++i) m = std::max(m, std::abs(v[i]));
  return m;
}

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
  const double a_max = rig.cfg.sim_head.accel_max_radps2[5];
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

// The UDP backend against a fake servo board run by the test: commands arrive
// as v1 datagrams, the board's joint state comes back onto DDS.
TEST(ServoGateway, UdpBackendTalksToTheServoBoard) {
  Rig rig(53);
  const int n = rig.cfg.head->dof();
  int board = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(47290);
  a.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(board, reinterpret_cast<sockaddr*>(&a), sizeof a), 0);
  timeval tv{0, 20000};
  setsockopt(board, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  const std::string dir = testing::test_dir("servo_udp");
  const std::string cfg_path = dir + "/gaze.yaml";
  {
    std::string y = testing::ProcessGroup::read_file(testing::source_dir() + "/config/gaze.yaml");
    y += "";
    // Point the backend at the fake board; the model path is relative to config/.
    const auto pos = y.find("urdf: armar3_head_6dof.urdf");
    y.replace(pos, std::string("urdf: armar3_head_6dof.urdf").size(), "urdf: " + testing::source_dir() + "/config/armar3_head_6dof.urdf");
    const auto bp = y.find("board_port: 47200");
    y.replace(bp, std::string("board_port: 47200").size(), "board_port: 47290");
    const auto lp = y.find("local_port: 47201");
    y.replace(lp, std::string("local_port: 47201").size(), "local_port: 47291");
    std::ofstream(cfg_path) << y;
  }
  testing::ProcessGroup procs;
  procs.start("servo_gateway", {SERVO_GATEWAY, "--no-realtime", "--backend", "udp", "--config", cfg_path}, dir + "/servo.log");
  sockaddr_in gw{};
  gw.sin_family = AF_INET;
  gw.sin_port = htons(47291);
  gw.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  uint8_t buf[512];
  servo::ServoStateMsg sm;
  sm.n_joints = static_cast<uint32_t>(n);
  sm.position_rad[5] = 0.1;
  int commands = 0;
  gaze_msgs_JointState st{};
  bool seen = false;
  double last_cmd_v5 = 0;
  const auto end = std::chrono::steady_clock::now() + 5s;
  double v[8] = {0, 0, 0, 0, 0, 0.3, 0, 0};
  int64_t next_cmd = 0;
  while (std::chrono::steady_clock::now() < end) {
    const ssize_t r = ::recv(board, buf, sizeof buf, 0);
    if (r == static_cast<ssize_t>(servo::kServoCommandSize)) {
      ++commands;
      double v5;
      std::memcpy(&v5, buf + 24 + 8 * 5, 8);
      last_cmd_v5 = v5;
    }
    // The board answers with its state (every datagram).
    ++sm.seq;
    sm.stamp_ns = now_ns();
    servo::encode_servo_state(buf, sm);
    ::sendto(board, buf, servo::kServoStateSize, 0, reinterpret_cast<sockaddr*>(&gw), sizeof gw);
    if (rig.js->take_newest(st)) seen = seen || std::abs(st.position_rad[5] - 0.1) < 1e-12;
    if (now_ns() > next_cmd) {
      rig.send(v, static_cast<uint32_t>(n));
      next_cmd = now_ns() + 30000000;
    }
    if (seen && commands > 500 && std::abs(last_cmd_v5 - 0.3) < 1e-9) break;
  }
  ::close(board);
  procs.stop_all(3s);
  EXPECT_TRUE(seen) << "the board's joint state reaches DDS";
  EXPECT_GT(commands, 500) << "the board gets a command every millisecond";
  EXPECT_NEAR(last_cmd_v5, 0.3, 1e-9) << "the DDS command reaches the board (after the ramp)";
}

}  // namespace
}  // namespace gaze
