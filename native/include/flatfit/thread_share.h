// The cores of a run shared by jobs that run at the same time (the pipeline's candidates).
//
// Each candidate is serial except for its closest-point passes, which can use several threads.
// A job enrols while it runs and asks for its share before each parallel pass: total / (jobs
// running), at least 1. So two candidates on two cores take one thread each, and the last one
// running (or the only one, at limits where no copies are perturbed) takes both. Answers do not
// depend on the thread count (ClosestPointQuery::queryAll equals query per row), so the share
// changes only the time.
#pragma once

#include <algorithm>
#include <atomic>

namespace flatfit {

class ThreadShare {
 public:
  explicit ThreadShare(int total) : total_(std::max(1, total)) {}
  ThreadShare(const ThreadShare&) = delete;
  ThreadShare& operator=(const ThreadShare&) = delete;

  int threads() const { return std::max(1, total_ / std::max(1, running_.load())); }

  // Enrols a job for its lifetime.
  class Job {
   public:
    explicit Job(ThreadShare& share) : share_(share) { ++share_.running_; }
    ~Job() { --share_.running_; }
    Job(const Job&) = delete;
    Job& operator=(const Job&) = delete;

   private:
    ThreadShare& share_;
  };

 private:
  int total_;
  std::atomic<int> running_{0};
};

}  // namespace flatfit
