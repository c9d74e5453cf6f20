// systemd's notification protocol in every service (gaze/dds/sd_notify.hpp,
// deploy/README.md): each service is started as systemd would start a
// Type=notify unit with WatchdogSec (NOTIFY_SOCKET naming a unix datagram
// socket this test owns, WATCHDOG_USEC), and must send READY=1, then
// WATCHDOG=1 periodically from its loop; SIGSTOPped, the pings must stop, and
// come back after SIGCONT. Every child is cleaned up by PID, every wait bounded.
#include "support/process.hpp"

#include <gtest/gtest.h>

#include <poll.h>
#include <sys/socket.h>
#include <sys/un.h>

#include <chrono>
#include <cstring>
#include <filesystem>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
using gaze::testing::ProcessGroup;
using Clock = std::chrono::steady_clock;

constexpr int kDomain = 44;
constexpr int kWatchdogUsec = 400000;  // pings every 200 ms

struct Message {
  std::string text;
  pid_t pid = -1;  // the sender (SCM_CREDENTIALS): NotifyAccess=main accepts only the main PID
  Clock::time_point at;
};

// The socket systemd would own: datagrams with the sender's credentials.
class NotifySocket {
 public:
  NotifySocket() {
    path_ = (fs::temp_directory_path() / ("gaze_sd_notify_" + std::to_string(getpid()) + ".sock")).string();
    fs::remove(path_);
    fd_ = socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un a{};
    a.sun_family = AF_UNIX;
    std::strncpy(a.sun_path, path_.c_str(), sizeof a.sun_path - 1);
    ok_ = fd_ >= 0 && bind(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) == 0;
    const int one = 1;
    ok_ = ok_ && setsockopt(fd_, SOL_SOCKET, SO_PASSCRED, &one, sizeof one) == 0;
  }
  ~NotifySocket() {
    if (fd_ >= 0) close(fd_);
    fs::remove(path_);
  }
  bool ok() const { return ok_; }
  const std::string& path() const { return path_; }

  // The next datagram within timeout, if any.
  bool receive(Message& m, std::chrono::milliseconds timeout) {
    pollfd p{fd_, POLLIN, 0};
    if (poll(&p, 1, static_cast<int>(timeout.count())) <= 0) return false;
    char buf[4096];
    alignas(cmsghdr) char control[CMSG_SPACE(sizeof(ucred))];
    iovec iov{buf, sizeof buf - 1};
    msghdr h{};
    h.msg_iov = &iov;
    h.msg_iovlen = 1;
    h.msg_control = control;
    h.msg_controllen = sizeof control;
    const ssize_t n = recvmsg(fd_, &h, 0);
    if (n < 0) return false;
    m.text.assign(buf, static_cast<size_t>(n));
    m.pid = -1;
    m.at = Clock::now();
    for (cmsghdr* c = CMSG_FIRSTHDR(&h); c; c = CMSG_NXTHDR(&h, c)) {
      if (c->cmsg_level == SOL_SOCKET && c->cmsg_type == SCM_CREDENTIALS) {
        ucred cred;
        std::memcpy(&cred, CMSG_DATA(c), sizeof cred);
        m.pid = cred.pid;
      }
    }
    return true;
  }

  // Every datagram for `span`; returns the WATCHDOG=1 ones (their times).
  std::vector<Message> collect(std::chrono::milliseconds span) {
    std::vector<Message> pings;
    const auto end = Clock::now() + span;
    Message m;
    for (auto now = Clock::now(); now < end; now = Clock::now()) {
      if (!receive(m, std::chrono::duration_cast<std::chrono::milliseconds>(end - now) + std::chrono::milliseconds(1))) {
        continue;
      }
      if (m.text.find("WATCHDOG=1") != std::string::npos) pings.push_back(m);
    }
    return pings;
  }

 private:
  std::string path_;
  int fd_ = -1;
  bool ok_ = false;
};

struct Service {
  const char* name;
  std::vector<std::string> args;  // after the executable
};

class SdNotify : public ::testing::TestWithParam<Service> {};

