// gaze::monitor::LiveView, the web view's state, without DDS or HTTP: the
// ring keeps the newest cycles and answers only those after `since`; a
// service is up, down after LiveView::kDownAfterS without health, or stopped;
// the QoS events are the newest, newest first; and its memory is that of its
// construction (the ring does not grow).
#include "live_view.hpp"

#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include <cmath>
#include <cstring>

namespace {

using gaze::monitor::LiveView;
using gaze::monitor::ViewCycle;
using nlohmann::json;

constexpr int64_t kS = 1'000'000'000;

LiveView make(size_t capacity) { return LiveView(capacity, {{"a", -45, 45}, {"b", -30, 30}}, "live"); }

ViewCycle cycle(uint64_t k) {
  ViewCycle c;
  c.time_ns = static_cast<int64_t>(k) * 30'000'000;
  c.cycle = k;
  c.controller_id = 1;
  c.status = 1;
  c.observation_is_new = k % 2 == 0;
  c.pointing_error_deg = k == 3 ? std::nan("") : 0.5;
  c.n_joints = 2;
  c.q_deg[0] = static_cast<double>(k);
  c.q_deg[1] = -static_cast<double>(k);
  for (double& l : c.latency_ms) l = 1.0;
  return c;
}

gaze_msgs_ServiceHealth health(const char* service, uint32_t instance, const char* state) {
  gaze_msgs_ServiceHealth h{};
  std::strncpy(h.service, service, sizeof h.service - 1);
  std::strncpy(h.state, state, sizeof h.state - 1);
  h.instance_id = instance;
  h.n_topics = 1;
  std::strncpy(h.topics[0].topic, "gaze/joint_state", sizeof h.topics[0].topic - 1);
  h.topics[0].deadline_missed = 2;
  h.topics[0].alive_writers = 1;
  return h;
}

TEST(LiveView, TheRingKeepsTheNewestCyclesAndAnswersThoseAfterSince) {
  LiveView v = make(10);
  for (uint64_t k = 1; k <= 25; ++k) v.add_cycle(cycle(k));
  json all = json::parse(v.state_json(0, 0, 0));
  ASSERT_EQ(all["cycles"]["cycle"].size(), 10u) << "only the ring's size";
  EXPECT_EQ(all["cycles"]["cycle"][0], 16u);
  EXPECT_EQ(all["cycles"]["cycle"][9], 25u);
  EXPECT_EQ(all["last_seq"], 25u);
  const json after = json::parse(v.state_json(22, 0, 0));
  ASSERT_EQ(after["cycles"]["seq"].size(), 3u);
  EXPECT_EQ(after["cycles"]["seq"][0], 23u);
  EXPECT_EQ(after["cycles"]["q_deg"].size(), 2u);
  EXPECT_EQ(after["cycles"]["q_deg"][1][0], -23.0);
  const json none = json::parse(v.state_json(25, 0, 0));
  EXPECT_TRUE(none["cycles"]["seq"].empty());
  EXPECT_EQ(none["last_seq"], 25u) << "nothing new: the page keeps its place";
  EXPECT_EQ(v.capacity(), 10u);
}

TEST(LiveView, NonFiniteValuesAndStaleStagesAreNull) {
  LiveView v = make(8);
  for (uint64_t k = 1; k <= 4; ++k) v.add_cycle(cycle(k));
  const json c = json::parse(v.state_json(0, 0, 0))["cycles"];
  EXPECT_TRUE(c["error_deg"][2].is_null()) << "NaN (no truth) is no JSON number";
  // Cycle 1 fused no new observation: its capture stages repeat an old one.
  EXPECT_TRUE(c["latency_ms"][0][0].is_null());
  EXPECT_EQ(c["latency_ms"][0][1], 1.0);
  EXPECT_EQ(c["latency_ms"][4][0], 1.0) << "the servo stages belong to every cycle";
}

TEST(LiveView, AServiceIsUpDownAfterTheBoundOrStopped) {
  LiveView v = make(4);
  v.health(health("vision_gateway", 7, "sim paper t 3.0 s"), 100 * kS, 100 * kS);
  v.health(health("servo_gateway", 0, "TRACKING"), 100 * kS, 100 * kS);
  auto svc = [&](int64_t now, const char* name) {
    const json state = json::parse(v.state_json(0, now, now));
    for (const json& s : state["services"]) {
      if (s["service"] == name) return s;
    }
    return json();
  };
  EXPECT_EQ(svc(101 * kS, "vision_gateway")["health"], "up");
  EXPECT_EQ(svc(101 * kS, "vision_gateway")["topics"][0]["deadline_missed"], 2u);
  const auto bound = static_cast<int64_t>(LiveView::kDownAfterS * 1e9);
  EXPECT_EQ(svc(100 * kS + bound, "vision_gateway")["health"], "up");
  EXPECT_EQ(svc(100 * kS + bound + 1, "vision_gateway")["health"], "down");
  EXPECT_FALSE(svc(100 * kS + bound + 1, "vision_gateway")["up"].get<bool>());
  v.health(health("vision_gateway", 7, "sim paper t 27.0 s, stopped"), 102 * kS, 102 * kS);
  EXPECT_EQ(svc(102 * kS, "vision_gateway")["health"], "stopped");
  EXPECT_EQ(svc(102 * kS, "vision_gateway")["health_samples"], 2u) << "the same (service, instance): one row";
  // Sorted by service name.
  const json all = json::parse(v.state_json(0, 102 * kS, 102 * kS))["services"];
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0]["service"], "servo_gateway");
}

