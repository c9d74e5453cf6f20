// tap_delay: a user-space delay line between two TAP devices, for the robot
// network in namespaces (tests/netns/robot-net.sh `delay`; docs/NETWORK.md).
// This kernel has no sch_netem, so added latency is made here.
//
// What it does: opens (creating them if absent) two TAP devices by name
// (IFF_TAP | IFF_NO_PI, in the network namespace it runs in) and forwards
// every Ethernet frame read from one to the other, both ways, after a one-way
// delay: each frame is stamped on CLOCK_MONOTONIC when read and written out
// at stamp + d, d drawn uniformly from [delay - jitter, delay + jitter]
// (xorshift PRNG, --seed). The order of the frames of one direction is kept:
// a frame is never released before the one read before it (so with jitter
// the later of two close frames waits for the earlier one, as netem does
// without reordering). One thread, ppoll() with a nanosecond timeout on the
// next release; the frames wait in a ring per direction allocated at
// start-up (no allocation per frame). A frame that finds its ring full is
// read and dropped (counted). On SIGTERM or SIGINT it prints its counters
// and exits 0; SIGUSR1 prints them and goes on.
//
// Use (root or CAP_NET_ADMIN; robot-net.sh does all of this):
//   ip netns exec gaze-ID-bridge tap_delay --tap-a vision-tn --tap-b vision-tb --delay-ms 20 &
//   ip -n gaze-ID-bridge link set vision-tn master vision-d up   # the node's side
//   ip -n gaze-ID-bridge link set vision-tb master br0 up        # the bridge's side
// The devices are not persistent: they vanish when it exits.
//
// Limits: one-way delay and jitter only (no loss, duplication, reordering or
// rate limit: nftables and tc do loss and rate); frames up to kSlotBytes
// (larger ones are truncated by read(); the devices' MTU is 1500); the delay
// is as exact as this process is scheduled (--sched-fifo helps; a stall of
// the machine delays the frames queued meanwhile by as much, and the frames
// of a direction then leave in a burst); at most --ring frames in flight per
// direction (default 4096: 50 ms at 80 000 frames/s).
//
// Exit status: 0 after SIGTERM/SIGINT; 2 for a bad argument (with a message);
// 1 when a device cannot be opened or a read fails.
#include <fcntl.h>
#include <linux/if.h>
#include <linux/if_tun.h>
#include <poll.h>
#include <sched.h>
#include <signal.h>
#include <sys/ioctl.h>
#include <sys/mman.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cinttypes>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <memory>
#include <string>

