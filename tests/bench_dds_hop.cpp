// One DDS hop through the project's own layer (gaze::dds, the system's QoS
// and types), measured as ping/pong the way Cyclone's ddsperf measures, so
// that the two can be compared in the same run on the same machine
// (scripts/bench-dds.sh):
//   bench_dds_hop pong --type observation|command
//   bench_dds_hop ping --type observation|command --rate 100 --duration 10
// The ping side prints the one-way latency (round trip / 2) p50/p99/max [us].
// As ddsperf: the send instant travels as the sample's source timestamp,
// the pong echoes it in Cyclone's receive thread (listener), and the ping's
// listener stamps the reply's arrival against it. Nothing waits on a
// condition variable: an earlier version woke the ping thread from the
// listener, and that cross-CPU wake-up (not DDS) was 30-60 % of the figure.
#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <CLI/CLI.hpp>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <thread>
#include <vector>

namespace {

using gaze::dds::now_ns;

template <class T>
struct Side {
  gaze::dds::Writer<T>* writer = nullptr;
  std::vector<double> one_way_us;  ///< preallocated; written by the receive thread only
  std::atomic<size_t> received{0};
  T buf[8];
  dds_sample_info_t info[8];
};

// Pong: echo in the receive thread with the ping's timestamp (ddsperf's listener mode).
template <class T>
void echo(dds_entity_t reader, void* arg) {
  auto* side = static_cast<Side<T>*>(arg);
  void* ptrs[8];
  for (int i = 0; i < 8; ++i) ptrs[i] = &side->buf[i];
  const dds_return_t n = dds_take(reader, ptrs, side->info, 8, 8);
  for (int i = 0; i < n; ++i) {
    if (side->info[i].valid_data) side->writer->write_ts(side->buf[i], side->info[i].source_timestamp);
  }
}

// Ping: the reply's arrival against the send instant it carries, in the receive thread.
template <class T>
void arrive(dds_entity_t reader, void* arg) {
  auto* side = static_cast<Side<T>*>(arg);
  void* ptrs[8];
  for (int i = 0; i < 8; ++i) ptrs[i] = &side->buf[i];
  const dds_return_t n = dds_take(reader, ptrs, side->info, 8, 8);
  const int64_t t1 = dds_time();
  for (int i = 0; i < n; ++i) {
    if (!side->info[i].valid_data) continue;
    const size_t k = side->received.load(std::memory_order_relaxed);
    if (k < side->one_way_us.size()) {
      side->one_way_us[k] = static_cast<double>(t1 - side->info[i].source_timestamp) * 1e-3 / 2.0;
      side->received.store(k + 1, std::memory_order_release);
    }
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
  side.one_way_us.assign(static_cast<size_t>(rate_hz * duration_s) + 16, 0.0);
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
  const auto period = std::chrono::nanoseconds(static_cast<int64_t>(1e9 / rate_hz));
  auto next = std::chrono::steady_clock::now();
  const int64_t end = now_ns() + gaze::dds::seconds_to_ns(duration_s);
  long sent = 0;
  T s{};
  while (now_ns() < end && static_cast<size_t>(sent) < side.one_way_us.size()) {
    next += period;
    std::this_thread::sleep_until(next);
    w.write_ts(s, dds_time());
    ++sent;
  }
  std::this_thread::sleep_for(std::chrono::milliseconds(100));  // the last replies
  std::vector<double> one_way_us(side.one_way_us.begin(),
                                 side.one_way_us.begin() + static_cast<long>(side.received.load(std::memory_order_acquire)));
  const long lost = sent - static_cast<long>(one_way_us.size());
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
