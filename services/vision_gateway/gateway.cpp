#include "gateway.hpp"

#include "gaze/dds/convert.hpp"

#include "gaze/dds/service.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <unistd.h>
#include <vector>

namespace gaze::vision {
namespace {

constexpr int64_t kSecondNs = 1000000000LL;

const char* source_name(gaze_msgs_ObservationSource s) {
  switch (s) {
    case gaze_msgs_SOURCE_UDP: return "udp";
    case gaze_msgs_SOURCE_SIM: return "sim";
    case gaze_msgs_SOURCE_REPLAY: return "replay";
    case gaze_msgs_SOURCE_CAMERA: return "camera";
    case gaze_msgs_SOURCE_RENDER: return "render";
    case gaze_msgs_SOURCE_CAMERA_WIDE: return "camera (wide pair)";
    case gaze_msgs_SOURCE_RENDER_WIDE: return "render (wide pair)";
  }
  return "?";
}

}  // namespace

Gateway::Gateway(const GazeConfig& config, const GatewayOptions& options, bool with_truth)
    : config_(config),
      options_(options),
      instance_id_(static_cast<uint32_t>(::getpid())),
      participant_(kService, config.services.dds.domain_id, config.robot_id),
      shutdown_(participant_),
      qos_(dds::system_qos(config)),
      observation_(participant_, dds::topic::kObservation, qos_.observation),
      health_(participant_, dds::topic::kHealth, qos_.health) {
  if (with_truth) truth_ = std::make_unique<dds::Writer<gaze_msgs_TargetTruth>>(participant_, dds::topic::kTruth, qos_.truth);
  if (!options_.record_path.empty()) {
    record_ = std::make_unique<ReplayLogWriter>(options_.record_path);
    spdlog::info("recording the published observations to {}", options_.record_path);
  }
}

void Gateway::publish(const gaze_msgs_TargetObservation& o) {
  if (!observation_.write(o)) {
    // Not counted as a sample: the health sample then shows fewer samples than observations.
    spdlog::error("{}: write of seq {} failed", dds::topic::kObservation, o.seq);
  }
  record(o);
}

void Gateway::record(const gaze_msgs_TargetObservation& o) {
  if (!record_) return;
  if (!record_origin_set_) {
    record_origin_ns_ = o.capture_time_ns;  // udp: the first observation (timed sources set the epoch)
    record_origin_set_ = true;
  }
  ReplayRow row;
  row.capture_offset_ns = o.capture_time_ns - record_origin_ns_;
  row.seq = o.seq;
  for (size_t i = 0; i < 3; ++i) row.position_m[i] = o.position_m[i];
  row.target_id = o.target_id;
  if (!record_->append(row)) {
    spdlog::warn("record: seq {} of target {} goes back in sequence or time (sender restarted?); the log {} ends here "
                 "with {} rows",
                 o.seq, o.target_id, record_->path(), record_->rows());
    record_->flush();
    record_.reset();
  }
}

void Gateway::publish_health(const std::string& state) {
  std::vector<const dds::EntityCounters*> eps{&observation_.counters()};
  if (truth_) eps.push_back(&truth_->counters());
  gaze_msgs_ServiceHealth h;
  dds::fill_health(h, kService, instance_id_, state.c_str(), eps);
  if (!health_.write(h)) spdlog::warn("{}: write failed", dds::topic::kHealth);
  if (record_) record_->flush();
}

bool Gateway::wait_for_readers() {
  const int want = options_.min_readers;
  if (want <= 0) return true;
  const int64_t start = service::monotonic_ns();
  const int64_t limit = start + static_cast<int64_t>(options_.wait_for_readers_s * 1e9);
  int64_t next_log = start;
  while (!shutdown_.requested()) {
    sd_.alive(service::monotonic_ns());
    const int have = observation_.matched();
    if (have >= want) {
      spdlog::info("{} reader(s) of {} matched: starting", have, dds::topic::kObservation);
      return true;
    }
    const int64_t now = service::monotonic_ns();
    if (now >= limit) {
      spdlog::warn("waited {:.1f} s for {} reader(s) of {}, {} matched: starting anyway", options_.wait_for_readers_s,
                   want, dds::topic::kObservation, have);
      return true;
    }
    if (now >= next_log) {
      spdlog::info("waiting for {} reader(s) of {} (controller, monitor): {} matched, {:.1f} s left", want,
                   dds::topic::kObservation, have, static_cast<double>(limit - now) * 1e-9);
      publish_health(fmt::format("waiting for readers ({}/{})", have, want));
      next_log = now + kSecondNs;
    }
    ::usleep(10000);
  }
  return false;
}

void Gateway::publish_truth(const TimedSource& src, int64_t epoch_rt_ns, int64_t t_ns, int64_t& next_k) {
  if (!truth_) return;
  const int64_t period_ns = static_cast<int64_t>(std::llround(config_.services.dds.truth_period_s * 1e9));
  gaze_msgs_TargetTruth truth{};
  std::array<double, 3> p{};
  while (next_k * period_ns <= t_ns) {
    const int64_t tk = next_k * period_ns;
    for (size_t k = 0; k < src.truth_targets(); ++k) {  // one sample per target, same stamp
      const uint32_t id = src.truth(tk, k, p);
      dds::truth_to_idl(epoch_rt_ns + tk, static_cast<double>(tk) * 1e-9, id, p, truth);
      if (!truth_->write(truth)) spdlog::error("{}: write failed", dds::topic::kTruth);
    }
    ++next_k;
  }
}

bool Gateway::start_clock(int64_t& epoch_rt_ns, int64_t& epoch_mono_ns) {
  sd_.ready("source started");
  if (!wait_for_readers()) {
    publish_health("stopped before start");
    return false;
  }
  epoch_rt_ns = dds::now_ns();
  epoch_mono_ns = service::monotonic_ns();
  record_origin_ns_ = epoch_rt_ns;
  record_origin_set_ = true;
  return true;
}

int Gateway::run_timed(TimedSource& src, gaze_msgs_ObservationSource kind, const std::string& label) {
  int64_t epoch_rt = 0, epoch_mono = 0;
  if (!start_clock(epoch_rt, epoch_mono)) return 0;
  const int64_t duration_ns = static_cast<int64_t>(options_.duration_s * 1e9);
  const int64_t health_period_ns = static_cast<int64_t>(options_.health_period_s * 1e9);
  spdlog::info("{} source started (epoch {} ns){}", label, epoch_rt,
               duration_ns > 0 ? fmt::format(", for {:.3f} s", options_.duration_s) : std::string(", until stopped"));

  service::PeriodicTimer timer(0.001);
  int64_t truth_k = 0;
  int64_t next_health = 0;
  bool announced_end = false;
  TimedObservation t_obs;
  gaze_msgs_TargetObservation o{};
  auto state = [&](int64_t t) {
    return fmt::format("{} t {:.1f} s, {} obs{}", label, static_cast<double>(t) * 1e-9, src.delivered(),
                       src.exhausted() ? ", log done" : "");
  };
  int64_t t = 0;
  while (!shutdown_.requested()) {
    timer.wait();
    t = service::monotonic_ns() - epoch_mono;
    sd_.alive(epoch_mono + t);
    if (duration_ns > 0 && t >= duration_ns) break;
    while (src.deliver(t, t_obs)) {
      dds::observation_to_idl(epoch_rt + t_obs.capture_offset_ns, dds::now_ns(), t_obs.seq, kFrameHeadBase,
                              t_obs.position_m, kind, t_obs.target_id, o);
      publish(o);
    }
    publish_truth(src, epoch_rt, t, truth_k);
    if (src.exhausted() && !announced_end) {
      spdlog::info("{}: all {} observations published{}", label, src.delivered(),
                   duration_ns > 0 ? "" : "; idle until stopped");
      announced_end = true;
    }
    if (t >= next_health) {
      publish_health(state(t));
      next_health += health_period_ns;
    }
  }
  sd_.stopping("stopped");
  publish_health(state(t) + ", stopped");
  spdlog::info("{} source stopped after {:.3f} s: {} observations published ({})", label, static_cast<double>(t) * 1e-9,
               observation_.counters().samples.load(), source_name(kind));
  if (timer.skipped_ticks() > 0) spdlog::info("clock loop: {} ticks of 1 ms skipped (late wake-ups)", timer.skipped_ticks());
  return 0;
}

int Gateway::run_udp(UdpReceiver& rx, const WireLimits& limits) {
  std::vector<uint8_t> buf(65536);  // larger than any UDP payload: an oversized datagram is measured, not cut
  std::string from;
  // A best-effort sample written before the writer knows its readers is lost:
  // wait for them as sim and replay do. Datagrams that arrived meanwhile are
  // stale (they would only fail the clock check): dropped, with a count.
  sd_.ready("source started");
  if (!wait_for_readers()) {
    publish_health("stopped before start");
    return 0;
  }
  uint64_t stale = 0;
  while (rx.receive(buf.data(), buf.size(), from) >= 0) ++stale;
  if (stale > 0) spdlog::info("dropped {} datagram(s) that arrived while waiting for readers", stale);
  spdlog::info("receiving observation datagrams (wire formats v{} of {} bytes, target 0, and v{} of {} bytes, up to {} "
               "targets at once) on UDP port {}",
               unsigned{kWireVersion1}, kDatagramSizeV1, unsigned{kWireVersion2}, kDatagramSizeV2, kMaxTargetsPerSender,
               rx.port());
  WireState wire;
  RejectionLog rejections;
  gaze_msgs_TargetObservation o{};
  const int64_t start = service::monotonic_ns();
  const int64_t duration_ns = static_cast<int64_t>(options_.duration_s * 1e9);
  const int64_t health_period_ns = static_cast<int64_t>(options_.health_period_s * 1e9);
  int64_t next_health = start;
  int64_t last_accept_mono = 0;
  auto state = [&](int64_t now) {
    std::string s = "udp ";
    if (rejections.counters().accepted == 0) {
      s += "waiting, ";
    } else if (now - last_accept_mono > kSecondNs) {
      s += fmt::format("silent {:.1f} s, ", static_cast<double>(now - last_accept_mono) * 1e-9);
    }
    return s + fmt::format("{} ok, ", rejections.counters().accepted) + rejections.summary();
  };
  int64_t now = start;
  while (!shutdown_.requested()) {
    now = service::monotonic_ns();
    sd_.alive(now);
    if (duration_ns > 0 && now - start >= duration_ns) break;
    if (now >= next_health) {
      publish_health(state(now));
      next_health += health_period_ns;
      if (next_health <= now) next_health = now + health_period_ns;
    }
    // Wake at least every 50 ms: prompt shutdown, health on time.
    int64_t wait_ns = std::min<int64_t>(50000000LL, next_health - now);
    if (duration_ns > 0) wait_ns = std::min(wait_ns, start + duration_ns - now);
    if (!rx.wait(static_cast<int>(std::max<int64_t>(1, wait_ns / 1000000)))) continue;
    for (int k = 0; k < 256; ++k) {  // drain, bounded so that the loop still sees a shutdown
      const long n = rx.receive(buf.data(), buf.size(), from);
      if (n < 0) break;
      const ParseResult r = parse_observation(buf.data(), static_cast<size_t>(n), limits, wire, dds::now_ns());
      rejections.record(r, from.c_str(), service::monotonic_ns());
      if (!r.accepted()) {
        observation_.counters().rejected.fetch_add(1, std::memory_order_relaxed);
        continue;
      }
      last_accept_mono = service::monotonic_ns();
      dds::observation_to_idl(r.obs.capture_time_ns, dds::now_ns(), r.obs.seq, r.obs.frame_id, r.obs.position_m,
                              gaze_msgs_SOURCE_UDP, r.obs.target_id, o);
      publish(o);
      if (rejections.counters().accepted == 1) {
        spdlog::info("first valid datagram from {} (v{}, target {}, seq {})", from, unsigned{r.obs.version}, o.target_id,
                     o.seq);
      }
    }
  }
  sd_.stopping("stopped");
  publish_health(state(service::monotonic_ns()) + ", stopped");
  const WireCounters& c = rejections.counters();
  spdlog::info("UDP datagrams: {} accepted ({} resyncs), {} rejected ({})", c.accepted, c.resyncs, c.rejected_total(),
               rejections.full_summary());
  return 0;
}

}  // namespace gaze::vision
