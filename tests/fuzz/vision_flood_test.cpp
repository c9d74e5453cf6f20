// UDP flood of the real vision_gateway, built (like this test) with
// AddressSanitizer and UndefinedBehaviorSanitizer: at least 100,000 bad
// datagrams (random bytes, truncated and extended valid ones, mutated valid
// ones) with valid ones interleaved, sent on 127.0.0.1 as fast as the gateway
// takes them. Wire formats v1 and v2 mixed: the valid stream has 8 targets
// (target 0 in v1 and v2, the others in v2), which fill the gateway's table of
// 8, so that a mutant of another target id is refused as "targets". Asserts: the gateway stays alive, counts every bad datagram as
// rejected (per reason, in its exit log line and its health sample), publishes
// every valid one (read here from gaze/target_observation), drops nothing in
// the kernel, exits 0 on SIGTERM and logs no sanitizer report. A second case
// sends SIGTERM in the middle of an unpaced flood.
//
// The sender paces itself on the gateway's socket queue (/proc/net/udp), so
// that the kernel never drops a datagram and the counts must match exactly.
// Each mutated or random datagram is classified before it is sent with
// parse_observation on the gateway's expected state, at the two ends of the
// window in which the gateway can receive it: refused at both ends for the
// same reason, it is a bad one (counted per reason); accepted at both (a
// mutant that is still valid: -0.0, a jump in seq, a RESTART flag), it is a
// valid one and must be published bit for bit; otherwise it is not sent.
// A valid datagram of every target goes out at least every 0.5 s, so that the
// gateway's silence resync never applies and no target's book is given away. DDS domain 76 (GAZE_FLOOD_DOMAIN to change).
// GAZE_FLOOD_DATAGRAMS (default 100000) and GAZE_FLOOD_SEED (default 1) set
// the size and the random sequence.
#include "support/process.hpp"
#include "support/udp.hpp"
#include "support/wait.hpp"
#include "wire.hpp"

#include "gaze/config.hpp"
#include "gaze/dds/dds.hpp"
#include "gaze/dds/topics.hpp"

#include <gtest/gtest.h>

#include <algorithm>
#include <arpa/inet.h>
#include <array>
#include <atomic>
#include <cinttypes>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <netinet/in.h>
#include <random>
#include <regex>
#include <sstream>
#include <sys/socket.h>
#include <sys/wait.h>
#include <thread>
#include <unistd.h>

namespace gv = gaze::vision;
namespace gd = gaze::dds;
using gaze::testing::ProcessGroup;
using namespace std::chrono_literals;
using gaze::testing::free_udp_port;
using gaze::testing::wait_until;  // pred() polled every 5 ms

namespace {

constexpr int64_t kMsNs = 1000000LL;

uint64_t env_u64(const char* name, uint64_t fallback) {
  const char* v = std::getenv(name);
  return v && *v ? std::strtoull(v, nullptr, 10) : fallback;
}

// The kernel's view of the gateway's socket (bound to 127.0.0.1:port).
struct SocketQueue {
  bool found = false;
  uint64_t rx_queue_bytes = 0;
  uint64_t drops = 0;
};

SocketQueue socket_queue(int port) {
  SocketQueue q;
  std::ifstream in("/proc/net/udp");
  std::string line;
  std::getline(in, line);  // header
  char want[16];
  std::snprintf(want, sizeof want, "0100007F:%04X", static_cast<unsigned>(port));
  while (std::getline(in, line)) {
    std::istringstream ss(line);
    std::vector<std::string> f;
    for (std::string t; ss >> t;) f.push_back(t);
    // sl local rem st tx:rx tr:when retrnsmt uid timeout inode ref pointer drops
    if (f.size() < 13 || f[1] != want) continue;
    q.found = true;
    q.rx_queue_bytes = std::stoull(f[4].substr(f[4].find(':') + 1), nullptr, 16);
    q.drops = std::stoull(f.back());
  }
  return q;
}

using Sender = gaze::testing::UdpSender;

template <class T>
size_t drain(gd::Reader<T>& r, std::vector<T>& out) {
  T buf[64];
  dds_sample_info_t info[64];
  size_t total = 0;
  for (;;) {
    const int n = r.take(buf, info, 64);
    for (int i = 0; i < n; ++i) out.push_back(buf[i]);
    total += static_cast<size_t>(std::max(n, 0));
    if (n < 64) break;
  }
  return total;
}

// The datagram generator: the gateway's expected WireState, the valid
// stream, and the bad datagrams of the three kinds. The valid stream has
// kTargets.size() = 8 targets (target 0 in v1 and v2 datagrams, the others in
// v2), each refreshed at least every 0.5 s, so that the gateway's table stays
// full: a mutant of another target id is refused as "targets".
class Flood {
 public:
  static constexpr std::array<uint32_t, 8> kTargets{0, 1, 2, 3, 7, 42, 1000, 0xffffffffu};
  static_assert(kTargets.size() == gv::kMaxTargetsPerSender);

