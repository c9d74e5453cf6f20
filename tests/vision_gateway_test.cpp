// vision_gateway as the system runs it: the real executable as a child
// process on the loopback Cyclone configuration, test domain 42, a DDS reader
// in this process. UDP path (valid and malformed datagrams of every kind, v1
// and v2, several targets with their own sequences, the table of 8), sim path
// (rates, stamps, truth, noise, extra targets), record -> replay, and start-up
// errors. Every child is stopped by PID; every test is bounded. The sim
// source's targets are also tested in this process, without DDS (SimSource).
#include "sources.hpp"
#include "support/process.hpp"
#include "support/udp.hpp"
#include "support/wait.hpp"
#include "wire.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <filesystem>
#include <gtest/gtest.h>
#include <opencv2/imgcodecs.hpp>

#include <algorithm>
#include <arpa/inet.h>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <map>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

namespace gv = gaze::vision;
namespace gd = gaze::dds;
using gaze::testing::ProcessGroup;
using namespace std::chrono_literals;
using gaze::testing::free_udp_port;
using gaze::testing::wait_until;  // pred() polled every 5 ms

namespace {

constexpr int kDomain = 42;
constexpr int64_t kMs = 1000000LL;

template <class T>
struct Taken {
  T sample;
  int64_t receive_ns;  // this process's realtime at take
};

template <class T>
void drain(gd::Reader<T>& r, std::vector<Taken<T>>& out) {
  T buf[32];
  dds_sample_info_t info[32];
  for (;;) {
    const int n = r.take(buf, info, 32);
    const int64_t now = gd::now_ns();
    for (int i = 0; i < n; ++i) out.push_back({buf[i], now});
    if (n < 32) break;
  }
}

struct Command {
  int status;
  std::string output;
};

// Runs the gateway to completion (bounded by `timeout`, the child is killed by PID after it).
Command run_gateway(const std::vector<std::string>& args, const std::string& dir, std::chrono::milliseconds timeout = 15s) {
  ProcessGroup g;
  std::vector<std::string> argv{VISION_GATEWAY};
  argv.insert(argv.end(), args.begin(), args.end());
  const std::string log = dir + "/run.log";
  const size_t i = g.start("vision_gateway", argv, log);
  const int st = g.wait(i, timeout);
  g.stop(i, 1000ms);
  return {st != -1 && WIFEXITED(st) ? WEXITSTATUS(st) : -1, ProcessGroup::read_file(log)};
}

size_t count_of(const std::string& text, const std::string& what) {
  size_t n = 0;
  for (size_t p = text.find(what); p != std::string::npos; p = text.find(what, p + 1)) ++n;
  return n;
}

double median(std::vector<double> v) {
  std::sort(v.begin(), v.end());
  return v.empty() ? 0.0 : v[v.size() / 2];
}

class VisionGateway : public ::testing::Test {
 protected:
  void SetUp() override {
    gaze::testing::use_loopback_domain(kDomain);
    config_ = gaze::load_config(gaze::testing::source_dir() + "/config/gaze.yaml");
    qos_ = gd::system_qos(config_);
    participant_ = std::make_unique<gd::Participant>("vision_gateway_test", config_.services.dds.domain_id);
    // Deeper histories than the services use (history is not request/offered):
    // the test must not lose samples while it is busy sending.
    gd::QosSpec obs = qos_.observation;
    obs.history_depth = 256;
    observations_ = std::make_unique<gd::Reader<gaze_msgs_TargetObservation>>(*participant_, gd::topic::kObservation, obs);
    gd::QosSpec truth = qos_.truth;
    truth.history_depth = 1024;
    truth_ = std::make_unique<gd::Reader<gaze_msgs_TargetTruth>>(*participant_, gd::topic::kTruth, truth);
    health_ = std::make_unique<gd::Reader<gaze_msgs_ServiceHealth>>(*participant_, gd::topic::kHealth, qos_.health);
    const ::testing::TestInfo* t = ::testing::UnitTest::GetInstance()->current_test_info();
    dir_ = gaze::testing::test_dir(std::string("vision_gateway_test/") + t->name());
  }
  void TearDown() override {
    procs_.stop_all(3000ms);  // before the readers go away
    health_.reset();
    truth_.reset();
    observations_.reset();
    participant_.reset();
  }

  size_t start(const std::vector<std::string>& args, const std::string& log_name) {
    std::vector<std::string> argv{VISION_GATEWAY};
    argv.insert(argv.end(), args.begin(), args.end());
    return procs_.start("vision_gateway", argv, dir_ + "/" + log_name);
  }

  // Waits for a health sample of the gateway `child` whose state starts with
  // `prefix` ("udp": reception started, i.e. its writer matched our reader).
  bool wait_for_health_state(size_t child, const std::string& prefix, std::chrono::milliseconds timeout = 15s) {
    const auto pid = static_cast<uint32_t>(procs_.child(child).pid);
    std::vector<Taken<gaze_msgs_ServiceHealth>> h;
    return wait_until(
        [&] {
          drain(*health_, h);
          for (const auto& x : h) {
            if (x.sample.instance_id == pid && std::string(x.sample.state).rfind(prefix, 0) == 0) return true;
          }
          return false;
        },
        timeout);
  }

  // Collects observations and truth until the child exits (then 300 ms more).
  void collect_until_exit(size_t child, std::chrono::milliseconds timeout, std::vector<Taken<gaze_msgs_TargetObservation>>& obs,
                          std::vector<Taken<gaze_msgs_TargetTruth>>* truth = nullptr) {
    const auto end = std::chrono::steady_clock::now() + timeout;
    while (procs_.alive(child) && std::chrono::steady_clock::now() < end) {
      drain(*observations_, obs);
      if (truth) drain(*truth_, *truth);
      std::this_thread::sleep_for(2ms);
    }
    const auto tail = std::chrono::steady_clock::now() + 300ms;
    while (std::chrono::steady_clock::now() < tail) {
      drain(*observations_, obs);
      if (truth) drain(*truth_, *truth);
      std::this_thread::sleep_for(5ms);
    }
  }

