// vision_gateway as the system runs it: the real executable as a child
// process on the loopback Cyclone configuration, test domain 42, a DDS reader
// in this process. UDP path (valid and malformed datagrams of every kind),
// sim path (rates, stamps, truth, noise), record -> replay, and start-up
// errors. Every child is stopped by PID; every test is bounded.
#include "support/process.hpp"
#include "wire.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <arpa/inet.h>
#include <array>
#include <cmath>
#include <cstdio>
#include <fstream>
#include <limits>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

namespace gv = gaze::vision;
namespace gd = gaze::dds;
using gaze::testing::ProcessGroup;
using namespace std::chrono_literals;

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

// Waits until pred() holds, draining nothing; false on timeout.
template <class Pred>
bool wait_until(Pred pred, std::chrono::milliseconds timeout) {
  const auto end = std::chrono::steady_clock::now() + timeout;
  while (std::chrono::steady_clock::now() < end) {
    if (pred()) return true;
    std::this_thread::sleep_for(5ms);
  }
  return pred();
}

int free_udp_port() {
  const int fd = ::socket(AF_INET, SOCK_DGRAM, 0);
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  sa.sin_port = 0;
  ::bind(fd, reinterpret_cast<sockaddr*>(&sa), sizeof sa);
  socklen_t sl = sizeof sa;
  ::getsockname(fd, reinterpret_cast<sockaddr*>(&sa), &sl);
  ::close(fd);
  return ntohs(sa.sin_port);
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
  explicit UdpSender(int port) : fd_(::socket(AF_INET, SOCK_DGRAM, 0)) {
    to_.sin_family = AF_INET;
    to_.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    to_.sin_port = htons(static_cast<uint16_t>(port));
  }
  ~UdpSender() { ::close(fd_); }
  void send(const uint8_t* data, size_t n) {
    ASSERT_EQ(::sendto(fd_, data, n, 0, reinterpret_cast<const sockaddr*>(&to_), sizeof to_), static_cast<ssize_t>(n));
    std::this_thread::sleep_for(2ms);  // keep the order obvious in the gateway's log
  }
  void send(const gv::WireObservation& o) {
    const auto b = gv::encode_observation(o);
    send(b.data(), b.size());
  }

 private:
  int fd_;
  sockaddr_in to_{};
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
    const auto e = gv::encode_observation(o);
    std::copy(e.begin(), e.begin() + static_cast<long>(std::min(len, e.size())), b.begin());
    tx.send(b.data(), b.size());
  };

  good(obs(1, 40, gv::kFlagRestart));
  raw(obs(2), 47);  // size x3
  raw(obs(2), 49);
  raw(obs(2), 0);
  {
    auto b = gv::encode_observation(obs(2));
    b[0] = 'X';  // magic
    tx.send(b.data(), b.size());
    b = gv::encode_observation(obs(2));
    b[4] = 2;  // version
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
  good(obs(5, 40));  // a gap is fine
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
                     "nan 2, range 1, behind 1, skew 2, seq 2, time 1)"),
            std::string::npos)
      << log;
  // Rate limit: one line per reason within the second, with its counts.
  for (const char* reason : {"wrong size", "bad magic", "unsupported version", "unknown flags", "unsupported frame",
                             "position not finite", "position out of range", "position behind the head",
                             "capture time too far from now", "sequence not increasing", "capture time went back"}) {
    EXPECT_EQ(count_of(log, std::string("rejected: ") + reason + ":"), 1u) << reason << "\n" << log;
  }
  EXPECT_NE(log.find("expected 48 bytes, got 47"), std::string::npos);
}

// (a') The stand-in sender's datagrams are all accepted.
TEST_F(VisionGateway, UdpAcceptsTheSenderTool) {
  const int port = free_udp_port();
  const size_t gw = start({"--source", "udp", "--udp-port", std::to_string(port), "--duration", "4"}, "gateway.log");
  ASSERT_TRUE(wait_for_health_state(gw, "udp")) << log_of(gw);
  const std::string cmd = std::string(VISION_UDP_SEND) + " --port " + std::to_string(port) + " --duration 1 --rate 20 --quiet";
  ASSERT_EQ(std::system(cmd.c_str()), 0);
  std::vector<Taken<gaze_msgs_TargetObservation>> got;
  wait_until([&] { drain(*observations_, got); return got.size() >= 20; }, 3000ms);
  ASSERT_EQ(got.size(), 20u) << log_of(gw);
  for (size_t k = 0; k < got.size(); ++k) EXPECT_EQ(got[k].sample.seq, k + 1);
  for (size_t k = 1; k < got.size(); ++k) {
    EXPECT_EQ(got[k].sample.capture_time_ns - got[k - 1].sample.capture_time_ns, 50 * kMs);
  }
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

// (d) Start-up errors: a clear message and a non-zero exit, before any DDS traffic.
TEST_F(VisionGateway, BadSourceIsRefused) {
  const Command r = run_gateway({"--source", "camera"}, dir_);
  EXPECT_NE(r.status, 0);
  EXPECT_NE(r.output.find("--source"), std::string::npos) << r.output;
  EXPECT_NE(r.output.find("camera"), std::string::npos) << r.output;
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
  for (const char* opt : {"--config", "--source", "--udp-port", "--trajectory", "--seed", "--replay", "--record",
                          "--min-readers", "--duration", "--log-level"}) {
    EXPECT_NE(r.output.find(opt), std::string::npos) << opt;
  }
}
