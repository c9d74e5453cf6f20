// The machine's own stalls during a chaos run (scripts/chaos.sh): the stall
// probe of the timing tests (tests/support/stall_probe.hpp: a SCHED_FIFO 99
// thread pinned to each CPU, above every product thread, so the chaos run's
// CPU hogs at normal priority do not show; a late wake-up is the machine not
// running that CPU) writes every wake-up later than THRESHOLD_MS as a line
// "end_realtime_ns late_ns" to FILE, once a second, until SIGTERM or SIGINT.
//   stall_watch FILE [THRESHOLD_MS=10]
#include "support/stall_probe.hpp"

#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <thread>

namespace {
volatile std::sig_atomic_t g_stop = 0;
void on_signal(int) { g_stop = 1; }
}  // namespace

int main(int argc, char** argv) {
  if (argc < 2 || argc > 3) {
    std::fprintf(stderr, "usage: stall_watch FILE [THRESHOLD_MS]\n");
    return 2;
  }
  const double threshold_ms = argc > 2 ? std::atof(argv[2]) : 10.0;
  if (!(threshold_ms > 0)) {
    std::fprintf(stderr, "stall_watch: THRESHOLD_MS must be > 0, got '%s'\n", argv[2]);
    return 2;
  }
  FILE* out = std::fopen(argv[1], "w");
  if (out == nullptr) {
    std::perror(argv[1]);
    return 2;
  }
  std::signal(SIGTERM, on_signal);
  std::signal(SIGINT, on_signal);
  gaze::testing::StallProbe probe(threshold_ms * 1e-3);
  size_t written = 0;
  while (true) {
    const bool last = g_stop != 0;
    for (const auto& [end_ns, late_ns] : probe.events_since(written)) {
      std::fprintf(out, "%lld %lld\n", static_cast<long long>(end_ns), static_cast<long long>(late_ns));
      ++written;
    }
    std::fflush(out);
    if (last) break;
    std::this_thread::sleep_for(std::chrono::seconds(1));
  }
  probe.stop();
  std::fclose(out);
  return 0;
}