  Flood(uint64_t seed, gv::WireLimits limits) : rng_(seed), limits_(limits) {}

  // The next valid datagram of `target` (seq + 1, captured 40 ms ago, not
  // before its last one; after seq 2^64 - 1 a restart at 1); the expected
  // state advances as the gateway's will.
  std::vector<uint8_t> next_valid(int64_t now_ns, uint32_t target) {
    gv::WireObservation o = base(now_ns, target, version_for(target));
    o.flags = state_.find(target) == nullptr || o.seq == 0 ? gv::kFlagRestart : 0;
    if (o.seq == 0) o.seq = 1;
    const gv::Datagram b = gv::encode_observation(o);
    std::vector<uint8_t> out(b.begin(), b.end());
    EXPECT_TRUE(commit(out, now_ns));
    ++value_;
    return out;
  }
  // The target whose last valid datagram is the oldest, if older than max_age_ns.
  bool due(int64_t now_ns, int64_t max_age_ns, uint32_t& target) const {
    size_t oldest = 0;
    for (size_t i = 1; i < kTargets.size(); ++i) {
      if (last_valid_ns_[i] < last_valid_ns_[oldest]) oldest = i;
    }
    target = kTargets[oldest];
    return now_ns - last_valid_ns_[oldest] > max_age_ns;
  }
  uint32_t any_target() { return kTargets[uniform(0, kTargets.size() - 1)]; }

  enum class Kind { kRandom, kResized, kMutated };
  enum class Verdict { kBad, kValid, kUnsure };
  // A datagram of `kind`. kBad: `why` is the reason the gateway will give;
  // kValid (a mutant that is still valid): the expected state has advanced;
  // kUnsure: not to be sent.
  Verdict next(Kind kind, int64_t now_ns, std::vector<uint8_t>& out, gv::RejectReason& why) {
    switch (kind) {
      case Kind::kRandom: random_bytes(out); break;
      case Kind::kResized: resized(now_ns, out); break;
      case Kind::kMutated: mutated(now_ns, out); break;
    }
    // The gateway parses it at some instant in [now - 2 ms, now + 400 ms]
    // (the sender waits for an empty queue before it makes the next batch).
    // The window is narrower than the skew window (1 s): a capture time
    // refused at both ends is refused in between. With a valid datagram of
    // every target at most 0.5 s before, the gateway's silence of any target
    // stays under 0.9 s < 1 s: no silence resync, no book given away.
    gv::WireState s1 = state_, s2 = state_;
    const gv::ParseResult early = gv::parse_observation(out.data(), out.size(), limits_, s1, now_ns - 2 * kMsNs);
    const gv::ParseResult late = gv::parse_observation(out.data(), out.size(), limits_, s2, now_ns + 400 * kMsNs);
    if (early.reason != late.reason || early.resynced != late.resynced) return Verdict::kUnsure;
    if (early.accepted()) {
      EXPECT_TRUE(commit(out, now_ns));
      return Verdict::kValid;
    }
    why = early.reason;
    return Verdict::kBad;
  }

