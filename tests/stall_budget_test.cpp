// The stall budget (tests/support/stall_budget.hpp) on fixed stalls, no
// threads: quiet, widened once, inconclusive above the cap or with two
// stalls, recorded, and a failure when every try was inconclusive.
#include "support/process.hpp"
#include "support/stall_budget.hpp"

#include <gtest/gtest-spi.h>
#include <gtest/gtest.h>

#include <fstream>

namespace gaze {
namespace {

long lines(const std::string& path) {
  std::ifstream in(path);
  long n = 0;
  for (std::string l; std::getline(in, l);) ++n;
  return n;
}

// (Recorded in a file of its own: the CI count is for the timing tests.)
std::string own_file() { return std::string(GAZE_BINARY_DIR) + "/test-output/stall_budget_test/inconclusive.txt"; }

TEST(StallBudget, QuietWidenedOnceOrInconclusive) {
  testing::StallBudget b(15.0, 80.0, 5, own_file());
  const long before = lines(own_file());
  testing::StallVerdict v = b.judge(10.0, 0);
  EXPECT_TRUE(v.conclusive);
  EXPECT_FALSE(v.widened());
  v = b.judge(50.0, 1);
  EXPECT_TRUE(v.conclusive);
  EXPECT_DOUBLE_EQ(v.widen_ms, 50.0) << "widened by the stall itself";
  v = b.judge(80.1, 1);
  EXPECT_FALSE(v.conclusive) << "above the cap";
  EXPECT_DOUBLE_EQ(v.widen_ms, 0.0);
  v = b.judge(30.0, 2);
  EXPECT_FALSE(v.conclusive) << "two stalls above the margin: only one may be excused";
  EXPECT_EQ(lines(own_file()), before + 2) << "each inconclusive try recorded";
  EXPECT_TRUE(b.retry()) << "4 of 5 tries used";
}

TEST(StallBudget, EveryTryInconclusiveFails) {
  EXPECT_NONFATAL_FAILURE(
      {
        testing::StallBudget b(15.0, 80.0, 2, own_file());
        EXPECT_FALSE(b.judge(200.0, 1).conclusive);
        EXPECT_TRUE(b.retry());
        EXPECT_FALSE(b.judge(150.0, 1).conclusive);
        EXPECT_FALSE(b.retry());
      },
      "all 2 tries inconclusive");
}

// Pooled runs (the netns loss and delay tests): the run repeated after an
// inconclusive try is the worst one, so a quiet run's result stands.
TEST(StallBudget, TheSpoiledRunIsTheWorst) {
  const testing::StallBudget b(15.0, 80.0, 5, own_file());
  EXPECT_EQ(b.spoiled({{0.0, 0}, {30.0, 2}, {50.0, 1}}), 1U) << "more stalls first";
  EXPECT_EQ(b.spoiled({{20.0, 1}, {0.0, 0}, {40.0, 1}}), 2U) << "then the larger stall";
  EXPECT_EQ(b.spoiled({{30.0, 3}, {90.0, 1}, {0.0, 0}}), 1U) << "a stall above the cap first of all";
  EXPECT_EQ(b.spoiled({{0.0, 0}}), 0U);
}

}  // namespace
}  // namespace gaze
