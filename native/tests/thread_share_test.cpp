// ThreadShare: each running job's share of the threads.
#include "flatfit/thread_share.h"

#include <gtest/gtest.h>

#include <optional>

namespace flatfit {
namespace {

TEST(ThreadShare, RunningJobsSplitTheThreadsAndTheLastOneTakesThemAll) {
  ThreadShare share(4);
  EXPECT_EQ(share.threads(), 4);  // nobody enrolled: a caller outside any job gets them all
  std::optional<ThreadShare::Job> a(std::in_place, share);
  EXPECT_EQ(share.threads(), 4);
  {
    const ThreadShare::Job b(share), c(share);
    EXPECT_EQ(share.threads(), 1);  // 4 / 3
    const ThreadShare::Job d(share), e(share);
    EXPECT_EQ(share.threads(), 1);  // never below one
  }
  EXPECT_EQ(share.threads(), 4);
  a.reset();
  EXPECT_EQ(share.threads(), 4);
  EXPECT_EQ(ThreadShare(0).threads(), 1);
}

}  // namespace
}  // namespace flatfit
