// vision_udp_send: stands in for the stereo image-processing computer. Sends
// observation datagrams (wire format v2, or v1 with --wire-version 1;
// docs/WIRE_FORMATS.md) to vision_gateway over UDP: either the rows of a
// replay log (CSV capture_time_s,seq,x_m,y_m,z_m[,target_id]) with their
// timing, in order of capture time, or a synthetic target moving on a circle
// in front of the head. Capture times are this computer's CLOCK_REALTIME at
// "capture"; each datagram leaves --latency later. The first datagram of each
// target carries the RESTART flag, so that the gateway resynchronises it.
// --target-id N sends every datagram as target N (v2 only: a v1 datagram is
// always target 0).
#include "replay_log.hpp"
#include "wire.hpp"

#include "gaze/version.hpp"

#include <CLI/CLI.hpp>

#include <arpa/inet.h>
#include <cerrno>
#include <cstdint>
#include <cmath>
#include <cstring>
#include <ctime>
#include <iostream>
#include <netinet/in.h>
#include <numbers>
#include <set>
#include <sys/socket.h>
#include <unistd.h>

namespace {

int64_t clock_ns(clockid_t c) {
  timespec ts{};
  clock_gettime(c, &ts);
  return static_cast<int64_t>(ts.tv_sec) * 1000000000LL + ts.tv_nsec;
}

void sleep_until_mono(int64_t t_ns) {
  timespec ts{};
  ts.tv_sec = static_cast<time_t>(t_ns / 1000000000LL);
  ts.tv_nsec = static_cast<long>(t_ns % 1000000000LL);
  while (clock_nanosleep(CLOCK_MONOTONIC, TIMER_ABSTIME, &ts, nullptr) == EINTR) {
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"vision_udp_send: sends target observations to vision_gateway over UDP (wire format v2 or v1)"};
  app.set_version_flag("--version", gaze::version_line("vision_udp_send"));
  std::string host = "127.0.0.1";
  int port = 47100;
  std::string csv;
  double rate_hz = 20.0, duration_s = 10.0, latency_s = 0.040;
  double plane_x_m = 1.1, radius_m = 0.3, circle_period_s = 4.0;
  uint64_t seq0 = 1;
  uint32_t target_id = 0;
  int wire_version = gaze::vision::kWireVersion2;
  bool quiet = false;
  app.add_option("--host", host, "gateway address (IPv4)")->capture_default_str();
  app.add_option("--port", port, "gateway UDP port (vision_gateway.udp_port)")->capture_default_str()->check(CLI::Range(1, 65535));
  app.add_option("--csv", csv,
                 "send this replay log (capture_time_s,seq,x_m,y_m,z_m[,target_id]) instead of the synthetic target");
  app.add_option("--rate", rate_hz, "synthetic: frames per second")->capture_default_str()->check(CLI::Range(0.1, 1000.0));
  app.add_option("--duration", duration_s, "synthetic: how long [s]")->capture_default_str()->check(CLI::Range(0.0, 86400.0));
  app.add_option("--latency", latency_s, "capture -> send delay [s]")->capture_default_str()->check(CLI::Range(0.0, 1.0));
  app.add_option("--plane-x", plane_x_m, "synthetic: distance of the circle's plane [m]")->capture_default_str();
  app.add_option("--radius", radius_m, "synthetic: circle radius [m]")->capture_default_str();
  app.add_option("--circle-period", circle_period_s, "synthetic: time per turn [s]")->capture_default_str()->check(CLI::Range(0.1, 1000.0));
  app.add_option("--seq-start", seq0, "synthetic: first sequence number")->capture_default_str();
  app.add_option("--target-id", target_id,
                 "target id of every datagram (default: 0 for the synthetic target, the log's target_id column for "
                 "--csv); not 0 needs --wire-version 2")
      ->check(CLI::Range(uint32_t{0}, UINT32_MAX));
  app.add_option("--wire-version", wire_version, "datagram format: 2 (52 bytes, with the target id) or 1 (48 bytes, target 0)")
      ->capture_default_str()
      ->check(CLI::IsMember({1, 2}));
  app.add_flag("--quiet", quiet, "no summary line");
  CLI11_PARSE(app, argc, argv);

  std::vector<gaze::vision::ReplayRow> rows;
  try {
    if (!csv.empty()) {
      rows = gaze::vision::load_replay_log(csv);
      gaze::vision::sort_by_capture_time(rows);
    } else {
      const auto n = static_cast<uint64_t>(std::floor(duration_s * rate_hz));
      for (uint64_t k = 0; k < n; ++k) {
        gaze::vision::ReplayRow r;
        const double t = static_cast<double>(k) / rate_hz;
        r.capture_offset_ns = std::llround(t * 1e9);
        r.seq = seq0 + k;
        const double a = 2.0 * std::numbers::pi * t / circle_period_s;
        r.position_m = {plane_x_m, radius_m * std::cos(a), 0.15 + radius_m * std::sin(a)};
        rows.push_back(r);
      }
    }
  } catch (const std::exception& e) {
    std::cerr << "vision_udp_send: error: " << e.what() << '\n';
    return 2;
  }
  if (app.count("--target-id") > 0) {
    for (auto& r : rows) r.target_id = target_id;
  }
  if (wire_version == gaze::vision::kWireVersion1) {
    for (const auto& r : rows) {
      if (r.target_id != 0) {
        std::cerr << "vision_udp_send: error: --wire-version 1 carries target 0 only, got target " << r.target_id
                  << (app.count("--target-id") > 0 ? " (--target-id)" : " (in the log; give --wire-version 2)") << '\n';
        return 2;
      }
    }
  }

  sockaddr_in to{};
  to.sin_family = AF_INET;
  to.sin_port = htons(static_cast<uint16_t>(port));
  if (inet_pton(AF_INET, host.c_str(), &to.sin_addr) != 1) {
    std::cerr << "vision_udp_send: error: --host: expected an IPv4 address, got '" << host << "'\n";
    return 2;
  }
  const int fd = ::socket(AF_INET, SOCK_DGRAM | SOCK_CLOEXEC, 0);
  if (fd < 0) {
    std::cerr << "vision_udp_send: error: socket: " << std::strerror(errno) << '\n';
    return 1;
  }
  const int64_t start_mono = clock_ns(CLOCK_MONOTONIC) + 20000000LL;  // first capture 20 ms from now
  const int64_t start_rt = clock_ns(CLOCK_REALTIME) + 20000000LL;
  const int64_t latency_ns = std::llround(latency_s * 1e9);
  uint64_t sent = 0, failed = 0;
  std::set<uint32_t> started;  // targets whose first datagram (RESTART) is out
  for (size_t i = 0; i < rows.size(); ++i) {
    const gaze::vision::ReplayRow& r = rows[i];
    sleep_until_mono(start_mono + r.capture_offset_ns + latency_ns);
    gaze::vision::WireObservation o;
    o.version = static_cast<uint8_t>(wire_version);
    o.flags = started.insert(r.target_id).second ? gaze::vision::kFlagRestart : 0;
    o.target_id = r.target_id;
    o.seq = r.seq;
    o.capture_time_ns = start_rt + r.capture_offset_ns;
    o.position_m = r.position_m;
    const auto bytes = gaze::vision::encode_observation(o);
    if (::sendto(fd, bytes.data(), bytes.size(), 0, reinterpret_cast<const sockaddr*>(&to), sizeof to) ==
        static_cast<ssize_t>(bytes.size())) {
      ++sent;
    } else {
      ++failed;
    }
  }
  ::close(fd);
  if (!quiet) std::cout << "vision_udp_send: " << sent << " datagrams (v" << wire_version << ") sent to " << host << ':' << port << ", " << failed << " failed\n";
  return failed == 0 ? 0 : 1;
}