TEST(LiveView, ANewServiceWithEveryRowTakenReplacesTheOneSilentLongest) {
  LiveView v = make(4);
  for (uint32_t i = 0; i < LiveView::kServices; ++i) {
    v.health(health("gaze_controller", i, "TRACKING"), (10 + i) * kS, (10 + i) * kS);
  }
  v.health(health("gaze_controller", 999, "TRACKING"), 100 * kS, 100 * kS);
  const json all = json::parse(v.state_json(0, 100 * kS, 100 * kS))["services"];
  ASSERT_EQ(all.size(), LiveView::kServices);
  bool has_new = false, has_oldest = false;
  for (const json& s : all) {
    has_new |= s["instance"] == 999u;
    has_oldest |= s["instance"] == 0u;
  }
  EXPECT_TRUE(has_new);
  EXPECT_FALSE(has_oldest);
}

TEST(LiveView, TheNewestQosEventsNewestFirst) {
  LiveView v = make(4);
  for (int k = 0; k < static_cast<int>(LiveView::kEvents) + 10; ++k) {
    v.qos_event(k, "servo_gateway", 0, "gaze/joint_command", "deadline_missed", k == 0 ? -1 : k - 1, k);
  }
  const json j = json::parse(v.state_json(0, 0, 0));
  ASSERT_EQ(j["qos_events"].size(), LiveView::kEvents);
  EXPECT_EQ(j["qos_events"][0]["new"], static_cast<int>(LiveView::kEvents) + 9);
  EXPECT_EQ(j["qos_events_total"], LiveView::kEvents + 10);
  v.totals(100, 2, 5, 1);
  const json t = json::parse(v.state_json(0, 0, 0));
  EXPECT_EQ(t["cycles_total"], 100u);
  EXPECT_EQ(t["deadline_missed"], 5u);
}

TEST(LiveView, InfoHasTheJointsTheirLimitsAndTheStatusNames) {
  const json i = json::parse(make(33).info_json());
  EXPECT_EQ(i["mode"], "live");
  EXPECT_EQ(i["capacity"], 33u);
  ASSERT_EQ(i["joints"].size(), 2u);
  EXPECT_EQ(i["joints"][1]["min_deg"], -30.0);
  EXPECT_EQ(i["status_names"][1], "TRACKING");
  EXPECT_EQ(i["latency_stages"].size(), 5u);
}

}  // namespace