namespace {

constexpr size_t kSlotBytes = 2048;  // an Ethernet frame of MTU 1500 is 1514 bytes (1518 tagged)

volatile sig_atomic_t g_stop = 0;
volatile sig_atomic_t g_report = 0;
void on_signal(int sig) {
  if (sig == SIGUSR1) {
    g_report = 1;
  } else {
    g_stop = 1;
  }
}

int64_t mono_ns() {
  timespec ts{};
  clock_gettime(CLOCK_MONOTONIC, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000 + ts.tv_nsec;
}

struct Options {
  std::string tap_a, tap_b;
  double delay_ms = -1, jitter_ms = 0;
  uint64_t seed = 1;
  size_t ring = 4096;
  int fifo = 0;
};

void usage(FILE* out) {
  std::fprintf(out,
               "usage: tap_delay --tap-a NAME --tap-b NAME --delay-ms MS [--jitter-ms MS] [--seed N] [--ring FRAMES]\n"
               "                 [--sched-fifo PRIO]\n"
               "Forwards every Ethernet frame between two TAP devices (created if absent, IFF_TAP | IFF_NO_PI, in this\n"
               "network namespace) after a one-way delay, both directions, order kept per direction.\n"
               "  --tap-a NAME, --tap-b NAME  the two devices (1-15 characters)\n"
               "  --delay-ms MS      one-way delay [ms], 0-10000\n"
               "  --jitter-ms MS     each frame's delay uniform in [delay - jitter, delay + jitter] [ms], 0-delay (default 0)\n"
               "  --seed N           seed of the jitter (default 1)\n"
               "  --ring FRAMES      frames in flight per direction, 16-1000000 (default 4096; more are dropped, counted)\n"
               "  --sched-fifo PRIO  run SCHED_FIFO at PRIO 1-99 with mlockall (default 0: stay SCHED_OTHER)\n"
               "  --help             this text\n"
               "Counters on SIGTERM/SIGINT (then exit 0) and on SIGUSR1.\n");
}

[[noreturn]] void bad(const std::string& why) {
  std::fprintf(stderr, "tap_delay: %s (--help for usage)\n", why.c_str());
  std::exit(2);
}

double number(const char* opt, const char* s, double lo, double hi) {
  char* end = nullptr;
  errno = 0;
  const double v = std::strtod(s, &end);
  if (errno != 0 || end == s || *end != '\0' || !(v >= lo && v <= hi)) {
    char b[96];
    std::snprintf(b, sizeof b, ": expected a number in [%g, %g], got '", lo, hi);
    bad(std::string(opt) + b + s + "'");
  }
  return v;
}

Options parse(int argc, char** argv) {
  Options o;
  bool have_delay = false;
  for (int i = 1; i < argc; ++i) {
    const std::string a = argv[i];
    if (a == "--help" || a == "-h") {
      usage(stdout);
      std::exit(0);
    }
    if (i + 1 >= argc) bad("unknown option or missing value: '" + a + "'");
    const char* v = argv[++i];
    if (a == "--tap-a" || a == "--tap-b") {
      const size_t n = std::strlen(v);
      if (n == 0 || n >= IFNAMSIZ || std::strchr(v, '/') || std::strchr(v, ' ')) bad(a + ": a device name of 1-15 characters, got '" + v + "'");
      (a == "--tap-a" ? o.tap_a : o.tap_b) = v;
    } else if (a == "--delay-ms") {
      o.delay_ms = number("--delay-ms", v, 0, 10000);
      have_delay = true;
    } else if (a == "--jitter-ms") {
      o.jitter_ms = number("--jitter-ms", v, 0, 10000);
    } else if (a == "--seed") {
      o.seed = static_cast<uint64_t>(number("--seed", v, 0, 9007199254740992.0));
    } else if (a == "--ring") {
      o.ring = static_cast<size_t>(number("--ring", v, 16, 1000000));
    } else if (a == "--sched-fifo") {
      o.fifo = static_cast<int>(number("--sched-fifo", v, 0, 99));
    } else {
      bad("unknown option '" + a + "'");
    }
  }
  if (o.tap_a.empty() || o.tap_b.empty()) bad("--tap-a and --tap-b are required");
  if (o.tap_a == o.tap_b) bad("--tap-a and --tap-b must differ");
  if (!have_delay) bad("--delay-ms is required");
  if (o.jitter_ms > o.delay_ms) bad("--jitter-ms must not exceed --delay-ms (a frame's delay is delay +- jitter)");
  return o;
}

int open_tap(const std::string& name) {
  const int fd = open("/dev/net/tun", O_RDWR | O_NONBLOCK | O_CLOEXEC);
  if (fd < 0) {
    std::fprintf(stderr, "tap_delay: /dev/net/tun: %s\n", std::strerror(errno));
    std::exit(1);
  }
  ifreq ifr{};
  ifr.ifr_flags = IFF_TAP | IFF_NO_PI;
  std::strncpy(ifr.ifr_name, name.c_str(), IFNAMSIZ - 1);
  if (ioctl(fd, TUNSETIFF, &ifr) < 0) {
    std::fprintf(stderr, "tap_delay: TAP device '%s': %s\n", name.c_str(), std::strerror(errno));
    std::exit(1);
  }
  return fd;
}

/// One direction: frames read from `in`, written to `out` when due.
struct Line {
  int in = -1, out = -1;
  const char* name = "";
  size_t cap = 0, head = 0, count = 0;  // ring of cap slots: head = oldest
  unsigned char* data = nullptr;        // cap * kSlotBytes
  uint32_t* len = nullptr;
  int64_t* due = nullptr;
  int64_t last_due = 0;
  uint64_t forwarded = 0, dropped_full = 0, write_errors = 0, bytes = 0;
};

uint64_t g_rng = 1;
uint64_t next_rand() {  // xorshift64*
  g_rng ^= g_rng >> 12;
  g_rng ^= g_rng << 25;
  g_rng ^= g_rng >> 27;
  return g_rng * 2685821657736338717ULL;
}

/// Reads every frame waiting on l.in into the ring; false on a read error.
bool drain(Line& l, int64_t delay_ns, int64_t jitter_ns, unsigned char* scratch) {
  for (;;) {
    const bool full = l.count == l.cap;
    unsigned char* slot = full ? scratch : l.data + ((l.head + l.count) % l.cap) * kSlotBytes;
    const ssize_t n = read(l.in, slot, kSlotBytes);
    if (n < 0) {
      if (errno == EAGAIN || errno == EINTR) return true;
      std::fprintf(stderr, "tap_delay: read (%s): %s\n", l.name, std::strerror(errno));
      return false;
    }
    if (n == 0) return true;
    if (full) {
      ++l.dropped_full;
      continue;
    }
    const int64_t now = mono_ns();
    int64_t d = delay_ns;
    if (jitter_ns > 0) d += static_cast<int64_t>(next_rand() % static_cast<uint64_t>(2 * jitter_ns + 1)) - jitter_ns;
    int64_t due = now + d;
    if (due < l.last_due) due = l.last_due;  // order kept within the direction
    l.last_due = due;
    const size_t i = (l.head + l.count) % l.cap;
    l.len[i] = static_cast<uint32_t>(n);
    l.due[i] = due;
    ++l.count;
  }
}

/// Writes every frame whose time has come.
void release(Line& l, int64_t now) {
  while (l.count > 0 && l.due[l.head] <= now) {
    const ssize_t w = write(l.out, l.data + l.head * kSlotBytes, l.len[l.head]);
    if (w == static_cast<ssize_t>(l.len[l.head])) {
      ++l.forwarded;
      l.bytes += l.len[l.head];
    } else {
      ++l.write_errors;  // the other device down (EIO) or its queue full: the frame is lost
    }
    l.head = (l.head + 1) % l.cap;
    --l.count;
  }
}

void report(const Line* lines, const Options& o) {
  for (int k = 0; k < 2; ++k) {
    const Line& l = lines[k];
    std::printf("tap_delay: %s: forwarded %" PRIu64 " frames (%" PRIu64 " bytes), dropped (ring full) %" PRIu64
                ", write errors %" PRIu64 ", in flight %zu\n",
                l.name, l.forwarded, l.bytes, l.dropped_full, l.write_errors, l.count);
  }
  std::printf("tap_delay: delay %.3f ms, jitter %.3f ms, ring %zu frames per direction\n", o.delay_ms, o.jitter_ms, o.ring);
  std::fflush(stdout);
}

}  // namespace

int main(int argc, char** argv) {
  const Options o = parse(argc, argv);
  g_rng = o.seed * 0x9E3779B97F4A7C15ULL + 0x2545F4914F6CDD1DULL;
  if (g_rng == 0) g_rng = 1;

  // Signals blocked except inside ppoll (no lost wake-up).
  sigset_t block, during_poll;
  sigemptyset(&block);
  sigaddset(&block, SIGTERM);
  sigaddset(&block, SIGINT);
  sigaddset(&block, SIGUSR1);
  sigprocmask(SIG_BLOCK, &block, &during_poll);
  sigdelset(&during_poll, SIGTERM);
  sigdelset(&during_poll, SIGINT);
  sigdelset(&during_poll, SIGUSR1);
  struct sigaction sa {};
  sa.sa_handler = on_signal;
  sigemptyset(&sa.sa_mask);
  for (int s : {SIGTERM, SIGINT, SIGUSR1}) sigaction(s, &sa, nullptr);

  // Everything allocated here, once.
  const size_t cap = o.ring;
  auto data = std::make_unique<unsigned char[]>(2 * cap * kSlotBytes);
  auto lens = std::make_unique<uint32_t[]>(2 * cap);
  auto dues = std::make_unique<int64_t[]>(2 * cap);
  auto scratch = std::make_unique<unsigned char[]>(kSlotBytes);
  const std::string name_ab = o.tap_a + " -> " + o.tap_b, name_ba = o.tap_b + " -> " + o.tap_a;

  const int fa = open_tap(o.tap_a);
  const int fb = open_tap(o.tap_b);
  Line lines[2];
  lines[0].in = fa;
  lines[0].out = fb;
  lines[0].name = name_ab.c_str();
  lines[1].in = fb;
  lines[1].out = fa;
  lines[1].name = name_ba.c_str();
  for (int k = 0; k < 2; ++k) {
    lines[k].cap = cap;
    lines[k].data = data.get() + static_cast<size_t>(k) * cap * kSlotBytes;
    lines[k].len = lens.get() + static_cast<size_t>(k) * cap;
    lines[k].due = dues.get() + static_cast<size_t>(k) * cap;
  }
  if (o.fifo > 0) {
    sched_param sp{};
    sp.sched_priority = o.fifo;
    if (sched_setscheduler(0, SCHED_FIFO, &sp) != 0) std::fprintf(stderr, "tap_delay: SCHED_FIFO %d: %s (going on)\n", o.fifo, std::strerror(errno));
  }
  if (o.fifo > 0 && mlockall(MCL_CURRENT | MCL_FUTURE) != 0) std::fprintf(stderr, "tap_delay: mlockall: %s (going on)\n", std::strerror(errno));
  // Touch the ring so that the first frames do not fault its pages in.
  std::memset(data.get(), 0, 2 * cap * kSlotBytes);
  std::printf("tap_delay: forwarding %s <-> %s, delay %.3f ms, jitter %.3f ms, ring %zu frames per direction\n", o.tap_a.c_str(),
              o.tap_b.c_str(), o.delay_ms, o.jitter_ms, cap);
  std::fflush(stdout);

  const auto delay_ns = static_cast<int64_t>(o.delay_ms * 1e6 + 0.5);
  const auto jitter_ns = static_cast<int64_t>(o.jitter_ms * 1e6 + 0.5);
  pollfd pfd[2] = {{fa, POLLIN, 0}, {fb, POLLIN, 0}};
  int rc = 0;
  while (!g_stop) {
    if (g_report) {
      g_report = 0;
      report(lines, o);
    }
    int64_t next = INT64_MAX;
    for (const Line& l : lines) {
      if (l.count > 0 && l.due[l.head] < next) next = l.due[l.head];
    }
    timespec to{};
    timespec* top = nullptr;
    if (next != INT64_MAX) {
      const int64_t wait = std::max<int64_t>(0, next - mono_ns());
      to.tv_sec = static_cast<time_t>(wait / 1000000000);
      to.tv_nsec = static_cast<long>(wait % 1000000000);
      top = &to;
    }
    const int n = ppoll(pfd, 2, top, &during_poll);
    if (n < 0 && errno != EINTR) {
      std::fprintf(stderr, "tap_delay: ppoll: %s\n", std::strerror(errno));
      rc = 1;
      break;
    }
    for (int k = 0; k < 2 && n > 0; ++k) {
      if (pfd[k].revents & (POLLERR | POLLNVAL)) {
        std::fprintf(stderr, "tap_delay: device %s: poll error\n", k == 0 ? o.tap_a.c_str() : o.tap_b.c_str());
        rc = 1;
        g_stop = 1;
      } else if ((pfd[k].revents & POLLIN) && !drain(lines[k], delay_ns, jitter_ns, scratch.get())) {
        rc = 1;
        g_stop = 1;
      }
    }
    const int64_t now = mono_ns();
    for (Line& l : lines) release(l, now);
  }
  report(lines, o);
  close(fa);
  close(fb);
  return rc;
}
