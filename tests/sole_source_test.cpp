// gaze::SoleSource: one live source per role on a stream; a second one is an
// intruder (refused, latched), a restarted one (the old writer silent for
// longer than the lease) is not.
#include "gaze/sole_source.hpp"

#include <gtest/gtest.h>

namespace gaze {
namespace {

constexpr int64_t kMs = 1000000;

TEST(SoleSource, ASecondLiveWriterIsRefusedAndLatchedWhoeverSendsNext) {
  SoleSource s(100 * kMs);
  int64_t t = 1000 * kMs;
  for (int i = 0; i < 100; ++i, t += 5 * kMs) ASSERT_EQ(s.offer(11, 0, t), SoleSource::Verdict::kAccepted);
  EXPECT_FALSE(s.intrusion());
  // A second servo gateway joins: refused from its first sample on.
  EXPECT_EQ(s.offer(22, 0, t), SoleSource::Verdict::kIntruder);
  EXPECT_TRUE(s.intrusion());
  EXPECT_EQ(s.intruder(), 22u);
  EXPECT_EQ(s.incumbent(), 11u);
  for (int i = 0; i < 50; ++i, t += 5 * kMs) {
    ASSERT_EQ(s.offer(11, 0, t), SoleSource::Verdict::kAccepted);
    ASSERT_EQ(s.offer(22, 0, t + kMs), SoleSource::Verdict::kIntruder);
  }
  EXPECT_EQ(s.refused(), 51u);
  // Still refused once the first source is gone: the intrusion is latched.
  t += 500 * kMs;
  EXPECT_EQ(s.offer(22, 0, t), SoleSource::Verdict::kIntruder);
  EXPECT_TRUE(s.intrusion());
}

TEST(SoleSource, ARestartedWriterTakesOverAndOtherRolesCoexist) {
  SoleSource s(100 * kMs);
  int64_t t = 0;
  for (int i = 0; i < 10; ++i, t += 30 * kMs) {
    ASSERT_EQ(s.offer(1, 100, t), SoleSource::Verdict::kAccepted);  // the primary, strength 100
    ASSERT_EQ(s.offer(2, 50, t + kMs), SoleSource::Verdict::kAccepted);  // its hot standby, strength 50
  }
  // The primary killed; restarted 150 ms later as a new writer: a restart.
  t += 150 * kMs;
  EXPECT_EQ(s.offer(3, 100, t), SoleSource::Verdict::kAccepted);
  EXPECT_FALSE(s.intrusion());
  // Writer 0 (unknown identity) is never judged.
  EXPECT_EQ(s.offer(0, 100, t), SoleSource::Verdict::kAccepted);
  // A writer seen earlier but late to send again: the later-seen one is the intruder.
  SoleSource s2(100 * kMs);
  s2.offer(7, 0, 0);
  EXPECT_EQ(s2.offer(8, 0, 200 * kMs), SoleSource::Verdict::kAccepted) << "7 was silent: 8 is a restart";
  EXPECT_EQ(s2.offer(7, 0, 210 * kMs), SoleSource::Verdict::kIntruder) << "7 back while 8 is live: 8 came first now";
  EXPECT_EQ(s2.intruder(), 7u) << "the writer whose current run began later";
}

// A controller stopped cleanly (its writer deleted: DDS has no alive command
// writer) and started again at once, within the lease of its last sample: a
// restart once the servo has forgotten the gone writers (forget_all), an
// intrusion without (the ServoGateway phase test's restart, 35 ms after the
// old writer was gone, failed on it once). A latched intrusion stays.
TEST(SoleSource, ARestartRightAfterAllWritersAreGoneIsNoIntrusion) {
  SoleSource s(100 * kMs);
  int64_t t = 0;
  for (int i = 0; i < 5; ++i, t += 30 * kMs) ASSERT_EQ(s.offer(1, 100, t), SoleSource::Verdict::kAccepted);
  SoleSource without = s;
  s.forget_all();
  t += 40 * kMs;  // the new controller's first command, 70 ms after the old one's last
  EXPECT_EQ(s.offer(2, 100, t), SoleSource::Verdict::kAccepted);
  EXPECT_FALSE(s.intrusion());
  EXPECT_EQ(without.offer(2, 100, t), SoleSource::Verdict::kIntruder) << "without forgetting, the old writer is still live";
  without.forget_all();
  EXPECT_TRUE(without.intrusion()) << "a latched intrusion is not forgotten";
}

}  // namespace
}  // namespace gaze
