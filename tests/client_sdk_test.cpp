// The application SDK's client (gaze/client.hpp, libgaze_client.so: this test
// links the shared library applications link, not the services' gaze_dds):
//  - it never throws and logs nothing unless asked: a missing configuration
//    or CYCLONEDDS_URI is ok() false with the reason;
//  - event semantics (docs/GOALS.md "Events"): against the running system
//    (servo_gateway, gaze_controller, vision_gateway as processes, DDS
//    domains 82 and 83), every event reaches next_event, those the waits
//    looked at included, in order; the reference is this test's own raw DDS
//    reader of gaze/gaze_event (Cyclone's C API, not the client);
//  - events of another process's goals (gazectl) are marked mine == false,
//    the client's own mine == true, also through the on_event callback.
#include "gaze/client.hpp"
#include "gaze_msgs.h"
#include "support/process.hpp"

#include <dds/dds.h>
#include <gtest/gtest.h>

#include <algorithm>
#include <map>
#include <set>

namespace gaze {
namespace {

using namespace std::chrono_literals;

std::string bin(const std::string& name) { return std::string(GAZE_BIN_DIR) + "/" + name; }

/// Every gaze/gaze_event sample, by Cyclone's C API alone (the independent reference).
class RawEventReader {
 public:
  explicit RawEventReader(int domain) {
    participant_ = dds_create_participant(static_cast<dds_domainid_t>(domain), nullptr, nullptr);
    dds_qos_t* pq = dds_create_qos();
    dds_qset_partition1(pq, "gaze.head0");
    const dds_entity_t sub = dds_create_subscriber(participant_, pq, nullptr);
    dds_delete_qos(pq);
    const dds_entity_t topic = dds_create_topic(participant_, &gaze_msgs_GazeEvent_desc, "gaze/gaze_event", nullptr, nullptr);
    dds_qos_t* q = dds_create_qos();
    dds_qset_reliability(q, DDS_RELIABILITY_RELIABLE, DDS_MSECS(100));
    dds_qset_history(q, DDS_HISTORY_KEEP_LAST, 64);
    dds_qset_durability(q, DDS_DURABILITY_TRANSIENT_LOCAL);
    reader_ = dds_create_reader(sub, topic, q, nullptr);
    dds_delete_qos(q);
  }
  ~RawEventReader() { dds_delete(participant_); }
  bool ok() const { return participant_ > 0 && reader_ > 0; }
  /// Takes what arrived.
  void take() {
    gaze_msgs_GazeEvent buf[16];
    void* ptrs[16];
    dds_sample_info_t info[16];
    for (int i = 0; i < 16; ++i) ptrs[i] = &buf[i];
    for (;;) {
      const dds_return_t n = dds_take(reader_, ptrs, info, 16, 16);
      for (int i = 0; i < n; ++i) {
        if (info[i].valid_data) events.push_back(buf[i]);
      }
      if (n < 16) break;
    }
  }
  std::vector<gaze_msgs_GazeEvent> events;

