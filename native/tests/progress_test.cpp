// Tests of RunProgress (progress.h): one percentage for a run that never goes back, fills each
// stage's part of the bar, and gives a time estimate once there is something to go on.
#include "flatfit/progress.h"

#include <gtest/gtest.h>

namespace flatfit {
namespace {

TEST(RunProgress, OnePercentageThatNeverGoesBack) {
  RunProgress run("direct");
  EXPECT_DOUBLE_EQ(run.update("strain_limit", 0.5), 0.15);
  EXPECT_DOUBLE_EQ(run.update("fl_mesh", 0.1), 0.15);  // method direct after the try: no way back
  EXPECT_DOUBLE_EQ(run.update("fit", 0.0), 0.35);
  EXPECT_DOUBLE_EQ(run.update("unknown_stage", 1.0), 0.35);
  EXPECT_DOUBLE_EQ(run.update("constrained_fit", 2.0), 1.0);  // fractions are clamped
  EXPECT_DOUBLE_EQ(RunProgress("fl").update("done", 0), 1.0);
  EXPECT_THROW(RunProgress("magic"), std::invalid_argument);
}

TEST(RunProgress, SecondsLeftExtrapolatesOnceThereIsSomethingToGoOn) {
  RunProgress run("multiscale");
  EXPECT_LT(run.secondsLeft(10), 0);
  run.update("refine", 0.3);  // 0.35 + 0.55 * 0.3 = 0.515 of the run
  EXPECT_NEAR(run.secondsLeft(10), 10 * (1 - 0.515) / 0.515, 1e-9);
}

}  // namespace
}  // namespace flatfit