  /// What the gateway must publish, in order.
  const std::vector<gv::WireObservation>& valid() const { return valid_; }
  uint64_t resyncs() const { return resyncs_; }
  uint64_t valid_v1() const { return valid_v1_; }
  std::mt19937_64& rng() { return rng_; }

 private:
  bool commit(const std::vector<uint8_t>& b, int64_t now_ns) {
    const gv::ParseResult r = gv::parse_observation(b.data(), b.size(), limits_, state_, now_ns);
    if (!r.accepted()) return false;
    valid_.push_back(r.obs);
    if (r.resynced) ++resyncs_;
    if (r.obs.version == gv::kWireVersion1) ++valid_v1_;
    for (size_t i = 0; i < kTargets.size(); ++i) {
      if (kTargets[i] == r.obs.target_id) last_valid_ns_[i] = now_ns;
    }
    return true;
  }

  // Target 0 in either version, the others in v2.
  uint8_t version_for(uint32_t target) {
    return target == 0 && uniform(0, 1) == 0 ? gv::kWireVersion1 : gv::kWireVersion2;
  }

  gv::WireObservation base(int64_t now_ns, uint32_t target, uint8_t version) const {
    gv::WireObservation o;
    o.version = version;
    o.target_id = target;
    const gv::TargetBook* b = state_.find(target);
    o.seq = b ? b->last_seq + 1 : 1;
    o.capture_time_ns = std::max(now_ns - 40 * kMsNs, b ? b->last_capture_ns : 0);
    const double a = 0.01 * static_cast<double>(value_);
    o.position_m = {1.1, 0.3 * std::cos(a), 0.15 + 0.3 * std::sin(a)};
    return o;
  }
  gv::WireObservation any_base(int64_t now_ns) {
    const uint32_t target = any_target();
    return base(now_ns, target, version_for(target));
  }
  size_t uniform(size_t lo, size_t hi) { return std::uniform_int_distribution<size_t>(lo, hi)(rng_); }
  uint8_t byte() { return static_cast<uint8_t>(uniform(0, 255)); }

  void random_bytes(std::vector<uint8_t>& out) {
    // Half of them of a valid size (48 or 52); a third of those behind a valid magic and the version of that size.
    const size_t pick = uniform(0, 3);
    const size_t len = pick == 0 ? gv::kDatagramSizeV1 : pick == 1 ? gv::kDatagramSizeV2 : uniform(0, 100);
    out.resize(len);
    for (auto& b : out) b = byte();
    if ((len == gv::kDatagramSizeV1 || len == gv::kDatagramSizeV2) && uniform(0, 2) == 0) {
      std::memcpy(out.data(), len == gv::kDatagramSizeV1 ? "GZOB\x01" : "GZOB\x02", 5);
    }
  }

  void resized(int64_t now_ns, std::vector<uint8_t>& out) {
    const gv::Datagram b = gv::encode_observation(any_base(now_ns));
    size_t len = 0;
    const size_t pick = uniform(0, 999);
    if (pick < 500) {
      len = uniform(0, b.size() - 1);  // truncated (a v2 cut to 48 bytes too)
    } else if (pick < 998) {
      len = uniform(b.size() + 1, 300);  // extended (a v1 grown to 52 bytes too)
    } else {
      len = uniform(1000, 65507);  // up to the largest UDP/IPv4 payload
    }
    out.assign(len, 0);
    std::memcpy(out.data(), b.data(), std::min(len, b.size()));
    for (size_t i = b.size(); i < len; ++i) out[i] = byte();
  }

  void mutated(int64_t now_ns, std::vector<uint8_t>& out) {
    const gv::WireObservation o = any_base(now_ns);
    const gv::Datagram b = gv::encode_observation(o);
    out.assign(b.begin(), b.end());
    const size_t n = uniform(1, 4);
    const gv::TargetBook* book = state_.find(o.target_id);
    const gv::TargetBook none;
    for (size_t k = 0; k < n; ++k) mutate_once(now_ns, book ? *book : none, out);
  }

