// The real-time loops must not touch the heap: GazeController::step (Fig. 3:
// estimator -> control law -> IK) with add_measurement, the simulated head's
// servo step and the simulated camera. Every global operator new / delete is
// replaced by a counting version; counting is switched on only around the
// loops under test (gtest itself allocates freely outside).
#include "gaze/base_motion_sim.hpp"
#include "gaze/egomotion.hpp"
#include "gaze/gaze_controller.hpp"
#include "gaze/servo_core.hpp"
#include "gaze/servo_node.hpp"
#include "gaze/sim_camera.hpp"
#include "gaze/sim_head.hpp"
#include "gaze/sole_source.hpp"
#include "gaze/trajectory.hpp"

#include <gtest/gtest.h>

#include <array>
#include <cmath>
#include <atomic>
#include <cstdlib>
#include <new>
#include <string>
#include <string_view>

namespace {

std::atomic<bool> g_counting{false};
std::atomic<long> g_news{0};
std::atomic<long> g_deletes{0};

void* counted_alloc(std::size_t size) {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  void* p = std::malloc(size == 0 ? 1 : size);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

void* counted_alloc_nothrow(std::size_t size) noexcept {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  return std::malloc(size == 0 ? 1 : size);
}

void* counted_aligned_alloc_nothrow(std::size_t size, std::align_val_t al) noexcept {
  if (g_counting.load(std::memory_order_relaxed)) g_news.fetch_add(1, std::memory_order_relaxed);
  const auto a = static_cast<std::size_t>(al);
  const std::size_t rounded = ((size == 0 ? 1 : size) + a - 1) / a * a;  // aligned_alloc needs a multiple
  return std::aligned_alloc(a, rounded);
}

void* counted_aligned_alloc(std::size_t size, std::align_val_t al) {
  void* p = counted_aligned_alloc_nothrow(size, al);
  if (p == nullptr) throw std::bad_alloc();
  return p;
}

void counted_free(void* p) noexcept {
  if (p == nullptr) return;
  if (g_counting.load(std::memory_order_relaxed)) g_deletes.fetch_add(1, std::memory_order_relaxed);
  std::free(p);
}

}  // namespace

// Replacements of every replaceable global allocation function.
void* operator new(std::size_t size) { return counted_alloc(size); }
void* operator new[](std::size_t size) { return counted_alloc(size); }
void* operator new(std::size_t size, const std::nothrow_t&) noexcept { return counted_alloc_nothrow(size); }
void* operator new[](std::size_t size, const std::nothrow_t&) noexcept { return counted_alloc_nothrow(size); }
void* operator new(std::size_t size, std::align_val_t al) { return counted_aligned_alloc(size, al); }
void* operator new[](std::size_t size, std::align_val_t al) { return counted_aligned_alloc(size, al); }
void* operator new(std::size_t size, std::align_val_t al, const std::nothrow_t&) noexcept {
  return counted_aligned_alloc_nothrow(size, al);
}
void* operator new[](std::size_t size, std::align_val_t al, const std::nothrow_t&) noexcept {
  return counted_aligned_alloc_nothrow(size, al);
}
void operator delete(void* p) noexcept { counted_free(p); }
void operator delete[](void* p) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t) noexcept { counted_free(p); }
void operator delete(void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete(void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::align_val_t) noexcept { counted_free(p); }
void operator delete(void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
void operator delete[](void* p, std::size_t, std::align_val_t) noexcept { counted_free(p); }
void operator delete(void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_free(p); }
void operator delete[](void* p, std::align_val_t, const std::nothrow_t&) noexcept { counted_free(p); }

namespace {

using gaze::VecJ;

/// Counts heap operations between construction and stop().
class AllocationCounter {
 public:
  AllocationCounter() {
    g_news = 0;
    g_deletes = 0;
    g_counting = true;
  }
  ~AllocationCounter() { g_counting = false; }
  AllocationCounter(const AllocationCounter&) = delete;
  AllocationCounter& operator=(const AllocationCounter&) = delete;
  void stop() { g_counting = false; }
  long news() const { return g_news; }
  long deletes() const { return g_deletes; }
};

std::string config_path(const std::string& file) { return std::string(GAZE_SOURCE_DIR) + "/config/" + file; }

gaze::HeadModel head() {
  return gaze::HeadModel::from_urdf_file(config_path("armar3_head_6dof.urdf"), "head_base", "camera");
}

TEST(Allocation, TheCounterSeesEveryVariant) {
  // Guards the test itself: the replacements are in effect and count.
  AllocationCounter counter;
  int* a = new int(1);
  delete a;
  int* b = new int[4];
  delete[] b;
  int* c = new (std::nothrow) int(2);
  delete c;
  struct alignas(64) Wide {
    double d[8];
  };
  Wide* w = new Wide;
  delete w;
  Wide* wa = new Wide[2];
  delete[] wa;
  Wide* wn = new (std::nothrow) Wide;
  delete wn;
  std::string s(100, 'x');  // through std::allocator
  counter.stop();
  EXPECT_EQ(counter.news(), 7);
  EXPECT_EQ(counter.deletes(), 6);  // s is still alive
}

TEST(Allocation, TheCounterSeesLibraryAllocations) {
  // Loading a URDF does allocate: the counter sees allocations inside gaze_core.
  AllocationCounter counter;
  const gaze::HeadModel model = head();
  counter.stop();
  EXPECT_EQ(model.dof(), 6);
  EXPECT_GT(counter.news(), 10);
}

TEST(Allocation, GazeControllerStepAllocatesNothing) {
  const gaze::HeadModel model = head();
  gaze::GazeControllerParams params;
  params.ik.priority = VecJ(6);
  params.ik.priority << 4, 4, 4, 3, 1, 1;  // Sect. IV (f4 erratum)
  params.ik.accel_max = VecJ::Constant(6, 8.0);
  params.estimator.imm = true;  // as shipped in config/gaze.yaml
  params.estimator.rest_b_sigma_q = 0.5;
  gaze::GazeController controller(model, params);
  const auto trajectory = gaze::make_paper_trajectory();

  const double T = params.control.period_s;
  VecJ q = VecJ::Zero(6);
  gaze::CycleInput in;
  in.q_rad = q;
  uint64_t seq = 0;
  double next_capture = 0.007;
  std::array<int, 5> status_counts{};
  std::array<int, 6> verdict_counts{};

  auto cycle = [&](int k) {
    const double t = k * T;
    // A gap in the observations between 15 and 16 s: COASTING, TARGET_LOST, re-acquisition.
    while (next_capture + 0.040 <= t) {
      gaze::Measurement m;
      m.capture_time_s = next_capture;
      m.seq = ++seq;
      m.p_m = trajectory->position_m(next_capture);
      if (!(next_capture > 15.0 && next_capture < 16.0)) {
        ++verdict_counts[static_cast<size_t>(controller.add_measurement(m, t))];
      }
      next_capture += 0.050;
    }
    // Every 100th cycle: no joint state.
    in.t_s = t;
    in.q_rad = q;
    in.joint_state_valid = (k % 100) != 50;
    const gaze::CycleOutput& out = controller.step(in);
    ++status_counts[static_cast<size_t>(out.status)];
    q += out.qd_cmd_radps * T;
  };

  cycle(0);  // warm-up
  AllocationCounter counter;
  for (int k = 1; k <= 1000; ++k) cycle(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  // The loop went through every status and fused observations.
  EXPECT_GT(status_counts[static_cast<size_t>(gaze::GazeStatus::kTracking)], 500);
  EXPECT_GT(status_counts[static_cast<size_t>(gaze::GazeStatus::kCoasting)], 0);
  EXPECT_GT(status_counts[static_cast<size_t>(gaze::GazeStatus::kTargetLost)], 0);
  EXPECT_GT(status_counts[static_cast<size_t>(gaze::GazeStatus::kNoJointState)], 0);
  EXPECT_GT(verdict_counts[static_cast<size_t>(gaze::MeasurementVerdict::kFused)], 500);
  EXPECT_TRUE(q.allFinite());
}

// Egomotion compensation: base-motion samples every 5 ms (some bad, and an
// outage: STALE, the fallback event, then EGOMOTION_RESUMED and the filters'
// restart), observations mapped to W, the feedforward with the base's lead.
TEST(Allocation, EgomotionCompensationAllocatesNothing) {
  const gaze::HeadModel model = head();
  gaze::GazeControllerParams params;
  params.ik.priority = VecJ(6);
  params.ik.priority << 4, 4, 4, 3, 1, 1;
  params.ik.accel_max = VecJ::Constant(6, 8.0);
  params.estimator.imm = true;
  gaze::GazeController controller(model, params);
  const auto base = gaze::make_torso_yaw_motion();
  const Eigen::Vector3d target_w(1.1, 0.2, 0.25);
  const double T = params.control.period_s;
  gaze::CycleInput in;
  in.q_rad = VecJ::Zero(6);
  uint64_t seq = 0;
  double next_capture = 0.007, next_imu = 0.0;
  std::array<int, 3> ego_counts{};
  std::array<char, 96> rejected_text{};
  auto cycle = [&](int k) {
    const double t = k * T;
    while (next_imu <= t) {
      gaze::BaseMotion b = base->at(next_imu);
      if (static_cast<long>(next_imu * 200.0) % 97 == 3) b.omega_w_radps.x() = std::nan("");  // refused
      if (!(next_imu > 12.0 && next_imu < 13.0)) controller.add_base_motion(b, t);
      next_imu += 0.005;
    }
    while (next_capture + 0.040 <= t) {
      gaze::Measurement m;
      m.capture_time_s = next_capture;
      m.seq = ++seq;
      m.p_m = gaze::to_base(base->at(next_capture), target_w);
      controller.add_measurement(m, t);
      next_capture += 0.050;
    }
    if ((k > 0 && k % 150 == 0) || k == 420) {  // world-frame goals: mapped with the base every cycle; refused while stale (k 420)
      gaze::GazeGoal g;
      g.client_id = 4;
      g.goal_seq = static_cast<uint64_t>(k) + 1;
      g.mode = k % 300 == 0 ? gaze::GoalMode::kTrackTarget : gaze::GoalMode::kLookAtPoint;
      g.frame = gaze::GoalFrame::kWorld;
      g.point_m = Eigen::Vector3d(1.2, -0.1, 0.2);
      controller.submit_goal(g, t);
    }
    in.t_s = t;
    const gaze::CycleOutput& out = controller.step(in);
    ++ego_counts[static_cast<size_t>(out.egomotion)];
    in.q_rad += out.qd_cmd_radps * T;
    gaze::GazeEvent e;
    while (controller.events().pop(e)) {
      if (e.type == gaze::GazeEventType::kGoalRejected) {
        std::snprintf(rejected_text.data(), rejected_text.size(), "%s", e.text.data());
      }
    }
  };
  cycle(0);
  AllocationCounter counter;
  for (int k = 1; k <= 1000; ++k) cycle(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_GT(ego_counts[static_cast<size_t>(gaze::EgomotionState::kCompensating)], 900);
  EXPECT_GT(ego_counts[static_cast<size_t>(gaze::EgomotionState::kStale)], 20);
  EXPECT_GT(controller.base_motion_counters().rejected(), 0U);
  EXPECT_GE(controller.goals_accepted(), 5U);
  EXPECT_EQ(controller.goals_rejected(), 1U) << rejected_text.data();  // the world goal while the stream was stale
  EXPECT_TRUE(in.q_rad.allFinite());
}

// The two-eye head: the 3-row fixation task (vergence row, 3 x 7 pseudoinverse).
TEST(Allocation, TwoEyeGazeControllerStepAllocatesNothing) {
  const gaze::HeadModel model =
      gaze::HeadModel::from_urdf_file_two_eyes(config_path("armar3_head_7dof.urdf"), "head_base", "eye_left_camera", "eye_right_camera");
  ASSERT_EQ(model.dof(), 7);
  gaze::GazeControllerParams params;
  params.ik.priority = VecJ(7);
  params.ik.priority << 4, 4, 4, 3, 1, 1, 1;
  params.ik.accel_max = VecJ::Constant(7, 8.0);
  params.estimator.imm = true;
  gaze::GazeController controller(model, params);
  const auto trajectory = gaze::make_paper_trajectory();
  const double T = params.control.period_s;
  VecJ q = model.centre();
  gaze::CycleInput in;
  uint64_t seq = 0;
  double next_capture = 0.007;
  int tracking = 0;
  auto cycle = [&](int k) {
    const double t = k * T;
    while (next_capture + 0.040 <= t) {
      gaze::Measurement m;
      m.capture_time_s = next_capture;
      m.seq = ++seq;
      m.p_m = trajectory->position_m(next_capture);
      controller.add_measurement(m, t);
      next_capture += 0.050;
    }
    in.t_s = t;
    in.q_rad = q;
    const gaze::CycleOutput& out = controller.step(in);
    tracking += out.status == gaze::GazeStatus::kTracking ? 1 : 0;
    q += out.qd_cmd_radps * T;
  };
  cycle(0);
  AllocationCounter counter;
  for (int k = 1; k <= 1000; ++k) cycle(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_GT(tracking, 900);
  EXPECT_GT(std::abs(controller.last().vergence.theta_rad), 0.0);  // the vergence row ran
  EXPECT_TRUE(q.allFinite());
}

TEST(Allocation, RejectedMeasurementsAllocateNothing) {
  const gaze::HeadModel model = head();
  gaze::GazeController controller(model, gaze::GazeControllerParams{});
  gaze::Measurement m;
  m.capture_time_s = 0.0;
  m.seq = 1;
  m.p_m = Eigen::Vector3d(1.0, 0.0, 0.2);
  controller.add_measurement(m, 0.0);  // warm-up and initialise
  AllocationCounter counter;
  for (int k = 0; k < 1000; ++k) {
    gaze::Measurement bad = m;  // duplicate, NaN, future, too old in turn
    switch (k % 4) {
      case 0: break;
      case 1: bad.p_m.x() = std::nan(""); break;
      case 2: bad.capture_time_s = 10.0; bad.seq = 2; break;
      case 3: bad.capture_time_s = -5.0; bad.seq = 3; break;
    }
    controller.add_measurement(bad, 0.01);
  }
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(controller.estimator().counters().rejected(), 1000u);
}

TEST(Allocation, SimHeadAndSimCameraAllocateNothing) {
  const gaze::HeadModel model = head();
  gaze::SimHeadParams hp;
  hp.accel_max_radps2 = VecJ::Constant(6, 20.0);
  gaze::SimHead sim_head(model, hp);
  const auto trajectory = gaze::make_paper_trajectory();
  gaze::SimCameraParams cp;
  cp.dropout_probability = 0.1;
  gaze::SimCamera camera(*trajectory, cp);

  VecJ cmd = VecJ::Zero(6);
  gaze::Measurement m;
  int delivered = 0;
  auto cycle = [&](int k) {
    // 30 ms control period, 1 kHz servo loop.
    const double t = k * 0.030;
    camera.capture_until(t);
    while (camera.deliver(t, m)) ++delivered;
    for (int i = 0; i < 6; ++i) cmd[i] = 0.5 * std::sin(0.7 * t + i);
    sim_head.command(cmd);
    for (int s = 0; s < 30; ++s) sim_head.step();
  };
  cycle(0);  // warm-up
  AllocationCounter counter;
  for (int k = 1; k <= 1000; ++k) cycle(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_GT(delivered, 400);   // ~600 frames in 30 s, 10 % dropped
  EXPECT_GT(camera.dropped(), 0u);
  EXPECT_TRUE(sim_head.q_rad().allFinite());
  EXPECT_GT((sim_head.q_rad() - model.centre()).norm(), 0.0);  // it moved
}


// The servo loop's policy through commands, a board fault and its clearing,
// and the intrusion checks on every command: nothing on the heap.
TEST(Allocation, ServoCoreWithFaultsAndSoleSourceAllocateNothing) {
  const gaze::HeadModel model = head();
  gaze::servo::ServoCoreParams p;
  gaze::servo::ServoCore core(model, VecJ::Constant(6, 20.0), p);
  gaze::SoleSource by_strength(100000000), by_id(100000000);
  VecJ q = model.centre(), qd = VecJ::Zero(6);
  const double v[8] = {0.2, 0, 0, 0, 0, 0.2, 0, 0};
  int64_t mono = 1000000000;
  uint64_t seq = 0;
  auto tick = [&](int k) {
    mono += 1000000;
    if (k % 30 == 0) {
      gaze::servo::CommandSample c;
      c.writer = 11;
      c.strength = 100;
      c.seq = ++seq;
      c.controller_id = 1;
      c.n_joints = 6;
      c.velocity_radps = v;
      c.stamp_rt_ns = mono - 200000;
      by_strength.offer(c.writer, 100, mono);
      by_id.offer(c.writer, 1, mono);
      by_strength.offer(12, 100, mono);  // an intruder, refused
      core.offer(c, mono, mono);
    }
    gaze::servo::TickInput in;
    in.mono_ns = mono;
    in.rt_ns = mono;
    in.have_state = true;
    in.q_rad = &q;
    in.qd_radps = &qd;
    in.alive_writers = 1;
    in.backend_fault = (k / 500) % 2 == 1;  // a fault every other half second
    qd = *core.tick(in).velocity_radps;
  };
  tick(0);
  AllocationCounter counter;
  for (int k = 1; k <= 3000; ++k) tick(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_EQ(core.counters().faults, 3u);
  EXPECT_TRUE(by_strength.intrusion());
}

// The servo gateway's node around the core: offers with the intrusion
// trackers, regular ticks and ticks between them, the records, the health
// text, an intrusion and the shutdown ramp.
TEST(Allocation, ServoNodeTicksBetweenTicksIntrusionAndShutdownAllocateNothing) {
  const gaze::HeadModel model = head();
  gaze::servo::ServoNodeParams p;
  gaze::servo::ServoNode node(model, VecJ::Constant(6, 20.0), p);
  VecJ q = model.centre(), qd = VecJ::Zero(6);
  const double v[8] = {0.2, 0, 0, 0, 0, 0.2, 0, 0};
  int64_t mono = 1000000000;
  uint64_t seq = 0;
  long health_chars = 0;
  auto input = [&](int64_t now) {
    gaze::servo::NodeTickInput in;
    in.mono_ns = now;
    in.rt_ns = now;
    in.step_mono_ns = now;
    in.have_state = true;
    in.q_rad = &q;
    in.qd_radps = &qd;
    in.alive_writers = 1;
    return in;
  };
  auto offer = [&](uint64_t writer, uint32_t id, int64_t now) {
    gaze::servo::CommandSample c;
    c.writer = writer;
    c.strength = 100;
    c.seq = ++seq;
    c.controller_id = id;
    c.n_joints = 6;
    c.velocity_radps = v;
    c.stamp_rt_ns = now - 200000;
    node.offer(c, true);
  };
  auto tick = [&](int k) {
    mono += 1000000;
    if (k % 30 == 15) {  // a command between two ticks
      const int64_t now = mono + 300000;
      if (node.applies_on_wake(mono + 1000000, now)) {
        node.begin_between(mono + 1000000, now, now);
        offer(11, 1, now);
        if (const gaze::servo::NodeOutput* o = node.tick_between(input(now))) qd = *o->tick->velocity_radps;
      }
    }
    node.begin_tick(mono, mono, mono - 500000, 1);
    if (k % 30 == 0) offer(11, 1, mono);
    if (k == 2000) offer(12, 1, mono);  // a second controller with the same id: intrusion
    const gaze::servo::NodeOutput& o = node.tick(input(mono));
    qd = *o.tick->velocity_radps;
    if (o.health_due) health_chars += static_cast<long>(std::string_view(node.health_text({})).size());
  };
  tick(0);
  AllocationCounter counter;
  for (int k = 1; k <= 3000; ++k) tick(k);
  for (int k = 0; k < 100; ++k) node.shutdown_tick(true, q);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_GT(node.between_ticks(), 50u);
  EXPECT_EQ(node.exit_status(), 4);
  EXPECT_GT(health_chars, 0);
}

}  // namespace

TEST(Allocation, GoalsSaccadesTargetsAndEventsAllocateNothing) {
  // Goals of every mode (valid and invalid), saccades, joint locks, several
  // targets and the event queue, in the loop: nothing touches the heap.
  const gaze::HeadModel model = head();
  gaze::GazeControllerParams p;
  p.ik.priority = gaze::VecJ::Ones(model.dof());
  p.goals.saccade_priority = gaze::VecJ::Constant(model.dof(), 10.0);
  gaze::GazeController controller(model, p);
  gaze::VecJ q = model.centre();
  gaze::CycleInput in;
  in.q_rad = q;
  const double T = p.control.period_s;
  uint64_t seq = 0;
  gaze::GazeEvent e;
  size_t events = 0;
  auto cycle = [&](int k) {
    const double t = k * T;
    gaze::Measurement m;
    m.capture_time_s = t - 0.04;
    m.seq = static_cast<uint64_t>(k) + 1;
    m.target_id = static_cast<uint32_t>(k % 3);  // targets 0, 1, 2
    m.p_m = Eigen::Vector3d(1.1, 0.2 * (k % 3) - 0.2, 0.15);
    controller.add_measurement(m, t);
    if (k % 20 == 0) {
      gaze::GazeGoal g;
      g.client_id = 3;
      g.goal_seq = ++seq;
      g.mode = static_cast<gaze::GoalMode>((k / 20) % gaze::kGoalModeCount);
      g.target_id = static_cast<uint32_t>((k / 20) % 4);  // 3 is unknown: rejected
      g.point_m = Eigen::Vector3d(1.0, (k % 40 == 0) ? 0.4 : -0.4, 0.1);
      g.angles_rad = Eigen::Vector2d(0.3, 0.0);
      g.pixel_px = {100.0, 100.0, 0.0, 0.0};
      g.depth_m = 1.0;
      g.lock_mask = (k % 60 == 0) ? 0b000111U : 0U;
      if (k % 100 == 0) g.point_m.x() = std::nan("");
      controller.submit_goal(g, t);
    }
    in.t_s = t;
    in.q_rad = q;
    in.joint_state_valid = (k % 97) != 50;
    const gaze::CycleOutput& out = controller.step(in);
    q += out.qd_cmd_radps * T;
    while (controller.events().pop(e)) ++events;
  };
  cycle(0);
  AllocationCounter counter;
  for (int k = 1; k <= 1000; ++k) cycle(k);
  counter.stop();
  EXPECT_EQ(counter.news(), 0);
  EXPECT_EQ(counter.deletes(), 0);
  EXPECT_GT(controller.goals_accepted(), 20u);
  EXPECT_GT(controller.goals_rejected(), 2u);
  EXPECT_GT(events, 100u);
  EXPECT_TRUE(q.allFinite());
}
