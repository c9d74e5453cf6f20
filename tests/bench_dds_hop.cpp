// One DDS hop through the project's own layer (gaze::dds, the system's QoS
// and types), measured as ping/pong like Cyclone's ddsperf so that the two
// can be compared in the same run on the same machine (scripts/bench-dds.sh):
//   bench_dds_hop pong --type observation|command
//   bench_dds_hop ping --type observation|command --rate 100 --duration 10
// The ping side prints the one-way latency (round trip / 2) p50/p99/max [us].
// Both sides work in Cyclone's receive thread (listener), as ddsperf does by
// default: the pong echoes at once, the ping stamps the reply's arrival.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <condition_variable>
#include <mutex>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

namespace {

using gaze::dds::now_ns;

template <class T>
struct Side {
  gaze::dds::Writer<T>* writer = nullptr;
  std::atomic<int64_t> received_ns{0};
  std::mutex m;
  std::condition_variable cv;
  T buf[8];
  dds_sample_info_t info[8];
};

// Pong: echo in the receive thread (no hand-off), as ddsperf's listener mode.
template <class T>
void echo(dds_entity_t reader, void* arg) {
  auto* side = static_cast<Side<T>*>(arg);
  void* ptrs[8];
  for (int i = 0; i < 8; ++i) ptrs[i] = &side->buf[i];
  const dds_return_t n = dds_take(reader, ptrs, side->info, 8, 8);
  for (int i = 0; i < n; ++i) {
    if (side->info[i].valid_data) side->writer->write(side->buf[i]);
  }
}

// Ping: stamp the reply's arrival in the receive thread.
template <class T>
void arrive(dds_entity_t reader, void* arg) {
  auto* side = static_cast<Side<T>*>(arg);
  void* ptrs[8];
  for (int i = 0; i < 8; ++i) ptrs[i] = &side->buf[i];
  const dds_return_t n = dds_take(reader, ptrs, side->info, 8, 8);
  if (n > 0) {
    side->received_ns.store(now_ns());
    std::lock_guard<std::mutex> lock(side->m);
    side->cv.notify_one();
  }
}

template <class T>
int run(bool ping, const gaze::dds::QosSpec& qos_in, double rate_hz, double duration_s, int domain) {
  gaze::dds::Participant p(ping ? "bench_ping" : "bench_pong", domain);
  gaze::dds::QosSpec qos = qos_in;
  qos.deadline_s = 0;  // the bench is not periodic at the system's rate
  qos.lifespan_s = 0;
  qos.liveliness_lease_s = 0;
  qos.exclusive_ownership = false;
  Side<T> side;
  gaze::dds::Writer<T> w(p, ping ? "bench/ping" : "bench/pong", qos);
  side.writer = &w;
  gaze::dds::Reader<T> r(p, ping ? "bench/pong" : "bench/ping", qos, ping ? arrive<T> : echo<T>, &side);
  if (!ping) {
    std::this_thread::sleep_for(std::chrono::duration<double>(duration_s));
    return 0;
  }
  // Wait for the pong to match both ways.
  for (int i = 0; i < 500 && (w.matched() < 1 || r.counters().matched.load() < 1); ++i) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(200));
  std::vector<double> one_way_us;
  one_way_us.reserve(static_cast<size_t>(rate_hz * duration_s) + 16);
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate_hz));
  auto next = std::chrono::steady_clock::now();
  const int64_t end = now_ns() + gaze::dds::seconds_to_ns(duration_s);
  long lost = 0;
  T s{};
  while (now_ns() < end) {
    next += period;
    std::this_thread::sleep_until(next);
    side.received_ns.store(0);
    const int64_t t0 = now_ns();
    w.write(s);
    // The reply is stamped in the receive thread; this thread only collects it.
    {
      std::unique_lock<std::mutex> lock(side.m);
      side.cv.wait_for(lock, std::chrono::milliseconds(50), [&] { return side.received_ns.load() != 0; });
    }
    const int64_t t1 = side.received_ns.load();
    if (t1 != 0) {
      one_way_us.push_back(static_cast<double>(t1 - t0) * 1e-3 / 2.0);
    } else {
      ++lost;
    }
  }
  std::sort(one_way_us.begin(), one_way_us.end());
  auto pct = [&](double q) {
    if (one_way_us.empty()) return 0.0;
    return one_way_us[std::min(one_way_us.size() - 1, static_cast<size_t>(q * static_cast<double>(one_way_us.size())))];
  };
  std::printf("size %zu B  samples %zu  lost %ld  one-way (rtt/2) p50 %.1f us  p99 %.1f us  max %.1f us\n", sizeof(T),
              one_way_us.size(), lost, pct(0.5), pct(0.99), one_way_us.empty() ? 0.0 : one_way_us.back());
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"bench_dds_hop: ping/pong latency of one DDS hop through the project's layer, types and QoS"};
  std::string role, type = "command", config = std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml";
  double rate = 100, duration = 10;
  app.add_option("role", role, "ping|pong")->required()->check(CLI::IsMember({"ping", "pong"}));
  app.add_option("--type", type, "observation|command (payload and QoS of that topic)")
      ->check(CLI::IsMember({"observation", "command"}))
      ->capture_default_str();
  app.add_option("--rate", rate, "pings per second")->capture_default_str();
  app.add_option("--duration", duration, "seconds")->capture_default_str();
  app.add_option("--config", config, "configuration (QoS)")->capture_default_str();
  CLI11_PARSE(app, argc, argv);
  try {
    gaze::dds::require_cyclone_config(true);
    const gaze::GazeConfig cfg = gaze::load_config(config);
    const gaze::dds::SystemQos q = gaze::dds::system_qos(cfg);
    const bool ping = role == "ping";
    if (type == "observation") return run<gaze_msgs_TargetObservation>(ping, q.observation, rate, duration, cfg.services.dds.domain_id);
    return run<gaze_msgs_JointCommand>(ping, q.command, rate, duration, cfg.services.dds.domain_id);
  } catch (const std::exception& e) {
    std::fprintf(stderr, "bench_dds_hop: %s\n", e.what());
    return 1;
  }
}
