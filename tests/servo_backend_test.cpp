// The servo gateway's simulated backend with commands applied between two
// ticks (servo_gateway.apply_on_arrival): the head moves on the command it
// held until each arrival and on the new one from then on, exactly as a
// reference SimHead stepped over the same parts of the period; the next
// tick's write continues from there.
#include "backend.hpp"
#include "gaze/config.hpp"

#include <gtest/gtest.h>

namespace gaze {
namespace {

GazeConfig cfg() { return load_config(std::string(GAZE_SOURCE_DIR) + "/config/gaze.yaml"); }

void expect_state(servo::Backend& b, const SimHead& ref, const char* what) {
  VecJ q(ref.q_rad().size()), qd(ref.q_rad().size());
  int64_t stamp = 0;
  ASSERT_EQ(b.read(q, qd, stamp), servo::BackendStatus::kOk);
  for (int i = 0; i < q.size(); ++i) {
    EXPECT_NEAR(q[i], ref.q_rad()[i], 1e-15) << what << ", joint " << i;
    EXPECT_NEAR(qd[i], ref.qd_radps()[i], 1e-15) << what << ", joint " << i;
  }
}

TEST(SimBackend, ACommandBetweenTicksMovesTheHeadFromItsArrival) {
  const GazeConfig c = cfg();
  const HeadModel& m = *c.head;
  const double P = c.sim_head.servo_period_s;
  auto backend = servo::make_sim_backend(m, c.sim_head);
  backend->activate();
  VecJ v0 = VecJ::Zero(m.dof()), v1 = VecJ::Zero(m.dof()), v2 = VecJ::Zero(m.dof());
  v0[5] = 0.8;
  v1[5] = -0.5;
  v1[0] = 0.3;
  v2[5] = 0.2;
  // 20 ticks on v0; the reference stops at the start of the 20th period.
  SimHead ref(m, c.sim_head), v0_only(m, c.sim_head);
  for (int k = 0; k < 20; ++k) {
    backend->write(v0, 1);
    v0_only.command(v0);
    v0_only.step();
    ref.command(v0);
    if (k < 19) ref.step();
  }
  expect_state(*backend, v0_only, "20 ticks");
  // v1 arrives 0.35 of a period after the tick, v2 at 0.8 of it.
  backend->write_between(v1, 0.35);
  backend->write_between(v2, 0.8);
  ref.step(0.35 * P);
  ref.command(v1);
  ref.step(0.45 * P);
  ref.command(v2);
  ref.step(0.2 * P);
  expect_state(*backend, ref, "two commands between ticks");
  EXPECT_GT(std::abs(ref.q_rad()[0] - v0_only.q_rad()[0]), 1e-7) << "they changed this period's motion";
  // The next tick: a whole period on its command from there.
  backend->write(v2, 1);
  ref.command(v2);
  const SimHead::State tick_start = ref.state();
  ref.step();
  expect_state(*backend, ref, "the tick after");
  // Half a period later v1; then one stamped before it (out of order, e.g. a
  // clock step): held from the next tick on, this period left as it was.
  backend->write_between(v1, 0.5);
  SimHead e(m, c.sim_head);
  e.restore(tick_start);
  e.step(0.5 * P);
  e.command(v1);
  e.step(0.5 * P);
  expect_state(*backend, e, "half a period later");
  backend->write_between(v0, 0.4);
  expect_state(*backend, e, "out of order");
}

}  // namespace
}  // namespace gaze
