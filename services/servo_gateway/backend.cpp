#include "backend.hpp"

#include "servo_wire.hpp"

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

// The simulated head: its state is sampled now (realtime stamp of this
// computer); a write after a stall integrates the elapsed periods.
class SimBackend final : public Backend {
 public:
  SimBackend(const HeadModel& model, const SimHeadParams& p) : head_(model, p) {}
  std::string name() const override { return "sim (simulated ARMAR-III head, 1 kHz)"; }
  void write(const VecJ& qd, uint64_t elapsed_ticks) override {
    // The ticks of a stall: the head moved on with the command it held
    // (at most 2 s of them), then this tick's command.
    for (uint64_t k = 1; k < elapsed_ticks && k < 2000; ++k) head_.step();
    head_.command(qd);
    head_.step();
  }
  BackendStatus read(VecJ& q, VecJ& qd, int64_t& stamp) override {
    q = head_.q_rad();
    qd = head_.qd_radps();
    stamp = realtime_ns();
    return BackendStatus::kOk;
  }

 private:
  SimHead head_;
};

class UdpBackend final : public Backend {
 public:
  UdpBackend(const HeadModel& model, const std::string& addr, int port, int local_port, double max_age_s)
      : n_(model.dof()), max_age_ns_(static_cast<int64_t>(max_age_s * 1e9)) {
    fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK, 0);
    if (fd_ < 0) throw std::runtime_error(std::string("servo udp backend: socket: ") + std::strerror(errno));
    sockaddr_in local{};
    local.sin_family = AF_INET;
    local.sin_port = htons(static_cast<uint16_t>(local_port));
    local.sin_addr.s_addr = htonl(INADDR_ANY);
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&local), sizeof local) != 0) {
      const std::string e = std::strerror(errno);
      ::close(fd_);
      throw std::runtime_error("servo udp backend: bind to port " + std::to_string(local_port) + ": " + e);
    }
    board_.sin_family = AF_INET;
    board_.sin_port = htons(static_cast<uint16_t>(port));
    if (::inet_pton(AF_INET, addr.c_str(), &board_.sin_addr) != 1) {
      ::close(fd_);
      throw std::runtime_error("servo udp backend: board_address '" + addr + "' is not an IPv4 address");
    }
    q_ = VecJ::Zero(n_);
    qd_ = VecJ::Zero(n_);
  }
  ~UdpBackend() override { ::close(fd_); }
  std::string name() const override { return "udp (servo boards, wire format v1)"; }
  void write(const VecJ& qd, uint64_t /*elapsed_ticks: one datagram, never a catch-up burst*/) override {
    uint8_t buf[kServoCommandSize];
    encode_servo_command(buf, ++seq_, realtime_ns(), qd);
    ::sendto(fd_, buf, sizeof buf, 0, reinterpret_cast<const sockaddr*>(&board_), sizeof board_);
  }
  BackendStatus read(VecJ& q, VecJ& qd, int64_t& stamp) override {
    receive();
    if (rx_ == 0) return BackendStatus::kNoStateYet;
    if (monotonic_ns() - rx_ > max_age_ns_) return BackendStatus::kStateStale;
    q = q_;
    qd = qd_;
    stamp = stamp_;
    return BackendStatus::kOk;
  }
  uint64_t rejected() const override { return rejected_; }

 private:
  void receive() {
    uint8_t buf[512];
    for (;;) {
      const ssize_t r = ::recv(fd_, buf, sizeof buf, 0);
      if (r <= 0) break;
      ServoStateMsg m;
      if (decode_servo_state(buf, static_cast<size_t>(r), m) && m.n_joints == static_cast<uint32_t>(n_) &&
          m.seq > last_state_seq_) {
        last_state_seq_ = m.seq;
        for (int i = 0; i < n_; ++i) {
          q_[i] = m.position_rad[i];
          qd_[i] = m.velocity_rad_s[i];
        }
        stamp_ = m.stamp_ns;
        rx_ = monotonic_ns();
      } else {
        ++rejected_;
      }
    }
  }

  int n_;
  int64_t max_age_ns_;
  int fd_ = -1;
  sockaddr_in board_{};
  uint64_t seq_ = 0, last_state_seq_ = 0, rejected_ = 0;
  VecJ q_, qd_;
  int64_t stamp_ = 0, rx_ = 0;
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

std::unique_ptr<Backend> make_udp_backend(const HeadModel& model, const std::string& board_address, int board_port,
                                          int local_port, double max_age_s) {
  return std::make_unique<UdpBackend>(model, board_address, board_port, local_port, max_age_s);
}

}  // namespace gaze::servo