  template <class T>
  void put(std::vector<uint8_t>& d, size_t at, T v) {
    std::memcpy(d.data() + at, &v, sizeof v);  // little-endian host, as the wire
  }

  void mutate_once(int64_t now_ns, const gv::TargetBook& book, std::vector<uint8_t>& d) {
    static constexpr uint8_t kBytes[] = {0x00, 0x01, 0x02, 0x7f, 0x80, 0xfe, 0xff};
    const double nan = std::numeric_limits<double>::quiet_NaN(), inf = std::numeric_limits<double>::infinity();
    const double kDoubles[] = {nan, -nan, inf, -inf, 0.0, -0.0, 1e308, -1e308, std::numeric_limits<double>::denorm_min(),
                               5.0000001, 4.9999999, -1.0, 1e-300, 100.0};
    switch (uniform(0, 7)) {
      case 0: {  // one bit
        const size_t bit = uniform(0, d.size() * 8 - 1);
        d[bit / 8] = static_cast<uint8_t>(d[bit / 8] ^ (1u << (bit % 8)));
        break;
      }
      case 1: d[uniform(0, d.size() - 1)] = byte(); break;
      case 2: d[uniform(0, d.size() - 1)] = kBytes[uniform(0, std::size(kBytes) - 1)]; break;
      case 3: {  // a coordinate
        put(d, 24 + 8 * uniform(0, 2), kDoubles[uniform(0, std::size(kDoubles) - 1)]);
        break;
      }
      case 4: {  // the capture time
        const int64_t kTimes[] = {0, std::numeric_limits<int64_t>::min(), std::numeric_limits<int64_t>::max(),
                                  now_ns + 600 * kMsNs, now_ns - 600 * kMsNs, now_ns + 10000 * kMsNs,
                                  book.last_capture_ns - 1, -now_ns};
        put(d, 16, kTimes[uniform(0, std::size(kTimes) - 1)]);
        break;
      }
      case 5: {  // the sequence number
        const uint64_t kSeqs[] = {0, book.last_seq, book.last_seq - 1, std::numeric_limits<uint64_t>::max(), rng_()};
        put(d, 8, kSeqs[uniform(0, std::size(kSeqs) - 1)]);
        break;
      }
      case 6: {  // the target id (v2): another of the eight (its own book), a ninth, an extreme
        if (d.size() != gv::kDatagramSizeV2) break;
        const uint32_t kIds[] = {any_target(), any_target(), 4, 0, 0xfffffffeu, static_cast<uint32_t>(rng_())};
        put(d, 48, kIds[uniform(0, std::size(kIds) - 1)]);
        break;
      }
      default: {  // a header field: magic, version, flags, frame
        const size_t at = uniform(0, 7);
        d[at] = static_cast<uint8_t>(d[at] + 1 + uniform(0, 254));
        break;
      }
    }
  }

  std::mt19937_64 rng_;
  gv::WireLimits limits_;
  gv::WireState state_;
  std::array<int64_t, kTargets.size()> last_valid_ns_{};  // sender's clock of each target's last valid datagram
  std::vector<gv::WireObservation> valid_;
  uint64_t resyncs_ = 0;
  uint64_t valid_v1_ = 0;
  uint64_t value_ = 0;
};

// "UDP datagrams: A accepted (R resyncs), X rejected (size n, magic n, ...)" of the gateway's exit.
struct ExitCounts {
  bool found = false;
  uint64_t accepted = 0, resyncs = 0, rejected = 0;
  std::array<uint64_t, gv::kRejectReasonCount> per_reason{};
};

ExitCounts exit_counts(const std::string& log) {
  ExitCounts c;
  std::smatch m;
  const std::regex line(R"(UDP datagrams: (\d+) accepted \((\d+) resyncs\), (\d+) rejected \(([^)]*)\))");
  if (!std::regex_search(log, m, line)) return c;
  c.found = true;
  c.accepted = std::stoull(m[1]);
  c.resyncs = std::stoull(m[2]);
  c.rejected = std::stoull(m[3]);
  const std::string list = m[4];
  for (size_t i = 1; i < gv::kRejectReasonCount; ++i) {
    std::smatch n;
    const std::regex one(std::string("(^|, )") + gv::short_name(static_cast<gv::RejectReason>(i)) + " (\\d+)");
    if (std::regex_search(list, n, one)) c.per_reason[i] = std::stoull(n[2]);
  }
  return c;
}

// Lines a sanitizer writes when it finds something.
std::vector<std::string> sanitizer_reports(const std::string& log) {
  std::vector<std::string> found;
  std::istringstream in(log);
  for (std::string l; std::getline(in, l);) {
    for (const char* s : {"AddressSanitizer", "LeakSanitizer", "UndefinedBehaviorSanitizer", "runtime error:", "SUMMARY: "}) {
      if (l.find(s) != std::string::npos) {
        found.push_back(l);
        break;
      }
    }
  }
  return found;
}

}  // namespace

