// Progress reporting and cancellation, threaded through every long loop of the pipeline.
//
// A stage calls `progress.report(stage, fraction)` now and then (at least every ~0.1 s of work).
// When the user's callback returns false, `report` throws `Cancelled`; the pipeline lets it
// propagate, so a cancelled run produces no result and changes nothing the caller owns.
#pragma once

#include <functional>
#include <stdexcept>
#include <string>

namespace flatfit {

struct ProgressInfo {
  std::string stage;    // e.g. "fl_mesh", "fit", "relax", "layout"
  double fraction = 0;  // 0..1 within the stage (best effort)
  int candidate = 0;    // perturbation candidate k (0 = unperturbed P)
  int candidates = 1;   // N* + 1
};

// Returns false to request cancellation. May be called from several threads (the pipeline
// serialises calls to the user's callback).
using ProgressCallback = std::function<bool(const ProgressInfo&)>;

class Cancelled : public std::runtime_error {
 public:
  Cancelled() : std::runtime_error("cancelled by the user") {}
};

// A cheap handle passed by const reference into each algorithm.
class Progress {
 public:
  Progress() = default;
  explicit Progress(ProgressCallback callback, int candidate = 0, int candidates = 1)
      : callback_(std::move(callback)), candidate_(candidate), candidates_(candidates) {}

  // Throws Cancelled when the callback asks to stop.
  void report(const char* stage, double fraction) const {
    if (callback_ && !callback_(ProgressInfo{stage, fraction, candidate_, candidates_}))
      throw Cancelled();
  }

  Progress forCandidate(int candidate, int candidates) const {
    return Progress(callback_, candidate, candidates);
  }

 private:
  ProgressCallback callback_;
  int candidate_ = 0;
  int candidates_ = 1;
};

}  // namespace flatfit

namespace flatfit {

// One percentage for a whole fit from its stages' own fractions, for progress bars and time
// estimates: each stage fills its part of the run ("fl": the FL mesh, then its layout;
// "direct": method auto's try on P's own mesh, then method direct's stages; "multiscale": the
// coarse fit, the refinement levels, the last relaxation), and the percentage never goes back
// (candidates report in parallel, and a stage that is not in the table leaves it where it is).
class RunProgress {
 public:
  // "fl", "direct" (also auto below the multiscale size) or "multiscale".
  explicit RunProgress(const std::string& kind);
  // The run's fraction after `stage` reported `fraction` (0..1), never below the last one.
  double update(const std::string& stage, double fraction);
  double fraction() const { return done_; }
  // Seconds left by a straight extrapolation of `elapsed` (negative: too early to tell).
  double secondsLeft(double elapsed) const;

 private:
  std::string kind_;
  double done_ = 0;
};

}  // namespace flatfit
