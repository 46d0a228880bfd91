#include "flatfit/progress.h"

#include <algorithm>
#include <map>
#include <stdexcept>
#include <utility>

namespace flatfit {
namespace {

using Spans = std::map<std::string, std::pair<double, double>>;

const Spans& spansOf(const std::string& kind) {
  static const std::map<std::string, Spans> spans = {
      {"fl", {{"fl_mesh", {0.0, 0.9}}, {"layout", {0.9, 1.0}}}},
      {"direct",
       {{"strain_limit", {0.0, 0.3}}, {"principal_strain", {0.3, 0.4}}, {"fl_mesh", {0.0, 0.3}},
        {"layout", {0.3, 0.35}}, {"fit", {0.35, 0.6}}, {"relax", {0.6, 0.8}}, {"constrained_fit", {0.8, 1.0}}}},
      {"multiscale",
       {{"cvd", {0.0, 0.05}}, {"fl_mesh", {0.05, 0.15}}, {"layout", {0.15, 0.17}}, {"fit", {0.17, 0.25}},
        {"relax", {0.25, 0.3}}, {"constrained_fit", {0.3, 0.35}}, {"refine", {0.35, 0.9}},
        {"relax_springs", {0.9, 1.0}}}},
  };
  const auto it = spans.find(kind);
  if (it == spans.end()) throw std::invalid_argument("RunProgress: unknown kind '" + kind + "'");
  return it->second;
}

}  // namespace

RunProgress::RunProgress(const std::string& kind) : kind_(kind) { spansOf(kind); }

double RunProgress::update(const std::string& stage, double fraction) {
  if (stage == "done") return done_ = 1.0;
  const Spans& spans = spansOf(kind_);
  const auto it = spans.find(stage);
  if (it == spans.end()) return done_;
  const auto [lo, hi] = it->second;
  done_ = std::max(done_, lo + (hi - lo) * std::clamp(fraction, 0.0, 1.0));
  return done_;
}

double RunProgress::secondsLeft(double elapsed) const {
  if (done_ < 0.05 || elapsed < 1) return -1;
  return elapsed * (1 - done_) / done_;
}

}  // namespace flatfit