  std::string log_of(size_t child) { return ProcessGroup::read_file(procs_.child(child).log_path); }

  gaze::GazeConfig config_;
  gd::SystemQos qos_;
  std::unique_ptr<gd::Participant> participant_;
  std::unique_ptr<gd::Reader<gaze_msgs_TargetObservation>> observations_;
  std::unique_ptr<gd::Reader<gaze_msgs_TargetTruth>> truth_;
  std::unique_ptr<gd::Reader<gaze_msgs_ServiceHealth>> health_;
  ProcessGroup procs_;
  std::string dir_;
};

class UdpSender {
 public:
  explicit UdpSender(int port) : socket_(port) {}
  void send(const uint8_t* data, size_t n) {
    ASSERT_TRUE(socket_.send(data, n)) << "sendto: not all " << n << " bytes sent";
    std::this_thread::sleep_for(2ms);  // keep the order obvious in the gateway's log
  }
  void send(const gv::WireObservation& o) {
    const gv::Datagram b = gv::encode_observation(o);
    send(b.data(), b.size());
  }

 private:
  gaze::testing::UdpSender socket_;
};

}  // namespace

// (a) Valid datagrams are published with their values, and only they;
// malformed ones of every kind are counted per reason (health and log).
TEST_F(VisionGateway, UdpPublishesExactlyTheValidDatagrams) {
  const int port = free_udp_port();
  const size_t gw = start({"--source", "udp", "--udp-port", std::to_string(port)}, "gateway.log");
  ASSERT_TRUE(wait_for_health_state(gw, "udp")) << log_of(gw);
  const pid_t pid = procs_.child(gw).pid;

  UdpSender tx(port);
  std::vector<gv::WireObservation> expected;
  uint64_t value = 0;
  auto obs = [&](uint64_t seq, int64_t age_ms = 40, uint8_t flags = 0) {
    gv::WireObservation o;
    o.flags = flags;
    o.seq = seq;
    o.capture_time_ns = gd::now_ns() - age_ms * kMs;
    ++value;
    o.position_m = {1.0 + 0.01 * static_cast<double>(value), -0.2 + 0.001 * static_cast<double>(value), 0.15};
    return o;
  };
  auto good = [&](gv::WireObservation o) {
    expected.push_back(o);
    tx.send(o);
  };
  auto raw = [&](const gv::WireObservation& o, size_t len) {
    std::vector<uint8_t> b(len, 0);
    const gv::Datagram e = gv::encode_observation(o);
    std::copy(e.begin(), e.begin() + static_cast<long>(std::min(len, e.size())), b.begin());
    tx.send(b.data(), b.size());
  };

  {
    gv::WireObservation first = obs(1, 40, gv::kFlagRestart);
    first.version = gv::kWireVersion1;  // v1 and v2 datagrams of target 0 mixed: one sequence
    good(first);
  }
  raw(obs(2), 47);  // size x3
  raw(obs(2), 49);
  raw(obs(2), 0);
  {
    auto b = gv::encode_observation(obs(2));
    b[0] = 'X';  // magic
    tx.send(b.data(), b.size());
    b = gv::encode_observation(obs(2));
    b[4] = 9;  // version
    tx.send(b.data(), b.size());
  }
  gv::WireObservation o = obs(2);
  o.flags = 0x80;  // flags
  tx.send(o);
  o = obs(2);
  o.frame_id = 1;  // frame
  tx.send(o);
  o = obs(2);
  o.position_m[0] = std::numeric_limits<double>::quiet_NaN();  // nan x2
  tx.send(o);
  o = obs(2);
  o.position_m[1] = std::numeric_limits<double>::infinity();
  tx.send(o);
  o = obs(2);
  o.position_m = {6.0, 0.0, 0.0};  // range
  tx.send(o);
  o = obs(2);
  o.position_m[0] = -0.5;  // behind
  tx.send(o);
  tx.send(obs(2, -2000));  // skew x2: 2 s in the future, 2 s in the past
  tx.send(obs(2, 2000));
  good(obs(2));
  tx.send(obs(2));  // seq x2: repeated, back
  tx.send(obs(1));
  {
    gv::WireObservation v1 = obs(5, 40);  // a gap is fine
    v1.version = gv::kWireVersion1;
    good(v1);
  }
  tx.send(obs(6, 200));  // time: older than seq 5's capture
  good(obs(7));
  good(obs(1, 40, gv::kFlagRestart));  // the sender restarted: resync
  good(obs(2));
  constexpr uint64_t kRejected = 3 + 1 + 1 + 1 + 1 + 2 + 1 + 1 + 2 + 2 + 1;

  std::vector<Taken<gaze_msgs_TargetObservation>> got;
  wait_until([&] { drain(*observations_, got); return got.size() >= expected.size(); }, 3000ms);
  std::this_thread::sleep_for(300ms);  // nothing else may come
  drain(*observations_, got);
  ASSERT_EQ(got.size(), expected.size());
  for (size_t k = 0; k < expected.size(); ++k) {
    const gaze_msgs_TargetObservation& s = got[k].sample;
    EXPECT_EQ(s.seq, expected[k].seq) << k;
    EXPECT_EQ(s.capture_time_ns, expected[k].capture_time_ns) << k;
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(s.position_m[i], expected[k].position_m[i]) << k;
    EXPECT_EQ(s.frame_id, 0u);
    EXPECT_EQ(s.target_id, 0u);
    EXPECT_EQ(s.source, gaze_msgs_SOURCE_UDP);
    EXPECT_GE(s.publish_time_ns, s.capture_time_ns);
    EXPECT_LT(s.publish_time_ns - s.capture_time_ns, 500 * kMs);
    EXPECT_LE(s.publish_time_ns, got[k].receive_ns);
  }

  // Health: the observation writer's counters, rejections in `rejected`.
  std::vector<Taken<gaze_msgs_ServiceHealth>> health;
  const gaze_msgs_ServiceHealth* last = nullptr;
  const bool seen = wait_until(
      [&] {
        drain(*health_, health);
        for (const auto& h : health) {
          if (std::string(h.sample.service) == "vision_gateway" && h.sample.instance_id == static_cast<uint32_t>(pid) &&
              h.sample.n_topics >= 1 && h.sample.topics[0].rejected == kRejected) {
            last = &h.sample;
            return true;
          }
        }
        return false;
      },
      4000ms);
  ASSERT_TRUE(seen) << "no health sample with " << kRejected << " rejections";
  EXPECT_STREQ(last->topics[0].topic, gd::topic::kObservation);
  EXPECT_EQ(last->topics[0].samples, expected.size());
  EXPECT_NE(std::string(last->state).find("6 ok, 16 rejected"), std::string::npos) << last->state;

  const auto t0 = std::chrono::steady_clock::now();
  const int st = procs_.stop(gw, 3000ms);
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 1000ms) << "slow shutdown";
  ASSERT_TRUE(WIFEXITED(st)) << "status " << st;
  EXPECT_EQ(WEXITSTATUS(st), 0);
  const std::string log = log_of(gw);
  EXPECT_NE(log.find("UDP datagrams: 6 accepted (1 resyncs), 16 rejected (size 3, magic 1, version 1, flags 1, frame 1, "
                     "nan 2, range 1, behind 1, skew 2, targets 0, seq 2, time 1)"),
            std::string::npos)
      << log;
  // Rate limit: one line per reason within the second, with its counts.
  for (const char* reason : {"wrong size", "bad magic", "unsupported version", "unknown flags", "unsupported frame",
                             "position not finite", "position out of range", "position behind the head",
                             "capture time too far from now", "sequence not increasing", "capture time went back"}) {
    EXPECT_EQ(count_of(log, std::string("rejected: ") + reason + ":"), 1u) << reason << "\n" << log;
  }
  EXPECT_NE(log.find("expected 48 (v1) or 52 (v2) bytes, got 47"), std::string::npos);
}

