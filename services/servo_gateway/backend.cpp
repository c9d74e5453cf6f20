#include "backend.hpp"

#include "servo_wire.hpp"

#include "gaze/dds/service.hpp"

#include <spdlog/spdlog.h>

#include <arpa/inet.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <stdexcept>
#include <time.h>

namespace gaze::servo {
namespace {

int64_t clock_ns(clockid_t c) {
  timespec ts{};
  clock_gettime(c, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}
int64_t realtime_ns() { return clock_ns(CLOCK_REALTIME); }
int64_t monotonic_ns() { return clock_ns(CLOCK_MONOTONIC); }

// The simulated head: a write steps it by one servo period (after a stall,
// by every elapsed period). Its state is stamped with the instant it stands
// for on the simulated timeline (monotonic, mapped to this computer's
// realtime clock at the read), not with the read: a late wake-up of the loop
// would otherwise put jitter on the stamps that velocity differences read as
// acceleration (4.1 ms between stamps of states 5 ms apart).
class SimBackend final : public Backend {
 public:
  SimBackend(const HeadModel& model, const SimHeadParams& p)
      : head_(model, p), period_ns_(static_cast<int64_t>(p.servo_period_s * 1e9 + 0.5)), period_s_(p.servo_period_s) {}
  std::string name() const override { return "sim (simulated ARMAR-III head, 1 kHz)"; }
  void activate() override {
    Backend::activate();
    state_mono_ns_ = monotonic_ns();
  }
  void write(const VecJ& qd, uint64_t elapsed_ticks) override {
    // The ticks of a stall: the head moved on with the command it held
    // (at most 2 s of them), then this tick's command.
    for (uint64_t k = 1; k < elapsed_ticks && k < 2000; ++k) step();
    head_.command(qd);
    period_start_ = head_.state();  // the head at this tick, on this command
    start_fraction_ = 0.0;
    step();
  }
  void write_between(const VecJ& qd, double f) override {
    // A write steps the head a whole period ahead: go back to the last point
    // of this period that stands (its tick, or the previous write between),
    // run the held command up to this instant, then this one for the rest.
    if (!(f > start_fraction_) || !(f < 1.0) || period_start_.q_rad.size() == 0) {
      head_.command(qd);  // out of order (a clock step): from the next tick on, as a tick would
      return;
    }
    head_.restore(period_start_);
    head_.step((f - start_fraction_) * period_s_);
    head_.command(qd);
    period_start_ = head_.state();
    start_fraction_ = f;
    head_.step((1.0 - f) * period_s_);
  }
  BackendStatus read(VecJ& q, VecJ& qd, int64_t& stamp) override {
    q = head_.q_rad();
    qd = head_.qd_radps();
    const int64_t mono = monotonic_ns();
    // A stall beyond the 2 s the write catches up: the timeline restarts now.
    if (state_mono_ns_ == 0 || mono - state_mono_ns_ > 2000000000LL) state_mono_ns_ = mono;
    stamp = realtime_ns() - std::max<int64_t>(0, mono - state_mono_ns_);  // never in the future
    return BackendStatus::kOk;
  }

 private:
  void step() {
    head_.step();
    state_mono_ns_ += period_ns_;
  }
  SimHead head_;
  int64_t period_ns_;
  double period_s_;
  int64_t state_mono_ns_ = 0;  ///< the instant of the head's state [monotonic ns]
  SimHead::State period_start_;  ///< the head at the start of what is left of this period (its tick or a write between)
  double start_fraction_ = 0.0;  ///< where in the period that is [periods]
};

std::string address_text(const sockaddr_in& a) {
  char ip[INET_ADDRSTRLEN] = "?";
  ::inet_ntop(AF_INET, &a.sin_addr, ip, sizeof ip);
  return std::string(ip) + ":" + std::to_string(ntohs(a.sin_port));
}

sockaddr_in ipv4(const std::string& addr, int port, const char* key) {
  sockaddr_in a{};
  a.sin_family = AF_INET;
  a.sin_port = htons(static_cast<uint16_t>(port));
  if (::inet_pton(AF_INET, addr.c_str(), &a.sin_addr) != 1) {
    throw std::runtime_error(std::string("servo udp backend: servo_gateway.") + key + " '" + addr +
                             "' is not an IPv4 address (expected a.b.c.d)");
  }
  return a;
}

// The local address of the interface the kernel routes toward `to` (a UDP
// connect sends nothing).
in_addr route_toward(const sockaddr_in& to) {
  const int s = ::socket(AF_INET, SOCK_DGRAM, 0);
  if (s < 0) throw std::runtime_error(std::string("servo udp backend: socket: ") + std::strerror(errno));
  sockaddr_in local{};
  socklen_t len = sizeof local;
  if (::connect(s, reinterpret_cast<const sockaddr*>(&to), sizeof to) != 0 ||
      ::getsockname(s, reinterpret_cast<sockaddr*>(&local), &len) != 0) {
    const std::string e = std::strerror(errno);
    ::close(s);
    throw std::runtime_error("servo udp backend: no route toward the board at " + address_text(to) + " (" + e +
                             "): set servo_gateway.local_address");
  }
  ::close(s);
  return local.sin_addr;
}

// The first "no reply" line after this much silence, then one per second.
constexpr int64_t kFirstSilenceReportNs = 100000000;

class UdpBackend final : public Backend {
 public:
  UdpBackend(const HeadModel& model, const UdpBackendParams& p)
      : n_(model.dof()), max_age_ns_(static_cast<int64_t>(p.max_age_s * 1e9)) {
    board_ = ipv4(p.board_address, p.board_port, "board_address");
    sockaddr_in local{};
    if (p.local_address == "auto") {
      local.sin_family = AF_INET;
      local.sin_port = htons(static_cast<uint16_t>(p.local_port));
      local.sin_addr = route_toward(board_);
    } else {
      local = ipv4(p.local_address, p.local_port, "local_address");
    }
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    if (fd_ < 0) throw std::runtime_error(std::string("servo udp backend: socket: ") + std::strerror(errno));
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0) {
      const std::string e = std::strerror(errno);
      ::close(fd_);
      throw std::runtime_error("servo udp backend: bind to " + address_text(local) + " (servo_gateway.local_address" +
                               (p.local_address == "auto" ? " auto: the interface toward the board" : "") +
                               ", local_port): " + e);
    }
    peer_ = "board " + address_text(board_);
    board_text_ = address_text(board_);
    local_text_ = address_text(local);
    q_ = VecJ::Zero(n_);
    qd_ = VecJ::Zero(n_);
    zero_ = VecJ::Zero(n_);
    spdlog::info("udp backend: commands to the board at {}; its joint state taken on {} ({}) from {} only; wire "
                 "format v{}",
                 board_text_, local_text_, p.local_address == "auto" ? "the interface toward the board" : "configured",
                 board_text_, kServoWireVersion);
  }
  ~UdpBackend() override { ::close(fd_); }
  std::string name() const override { return "udp (servo board at " + board_text_ + ", wire format v2)"; }
  void activate() override {
    start_mono_ = monotonic_ns();
    lifecycle_ = Lifecycle::kActive;
  }
  void write(const VecJ& qd, uint64_t /*elapsed_ticks: one datagram, never a catch-up burst*/) override {
    uint8_t buf[kServoCommandSize];
    // A board in fault or emergency stop is not commanded: zero velocity
    // (the datagrams go on, as the board's watchdog expects them).
    encode_servo_command(buf, ++seq_, realtime_ns(), fault_flags_ != 0 ? zero_ : qd);
    if (::sendto(fd_, buf, sizeof buf, 0, reinterpret_cast<const sockaddr*>(&board_), sizeof board_) < 0) {
      ++c_.send_errors;
      if (send_log_.allow(monotonic_ns())) {
        spdlog::warn("udp backend: command to the board at {} not sent: {} ({} more in the last second)", board_text_,
                     std::strerror(errno), send_log_.suppressed());
      }
    }
  }
  // One more datagram now; the board applies it as it applies every command.
  void write_between(const VecJ& qd, double /*period_fraction*/) override { write(qd, 1); }
  BackendStatus read(VecJ& q, VecJ& qd, int64_t& stamp) override {
    const int64_t now = monotonic_ns();
    receive(now);
    watch_silence(now);
    if (rx_ == 0) return BackendStatus::kNoStateYet;
    if (now - rx_ > max_age_ns_) return BackendStatus::kStateStale;
    q = q_;
    qd = qd_;
    stamp = stamp_;
    return fault_flags_ != 0 ? BackendStatus::kFault : BackendStatus::kOk;
  }
  const BackendCounters& counters() const override { return c_; }
  const char* peer() const override { return peer_.c_str(); }
  int64_t silent_ns() const override { return silent_ ? silent_for_ : 0; }
  uint32_t fault_flags() const override { return fault_flags_; }
  uint32_t fault_code() const override { return fault_code_; }

 private:
  enum Reason { kMalformed, kVersion, kJointCount, kSender, kOutOfOrder, kReasons };

  void refuse(Reason r, uint64_t& counter, int64_t now, const sockaddr_in& from, const char* what, long got,
              long expected) {
    ++counter;
    if (!log_[r].allow(now)) return;
    spdlog::warn("udp backend: state datagram from {} refused: {} (got {}, expected {}); {} more refused for this "
                 "reason in the last second, {} refused in all",
                 address_text(from), what, got, expected, log_[r].suppressed(), c_.rejected());
  }

  void receive(int64_t now) {
    uint8_t buf[512];
    for (;;) {
      sockaddr_in from{};
      socklen_t from_len = sizeof from;
      const ssize_t r = ::recvfrom(fd_, buf, sizeof buf, 0, reinterpret_cast<sockaddr*>(&from), &from_len);
      if (r < 0) break;
      if (from.sin_addr.s_addr != board_.sin_addr.s_addr || from.sin_port != board_.sin_port) {
        ++c_.rejected_sender;
        if (log_[kSender].allow(now)) {
          spdlog::warn("udp backend: state datagram from {} refused: not the board ({}); {} more refused for this "
                       "reason in the last second, {} refused in all",
                       address_text(from), board_text_, log_[kSender].suppressed(), c_.rejected());
        }
        continue;
      }
      ServoStateMsg m;
      const StateDecode d = decode_servo_state(buf, static_cast<size_t>(r), m);
      if (d == StateDecode::kWrongVersion) {
        refuse(kVersion, c_.rejected_version, now, from, "protocol version", m.version, kServoWireVersion);
        continue;
      }
      if (d != StateDecode::kOk) {
        refuse(kMalformed, c_.rejected_malformed, now, from, to_string(d), static_cast<long>(r),
               static_cast<long>(kServoStateSize));
        continue;
      }
      if (m.n_joints != static_cast<uint32_t>(n_)) {
        refuse(kJointCount, c_.rejected_joint_count, now, from, "joint count", static_cast<long>(m.n_joints), n_);
        continue;
      }
      if (m.seq <= last_state_seq_) {
        if (rx_ != 0 && now - rx_ <= max_age_ns_) {
          refuse(kOutOfOrder, c_.rejected_out_of_order, now, from, "seq not above the last one",
                 static_cast<long>(m.seq), static_cast<long>(last_state_seq_ + 1));
          continue;
        }
        // After a silence, a lower seq is a restarted board, not a late datagram.
        spdlog::warn("udp backend: the board at {} restarted its sequence (seq {} after {})", board_text_, m.seq,
                     last_state_seq_);
      }
      last_state_seq_ = m.seq;
      for (int i = 0; i < n_; ++i) {
        q_[i] = m.position_rad[i];
        qd_[i] = m.velocity_rad_s[i];
      }
      stamp_ = m.stamp_ns;
      rx_ = now;
      ++c_.states;
      watch_fault(m.fault_flags, m.fault_code, now);
    }
  }

  void watch_fault(uint32_t flags, uint32_t code, int64_t now) {
    if (flags == fault_flags_ && code == fault_code_) return;
    if (flags != 0 && fault_flags_ == 0) {
      ++c_.faults;
      fault_began_ = now;
      spdlog::error("udp backend: the board at {} reports {} (flags 0x{:x}, code {}): the head is not commanded (zero "
                    "velocity) until the board clears it",
                    board_text_, fault_text(flags), flags, code);
    } else if (flags == 0) {
      spdlog::warn("udp backend: the board at {} cleared its {} after {:.0f} ms: the next command moves the head again",
                   board_text_, fault_text(fault_flags_), static_cast<double>(now - fault_began_) * 1e-6);
    } else {
      spdlog::error("udp backend: the board at {} now reports {} (flags 0x{:x}, code {})", board_text_,
                    fault_text(flags), flags, code);
    }
    fault_flags_ = flags;
    fault_code_ = code;
  }

  void watch_silence(int64_t now) {
    const int64_t since = now - (rx_ != 0 ? rx_ : start_mono_);
    if (since <= max_age_ns_) {
      if (silent_ && reported_) {
        spdlog::info("udp backend: the board at {} answers again after {:.0f} ms without a reply", board_text_,
                     static_cast<double>(silent_for_) * 1e-6);
      }
      silent_ = false;
      reported_ = false;
      return;
    }
    if (!silent_) ++c_.silences;
    silent_ = true;
    silent_for_ = since;
    if (since >= kFirstSilenceReportNs && silence_log_.allow(now)) {
      reported_ = true;
      spdlog::warn("udp backend: no reply from board at {} for {:.0f} ms (no valid joint state on {}; {} datagrams "
                   "refused in all)",
                   board_text_, static_cast<double>(since) * 1e-6, local_text_, c_.rejected());
    }
  }

  int n_;
  int64_t max_age_ns_;
  int fd_ = -1;
  sockaddr_in board_{};
  std::string peer_, board_text_, local_text_;
  uint64_t seq_ = 0, last_state_seq_ = 0;
  BackendCounters c_;
  VecJ q_, qd_, zero_;
  int64_t stamp_ = 0, rx_ = 0, start_mono_ = 0;
  uint32_t fault_flags_ = 0, fault_code_ = 0;
  int64_t fault_began_ = 0;
  bool silent_ = false, reported_ = false;
  int64_t silent_for_ = 0;
  gaze::service::LogLimiter log_[kReasons], silence_log_, send_log_;
};

}  // namespace

const char* to_string(BackendStatus s) {
  switch (s) {
    case BackendStatus::kOk: return "ok";
    case BackendStatus::kNoStateYet: return "no state yet";
    case BackendStatus::kStateStale: return "state stale";
    case BackendStatus::kFault: return "fault";
  }
  return "unknown";
}

const char* to_string(Lifecycle l) {
  switch (l) {
    case Lifecycle::kInactive: return "inactive";
    case Lifecycle::kActive: return "active";
    case Lifecycle::kFinalized: return "finalized";
  }
  return "unknown";
}

std::unique_ptr<Backend> make_sim_backend(const HeadModel& model, const SimHeadParams& params) {
  return std::make_unique<SimBackend>(model, params);
}

std::unique_ptr<Backend> make_udp_backend(const HeadModel& model, const UdpBackendParams& params) {
  return std::make_unique<UdpBackend>(model, params);
}

const BackendCounters& Backend::counters() const {
  static const BackendCounters none;
  return none;
}

const char* fault_text(uint32_t flags) {
  const bool fault = (flags & kBoardFault) != 0, estop = (flags & kBoardEstop) != 0;
  if (fault && estop) return "FAULT+E-STOP";
  if (estop) return "E-STOP";
  if (fault || flags != 0) return "FAULT";
  return "none";
}

}  // namespace gaze::servo
