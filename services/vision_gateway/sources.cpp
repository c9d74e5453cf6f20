#include "sources.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <arpa/inet.h>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <netinet/in.h>
#include <poll.h>
#include <stdexcept>
#include <sys/socket.h>
#include <unistd.h>

namespace gaze::vision {

SimSource::Target::Target(std::unique_ptr<Trajectory> t, double settle_s, const SimCameraParams& params,
                          const BaseMotionSource* base)
    : trajectory(std::move(t)), delayed(*trajectory, settle_s), seen(delayed, base), camera(seen, params) {}

SimSource::SimSource(std::unique_ptr<Trajectory> trajectory, double settle_s, const SimCameraParams& camera,
                     const BaseMotionSource* base)
    : settle_s_(settle_s), camera_(camera), base_(base) {
  targets_.push_back(std::make_unique<Target>(std::move(trajectory), settle_s_, camera_, base_));
}

uint32_t SimSource::add_target(std::unique_ptr<Trajectory> trajectory) {
  const auto id = static_cast<uint32_t>(targets_.size());
  SimCameraParams params = camera_;
  params.seed = camera_.seed + id;  // its own noise and dropouts, repeatable
  targets_.push_back(std::make_unique<Target>(std::move(trajectory), settle_s_, params, base_));
  return id;
}

bool SimSource::deliver(int64_t t_ns, TimedObservation& out) {
  const double t_s = static_cast<double>(t_ns) * 1e-9;
  // Each camera's next delivered frame waits in `pending`; the earliest
  // captured goes first (the lowest id among equal capture times).
  Target* first = nullptr;
  uint32_t first_id = 0;
  for (size_t id = 0; id < targets_.size(); ++id) {
    Target& tg = *targets_[id];
    if (!tg.has_pending) {
      tg.camera.capture_until(t_s);
      tg.has_pending = tg.camera.deliver(t_s, tg.pending);
    }
    if (tg.has_pending && (first == nullptr || tg.pending.capture_time_s < first->pending.capture_time_s)) {
      first = &tg;
      first_id = static_cast<uint32_t>(id);
    }
  }
  if (first == nullptr) return false;
  const Measurement& m = first->pending;
  out.capture_offset_ns = std::llround(m.capture_time_s * 1e9);
  out.seq = m.seq;
  for (int i = 0; i < 3; ++i) out.position_m[static_cast<size_t>(i)] = m.p_m[i];
  out.target_id = first_id;
  first->has_pending = false;
  ++delivered_;
  return true;
}

uint32_t SimSource::truth(int64_t t_ns, size_t k, std::array<double, 3>& p_m) const {
  const Eigen::Vector3d p = targets_[k]->seen.position_m(static_cast<double>(t_ns) * 1e-9);
  for (int i = 0; i < 3; ++i) p_m[static_cast<size_t>(i)] = p[i];
  return static_cast<uint32_t>(k);
}

uint64_t SimSource::dropped() const {
  uint64_t n = 0;
  for (const auto& tg : targets_) n += tg->camera.dropped();
  return n;
}

ReplaySource::ReplaySource(std::vector<ReplayRow> rows, double latency_s)
    : rows_(std::move(rows)), latency_ns_(std::llround(latency_s * 1e9)) {
  sort_by_capture_time(rows_);
}

bool ReplaySource::deliver(int64_t t_ns, TimedObservation& out) {
  if (next_ >= rows_.size()) return false;
  const ReplayRow& r = rows_[next_];
  if (r.capture_offset_ns + latency_ns_ > t_ns) return false;
  out.capture_offset_ns = r.capture_offset_ns;
  out.seq = r.seq;
  out.position_m = r.position_m;
  out.target_id = r.target_id;
  ++next_;
  return true;
}

void RejectionLog::record(const ParseResult& r, const char* from, int64_t mono_ns) {
  counters_.count(r);
  if (r.accepted()) {
    if (r.resynced) spdlog::info("UDP sender {} resynchronised target {} at seq {}", from, r.obs.target_id, r.obs.seq);
    return;
  }
  const auto i = static_cast<size_t>(r.reason);
  if (i >= kRejectReasonCount) return;
  if (last_log_ns_[i] != 0 && mono_ns - last_log_ns_[i] < 1000000000LL) {
    ++suppressed_[i];
    return;
  }
  last_log_ns_[i] = mono_ns;
  const uint64_t skipped = suppressed_[i];
  suppressed_[i] = 0;
  spdlog::warn("UDP datagram from {} rejected: {}: {} [{}: {} so far{}; {} rejected, {} accepted in all]", from,
               to_string(r.reason), r.detail, short_name(r.reason), counters_.rejected[i],
               skipped > 0 ? fmt::format(", {} not logged in the last second", skipped) : std::string(),
               counters_.rejected_total(), counters_.accepted);
}

std::string RejectionLog::summary() const {
  std::vector<size_t> idx;
  for (size_t i = 1; i < kRejectReasonCount; ++i) {
    if (counters_.rejected[i] > 0) idx.push_back(i);
  }
  std::stable_sort(idx.begin(), idx.end(), [&](size_t a, size_t b) { return counters_.rejected[a] > counters_.rejected[b]; });
  std::string s = std::to_string(counters_.rejected_total()) + " rejected";
  if (idx.empty()) return s;
  s += " (";
  for (size_t k = 0; k < idx.size(); ++k) {
    if (k > 0) s += ", ";
    s += std::string(short_name(static_cast<RejectReason>(idx[k]))) + " " + std::to_string(counters_.rejected[idx[k]]);
  }
  return s + ")";
}

std::string RejectionLog::full_summary() const {
  std::string s;
  for (size_t i = 1; i < kRejectReasonCount; ++i) {
    if (i > 1) s += ", ";
    s += std::string(short_name(static_cast<RejectReason>(i))) + " " + std::to_string(counters_.rejected[i]);
  }
  return s;
}

UdpReceiver::UdpReceiver(const std::string& address, int port) : port_(port) {
  sockaddr_in sa{};
  sa.sin_family = AF_INET;
  sa.sin_port = htons(static_cast<uint16_t>(port));
  if (port < 1 || port > 65535 || inet_pton(AF_INET, address.c_str(), &sa.sin_addr) != 1) {
    throw std::runtime_error("UDP bind address: expected an IPv4 address and a port in [1, 65535], got '" + address +
                             ":" + std::to_string(port) + "'");
  }
  fd_ = ::socket(AF_INET, SOCK_DGRAM | SOCK_NONBLOCK | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("UDP socket: ") + std::strerror(errno));
  if (::bind(fd_, reinterpret_cast<const sockaddr*>(&sa), sizeof sa) != 0) {
    const int e = errno;
    ::close(fd_);
    fd_ = -1;
    throw std::runtime_error("cannot bind UDP " + address + ":" + std::to_string(port) + ": " + std::strerror(e));
  }
}

UdpReceiver::~UdpReceiver() {
  if (fd_ >= 0) ::close(fd_);
}

bool UdpReceiver::wait(int timeout_ms) const {
  pollfd p{fd_, POLLIN, 0};
  const int n = ::poll(&p, 1, timeout_ms);
  return n > 0 && (p.revents & POLLIN) != 0;
}

long UdpReceiver::receive(uint8_t* buf, size_t cap, std::string& from) const {
  sockaddr_in sa{};
  socklen_t sl = sizeof sa;
  // MSG_TRUNC: the real length of an oversized datagram, so that it is refused as such.
  const ssize_t n = ::recvfrom(fd_, buf, cap, MSG_DONTWAIT | MSG_TRUNC, reinterpret_cast<sockaddr*>(&sa), &sl);
  if (n < 0) return -1;
  char ip[INET_ADDRSTRLEN] = "?";
  inet_ntop(AF_INET, &sa.sin_addr, ip, sizeof ip);
  from = std::string(ip) + ":" + std::to_string(ntohs(sa.sin_port));
  return static_cast<long>(n);
}

}  // namespace gaze::vision
