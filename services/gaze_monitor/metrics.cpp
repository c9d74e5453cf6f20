#include "metrics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze::monitor {
namespace {

using prometheus::Histogram;

const Histogram::BucketBoundaries kCaptureToCommandMs{10, 20, 30, 40, 50, 60, 70, 80, 90, 100, 120, 150, 200, 300, 500};
const Histogram::BucketBoundaries kCommandToServoMs{0.1, 0.2, 0.5, 1, 1.5, 2, 3, 5, 10, 20, 50};
const Histogram::BucketBoundaries kComputeTimeUs{10, 20, 50, 100, 200, 300, 500, 1000, 2000, 5000, 10000};

}  // namespace

void LogHistogram::add(double v) {
  if (!(v >= 0.0)) return;  // NaN and negative values are not latencies
  const double x = v <= kMin ? 0.0 : std::log(v / kMin) / kLogRatio;
  const int bin = std::clamp(static_cast<int>(x), 0, kBins - 1);
  ++bins_[static_cast<size_t>(bin)];
  ++count_;
}

double LogHistogram::quantile(double q) const {
  if (count_ == 0) return std::nan("");
  const auto rank = static_cast<uint64_t>(std::floor(std::clamp(q, 0.0, 1.0) * static_cast<double>(count_ - 1)));
  uint64_t seen = 0;
  for (int i = 0; i < kBins; ++i) {
    seen += bins_[static_cast<size_t>(i)];
    if (seen > rank) return kMin * std::exp((static_cast<double>(i) + 0.5) * kLogRatio);
  }
  return kMin * std::exp(kBins * kLogRatio);
}

Metrics::Metrics(const std::string& address)
    : registry_(std::make_shared<prometheus::Registry>()),
      capture_to_command_(prometheus::BuildHistogram()
                              .Name("gaze_capture_to_command_latency_ms")
                              .Help("Observation capture to joint command publish, cycles that fused a new observation [ms]")
                              .Register(*registry_)),
      command_to_servo_(prometheus::BuildHistogram()
                            .Name("gaze_command_to_servo_latency_ms")
                            .Help("Joint command publish to its first servo tick [ms]")
                            .Register(*registry_)),
      compute_time_(prometheus::BuildHistogram()
                        .Name("gaze_compute_time_us")
                        .Help("Controller compute time per cycle (core step and reading inputs) [us]")
                        .Register(*registry_)),
      cycles_(prometheus::BuildCounter()
                  .Name("gaze_cycles_total")
                  .Help("Control cycles recorded; chain=complete|incomplete (ServoApply received or not)")
                  .Register(*registry_)),
      status_(prometheus::BuildGauge()
                  .Name("gaze_status_code")
                  .Help("Status code of the last cycle: 0 WAITING_FOR_TARGET, 1 TRACKING, 2 COASTING, 3 TARGET_LOST, 4 NO_JOINT_STATE")
                  .Register(*registry_)),
      deadline_missed_(prometheus::BuildCounter()
                           .Name("gaze_deadline_missed_total")
                           .Help("DDS deadlines missed (requested by readers, offered by writers) per service and topic")
                           .Register(*registry_)),
      liveliness_lost_(prometheus::BuildCounter()
                           .Name("gaze_liveliness_lost_total")
                           .Help("DDS liveliness losses per service and topic")
                           .Register(*registry_)),
      rejected_(prometheus::BuildCounter()
                    .Name("gaze_rejected_samples_total")
                    .Help("Samples refused by a service's validation, per service and topic")
                    .Register(*registry_)),
      task_error_(prometheus::BuildGauge()
                      .Name("gaze_task_error_abs_deg")
                      .Help("|dtheta| of the owning controller's last cycle, axis=pan|tilt [deg]")
                      .Register(*registry_)),
      pointing_error_deg_(prometheus::BuildGauge()
                              .Name("gaze_pointing_error_deg")
                              .Help("True pointing error of the owning controller's last cycle (needs gaze/target_truth) [deg]")
                              .Register(*registry_)
                              .Add({})),
      dtheta_pan_deg_(task_error_.Add({{"axis", "pan"}})),
      dtheta_tilt_deg_(task_error_.Add({{"axis", "tilt"}})),
      alive_controllers_(prometheus::BuildGauge()
                             .Name("gaze_alive_controllers")
                             .Help("Controllers that published a status in the last 0.25 s")
                             .Register(*registry_)
                             .Add({})) {
  pointing_error_deg_.Set(std::nan(""));
  if (address.empty()) return;
  try {
    exposer_ = std::make_unique<prometheus::Exposer>(address, 1);
  } catch (const std::exception& e) {
    throw std::runtime_error("Prometheus exporter: cannot listen on '" + address + "' (" + e.what() +
                             "); choose another monitor.prometheus_address or --prometheus \"\" to disable it");
  }
  exposer_->RegisterCollectable(registry_);
  const std::vector<int> ports = exposer_->GetListeningPorts();
  const std::string host = address.substr(0, address.rfind(':'));
  endpoint_ = "http://" + host + ":" + (ports.empty() ? std::string("?") : std::to_string(ports.front())) + "/metrics";
}

Metrics::PerController& Metrics::controller(uint32_t id) {
  auto it = controllers_.find(id);
  if (it != controllers_.end()) return it->second;
  const prometheus::Labels l{{"controller_id", std::to_string(id)}};
  PerController c{};
  c.capture_to_command_ms = &capture_to_command_.Add(l, kCaptureToCommandMs);
  c.command_to_servo_ms = &command_to_servo_.Add(l, kCommandToServoMs);
  c.compute_time_us = &compute_time_.Add(l, kComputeTimeUs);
  c.complete = &cycles_.Add({{"controller_id", std::to_string(id)}, {"chain", "complete"}});
  c.incomplete = &cycles_.Add({{"controller_id", std::to_string(id)}, {"chain", "incomplete"}});
  c.status = &status_.Add(l);
  return controllers_.emplace(id, c).first->second;
}

void Metrics::cycle(uint32_t controller_id, bool /*owner*/, bool chain_complete, uint32_t status, bool observation_is_new,
                    const CycleLatencies& l, double compute_time_us) {
  PerController& c = controller(controller_id);
  (chain_complete ? c.complete : c.incomplete)->Increment();
  c.status->Set(static_cast<double>(status));
  if (observation_is_new && std::isfinite(l.capture_to_command_ms)) c.capture_to_command_ms->Observe(l.capture_to_command_ms);
  if (std::isfinite(l.command_to_servo_ms)) c.command_to_servo_ms->Observe(l.command_to_servo_ms);
  if (std::isfinite(compute_time_us)) c.compute_time_us->Observe(compute_time_us);
}

void Metrics::tracking(double pointing_error_deg, double dtheta_pan_deg, double dtheta_tilt_deg) {
  pointing_error_deg_.Set(pointing_error_deg);
  dtheta_pan_deg_.Set(dtheta_pan_deg);
  dtheta_tilt_deg_.Set(dtheta_tilt_deg);
}

void Metrics::counter_increase(const std::string& service, const std::string& topic, const char* counter,
                               uint64_t delta) {
  prometheus::Family<prometheus::Counter>* family = nullptr;
  const std::string name = counter;
  if (name == "deadline_missed") family = &deadline_missed_;
  else if (name == "liveliness_lost") family = &liveliness_lost_;
  else if (name == "rejected") family = &rejected_;
  if (!family || delta == 0) return;
  family->Add({{"service", service}, {"topic", topic}}).Increment(static_cast<double>(delta));
}

void Metrics::alive_controllers(int n) { alive_controllers_.Set(n); }

}  // namespace gaze::monitor