TEST_P(SdNotify, ReadyThenWatchdogPingsThatStopWhenTheLoopStops) {
  const Service& svc = GetParam();
  gaze::testing::use_loopback_domain(kDomain);
  NotifySocket sock;
  ASSERT_TRUE(sock.ok()) << std::strerror(errno);
  const fs::path dir = fs::temp_directory_path() / ("gaze_sd_notify_" + std::to_string(getpid()) + "_" + svc.name);
  fs::remove_all(dir);
  fs::create_directories(dir);

  std::vector<std::string> argv = {svc.args[0]};
  for (size_t i = 1; i < svc.args.size(); ++i) {
    argv.push_back(svc.args[i] == "@DIR" ? (dir / "out").string() : svc.args[i]);
  }
  setenv("NOTIFY_SOCKET", sock.path().c_str(), 1);
  setenv("WATCHDOG_USEC", std::to_string(kWatchdogUsec).c_str(), 1);
  ProcessGroup group;
  const size_t i = group.start(svc.name, argv, (dir / "log.txt").string());
  unsetenv("NOTIFY_SOCKET");
  unsetenv("WATCHDOG_USEC");
  ASSERT_GT(group.child(i).pid, 0);
  const pid_t pid = group.child(i).pid;
  auto log = [&] { return ProcessGroup::read_file((dir / "log.txt").string()); };

  // READY=1 within 20 s of the start (DDS discovery, URDF, source).
  Message m;
  bool ready = false;
  const auto ready_by = Clock::now() + std::chrono::seconds(20);
  while (!ready && Clock::now() < ready_by && group.alive(i)) {
    if (sock.receive(m, std::chrono::milliseconds(100)) && m.text.find("READY=1") != std::string::npos) {
      ready = true;
      EXPECT_EQ(m.pid, pid) << "READY=1 not from the main PID (NotifyAccess=main would drop it)";
    }
  }
  ASSERT_TRUE(ready) << svc.name << " sent no READY=1; its log:\n" << log();

  // Running: a ping every WATCHDOG_USEC / 2 = 200 ms, 10 in 2 s; at least 6
  // (a whole-guest freeze of this VM takes up to 180 ms).
  std::vector<Message> pings = sock.collect(std::chrono::milliseconds(2000));
  EXPECT_GE(pings.size(), 6u) << svc.name << "; its log:\n" << log();
  EXPECT_LE(pings.size(), 12u) << "pings faster than half the watchdog interval";
  for (const Message& p : pings) EXPECT_EQ(p.pid, pid);

  // Stalled (SIGSTOP: no thread runs): no ping for 1.5 s.
  ASSERT_EQ(::kill(pid, SIGSTOP), 0);
  sock.collect(std::chrono::milliseconds(100));  // one sent just before the stop
  pings = sock.collect(std::chrono::milliseconds(1500));
  EXPECT_EQ(pings.size(), 0u) << svc.name << " pinged while stopped";

  // Resumed: pings again within 1 s.
  ASSERT_EQ(::kill(pid, SIGCONT), 0);
  pings = sock.collect(std::chrono::milliseconds(1000));
  EXPECT_GE(pings.size(), 1u) << svc.name << " did not ping again after SIGCONT";

  group.stop(i, std::chrono::milliseconds(5000));
  fs::remove_all(dir);
}

INSTANTIATE_TEST_SUITE_P(
    Services, SdNotify,
    ::testing::Values(Service{"servo_gateway", {GAZE_SERVO_GATEWAY, "--backend", "sim", "--no-realtime"}},
                      Service{"gaze_controller", {GAZE_CONTROLLER, "--no-realtime"}},
                      Service{"vision_gateway", {GAZE_VISION_GATEWAY, "--source", "sim", "--min-readers", "0"}},
                      Service{"gaze_monitor", {GAZE_MONITOR, "--out", "@DIR", "--quiet", "--prometheus", "off", "--web", "off",
                                               "--plot-script", ""}}),
    [](const ::testing::TestParamInfo<Service>& p) { return std::string(p.param.name); });

}  // namespace