TEST(VisionFlood, GatewaySurvivesAndCountsEveryBadDatagram) {
  const auto domain = static_cast<int>(env_u64("GAZE_FLOOD_DOMAIN", 76));
  const uint64_t n_bad = env_u64("GAZE_FLOOD_DATAGRAMS", 100000);
  const uint64_t seed = env_u64("GAZE_FLOOD_SEED", 1);
  gaze::testing::use_loopback_domain(domain);
  // The gateway inherits these (unless the caller set its own): report and stop.
  setenv("ASAN_OPTIONS", "detect_leaks=1:halt_on_error=1:abort_on_error=0:print_summary=1", 0);
  setenv("UBSAN_OPTIONS", "halt_on_error=1:print_stacktrace=1:print_summary=1", 0);

  const gaze::GazeConfig config = gaze::load_config(gaze::testing::source_dir() + "/config/gaze.yaml");
  const gd::SystemQos qos = gd::system_qos(config);
  gd::Participant participant("vision_flood_test", config.services.dds.domain_id);
  gd::QosSpec obs_qos = qos.observation;
  obs_qos.history_depth = 1024;  // this test drains between batches; never lose a sample to the history
  gd::Reader<gaze_msgs_TargetObservation> observations(participant, gd::topic::kObservation, obs_qos);
  gd::Reader<gaze_msgs_ServiceHealth> health(participant, gd::topic::kHealth, qos.health);

  const std::string dir = gaze::testing::test_dir("vision_flood_test");
  const std::string log_path = dir + "/gateway.log";
  const int port = free_udp_port();
  ProcessGroup procs;
  const size_t gw = procs.start("vision_gateway", {VISION_GATEWAY, "--source", "udp", "--udp-port", std::to_string(port)},
                                log_path);
  const auto pid = static_cast<uint32_t>(procs.child(gw).pid);
  auto log = [&] { return ProcessGroup::read_file(log_path); };

  std::vector<gaze_msgs_ServiceHealth> hs;
  auto newest_health = [&](gaze_msgs_ServiceHealth& out) {
    drain(health, hs);
    bool got = false;
    for (const auto& h : hs) {
      if (h.instance_id == pid && std::string(h.service) == "vision_gateway") {
        out = h;
        got = true;
      }
    }
    return got;
  };
  gaze_msgs_ServiceHealth h{};
  ASSERT_TRUE(wait_until([&] { return newest_health(h) && std::string(h.state).rfind("udp", 0) == 0; }, 30s))
      << "the gateway did not start receiving\n" << log();

  gv::WireLimits limits;
  limits.max_range_m = config.services.vision.max_range_m;
  limits.max_clock_skew_s = config.services.vision.max_clock_skew_s;
  Flood flood(seed, limits);
  Sender tx(port);
  std::vector<gaze_msgs_TargetObservation> got;
  gv::WireCounters expected;  // per reason, as the gateway must count them
  uint64_t sent_bad = 0, sent_valid = 0, mutants_valid = 0, not_sent = 0, sent_bytes = 0, waits = 0;
  std::array<uint64_t, 3> by_kind{};

  // Waits until the gateway has taken every queued datagram (bounded).
  auto wait_drained = [&] {
    ++waits;
    const auto end = std::chrono::steady_clock::now() + 10s;
    for (;;) {
      const SocketQueue q = socket_queue(port);
      if (q.found && q.rx_queue_bytes == 0) return true;
      if (!q.found || std::chrono::steady_clock::now() > end) return false;
      std::this_thread::sleep_for(50us);
    }
  };
  std::vector<uint8_t> d;
  size_t in_batch = 0;
  // Small datagrams in batches of 64 (<= 64 x ~1.3 KB of kernel memory), large
  // ones alone. The wait comes before a datagram is made (its time window
  // starts when it is made), except before a large one: only its size counts.
  auto pace = [&] {
    ASSERT_TRUE(wait_drained()) << "the gateway stopped taking datagrams\n" << log();
    in_batch = 0;
    drain(observations, got);
  };
  auto send = [&](const std::vector<uint8_t>& b) {
    const bool large = b.size() > 1500;
    if (large && in_batch > 0) pace();
    ASSERT_TRUE(tx.send(b.data(), b.size())) << std::strerror(errno);
    sent_bytes += b.size();
    in_batch = large ? 64 : in_batch + 1;
  };
  auto send_valid = [&](uint32_t target) {
    send(flood.next_valid(gd::now_ns(), target));
    ++sent_valid;
  };

  const auto t0 = std::chrono::steady_clock::now();
  for (uint32_t target : Flood::kTargets) send_valid(target);  // the table full from the start
  while (sent_bad < n_bad) {
    if (in_batch >= 64) pace();
    if (::testing::Test::HasFatalFailure()) return;
    const int64_t now = gd::now_ns();
    uint32_t target = 0;
    if (flood.due(now, 500 * kMsNs, target)) {  // every target at least every 0.5 s
      send_valid(target);
      continue;
    }
    if (flood.rng()() % 10 == 0) {
      send_valid(flood.any_target());
      continue;
    }
    const uint64_t r = flood.rng()() % 100;
    const Flood::Kind kind = r < 30 ? Flood::Kind::kRandom : r < 55 ? Flood::Kind::kResized : Flood::Kind::kMutated;
    gv::RejectReason why{};
    const Flood::Verdict v = flood.next(kind, now, d, why);
    if (v == Flood::Verdict::kUnsure) {
      ++not_sent;
      continue;
    }
    send(d);
    if (v == Flood::Verdict::kValid) {
      ++sent_valid;
      ++mutants_valid;
      continue;
    }
    gv::ParseResult as_counted;
    as_counted.reason = why;
    expected.count(as_counted);
    ++by_kind[static_cast<size_t>(kind)];
    ++sent_bad;
  }
  if (::testing::Test::HasFatalFailure()) return;
  ASSERT_TRUE(wait_drained()) << log();
  const double flood_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  // Every valid datagram published, in order, and nothing else.
  wait_until([&] { drain(observations, got); return got.size() >= sent_valid; }, 5s);
  std::this_thread::sleep_for(200ms);
  drain(observations, got);
  EXPECT_EQ(got.size(), sent_valid);
  const auto& valid = flood.valid();
  ASSERT_EQ(valid.size(), sent_valid);
  for (size_t k = 0; k < std::min(got.size(), valid.size()); ++k) {
    const gaze_msgs_TargetObservation& s = got[k];
    const gv::WireObservation& e = valid[k];
    // Bit for bit (memcmp: -0.0 and denormals too).
    if (s.target_id != e.target_id || s.seq != e.seq || s.capture_time_ns != e.capture_time_ns ||
        s.frame_id != e.frame_id || std::memcmp(s.position_m, e.position_m.data(), sizeof s.position_m) != 0 ||
        s.source != gaze_msgs_SOURCE_UDP) {
      ADD_FAILURE() << "sample " << k << ": expected target " << e.target_id << " seq " << e.seq << " captured "
                    << e.capture_time_ns << " at (" << e.position_m[0] << ", " << e.position_m[1] << ", "
                    << e.position_m[2] << "), got target " << s.target_id << " seq " << s.seq << " captured "
                    << s.capture_time_ns << " at (" << s.position_m[0] << ", " << s.position_m[1] << ", "
                    << s.position_m[2] << ")";
      break;
    }
  }

  // The health sample counts the same (published once per second).
  const bool health_ok = wait_until(
      [&] {
        return newest_health(h) && h.n_topics >= 1 && h.topics[0].rejected == sent_bad && h.topics[0].samples == sent_valid;
      },
      5s);
  EXPECT_TRUE(health_ok) << "health: expected rejected " << sent_bad << " and samples " << sent_valid << ", got "
                         << (h.n_topics >= 1 ? h.topics[0].rejected : 0) << " and "
                         << (h.n_topics >= 1 ? h.topics[0].samples : 0) << " (" << h.state << ")";

  const SocketQueue q = socket_queue(port);
  EXPECT_TRUE(q.found);
  EXPECT_EQ(q.drops, 0u) << "the kernel dropped datagrams: the pacing is wrong, the counts cannot match";

  ASSERT_TRUE(procs.alive(gw)) << "the gateway died under the flood\n" << log();
  const auto t_stop = std::chrono::steady_clock::now();
  const int st = procs.stop(gw, 10000ms);
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t_stop).count();
  const std::string text = log();
  ASSERT_TRUE(WIFEXITED(st)) << "wait status " << st << "\n" << text.substr(text.size() > 8000 ? text.size() - 8000 : 0);
  EXPECT_EQ(WEXITSTATUS(st), 0) << text.substr(text.size() > 8000 ? text.size() - 8000 : 0);
  const std::vector<std::string> reports = sanitizer_reports(text);
  EXPECT_TRUE(reports.empty()) << reports.size() << " sanitizer line(s), the first: " << reports.front();

  const ExitCounts c = exit_counts(text);
  ASSERT_TRUE(c.found) << "no 'UDP datagrams:' line in the gateway's log";
  EXPECT_EQ(c.accepted, sent_valid);
  EXPECT_EQ(c.resyncs, flood.resyncs());
  EXPECT_EQ(c.rejected, sent_bad);
  std::string per_reason;
  for (size_t i = 1; i < gv::kRejectReasonCount; ++i) {
    const char* name = gv::short_name(static_cast<gv::RejectReason>(i));
    EXPECT_EQ(c.per_reason[i], expected.rejected[i]) << name;
    per_reason += std::string(i > 1 ? ", " : "") + name + " " + std::to_string(c.per_reason[i]);
  }
  // Both versions in the valid stream, and the table-full refusal reached.
  EXPECT_GT(flood.valid_v1(), 0u);
  EXPECT_LT(flood.valid_v1(), sent_valid);
  if (n_bad >= 10000) {
    EXPECT_GT(expected.rejected[static_cast<size_t>(gv::RejectReason::kTooManyTargets)], 0u);
  }

  std::printf("flood: %" PRIu64 " bad datagrams sent (random %" PRIu64 ", truncated/extended %" PRIu64 ", mutated %" PRIu64
              "; %" PRIu64 " candidates not sure, not sent) and %" PRIu64 " valid (%" PRIu64 " of them mutants still valid; %" PRIu64
              " v1, the rest v2, %zu targets), %.1f MB, in %.2f s (%.0f datagrams/s, "
              "%" PRIu64 " queue waits)\n",
              sent_bad, by_kind[0], by_kind[1], by_kind[2], not_sent, sent_valid, mutants_valid, flood.valid_v1(),
              Flood::kTargets.size(), static_cast<double>(sent_bytes) * 1e-6,
              flood_s, static_cast<double>(sent_bad + sent_valid) / flood_s, waits);
  std::printf("flood: gateway rejected %" PRIu64 " (%s), accepted %" PRIu64 ", %" PRIu64 " resyncs; %zu observations received here; "
              "kernel drops %" PRIu64 "; exit status %d after SIGTERM in %.2f s; %zu sanitizer reports\n",
              c.rejected, per_reason.c_str(), c.accepted, c.resyncs, got.size(), q.drops,
              WIFEXITED(st) ? WEXITSTATUS(st) : -1, stop_s, reports.size());
}

