// Benchmark (not a test): does a flood of goals delay the 30 ms loop?
// Against a running servo_gateway + gaze_controller (+ vision_gateway), on
// the loopback configuration (scripts/bench-goal-flood.sh starts them):
// phase 1 without goals, phase 2 with a hostile client writing goals at
// --rate per second (a third valid look-ats that preempt each other, a third
// out of reach with the neck locked: the costliest validation, a third NaN).
// Per phase: the controller's wake-up lateness and compute time (from its
// status), missed cycles (gaps in the cycle counter), and the largest gap
// between commands as this process receives them (its own monotonic clock).
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <thread>
#include <vector>

namespace {

using Clock = std::chrono::steady_clock;

double pct(std::vector<double> v, double p) {
  if (v.empty()) return std::nan("");
  std::sort(v.begin(), v.end());
  return v[static_cast<size_t>(std::floor(p * static_cast<double>(v.size() - 1)))];
}

struct Phase {
  std::vector<double> lateness_us, compute_us;
  uint64_t cycles = 0, missed = 0, last_cycle = 0;
  double max_command_gap_ms = 0.0;
  uint64_t accepted0 = 0, rejected0 = 0, accepted1 = 0, rejected1 = 0;
  long goals_sent = 0;
};

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_goal_flood: the controller's loop timing without and with a flood of goals"};
  double phase_s = 10.0, rate_hz = 1000.0;
  std::string config = std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml";
  app.add_option("--phase", phase_s, "seconds per phase")->check(CLI::Range(1.0, 600.0));
  app.add_option("--rate", rate_hz, "goals per second in the flood")->check(CLI::Range(1.0, 100000.0));
  app.add_option("--config", config, "configuration (QoS)");
  CLI11_PARSE(app, argc, argv);
  try {
    const gaze::GazeConfig cfg = gaze::load_config(config);
    gaze::dds::require_cyclone_config(true);
    gaze::dds::Participant p("bench_goal_flood", cfg.services.dds.domain_id);
    const gaze::dds::SystemQos q = gaze::dds::system_qos(cfg);
    gaze::dds::QosSpec sq = q.status;
    sq.deadline_s = 0.0;
    gaze::dds::Reader<gaze_msgs_ControllerStatus> status(p, gaze::dds::topic::kStatus, sq);
    gaze::dds::QosSpec cq = q.command;
    cq.deadline_s = 0.0;
    gaze::dds::Reader<gaze_msgs_JointCommand> commands(p, gaze::dds::topic::kJointCommand, cq);
    gaze::dds::Writer<gaze_msgs_GazeGoal> goals(p, gaze::dds::topic::kGoal, q.goal);

    gaze_msgs_ControllerStatus st[64];
    dds_sample_info_t info[64];
    gaze_msgs_JointCommand cmd{};
    // Wait for the controller and its goal reader.
    const auto t_wait = Clock::now() + std::chrono::seconds(20);
    while ((goals.matched() == 0 || status.take(st, info, 64) == 0) && Clock::now() < t_wait) {
      std::this_thread::sleep_for(std::chrono::milliseconds(20));
    }
    if (goals.matched() == 0) {
      std::fprintf(stderr, "bench_goal_flood: no controller\n");
      return 4;
    }
    auto run_phase = [&](bool flood) {
      Phase ph;
      std::atomic<bool> stop{false};
      std::atomic<long> sent{0};
      std::thread flooder;
      if (flood) {
        flooder = std::thread([&] {
          const auto period = std::chrono::nanoseconds(static_cast<long>(1e9 / rate_hz));
          auto next = Clock::now();
          uint64_t seq = static_cast<uint64_t>(gaze::dds::now_ns() / 1000);
          const double nan = std::nan("");
          for (long k = 0; !stop; ++k) {
            gaze_msgs_GazeGoal g{};
            g.client_id = 4242;
            g.goal_seq = ++seq;
            g.mode = gaze_msgs_GOAL_LOOK_AT_POINT;
            g.point_m[0] = 1.0;
            switch (k % 3) {
              case 0: g.point_m[1] = (k % 6 == 0) ? 0.3 : -0.3; break;        // valid: preempts the last
              case 1: g.point_m[1] = 1.2; g.lock_mask = 0b001111; break;        // out of the eyes' reach
              case 2: g.point_m[2] = nan; break;                                // not finite
            }
            g.stamp_ns = gaze::dds::now_ns();
            if (goals.write(g)) ++sent;
            next += period;
            std::this_thread::sleep_until(next);
          }
        });
      }
      const auto end = Clock::now() + std::chrono::duration<double>(phase_s);
      auto last_cmd = Clock::time_point{};
      bool first = true;
      while (Clock::now() < end) {
        for (int n; (n = status.take(st, info, 64)) > 0;) {
          for (int i = 0; i < n; ++i) {
            const gaze_msgs_ControllerStatus& s = st[i];
            if (first) {
              ph.accepted0 = s.goals_accepted;
              ph.rejected0 = s.goals_rejected;
              first = false;
            } else if (s.cycle > ph.last_cycle + 1) {
              ph.missed += s.cycle - ph.last_cycle - 1;
            }
            ph.last_cycle = s.cycle;
            ph.accepted1 = s.goals_accepted;
            ph.rejected1 = s.goals_rejected;
            ++ph.cycles;
            ph.lateness_us.push_back(static_cast<double>(s.wake_time_ns - s.cycle_time_ns) * 1e-3);
            ph.compute_us.push_back(s.compute_time_us);
          }
        }
        if (commands.take_newest(cmd)) {
          const auto now = Clock::now();
          if (last_cmd != Clock::time_point{}) {
            ph.max_command_gap_ms = std::max(ph.max_command_gap_ms, std::chrono::duration<double, std::milli>(now - last_cmd).count());
          }
          last_cmd = now;
        }
        std::this_thread::sleep_for(std::chrono::milliseconds(1));
      }
      stop = true;
      if (flooder.joinable()) flooder.join();
      ph.goals_sent = sent;
      return ph;
    };
    const Phase quiet = run_phase(false);
    const Phase flood = run_phase(true);
    std::printf("| phase | cycles | missed | lateness p50 / p99 / max [us] | compute p50 / p99 / max [us] | "
                "largest command gap [ms] | goals sent / accepted / rejected |\n|---|---|---|---|---|---|---|\n");
    for (const auto* ph : {&quiet, &flood}) {
      std::printf("| %s | %llu | %llu | %.0f / %.0f / %.0f | %.1f / %.1f / %.1f | %.1f | %ld / %llu / %llu |\n",
                  ph == &quiet ? "no goals" : "flood", static_cast<unsigned long long>(ph->cycles),
                  static_cast<unsigned long long>(ph->missed), pct(ph->lateness_us, 0.5), pct(ph->lateness_us, 0.99),
                  pct(ph->lateness_us, 1.0), pct(ph->compute_us, 0.5), pct(ph->compute_us, 0.99), pct(ph->compute_us, 1.0),
                  ph->max_command_gap_ms, ph->goals_sent,
                  static_cast<unsigned long long>(ph->accepted1 - ph->accepted0),
                  static_cast<unsigned long long>(ph->rejected1 - ph->rejected0));
    }
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_goal_flood: %s\n", e.what());
    return 1;
  }
  return 0;
}
