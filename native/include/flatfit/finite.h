// Numerical guard rails: checks that no NaN or Inf reaches an output (ISSUE 9, item 4).
//
// `allFinite(result)` is true when every number a caller can read from a FitResult (M, D, the
// stage and candidate figures) is finite. `firstNonFinite(result)` names the first offending
// field ("V", "U", "stages[2].error", ...), or returns "" when all are finite, so a caller can
// turn a numerical failure into a FitError that says where it happened instead of writing "nan"
// into a result file. Header-only; cost O(#V) per call.
#pragma once

#include <cmath>
#include <string>

#include "flatfit/pipeline.h"

namespace flatfit {

template <typename Derived>
bool allFinite(const Eigen::DenseBase<Derived>& m) {
  return m.derived().allFinite();
}

inline std::string firstNonFinite(const StageReport& s, const std::string& prefix) {
  if (!std::isfinite(s.seconds)) return prefix + ".seconds";
  if (!std::isfinite(s.error)) return prefix + ".error";
  if (!std::isfinite(s.maxStrain)) return prefix + ".maxStrain";
  if (!std::isfinite(s.meanStrain)) return prefix + ".meanStrain";
  if (!std::isfinite(s.boundaryGap)) return prefix + ".boundaryGap";
  return "";
}

inline std::string firstNonFinite(const FitResult& r) {
  if (!r.V.allFinite()) return "V";
  if (!r.U.allFinite()) return "U";
  for (std::size_t i = 0; i < r.stages.size(); ++i) {
    const std::string s = firstNonFinite(r.stages[i], "stages[" + std::to_string(i) + "]");
    if (!s.empty()) return s;
  }
  for (std::size_t i = 0; i < r.candidates.size(); ++i) {
    const CandidateReport& c = r.candidates[i];
    if (c.ok && !(std::isfinite(c.error) && std::isfinite(c.maxStrain)))
      return "candidates[" + std::to_string(i) + "]";
  }
  if (!std::isfinite(r.angleResidual)) return "angleResidual";
  if (!std::isfinite(r.seconds)) return "seconds";
  return "";
}

inline bool allFinite(const FitResult& r) { return firstNonFinite(r).empty(); }

}  // namespace flatfit