// SIGTERM in the middle of an unpaced flood of junk (the kernel drops what
// does not fit; nothing is counted here): the gateway stops promptly, exits 0,
// logs its counts and no sanitizer report.
TEST(VisionFlood, SigtermDuringAFloodExitsCleanly) {
  gaze::testing::use_loopback_domain(static_cast<int>(env_u64("GAZE_FLOOD_DOMAIN", 76)));
  setenv("ASAN_OPTIONS", "detect_leaks=1:halt_on_error=1:abort_on_error=0:print_summary=1", 0);
  setenv("UBSAN_OPTIONS", "halt_on_error=1:print_stacktrace=1:print_summary=1", 0);
  const std::string dir = gaze::testing::test_dir("vision_flood_test_sigterm");
  const std::string log_path = dir + "/gateway.log";
  const int port = free_udp_port();
  ProcessGroup procs;
  const size_t gw = procs.start(
      "vision_gateway", {VISION_GATEWAY, "--source", "udp", "--udp-port", std::to_string(port), "--min-readers", "0"}, log_path);
  ASSERT_TRUE(wait_until([&] { return ProcessGroup::read_file(log_path).find("receiving observation datagrams") != std::string::npos; },
                         30s))
      << ProcessGroup::read_file(log_path);

  std::atomic<bool> stop{false};
  std::atomic<uint64_t> sent{0};
  std::thread junk([&] {
    Sender tx(port);
    std::mt19937_64 rng(env_u64("GAZE_FLOOD_SEED", 1) + 1);
    std::vector<uint8_t> b;
    while (!stop.load()) {
      const uint64_t pick = rng() % 4;
      b.resize(pick == 0 ? gv::kDatagramSizeV1 : pick == 1 ? gv::kDatagramSizeV2 : rng() % 200);
      for (auto& x : b) x = static_cast<uint8_t>(rng());
      if (tx.send(b.data(), b.size())) sent.fetch_add(1);
    }
  });
  std::this_thread::sleep_for(1000ms);
  const auto t0 = std::chrono::steady_clock::now();
  procs.signal(gw, SIGTERM);
  const int st = procs.wait(gw, 5000ms);
  const double stop_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  stop.store(true);
  junk.join();
  const std::string text = ProcessGroup::read_file(log_path);
  ASSERT_NE(st, -1) << "no exit 5 s after SIGTERM under a flood";
  ASSERT_TRUE(WIFEXITED(st)) << "wait status " << st << "\n" << text.substr(text.size() > 8000 ? text.size() - 8000 : 0);
  EXPECT_EQ(WEXITSTATUS(st), 0);
  EXPECT_LT(stop_s, 1.0) << "slow shutdown under a flood";
  const std::vector<std::string> reports = sanitizer_reports(text);
  EXPECT_TRUE(reports.empty()) << reports.size() << " sanitizer line(s), the first: " << reports.front();
  const ExitCounts c = exit_counts(text);
  ASSERT_TRUE(c.found) << text;
  EXPECT_GT(c.rejected, 0u);
  EXPECT_LE(c.accepted + c.rejected, sent.load());
  std::printf("flood: SIGTERM during an unpaced flood (%" PRIu64 " datagrams sent in %.1f s, %" PRIu64
              " taken by the gateway): exit %d in %.2f s, %zu sanitizer reports\n",
              sent.load(), 1.0 + stop_s, c.accepted + c.rejected, WIFEXITED(st) ? WEXITSTATUS(st) : -1, stop_s, reports.size());
}
