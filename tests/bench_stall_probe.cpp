// The machine's own scheduling stalls, without DDS or any of our code: a
// bare clock_nanosleep(TIMER_ABSTIME) loop at PERIOD, optionally SCHED_FIFO,
// reporting how late it wakes. If this loop stalls, every periodic service
// on the machine does too (docs/BENCHMARKS.md, "The machine").
//   bench_stall_probe [PERIOD_MS=30] [SECONDS=30] [FIFO_PRIORITY=80, 0 = SCHED_OTHER]
#include <sched.h>
#include <time.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <vector>

int main(int argc, char** argv) {
  const double period_ms = argc > 1 ? std::atof(argv[1]) : 30.0;
  const double seconds = argc > 2 ? std::atof(argv[2]) : 30.0;
  const int prio = argc > 3 ? std::atoi(argv[3]) : 80;
  if (period_ms <= 0 || seconds <= 0) {
    std::fprintf(stderr, "usage: bench_stall_probe [PERIOD_MS] [SECONDS] [FIFO_PRIORITY]\n");
    return 2;
  }
  bool fifo = false;
  if (prio > 0) {
    sched_param sp{};
    sp.sched_priority = prio;
    fifo = sched_setscheduler(0, SCHED_FIFO, &sp) == 0;
  }
  const long period_ns = static_cast<long>(period_ms * 1e6);
  const long n = static_cast<long>(seconds * 1000.0 / period_ms);
  std::vector<double> late_ms;
  late_ms.reserve(static_cast<size_t>(n));
  timespec t{};
  clock_gettime(CLOCK_MONOTONIC, &t);
  for (long i = 0; i < n; ++i) {
    t.tv_nsec += period_ns;
    while (t.tv_nsec >= 1000000000L) {
      t.tv_nsec -= 1000000000L;
      ++t.tv_sec;
    }
    clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &t, nullptr);
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    late_ms.push_back(static_cast<double>((now.tv_sec - t.tv_sec) * 1000000000L + (now.tv_nsec - t.tv_nsec)) * 1e-6);
  }
  std::vector<double> s = late_ms;
  std::sort(s.begin(), s.end());
  auto pct = [&](double p) { return s[static_cast<size_t>(p * static_cast<double>(s.size() - 1))]; };
  auto above = [&](double ms) { return std::count_if(s.begin(), s.end(), [ms](double x) { return x > ms; }); };
  std::printf("%s, period %.1f ms, %ld wake-ups: lateness p50 %.3f ms, p99 %.3f ms, max %.3f ms; "
              "later than 1 ms: %ld, 5 ms: %ld, 15 ms: %ld, 45 ms: %ld\n",
              fifo ? "SCHED_FIFO" : "SCHED_OTHER", period_ms, n, pct(0.5), pct(0.99), s.back(), above(1), above(5),
              above(15), above(45));
  return 0;
}
