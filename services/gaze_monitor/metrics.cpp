#include "metrics.hpp"

#include <algorithm>
#include <cmath>
#include <stdexcept>

namespace gaze::monitor {
namespace {

using prometheus::Histogram;

// Prometheus base units: seconds (the recording keeps ms and us, docs/RECORDING.md).
const Histogram::BucketBoundaries kCaptureToCommandS{0.010, 0.020, 0.030, 0.040, 0.050, 0.060, 0.070, 0.080,
                                                     0.090, 0.100, 0.120, 0.150, 0.200, 0.300, 0.500};
const Histogram::BucketBoundaries kCommandToServoS{0.0001, 0.0002, 0.0005, 0.001, 0.0015, 0.002,
                                                   0.003,  0.005,  0.010,  0.020, 0.050};
const Histogram::BucketBoundaries kComputeTimeS{10e-6, 20e-6, 50e-6, 100e-6, 200e-6, 300e-6,
                                                500e-6, 1e-3, 2e-3, 5e-3, 10e-3};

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
                              .Name("gaze_capture_to_command_latency_seconds")
                              .Help("Observation capture to joint command publish, cycles that fused a new observation")
                              .Register(*registry_)),
      command_to_servo_(prometheus::BuildHistogram()
                            .Name("gaze_command_to_servo_latency_seconds")
                            .Help("Joint command publish to its first servo tick")
                            .Register(*registry_)),
      compute_time_(prometheus::BuildHistogram()
                        .Name("gaze_compute_time_seconds")
                        .Help("Controller compute time per cycle (core step and reading inputs)")
                        .Register(*registry_)),
      cycles_(prometheus::BuildCounter()
                  .Name("gaze_cycles_total")
                  .Help("Control cycles recorded; chain=complete|incomplete (ServoApply received or not)")
                  .Register(*registry_)),
      status_(prometheus::BuildGauge()
                  .Name("gaze_controller_status")
                  .Help("Status of the controller's last cycle, a state set: 1 for its state, 0 for the others")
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
                      .Name("gaze_task_error_abs_degrees")
                      .Help("|dtheta| of the owning controller's last cycle, axis=pan|tilt (degrees: the domain's unit)")
                      .Register(*registry_)),
      pointing_error_degrees_(prometheus::BuildGauge()
                                  .Name("gaze_pointing_error_degrees")
                                  .Help("Pointing error of the owning controller's last cycle against the goal in "
                                        "force: its target's truth (needs gaze/target_truth), its point or angles, "
                                        "else the controller's goal error; NaN under RELAX or without truth of a "
                                        "tracked target (degrees: the domain's unit)")
                                  .Register(*registry_)
                                  .Add({})),
      target0_pointing_error_degrees_(prometheus::BuildGauge()
                                          .Name("gaze_target0_pointing_error_degrees")
                                          .Help("True pointing error against vision target 0 whatever the goal "
                                                "(needs gaze/target_truth; NaN without it)")
                                          .Register(*registry_)
                                          .Add({})),
      goal_error_degrees_(prometheus::BuildGauge()
                              .Name("gaze_goal_error_degrees")
                              .Help("The owning controller's own goal error (ControllerStatus.goal_error_rad)")
                              .Register(*registry_)
                              .Add({})),
      goal_client_id_(prometheus::BuildGauge()
                          .Name("gaze_goal_client_id")
                          .Help("Client id of the goal in force (0: the default goal, track target 0)")
                          .Register(*registry_)
                          .Add({})),
      goal_seq_(prometheus::BuildGauge()
                    .Name("gaze_goal_seq")
                    .Help("Sequence number of the goal in force (with gaze_goal_client_id: its identity)")
                    .Register(*registry_)
                    .Add({})),
      goal_mode_(prometheus::BuildGauge()
                     .Name("gaze_goal_mode")
                     .Help("Mode of the goal in force, a state set: 1 for its mode, 0 for the others")
                     .Register(*registry_)),
      goal_state_(prometheus::BuildGauge()
                      .Name("gaze_goal_state")
                      .Help("State of the goal in force, a state set: 1 for its state, 0 for the others")
                      .Register(*registry_)),
      dtheta_pan_degrees_(task_error_.Add({{"axis", "pan"}})),
      dtheta_tilt_degrees_(task_error_.Add({{"axis", "tilt"}})),
      alive_controllers_(prometheus::BuildGauge()
                             .Name("gaze_alive_controllers")
                             .Help("Controllers that published a status in the last 0.25 s")
                             .Register(*registry_)
                             .Add({})),
      recording_paused_(prometheus::BuildGauge()
                            .Name("gaze_recording_paused")
                            .Help("1 while the recording is paused (a write failed: a full disk); samples are dropped")
                            .Register(*registry_)
                            .Add({})),
      recording_dropped_(prometheus::BuildGauge()
                             .Name("gaze_recording_samples_dropped")
                             .Help("Samples (rows) the recording dropped while paused, since the monitor started")
                             .Register(*registry_)
                             .Add({})),
      recording_free_bytes_(prometheus::BuildGauge()
                                .Name("gaze_recording_free_bytes")
                                .Help("Free space under the recording's folder (looked at once a second), bytes")
                                .Register(*registry_)
                                .Add({})),
      recording_disk_low_(prometheus::BuildGauge()
                              .Name("gaze_recording_disk_low")
                              .Help("1 while the free space under the recording is below monitor.recording_low_free_mb")
                              .Register(*registry_)
                              .Add({})) {
  recording_free_bytes_.Set(std::nan(""));
  pointing_error_degrees_.Set(std::nan(""));
  target0_pointing_error_degrees_.Set(std::nan(""));
  goal_error_degrees_.Set(std::nan(""));
  for (int k = 0; k < kGoalModeCount; ++k) {
    goal_modes_[static_cast<size_t>(k)] = &goal_mode_.Add({{"mode", to_string(static_cast<GoalMode>(k))}});
  }
  for (size_t k = 0; k < goal_states_.size(); ++k) {
    goal_states_[k] = &goal_state_.Add({{"state", to_string(static_cast<GoalState>(k))}});
  }
  if (address.empty() || address == "off") return;
  try {
    exposer_ = std::make_unique<prometheus::Exposer>(address, 1);
  } catch (const std::exception& e) {
    throw std::runtime_error("Prometheus exporter: cannot listen on '" + address + "' (" + e.what() +
                             "); choose another monitor.prometheus_address or --prometheus (HOST:PORT, port 0 picks a "
                             "free one; \"off\" disables it)");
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
  c.capture_to_command_s = &capture_to_command_.Add(l, kCaptureToCommandS);
  c.command_to_servo_s = &command_to_servo_.Add(l, kCommandToServoS);
  c.compute_time_s = &compute_time_.Add(l, kComputeTimeS);
  c.complete = &cycles_.Add({{"controller_id", std::to_string(id)}, {"chain", "complete"}});
  c.incomplete = &cycles_.Add({{"controller_id", std::to_string(id)}, {"chain", "incomplete"}});
  for (int k = 0; k < kGazeStatusCount; ++k) {
    c.state[static_cast<size_t>(k)] =
        &status_.Add({{"controller_id", std::to_string(id)}, {"state", to_string(static_cast<GazeStatus>(k))}});
  }
  return controllers_.emplace(id, c).first->second;
}

void Metrics::cycle(uint32_t controller_id, bool /*owner*/, bool chain_complete, uint32_t status, bool observation_is_new,
                    const CycleLatencies& l, double compute_time_us) {
  PerController& c = controller(controller_id);
  (chain_complete ? c.complete : c.incomplete)->Increment();
  if (status != c.status) {
    for (size_t k = 0; k < c.state.size(); ++k) c.state[k]->Set(k == status ? 1.0 : 0.0);
    c.status = status;
  }
  if (observation_is_new && std::isfinite(l.capture_to_command_ms)) {
    c.capture_to_command_s->Observe(l.capture_to_command_ms * 1e-3);
  }
  if (std::isfinite(l.command_to_servo_ms)) c.command_to_servo_s->Observe(l.command_to_servo_ms * 1e-3);
  if (std::isfinite(compute_time_us)) c.compute_time_s->Observe(compute_time_us * 1e-6);
}

void Metrics::tracking(double pointing_error_deg, double target0_pointing_error_deg, double dtheta_pan_deg,
                       double dtheta_tilt_deg) {
  pointing_error_degrees_.Set(pointing_error_deg);
  target0_pointing_error_degrees_.Set(target0_pointing_error_deg);
  dtheta_pan_degrees_.Set(dtheta_pan_deg);
  dtheta_tilt_degrees_.Set(dtheta_tilt_deg);
}

void Metrics::goal(uint32_t client_id, uint64_t goal_seq, uint32_t mode, uint32_t state, double goal_error_deg) {
  goal_client_id_.Set(client_id);
  goal_seq_.Set(static_cast<double>(goal_seq));  // exact below 2^53 (the client's microsecond clock: until year 2255)
  goal_error_degrees_.Set(goal_error_deg);
  if (mode != goal_mode_now_) {
    for (size_t k = 0; k < goal_modes_.size(); ++k) goal_modes_[k]->Set(k == mode ? 1.0 : 0.0);
    goal_mode_now_ = mode;
  }
  if (state != goal_state_now_) {
    for (size_t k = 0; k < goal_states_.size(); ++k) goal_states_[k]->Set(k == state ? 1.0 : 0.0);
    goal_state_now_ = state;
  }
}

void Metrics::endpoint_seen(const std::string& service, const std::string& topic) {
  const prometheus::Labels l{{"service", service}, {"topic", topic}};
  for (prometheus::Family<prometheus::Counter>* f : {&deadline_missed_, &liveliness_lost_, &rejected_}) f->Add(l);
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

void Metrics::recording(bool paused, uint64_t samples_dropped, uint64_t free_bytes, bool disk_low) {
  recording_disk_low_.Set(disk_low ? 1.0 : 0.0);
  recording_paused_.Set(paused ? 1.0 : 0.0);
  recording_dropped_.Set(static_cast<double>(samples_dropped));
  recording_free_bytes_.Set(free_bytes == UINT64_MAX ? std::nan("") : static_cast<double>(free_bytes));
}

}  // namespace gaze::monitor
