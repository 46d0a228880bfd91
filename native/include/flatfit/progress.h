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