 private:
  dds_entity_t participant_ = 0, reader_ = 0;
};

/// The system on a domain of its own.
class System {
 public:
  System(int domain, const std::string& name) {
    testing::use_loopback_domain(domain);
    dir = testing::test_dir(name);
    procs.start("servo_gateway", {bin("servo_gateway")}, dir + "/servo_gateway.log");
    procs.start("gaze_controller", {bin("gaze_controller")}, dir + "/gaze_controller.log");
    procs.start("vision_gateway", {bin("vision_gateway"), "--source", "sim", "--trajectory", "static", "--min-readers", "1"},
                dir + "/vision_gateway.log");
  }
  std::string logs() const {
    std::string s;
    for (const char* f : {"gaze_controller", "servo_gateway", "vision_gateway", "gazectl"}) {
      s += std::string("---- ") + f + "\n" + testing::ProcessGroup::read_file(dir + "/" + f + ".log");
    }
    return s;
  }
  std::string dir;
  testing::ProcessGroup procs;
};

ClientOptions options() {
  ClientOptions o;
  o.config_path = testing::source_dir() + "/config/gaze.yaml";
  return o;
}

std::pair<uint32_t, uint64_t> key(const gaze_msgs_GazeEvent& e) { return {e.controller_id, e.event_seq}; }
std::pair<uint32_t, uint64_t> key(const Event& e) { return {e.controller_id, e.event_seq}; }

TEST(ClientSdk, StartFailuresAreReportedNotThrownAndNothingIsLogged) {
  testing::use_loopback_domain(83);
  std::vector<std::string> lines;
  ClientOptions o;
  o.config_path = "/nonexistent/gaze.yaml";
  o.log = [&lines](LogLevel, const std::string& l) { lines.push_back(l); };
  Client bad(o);
  EXPECT_FALSE(bad.ok());
  EXPECT_NE(bad.error().find("/nonexistent/gaze.yaml"), std::string::npos) << bad.error();
  EXPECT_EQ(lines.size(), 1u);  // the error, to the callback that asked for it
  EXPECT_EQ(bad.look_at({1.0, 0.0, 0.0}), 0u);
  EXPECT_EQ(bad.wait_motion_done(1, 0.1).outcome, Client::Outcome::kError);
  Event e;
  EXPECT_FALSE(bad.next_event(e, 0.0));
  // Without CYCLONEDDS_URI: refused, like every service and gazectl.
  unsetenv("CYCLONEDDS_URI");
  Client no_uri(options());
  EXPECT_FALSE(no_uri.ok());
  EXPECT_NE(no_uri.error().find("CYCLONEDDS_URI"), std::string::npos) << no_uri.error();
  testing::use_loopback_domain(83);
  // A bad GAZE_DDS_DOMAIN is an error, not an exception.
  setenv("GAZE_DDS_DOMAIN", "999", 1);
  Client bad_domain(options());
  EXPECT_FALSE(bad_domain.ok());
  EXPECT_NE(bad_domain.error().find("GAZE_DDS_DOMAIN"), std::string::npos) << bad_domain.error();
  testing::use_loopback_domain(83);
  // GAZE_CONFIG is used when no path is given.
  setenv("GAZE_CONFIG", "/nonexistent/from_env.yaml", 1);
  Client from_env{ClientOptions{}};
  unsetenv("GAZE_CONFIG");
  EXPECT_NE(from_env.error().find("/nonexistent/from_env.yaml"), std::string::npos) << from_env.error();
  // Without a log callback nothing reaches stdout or stderr (the process's
  // own descriptors, redirected to a file while the client starts and waits).
  const std::string captured = testing::test_dir("client_sdk_quiet") + "/out.txt";
  fflush(stdout);
  fflush(stderr);
  const int saved_out = dup(1), saved_err = dup(2);
  const int file = ::open(captured.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  dup2(file, 1);
  dup2(file, 2);
  {
    Client quiet(options());
    quiet.wait_for_controller(0.3);
    quiet.wait_motion_done(quiet.look_at({1.0, 0.0, 0.0}), 0.2);
  }
  fflush(stdout);
  fflush(stderr);
  dup2(saved_out, 1);
  dup2(saved_err, 2);
  ::close(file);
  ::close(saved_out);
  ::close(saved_err);
  EXPECT_EQ(testing::ProcessGroup::read_file(captured), "") << "the client wrote to stdout or stderr without being asked";
  Client good(options());
  ASSERT_TRUE(good.ok()) << good.error();
  EXPECT_EQ(good.domain_id(), 83);
  EXPECT_EQ(good.joint_names().size(), 6u);
  std::string why;
  EXPECT_EQ(good.lock_mask({"neck"}, &why), 0b001111u);
  EXPECT_EQ(good.lock_mask({"nose"}, &why), 0u);
  EXPECT_NE(why.find("nose"), std::string::npos);
}

TEST(ClientSdk, EveryEventReachesNextEventAfterTheWaits) {
  System sys(82, "client_sdk_events");
  RawEventReader raw(82);
  ASSERT_TRUE(raw.ok());
  Client head(options());
  ASSERT_TRUE(head.ok()) << head.error();
  ASSERT_TRUE(head.wait_for_controller(15.0)) << sys.logs();
  std::vector<uint64_t> goals;
  for (const Eigen::Vector3d& p : {Eigen::Vector3d(1.0, 0.3, 0.2), Eigen::Vector3d(1.0, -0.3, 0.0)}) {
    const uint64_t g = head.look_at(p);
    ASSERT_NE(g, 0u) << head.error();
    ASSERT_EQ(head.wait_accepted(g, 3.0).outcome, Client::Outcome::kAccepted) << sys.logs();
    ASSERT_EQ(head.wait_motion_done(g, 10.0).outcome, Client::Outcome::kDone) << sys.logs();
    // A second wait on the same goal answers at once: the waits take nothing.
    EXPECT_EQ(head.wait_motion_done(g, 0.0).outcome, Client::Outcome::kDone);
    goals.push_back(g);
  }
  std::vector<Event> got;
  for (Event e; head.next_event(e, 0.5);) got.push_back(e);
  std::this_thread::sleep_for(200ms);
  raw.take();
  // The reference: every event of this client's goals the raw reader saw.
  std::vector<std::pair<uint32_t, uint64_t>> want, have;
  for (const gaze_msgs_GazeEvent& e : raw.events) {
    if (e.client_id == head.client_id()) want.push_back(key(e));
  }
  std::map<uint64_t, std::vector<std::string>> per_goal;
  for (const Event& e : got) {
    EXPECT_EQ(e.mine, e.client_id == head.client_id());
    if (e.mine) {
      have.push_back(key(e));
      per_goal[e.goal_seq].push_back(e.type_name());
    }
  }
  ASSERT_GE(want.size(), 4u) << "the raw reader saw too few events: " << sys.logs();
  EXPECT_EQ(have, want) << "next_event did not return exactly the client's events the raw reader saw, in order";
  for (const uint64_t g : goals) {
    const std::vector<std::string>& t = per_goal[g];
    const auto acc = std::find(t.begin(), t.end(), "GOAL_ACCEPTED");
    const auto done = std::find(t.begin(), t.end(), "MOTION_DONE");
    EXPECT_TRUE(acc != t.end() && done != t.end() && acc < done) << "goal " << g << ": ACCEPTED then MOTION_DONE expected";
  }
  // In order: event_seq increases per controller.
  for (size_t i = 1; i < got.size(); ++i) {
    if (got[i].controller_id == got[i - 1].controller_id) {
      EXPECT_GT(got[i].event_seq, got[i - 1].event_seq);
    }
  }
}

TEST(ClientSdk, EventsOfAnotherProcessGoalsAreNotMineAlsoThroughTheCallback) {
  System sys(83, "client_sdk_others");
  Client head(options());
  ASSERT_TRUE(head.ok()) << head.error();
  ASSERT_TRUE(head.wait_for_controller(15.0)) << sys.logs();
  std::vector<Event> seen;
  head.on_event([&seen](const Event& e) { seen.push_back(e); });
  const uint64_t mine = head.look_at({1.0, 0.2, 0.1});
  ASSERT_EQ(head.wait_motion_done(mine, 10.0).outcome, Client::Outcome::kDone) << sys.logs();
  // Another client, another process: gazectl.
  const size_t i = sys.procs.start("gazectl", {bin("gazectl"), "look-at", "1.0", "-0.2", "0.0", "--wait"},
                                   sys.dir + "/gazectl.log");
  const int st = sys.procs.wait(i, 20s);
  ASSERT_TRUE(st >= 0 && WIFEXITED(st) && WEXITSTATUS(st) == 0) << sys.logs();
  Status s;
  ASSERT_TRUE(head.status(s, 2.0));
  EXPECT_FALSE(s.goal_is_mine);
  EXPECT_NE(s.goal_client_id, head.client_id());
  head.poll(0.3);
  Event e;
  EXPECT_FALSE(head.next_event(e, 0.0)) << "with a callback, events do not also queue";
  std::set<uint32_t> other_clients;
  int mine_done = 0, other_done = 0;
  for (const Event& ev : seen) {
    EXPECT_EQ(ev.mine, ev.client_id == head.client_id());
    if (ev.type != GazeEventType::kMotionDone) continue;
    if (ev.mine && ev.goal_seq == mine) ++mine_done;
    if (!ev.mine && ev.client_id != 0) {
      ++other_done;
      other_clients.insert(ev.client_id);
    }
  }
  EXPECT_EQ(mine_done, 1);
  EXPECT_EQ(other_done, 1) << "gazectl's MOTION_DONE, marked not mine";
  EXPECT_EQ(other_clients.size(), 1u);
  EXPECT_EQ(other_clients.count(s.goal_client_id), 1u) << "the goal in force is gazectl's";
}

}  // namespace
}  // namespace gaze