// (a') Several targets over UDP: v1 is target 0, v2 carries the id; each
// target has its own sequence and capture-time book; a 9th active target is
// refused (counted as "targets"); sizes must match the version.
TEST_F(VisionGateway, UdpSeveralTargetsHaveTheirOwnSequences) {
  const int port = free_udp_port();
  const size_t gw = start({"--source", "udp", "--udp-port", std::to_string(port)}, "gateway.log");
  ASSERT_TRUE(wait_for_health_state(gw, "udp")) << log_of(gw);
  UdpSender tx(port);
  std::vector<gv::WireObservation> expected;
  auto obs = [&](uint8_t version, uint32_t target, uint64_t seq, int64_t age_ms = 40) {
    gv::WireObservation o;
    o.version = version;
    o.target_id = target;
    o.seq = seq;
    o.capture_time_ns = gd::now_ns() - age_ms * kMs;
    o.position_m = {1.0 + 0.05 * target, -0.2 + 0.001 * static_cast<double>(seq), 0.15};
    return o;
  };
  auto good = [&](const gv::WireObservation& o) {
    expected.push_back(o);
    tx.send(o);
  };
  constexpr uint8_t v1 = gv::kWireVersion1, v2 = gv::kWireVersion2;
  good(obs(v1, 0, 100));
  good(obs(v2, 1, 3, 200));   // lower seq and older capture than target 0's: its own book
  tx.send(obs(v2, 1, 3));     // seq: repeated for target 1
  good(obs(v2, 0, 101));      // target 0 unaffected
  tx.send(obs(v2, 1, 2));     // seq: back for target 1
  tx.send(obs(v1, 0, 100));   // seq: back for target 0 (v1)
  good(obs(v2, 1, 4));        // target 1 unaffected
  for (uint32_t id = 2; id < 8; ++id) good(obs(v2, id, 1));  // 8 targets active
  tx.send(obs(v2, 8, 1));     // targets: a 9th
  good(obs(v2, 7, 2));        // the eight go on
  {
    gv::Datagram b = gv::encode_observation(obs(v2, 0, 200));
    b[4] = v1;  // size: 52 bytes that say version 1
    tx.send(b.data(), b.size());
    b = gv::encode_observation(obs(v1, 0, 201));
    b[4] = v2;  // size: 48 bytes that say version 2
    tx.send(b.data(), b.size());
  }
  good(obs(v1, 0, 102));

  std::vector<Taken<gaze_msgs_TargetObservation>> got;
  wait_until([&] { drain(*observations_, got); return got.size() >= expected.size(); }, 3000ms);
  std::this_thread::sleep_for(300ms);
  drain(*observations_, got);
  ASSERT_EQ(got.size(), expected.size()) << log_of(gw);
  for (size_t k = 0; k < expected.size(); ++k) {
    const gaze_msgs_TargetObservation& o = got[k].sample;
    EXPECT_EQ(o.target_id, expected[k].target_id) << k;
    EXPECT_EQ(o.seq, expected[k].seq) << k;
    EXPECT_EQ(o.capture_time_ns, expected[k].capture_time_ns) << k;
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(o.position_m[i], expected[k].position_m[i]) << k;
  }
  const int st = procs_.stop(gw, 3000ms);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_EQ(WEXITSTATUS(st), 0);
  const std::string log = log_of(gw);
  EXPECT_NE(log.find("UDP datagrams: 12 accepted (0 resyncs), 6 rejected (size 2, magic 0, version 0, flags 0, frame 0, "
                     "nan 0, range 0, behind 0, skew 0, targets 1, seq 3, time 0)"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("rejected: too many targets: expected at most 8 targets active within 1 s, got another: target 8"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find("expected seq > 3 (target 1), got 3"), std::string::npos) << log;  // the first seq refusal
  EXPECT_NE(log.find("expected 48 bytes for version 1, got 52"), std::string::npos) << log;
}

// (a'') The stand-in sender's datagrams are all accepted: v2 (default), v2
// with a target id, v1; a target id in v1 is refused by the tool.
TEST_F(VisionGateway, UdpAcceptsTheSenderTool) {
  const int port = free_udp_port();
  const size_t gw = start({"--source", "udp", "--udp-port", std::to_string(port), "--duration", "12"}, "gateway.log");
  ASSERT_TRUE(wait_for_health_state(gw, "udp")) << log_of(gw);
  const std::string base = std::string(VISION_UDP_SEND) + " --port " + std::to_string(port) + " --duration 1 --rate 20 --quiet";
  std::vector<Taken<gaze_msgs_TargetObservation>> got;
  const std::pair<const char*, uint32_t> runs[] = {{"", 0}, {" --target-id 5", 5}, {" --wire-version 1", 0},
                                                   {" --wire-version 2 --target-id 4294967295", 4294967295u}};
  size_t want = 0;
  for (const auto& [args, id] : runs) {
    const std::string cmd = base + args;
    ASSERT_EQ(std::system(cmd.c_str()), 0) << cmd;
    want += 20;
    wait_until([&] { drain(*observations_, got); return got.size() >= want; }, 3000ms);
    ASSERT_EQ(got.size(), want) << cmd << "\n" << log_of(gw);
    for (size_t k = want - 20; k < want; ++k) {
      EXPECT_EQ(got[k].sample.target_id, id) << cmd;
      EXPECT_EQ(got[k].sample.seq, k - (want - 20) + 1) << cmd;  // each run restarts at seq 1 (RESTART)
    }
    for (size_t k = want - 19; k < want; ++k) {
      EXPECT_EQ(got[k].sample.capture_time_ns - got[k - 1].sample.capture_time_ns, 50 * kMs);
    }
  }
  // The tool refuses what v1 cannot carry, and unknown versions.
  for (const char* bad : {" --wire-version 1 --target-id 5", " --wire-version 3"}) {
    const std::string cmd = base + bad + " 2>/dev/null";
    const int rc = std::system(cmd.c_str());
    EXPECT_TRUE(WIFEXITED(rc) && WEXITSTATUS(rc) != 0) << cmd;
  }
  std::this_thread::sleep_for(200ms);
  drain(*observations_, got);
  EXPECT_EQ(got.size(), want) << "nothing sent by the refused runs";
  const int st = procs_.stop(gw, 3000ms);
  ASSERT_TRUE(WIFEXITED(st));
  EXPECT_NE(log_of(gw).find("UDP datagrams: 80 accepted (1 resyncs), 0 rejected"), std::string::npos) << log_of(gw);
}

// (b) The simulated camera: 20 Hz, 50 ms capture spacing, 40 ms latency,
// truth every 10 ms on the same epoch, noise as configured.
TEST_F(VisionGateway, SimPublishesAtTheCameraRateWithTruth) {
  const size_t gw = start({"--source", "sim", "--trajectory", "static", "--duration", "3", "--seed", "7"}, "gateway.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> obs;
  std::vector<Taken<gaze_msgs_TargetTruth>> truth;
  collect_until_exit(gw, 20s, obs, &truth);
  const int st = procs_.child(gw).exit_status;
  ASSERT_TRUE(WIFEXITED(st)) << log_of(gw);
  EXPECT_EQ(WEXITSTATUS(st), 0) << log_of(gw);

  // Deliveries at 47 + 50 k ms < 3 s: 60, the last may miss the end by a late wake-up.
  ASSERT_GE(obs.size(), 58u) << log_of(gw);
  ASSERT_LE(obs.size(), 60u);
  // Capture stamps exactly 50 ms apart; each sample published when capture +
  // latency is reached: its lateness past that instant is the loop's jitter
  // (one late wake-up shifts one sample, not the ones after it).
  const double latency_ms = config_.camera.latency_s * 1e3;
  std::vector<double> gaps_ms, late_ms;
  for (size_t k = 0; k < obs.size(); ++k) {
    const auto& s = obs[k].sample;
    EXPECT_EQ(s.seq, k + 1);
    EXPECT_EQ(s.source, gaze_msgs_SOURCE_SIM);
    late_ms.push_back(static_cast<double>(s.publish_time_ns - s.capture_time_ns) * 1e-6 - latency_ms);
    EXPECT_GE(late_ms.back(), -0.1) << "published before capture + latency";
    if (k == 0) continue;
    EXPECT_NEAR(static_cast<double>(s.capture_time_ns - obs[k - 1].sample.capture_time_ns), 50e6, 1e3) << k;
    gaps_ms.push_back(static_cast<double>(s.publish_time_ns - obs[k - 1].sample.publish_time_ns) * 1e-6);
  }
  const double span_ms = static_cast<double>(obs.back().sample.publish_time_ns - obs.front().sample.publish_time_ns) * 1e-6;
  EXPECT_NEAR(span_ms / static_cast<double>(obs.size() - 1), 50.0, 2.0) << "mean publish period";
  EXPECT_NEAR(median(gaps_ms), 50.0, 5.0);
  EXPECT_LT(median(late_ms), 5.0);
  const auto late = std::count_if(late_ms.begin(), late_ms.end(), [](double l) { return l > 20.0; });
  EXPECT_LE(late, static_cast<long>(late_ms.size() / 5)) << "samples more than 20 ms late (a loaded machine?)";

  // Truth: every 10 ms, trajectory time from 0 on the gateway's epoch.
  ASSERT_GE(truth.size(), 250u);
  EXPECT_LE(truth.size(), 301u);
  for (size_t k = 1; k < truth.size(); ++k) {
    EXPECT_EQ(truth[k].sample.stamp_ns - truth[k - 1].sample.stamp_ns, 10 * kMs) << k;
    EXPECT_NEAR(truth[k].sample.trajectory_time_s - truth[k - 1].sample.trajectory_time_s, 0.010, 1e-9);
  }
  ASSERT_EQ(truth.front().sample.trajectory_time_s, 0.0) << "first truth samples lost";
  const int64_t epoch = truth.front().sample.stamp_ns;
  // Captures at camera.phase_s + k camera.period_s after the epoch.
  EXPECT_NEAR(static_cast<double>(obs.front().sample.capture_time_ns - epoch), config_.camera.phase_s * 1e9, 1e3);

  // Observation minus truth at the capture instant: zero mean, sigma_m per axis.
  std::array<double, 3> sum{}, sq{};
  for (const auto& o : obs) {
    const auto it = std::find_if(truth.begin(), truth.end(), [&](const auto& t) { return t.sample.stamp_ns >= o.sample.capture_time_ns; });
    ASSERT_NE(it, truth.end());
    for (size_t i = 0; i < 3; ++i) {
      const double d = o.sample.position_m[i] - it->sample.position_m[i];  // static target: truth is constant
      sum[i] += d;
      sq[i] += d * d;
    }
  }
  const auto n = static_cast<double>(obs.size());
  for (size_t i = 0; i < 3; ++i) {
    const double sigma = config_.camera.sigma_m[static_cast<int>(i)];
    const double mean = sum[i] / n;
    const double sd = std::sqrt(std::max(0.0, sq[i] / n - mean * mean));
    EXPECT_LT(std::abs(mean), 4.0 * sigma / std::sqrt(n)) << "axis " << i;
    EXPECT_GT(sd, 0.6 * sigma) << "axis " << i;
    EXPECT_LT(sd, 1.5 * sigma) << "axis " << i;
  }
}

// (b') Extra simulated targets: each id published with its own sequence at
// the camera rate, in order of capture time, with its own noise, and a truth
// sample per target and stamp.
TEST_F(VisionGateway, SimExtraTargetsArePublishedWithTheirIdsAndTruth) {
  const size_t gw = start({"--source", "sim", "--trajectory", "static", "--extra-target", "point:1.2,-0.3,0.2",
                           "--extra-target", "step", "--duration", "2", "--seed", "7"},
                          "gateway.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> obs;
  std::vector<Taken<gaze_msgs_TargetTruth>> truth;
  collect_until_exit(gw, 20s, obs, &truth);
  const int st = procs_.child(gw).exit_status;
  ASSERT_TRUE(WIFEXITED(st)) << log_of(gw);
  EXPECT_EQ(WEXITSTATUS(st), 0) << log_of(gw);
  EXPECT_NE(log_of(gw).find("sim: target 1: trajectory static"), std::string::npos) << log_of(gw);
  EXPECT_NE(log_of(gw).find("camera seed 9"), std::string::npos) << "target 2: seed 7 + 2\n" << log_of(gw);

  std::map<uint32_t, std::vector<gaze_msgs_TargetObservation>> by_id;
  for (size_t k = 0; k < obs.size(); ++k) {
    by_id[obs[k].sample.target_id].push_back(obs[k].sample);
    if (k > 0) {
      EXPECT_GE(obs[k].sample.capture_time_ns, obs[k - 1].sample.capture_time_ns) << "in order of capture, " << k;
    }
  }
  ASSERT_EQ(by_id.size(), 3u) << log_of(gw);
  ASSERT_EQ(by_id.begin()->first, 0u);
  ASSERT_EQ(by_id.rbegin()->first, 2u);
  // Deliveries at 47 + 50 k ms < 2 s: 40 per target, the last may miss the end by a late wake-up.
  for (const auto& [id, v] : by_id) {
    EXPECT_GE(v.size(), 38u) << id;
    EXPECT_LE(v.size(), 40u) << id;
    EXPECT_LE(std::max(v.size(), by_id[0].size()) - std::min(v.size(), by_id[0].size()), 1u) << id;
    for (size_t k = 0; k < v.size(); ++k) {
      EXPECT_EQ(v[k].seq, k + 1) << "target " << id << ": its own sequence";
      EXPECT_EQ(v[k].source, gaze_msgs_SOURCE_SIM);
      EXPECT_EQ(v[k].frame_id, 0u);
      if (k < by_id[0].size()) {
        EXPECT_EQ(v[k].capture_time_ns, by_id[0][k].capture_time_ns) << "same camera timing";
      }
    }
  }

  // Truth: one sample per target and stamp.
  std::map<uint32_t, std::vector<gaze_msgs_TargetTruth>> truth_of;
  for (const auto& t : truth) truth_of[t.sample.target_id].push_back(t.sample);
  ASSERT_EQ(truth_of.size(), 3u);
  ASSERT_GE(truth_of[0].size(), 150u);
  for (uint32_t id : {1u, 2u}) {
    ASSERT_EQ(truth_of[id].size(), truth_of[0].size()) << id;
    for (size_t k = 0; k < truth_of[0].size(); ++k) {
      EXPECT_EQ(truth_of[id][k].stamp_ns, truth_of[0][k].stamp_ns) << id << " " << k;
      EXPECT_EQ(truth_of[id][k].trajectory_time_s, truth_of[0][k].trajectory_time_s);
    }
  }
  for (const auto& t : truth_of[1]) {
    EXPECT_EQ(t.position_m[0], 1.2);
    EXPECT_EQ(t.position_m[1], -0.3);
    EXPECT_EQ(t.position_m[2], 0.2);
  }
  EXPECT_NE(truth_of[0][0].position_m[1], truth_of[1][0].position_m[1]);

  // Target 1 seen where it is, with noise of its own (another seed than target 0's).
  const auto& t0 = truth_of[0].front().position_m;  // static: constant
  const auto& o0 = by_id[0];
  const auto& o1 = by_id[1];
  const size_t n = std::min(o0.size(), o1.size());
  size_t same_noise = 0;
  std::array<double, 3> sum{};
  for (size_t k = 0; k < n; ++k) {
    const std::array<double, 3> p1{1.2, -0.3, 0.2};
    for (size_t i = 0; i < 3; ++i) sum[i] += o1[k].position_m[i] - p1[i];
    if (o1[k].position_m[0] - 1.2 == o0[k].position_m[0] - t0[0]) ++same_noise;
  }
  for (size_t i = 0; i < 3; ++i) {
    const double sigma = config_.camera.sigma_m[static_cast<int>(i)];
    EXPECT_LT(std::abs(sum[i] / static_cast<double>(n)), 4.0 * sigma / std::sqrt(static_cast<double>(n))) << "axis " << i;
  }
  EXPECT_EQ(same_noise, 0u) << "target 1 has the noise of target 0: same seed?";
}

// (c) A recorded sim run replays with the same sequence, relative capture times and values.
TEST_F(VisionGateway, RecordedSimRunReplaysIdentically) {
  const std::string rec = dir_ + "/rec.csv";
  const size_t sim = start({"--source", "sim", "--trajectory", "paper", "--duration", "2", "--seed", "3", "--record", rec},
                           "sim.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> live;
  collect_until_exit(sim, 20s, live);
  ASSERT_TRUE(WIFEXITED(procs_.child(sim).exit_status)) << log_of(sim);
  ASSERT_GE(live.size(), 35u) << log_of(sim);
  std::ifstream in(rec);
  std::string line;
  size_t lines = 0;
  while (std::getline(in, line)) ++lines;
  EXPECT_EQ(lines, live.size() + 1) << "header + one row per published observation";

  const size_t rep = start({"--source", "replay", "--replay", rec, "--duration", "2.5"}, "replay.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> replayed;
  collect_until_exit(rep, 20s, replayed);
  const int st = procs_.child(rep).exit_status;
  ASSERT_TRUE(WIFEXITED(st)) << log_of(rep);
  EXPECT_EQ(WEXITSTATUS(st), 0);
  ASSERT_EQ(replayed.size(), live.size()) << log_of(rep);
  for (size_t k = 0; k < live.size(); ++k) {
    const auto& a = live[k].sample;
    const auto& b = replayed[k].sample;
    EXPECT_EQ(a.source, gaze_msgs_SOURCE_SIM);
    EXPECT_EQ(b.source, gaze_msgs_SOURCE_REPLAY);
    EXPECT_EQ(b.seq, a.seq) << k;
    EXPECT_EQ(b.capture_time_ns - replayed[0].sample.capture_time_ns, a.capture_time_ns - live[0].sample.capture_time_ns) << k;
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(b.position_m[i], a.position_m[i]) << k;
    EXPECT_GE(b.publish_time_ns - b.capture_time_ns, 40 * kMs - 100000) << k;
  }
  EXPECT_GT(replayed[0].sample.capture_time_ns, live.back().sample.capture_time_ns) << "a new epoch";
}

// (c') Two targets recorded and replayed: the log has the target_id column,
// the replay publishes the same ids, sequences, relative times and values in the same order.
TEST_F(VisionGateway, RecordedTwoTargetRunReplaysIdentically) {
  const std::string rec = dir_ + "/rec.csv";
  const size_t sim = start({"--source", "sim", "--trajectory", "paper", "--extra-target", "point:1.2,-0.3,0.2", "--duration",
                            "1.5", "--seed", "3", "--record", rec},
                           "sim.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> live;
  collect_until_exit(sim, 20s, live);
  ASSERT_TRUE(WIFEXITED(procs_.child(sim).exit_status)) << log_of(sim);
  ASSERT_GE(live.size(), 50u) << log_of(sim);
  std::ifstream in(rec);
  std::string header;
  std::getline(in, header);
  EXPECT_EQ(header, "capture_time_s,seq,x_m,y_m,z_m,target_id");

  const size_t rep = start({"--source", "replay", "--replay", rec, "--duration", "2"}, "replay.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> replayed;
  collect_until_exit(rep, 20s, replayed);
  ASSERT_TRUE(WIFEXITED(procs_.child(rep).exit_status)) << log_of(rep);
  ASSERT_EQ(replayed.size(), live.size()) << log_of(rep);
  size_t ones = 0;
  for (size_t k = 0; k < live.size(); ++k) {
    const auto& a = live[k].sample;
    const auto& b = replayed[k].sample;
    EXPECT_EQ(b.source, gaze_msgs_SOURCE_REPLAY);
    EXPECT_EQ(b.target_id, a.target_id) << k;
    EXPECT_EQ(b.seq, a.seq) << k;
    EXPECT_EQ(b.capture_time_ns - replayed[0].sample.capture_time_ns, a.capture_time_ns - live[0].sample.capture_time_ns) << k;
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(b.position_m[i], a.position_m[i]) << k;
    ones += a.target_id == 1 ? 1 : 0;
  }
  EXPECT_GE(ones, live.size() / 2 - 1);
  EXPECT_LE(ones, live.size() / 2 + 1);
}

// (c'') A log of the first format (no target_id column) replays as target 0.
TEST_F(VisionGateway, AnOldReplayLogIsTargetZero) {
  const std::string old = dir_ + "/old.csv";
  std::ofstream(old) << "capture_time_s,seq,x_m,y_m,z_m\n0.000,1,1.1,0.1,0.2\n0.050,2,1.1,0.2,0.2\n0.100,3,1.1,0.3,0.2\n";
  const size_t rep = start({"--source", "replay", "--replay", old, "--duration", "1"}, "replay.log");
  std::vector<Taken<gaze_msgs_TargetObservation>> got;
  collect_until_exit(rep, 20s, got);
  ASSERT_EQ(got.size(), 3u) << log_of(rep);
  const double y[] = {0.1, 0.2, 0.3};
  for (size_t k = 0; k < 3; ++k) {
    EXPECT_EQ(got[k].sample.target_id, 0u);
    EXPECT_EQ(got[k].sample.seq, k + 1);
    EXPECT_EQ(got[k].sample.position_m[1], y[k]);
  }
}

// (d) Start-up errors: a clear message and a non-zero exit, before any DDS traffic.
TEST_F(VisionGateway, BadSourceIsRefused) {
  const Command r = run_gateway({"--source", "webcam"}, dir_);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--source"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("webcam"), std::string::npos) << r.output;
}

// The stereo front end's start-up refusals (docs/VISION.md "Sources and what
// they refuse"): before DDS starts, exit 2, the cause named.
TEST_F(VisionGateway, CameraWithoutCamerasIsRefused) {
  const Command r = run_gateway({"--source", "camera"}, dir_);  // the shipped stereo.left_source is ""
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("stereo.left_source: empty"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, CamerasOfAnotherSizeThanTheCalibrationAreRefusedNamingBoth) {
  for (const char* side : {"left", "right"}) {
    std::filesystem::create_directories(dir_ + "/" + side);
    cv::imwrite(dir_ + "/" + side + "/f0.png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 90, 90)));
  }
  const Command r = run_gateway({"--source", "camera", "--left", dir_ + "/left", "--right", dir_ + "/right"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("320x240"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("640x480"), std::string::npos) << r.output;
}

// Real wide cameras (--wide with --source camera): the wide pair's keys are
// named when they are missing, and its cameras are checked like the narrow ones.
TEST_F(VisionGateway, WideCamerasWithoutTheirSourcesOrOfAnotherSizeAreRefused) {
  for (const char* side : {"left", "right", "wide_left"}) {
    std::filesystem::create_directories(dir_ + "/" + side);
    cv::imwrite(dir_ + "/" + side + "/f0.png", cv::Mat(480, 640, CV_8UC3, cv::Scalar(90, 90, 90)));
  }
  std::filesystem::create_directories(dir_ + "/wide_right");
  cv::imwrite(dir_ + "/wide_right/f0.png", cv::Mat(240, 320, CV_8UC3, cv::Scalar(90, 90, 90)));
  const std::vector<std::string> narrow = {"--source", "camera", "--wide", "--left", dir_ + "/left", "--right",
                                           dir_ + "/right"};
  Command r = run_gateway(narrow, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("stereo.wide_left_source: empty"), std::string::npos) << r.output;
  std::vector<std::string> both = narrow;
  both.insert(both.end(), {"--wide-left", dir_ + "/wide_left", "--wide-right", dir_ + "/wide_right"});
  r = run_gateway(both, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("wide pair: "), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("320x240"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, ACalibrationWithAMissingKeyIsRefusedNamingFileAndKey) {
  const std::string cal = dir_ + "/cal.yml";
  std::ofstream(cal) << "%YAML:1.0\n---\nimage_width: 640\nimage_height: 480\n"
                        "M1: !!opencv-matrix\n   rows: 3\n   cols: 3\n   dt: d\n   data: [ 500., 0., 320., 0., 500., 240., 0., 0., 1. ]\n";
  const std::string cfg = dir_ + "/gaze.yaml";
  std::ofstream(cfg) << "model:\n  urdf: " << GAZE_SOURCE_DIR << "/config/armar3_head_6dof.urdf\nstereo:\n  calibration: " << cal
                     << "\n";
  const Command r = run_gateway({"--config", cfg, "--source", "render"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(cfg + ": stereo.calibration: " + cal + ": D1"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, MissingReplayFileIsRefused) {
  const Command r = run_gateway({"--source", "replay", "--replay", dir_ + "/missing.csv"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(dir_ + "/missing.csv: cannot open the replay log"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, ReplayWithoutAFileIsRefused) {
  const Command r = run_gateway({"--source", "replay"}, dir_);  // the default config has replay_file: ""
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("--replay FILE"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, MalformedReplayLogNamesTheLine) {
  const std::string bad = dir_ + "/bad.csv";
  std::ofstream(bad) << "capture_time_s,seq,x_m,y_m,z_m\n0.0,1,1.1,0,0.1\n0.05,2,1.1,oops,0.1\n";
  const Command r = run_gateway({"--source", "replay", "--replay", bad}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find(bad + ":3: y_m"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, BadTrajectoryAndConfigAreRefused) {
  Command r = run_gateway({"--source", "sim", "--trajectory", dir_ + "/none.csv"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("none.csv"), std::string::npos) << r.output;
  r = run_gateway({"--config", dir_ + "/none.yaml"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("none.yaml"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, UnwritableRecordFileIsRefused) {
  const Command r = run_gateway({"--source", "sim", "--min-readers", "0", "--record", dir_ + "/no/such/dir/rec.csv"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("rec.csv: cannot create the record file"), std::string::npos) << r.output;
}

TEST_F(VisionGateway, UdpPortInUseIsRefused) {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  ASSERT_EQ(::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa), 0);
  socklen_t sl = sizeof sa;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &sl);
  const int port = ntohs(sa.sin_port);
  const Command r = run_gateway({"--source", "udp", "--udp-port", std::to_string(port)}, dir_);
  ::close(fd);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("cannot bind UDP 127.0.0.1:" + std::to_string(port)), std::string::npos) << r.output;
}

TEST_F(VisionGateway, HelpListsTheOptions) {
  const Command r = run_gateway({"--help"}, dir_);
  EXPECT_EQ(r.status, 0);
  for (const char* opt : {"--config", "--source", "--udp-port", "--trajectory", "--extra-target", "--seed", "--replay",
                          "--record", "--min-readers", "--duration", "--log-level"}) {
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  }
}

TEST_F(VisionGateway, BadExtraTargetIsRefused) {
  Command r = run_gateway({"--source", "sim", "--extra-target", "static", "--extra-target", dir_ + "/none.csv"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("none.csv"), std::string::npos) << r.output;
  r = run_gateway({"--source", "sim", "--extra-target", "point:-1,0,0"}, dir_);
  EXPECT_EQ(r.status, 2) << r.output;
  EXPECT_NE(r.output.find("point:-1,0,0"), std::string::npos) << r.output;
}

// ---- The sim source's targets, in this process (no DDS) ----

namespace {

gaze::SimCameraParams test_camera(uint64_t seed) {
  gaze::SimCameraParams c;
  c.seed = seed;
  c.dropout_probability = 0.1;  // dropouts drawn from the seed as well
  return c;
}

std::vector<gv::TimedObservation> run_source(gv::SimSource& src, double until_s) {
  std::vector<gv::TimedObservation> out;
  gv::TimedObservation o;
  for (int64_t t = 0; t <= static_cast<int64_t>(until_s * 1e9); t += kMs) {
    while (src.deliver(t, o)) out.push_back(o);
  }
  return out;
}

}  // namespace

TEST(SimSource, TargetZeroIsTheSameWithExtraTargets) {
  const Eigen::Vector3d p0(1.1, 0.2, 0.1);
  gv::SimSource alone(gaze::make_static_trajectory(p0), 0.5, test_camera(11));
  gv::SimSource with(gaze::make_static_trajectory(p0), 0.5, test_camera(11));
  EXPECT_EQ(with.add_target(gaze::make_static_trajectory(Eigen::Vector3d(1.3, -0.2, 0.0))), 1u);
  EXPECT_EQ(with.add_target(gaze::make_static_trajectory(Eigen::Vector3d(0.9, 0.0, 0.3))), 2u);
  EXPECT_EQ(with.targets(), 3u);
  EXPECT_EQ(with.camera(1).seed, 12u);
  EXPECT_EQ(with.camera(2).seed, 13u);
  const auto a = run_source(alone, 3.0);
  const auto b = run_source(with, 3.0);
  std::vector<gv::TimedObservation> b0;
  for (const auto& o : b) {
    if (o.target_id == 0) b0.push_back(o);
  }
  ASSERT_GE(a.size(), 40u);
  ASSERT_EQ(b0.size(), a.size());
  for (size_t k = 0; k < a.size(); ++k) {  // bit for bit
    EXPECT_EQ(b0[k].seq, a[k].seq);
    EXPECT_EQ(b0[k].capture_offset_ns, a[k].capture_offset_ns);
    for (size_t i = 0; i < 3; ++i) EXPECT_EQ(b0[k].position_m[i], a[k].position_m[i]);
  }
  EXPECT_EQ(alone.delivered(), a.size());
  EXPECT_EQ(with.delivered(), b.size());
}

TEST(SimSource, ExtraTargetsComeInOrderOfCaptureWithTheirOwnSeedAndTruth) {
  const Eigen::Vector3d p0(1.1, 0.2, 0.1), p1(1.3, -0.2, 0.0);
  gv::SimSource src(gaze::make_static_trajectory(p0), 0.5, test_camera(5));
  src.add_target(gaze::make_static_trajectory(p1));
  const auto all = run_source(src, 3.0);
  std::map<uint32_t, std::vector<gv::TimedObservation>> by_id;
  for (size_t k = 0; k < all.size(); ++k) {
    by_id[all[k].target_id].push_back(all[k]);
    if (k > 0) {
      EXPECT_TRUE(all[k].capture_offset_ns > all[k - 1].capture_offset_ns ||
                  (all[k].capture_offset_ns == all[k - 1].capture_offset_ns && all[k].target_id > all[k - 1].target_id))
          << "by capture time, then target id: " << k;
    }
  }
  ASSERT_EQ(by_id.size(), 2u);
  // 60 frames each in 3 s, about 10 % dropped, each target its own dropouts.
  for (auto& [id, v] : by_id) {
    EXPECT_GT(v.size(), 40u) << id;
    EXPECT_LT(v.size(), 60u) << id;
    for (size_t k = 1; k < v.size(); ++k) EXPECT_GT(v[k].seq, v[k - 1].seq) << id;
  }
  EXPECT_GT(src.dropped(), 0u);
  bool other_drops = by_id[0].size() != by_id[1].size();
  for (size_t k = 0; !other_drops && k < by_id[0].size(); ++k) other_drops = by_id[0][k].seq != by_id[1][k].seq;
  EXPECT_TRUE(other_drops) << "both targets dropped the same frames: the same seed?";
  // Near its own position; noise of its own.
  double mean_x1 = 0.0;
  for (const auto& o : by_id[1]) mean_x1 += o.position_m[0] / static_cast<double>(by_id[1].size());
  EXPECT_NEAR(mean_x1, p1.x(), 0.02);
  // Truth: every target, its own id and position.
  ASSERT_EQ(src.truth_targets(), 2u);
  std::array<double, 3> p{};
  EXPECT_EQ(src.truth(1500 * kMs, 0, p), 0u);
  EXPECT_EQ(p[1], p0.y());
  EXPECT_EQ(src.truth(1500 * kMs, 1, p), 1u);
  EXPECT_EQ(p[0], p1.x());
  EXPECT_EQ(p[1], p1.y());
  EXPECT_EQ(p[2], p1.z());
}

TEST(ReplaySourceTest, DeliversInOrderOfCaptureTime) {
  // Rows of two targets interleaved out of time order in the log: published by capture time.
  std::vector<gv::ReplayRow> rows = {{100 * kMs, 5, {1, 0, 0}, 0}, {50 * kMs, 1, {1, 0, 0}, 1}, {150 * kMs, 6, {1, 0, 0}, 0},
                                     {100 * kMs, 2, {1, 0, 0}, 1}};
  gv::ReplaySource src(rows, 0.040);
  EXPECT_EQ(src.truth_targets(), 0u);
  gv::TimedObservation o;
  EXPECT_FALSE(src.deliver(89 * kMs, o));
  ASSERT_TRUE(src.deliver(90 * kMs, o));
  EXPECT_EQ(o.target_id, 1u);
  EXPECT_EQ(o.seq, 1u);
  EXPECT_FALSE(src.deliver(139 * kMs, o));
  ASSERT_TRUE(src.deliver(140 * kMs, o));
  EXPECT_EQ(o.target_id, 0u);
  EXPECT_EQ(o.seq, 5u);
  ASSERT_TRUE(src.deliver(140 * kMs, o));
  EXPECT_EQ(o.target_id, 1u);
  EXPECT_EQ(o.seq, 2u);
  ASSERT_TRUE(src.deliver(190 * kMs, o));
  EXPECT_EQ(o.seq, 6u);
  EXPECT_TRUE(src.exhausted());
}
