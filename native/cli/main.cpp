// The `flatfit` command-line tool: batch work without Blender. Thin: reads files, calls the
// library, prints or writes results. Every failure is a message on stderr and a non-zero exit.
#include <CLI/CLI.hpp>
#include <unistd.h>

#include <chrono>
#include <cstdio>
#include <memory>
#include <set>
#include <fstream>
#include <iostream>
#include <sstream>
#include <string>
#include <vector>
#include <nlohmann/json.hpp>

#include "flatfit/closest_point.h"
#include "flatfit/mesh.h"
#include "flatfit/mesh_io.h"
#include "flatfit/metrics.h"
#include "flatfit/pattern_export.h"
#include "flatfit/piece_orientation.h"
#include "flatfit/pipeline.h"

namespace {

using nlohmann::json;
using namespace flatfit;

// Exit codes: 0 ok, 1 invalid input mesh or failed fit, 2 usage / file errors.
constexpr int kExitInvalid = 1;
constexpr int kExitFile = 2;
constexpr int kExitUsage = 2;

int runCheck(const std::string& path) {
  const MeshData data = readMesh(path);
  const MeshCheck check = checkPatch(data.V, data.F);
  if (!check.ok()) {
    std::cerr << "flatfit check: " << path << ": invalid patch (" << problemName(check.problem)
              << "): " << check.message << "\n";
    return kExitInvalid;
  }
  const Patch p = makePatch(data.V, data.F);
  const Eigen::RowVector3d lo = p.V.colwise().minCoeff(), hi = p.V.colwise().maxCoeff();
  std::printf("%s: valid disk patch\n", path.c_str());
  std::printf("  vertices        %d (%d interior, %d boundary)\n", p.numVertices(),
              static_cast<int>(p.topology.interiorVertices.size()),
              static_cast<int>(p.topology.boundaryLoop.size()));
  std::printf("  faces           %d\n", p.numFaces());
  std::printf("  edges           %d\n", p.topology.numEdges());
  if (p.numVertices() != data.V.rows())
    std::printf("  unreferenced    %d vertices ignored\n",
                static_cast<int>(data.V.rows()) - p.numVertices());
  std::printf("  boundary loops  1, length %.9g\n", boundaryLength(p.V, p.topology.boundaryLoop));
  std::printf("  area            %.9g\n", surfaceArea(p.V, p.F));
  std::printf("  bounding box    [%.6g %.6g %.6g] .. [%.6g %.6g %.6g], diagonal %.9g\n", lo[0],
              lo[1], lo[2], hi[0], hi[1], hi[2], p.diagonal());
  return 0;
}

json metricsJson(const Metrics& m) {
  return {
      {"vertices", m.numVertices},
      {"faces", m.numFaces},
      {"edges", m.numEdges},
      {"max_strain", m.maxStrain},
      {"mean_strain", m.meanStrain},
      {"max_strain_edge", m.maxStrainEdge},
      {"principal_strain",
       {{"max", m.maxPrincipalStrain},
        {"mean", m.meanPrincipalStrain},
        {"max_face", m.maxPrincipalStrainFace},
        {"area_fraction_over", {{"0.01", m.areaFractionOver(0.01)}, {"0.05", m.areaFractionOver(0.05)},
                                {"0.1", m.areaFractionOver(0.1)}}}}},
      {"shape_error", m.shape.mean},
      {"shape_error_over_diagonal", m.shape.meanOverDiagonal},
      {"max_distance_m_to_p", m.shape.maxMToP},
      {"max_distance_p_to_m", m.shape.maxPToM},
      {"boundary_gap", m.boundaryGap},
      {"boundary_gap_over_diagonal", m.boundaryGapOverDiagonal},
      {"woven", {{"grain_degrees", 90}, {"max_warp", m.maxWarp}, {"max_weft", m.maxWeft},
                 {"max_shear_degrees", m.maxShearDegrees}}},
      {"pattern",
       {{"flipped", m.pattern.flipped},
        {"degenerate", m.pattern.degenerate},
        {"overlaps", m.pattern.overlaps},
        {"valid", m.pattern.valid()}}},
  };
}

Patch readPatch(const std::string& path) {
  const MeshData data = readMesh(path);
  return makePatch(data.V, data.F);
}

int runMetrics(const std::string& patchPath, const std::string& resultPath) {
  const Patch P = readPatch(patchPath);
  const MeshData result = readMesh(resultPath);
  if (!result.hasTexcoords())
    throw std::runtime_error("'" + resultPath +
                             "' has no pattern: a result needs one 'vt u v' line per 'v' line and "
                             "faces written as 'f a/a b/b c/c'");
  const ClosestPointQuery onP(P.V, P.F);
  const Metrics m = evaluateResult(P, onP, result.V, result.U, result.F);
  std::cout << metricsJson(m).dump(2) << "\n";
  return 0;
}

// What --up takes (fit and export): an axis, or "none".
const std::vector<std::string> kUpChoices = {"x", "y", "z", "none"};

// The pattern with every piece upright for `up` ("x", "y", "z"; "none": as the fit laid it).
MatrixX2d upright(const MatrixX2d& U, const MatrixX3d& V, const MatrixX3i& F, const std::string& up) {
  return up == "none" ? U : orientUpright(U, V, F, parseUpAxis(up));
}

// A strain limit as a fraction or a percentage (parseStrainLimit), turned into the fraction.
CLI::Validator strainLimitValidator() {
  return CLI::Validator(
      [](std::string& text) {
        try {
          std::ostringstream s;
          s.precision(17);
          s << parseStrainLimit(text);
          text = s.str();
          return std::string();
        } catch (const std::invalid_argument& e) {
          return std::string(e.what());
        }
      },
      "FRACTION|PERCENT%");
}

struct FitArgs {
  std::string input, output, report, svg, unit = "mm", up = "y";
  double unitScale = 1.0;  // metres per unit of the input mesh (--unit-scale)
  bool quiet = false;
  bool keepBest = false;  // on a missed strain limit, write the closest valid result anyway
  FitOptions options;
};

// A warning on stderr where a piece would be cut larger than 3 m or smaller than 1 cm in its
// longest extent (pattern_pieces.h): most likely the mesh's unit is not what --unit-scale says.
void warnPieceSize(const MatrixX2d& U, double unitScale) {
  const double metres = (U.colwise().maxCoeff() - U.colwise().minCoeff()).maxCoeff() * unitScale;
  if (metres > kLargestPlausiblePieceMetres || metres < kSmallestPlausiblePieceMetres)
    std::fprintf(stderr,
                 "flatfit: warning: the piece is %.4g m long at --unit-scale %g (metres per mesh unit); "
                 "a model in cm needs --unit-scale 0.01, one in mm 0.001\n",
                 metres, unitScale);
}

json stageJson(const StageReport& s) {
  return {{"name", s.name},           {"iterations", s.iterations},   {"seconds", s.seconds},
          {"shape_error_over_diagonal", s.error}, {"max_strain", s.maxStrain}, {"mean_strain", s.meanStrain},
          {"boundary_gap_over_diagonal", s.boundaryGap}};
}

// Writes a fit's OBJ, optional SVG and report. `limitMet` is false for a --keep-best result.
// `onP`: closest points on P.
void writeFit(const FitArgs& a, const Patch& P, const ClosestPointQuery& onP, const FitResult& fitted,
              bool limitMet) {
  FitResult r = fitted;
  // A rotation: strains and E are unchanged. A woven fit's pattern is upright already, and
  // turning it again would turn its grain.
  if (!a.options.woven.enabled()) r.U = upright(r.U, r.V, r.F, a.up);
  // The promise is checked on what is written: metrics are recomputed from the output arrays
  // (written with 17 significant digits, so the file holds exactly these numbers).
  const Metrics m = evaluateResult(P, onP, r.V, r.U, r.F);
  const double over = m.areaFractionOver(a.options.maxStrain);  // of the pattern's area
  std::ostringstream header;
  header << "flatfit " << a.options.method << " result for " << a.input << "\n"
         << "max strain " << m.maxStrain << ", E/diagonal " << m.shape.meanOverDiagonal << "\n"
         << "v: fitted mesh M, vt: flat pattern D at true scale (one per vertex)";
  writeResultObj(a.output, r.V, r.U, r.F, header.str());
  // The multiscale result has its own connectivity: its outline comes from its own topology.
  // The SVG is in real units: the pattern's mesh units turned into --unit by --unit-scale.
  if (!a.svg.empty()) {
    const double perUnit = 1000 * a.unitScale / millimetresPer(parseLengthUnit(a.unit));
    warnPieceSize(r.U, a.unitScale);
    writePatternSvg(a.svg, r.U * perUnit, r.F, buildTopology(static_cast<int>(r.V.rows()), r.F).boundaryLoop,
                    true, a.unit);
  }

  json report = {
      {"input", a.input},
      {"output", a.output},
      {"method", a.options.method},
      {"max_strain_limit", a.options.method == "fl" ? 0.0 : a.options.maxStrain},
      {"strain_measure", r.strainMeasure},
      {"strain_limit_met", limitMet},
      {"area_fraction_over_limit", over},
      {"fl_angle_residual", r.angleResidual},
      {"fl_converged", r.flConverged},
      {"own_mesh_try", r.ownMeshTry.empty() ? "not run" : r.ownMeshTry},
      {"seconds", r.seconds},
      {"stages", json::array()},
      {"best_candidate", r.bestCandidate},
      {"fl_mesh_won", r.flMeshWon},
      {"candidates", json::array()},
      {"metrics", metricsJson(m)},
  };
  const WovenLimits& w = a.options.woven;
  if (w.enabled())
    report["woven_limits"] = {{"warp", w.warp}, {"weft", w.weft}, {"shear_degrees", w.shearDegrees},
                              {"grain_degrees", w.grainDegrees}, {"max_strain", a.options.maxStrain}};
  for (const auto& s : r.stages) report["stages"].push_back(stageJson(s));
  for (const auto& c : r.candidates)
    report["candidates"].push_back({{"index", c.index}, {"ok", c.ok}, {"shape_error_over_diagonal", c.error},
                                    {"max_strain", c.maxStrain}, {"failure", c.failure},
                                    {"fl_shape_error_over_diagonal", c.flError}});
  if (!a.report.empty()) {
    std::ofstream out(a.report);
    if (!out) throw std::runtime_error("cannot write '" + a.report + "'");
    out << report.dump(2) << "\n";
  }
  if (w.enabled()) {
    const WovenStrains ws = wovenStrains(r.V, r.U, r.F, w.grainDegrees);
    std::printf("%s: %d faces, max warp strain %.4g %%, weft %.4g %%, shear %.4g degrees (grain at %g degrees), "
                "%.4g %% in every direction, E/diagonal %.4g, boundary gap %.3g, %.2f s\n",
                a.output.c_str(), m.numFaces, 100 * ws.warp.cwiseAbs().maxCoeff(), 100 * ws.weft.cwiseAbs().maxCoeff(),
                ws.shearDegrees.cwiseAbs().maxCoeff(), w.grainDegrees, 100 * m.maxPrincipalStrain,
                m.shape.meanOverDiagonal, m.boundaryGap, r.seconds);
    return;
  }
  std::printf("%s: %d faces, max strain %.4g %% in triangles (%.4g %% on edges), %.3g %% of the pattern's area "
              "over %.4g %%, E/diagonal %.4g, boundary gap %.3g, %.2f s\n",
              a.output.c_str(), m.numFaces, 100 * m.maxPrincipalStrain, 100 * m.maxStrain,
              100 * over, 100 * a.options.maxStrain, m.shape.meanOverDiagonal,
              m.boundaryGap, r.seconds);
  if (a.options.method != "fl" && a.options.strainMeasure == "triangle" && r.strainMeasure == "edge")
    std::fprintf(stderr,
                 "flatfit: note: method multiscale keeps the limit on edges only; in some direction %.3g %% of "
                 "the pattern's area is over it (max %.4g %%). --method direct keeps it in every triangle.\n",
                 100 * over, 100 * m.maxPrincipalStrain);
}

// Progress on stderr: on a terminal one line rewritten in place (the stage, the candidate, the
// seconds so far), at most five times a second; in a log one line the first time each stage
// starts. (The pipeline serialises the callback.)
class ProgressPrinter {
 public:
  explicit ProgressPrinter(const std::string& kind) : run_(kind) {}
  bool operator()(const ProgressInfo& info) {
    const double now = std::chrono::duration<double>(Clock::now() - start_).count();
    run_.update(info.stage, info.fraction);
    if (!tty_) {
      if (seen_.insert(info.stage).second) std::fprintf(stderr, "flatfit: %s (%.1f s)\n", info.stage.c_str(), now);
      return true;
    }
    if (printed_ >= 0 && now - printed_ < 0.2) return true;
    std::string line = info.stage;
    if (info.candidates > 1) line += ", candidate " + std::to_string(info.candidate + 1) + " of " + std::to_string(info.candidates);
    const double left = run_.secondsLeft(now);
    char eta[48] = "";
    if (left >= 0) std::snprintf(eta, sizeof eta, ", about %.0f s left", std::max(1.0, left));
    std::fprintf(stderr, "\rflatfit: %3.0f %% %s, %.1f s%s\033[K", 100 * run_.fraction(), line.c_str(), now, eta);
    std::fflush(stderr);
    printed_ = now;
    return true;
  }
  // Clears the terminal line before the result is printed.
  void finish() const {
    if (tty_ && printed_ >= 0) std::fprintf(stderr, "\r\033[K");
  }

 private:
  using Clock = std::chrono::steady_clock;
  const bool tty_ = isatty(fileno(stderr));
  const Clock::time_point start_ = Clock::now();
  std::set<std::string> seen_;
  double printed_ = -1;
  RunProgress run_;
};

// The RunProgress kind of a fit of P with these options.
std::string progressKind(const Patch& P, const FitOptions& o) {
  if (o.method == "fl") return "fl";
  return runsMultiscale(P.numFaces(), o) ? "multiscale" : "direct";
}

int runFit(const FitArgs& a) {
  const Patch P = readPatch(a.input);
  auto printer = std::make_shared<ProgressPrinter>(progressKind(P, a.options));
  ProgressCallback progress;
  if (!a.quiet) progress = [printer](const ProgressInfo& info) { return (*printer)(info); };
  // Built once: the fit and the metrics of its output query the same P.
  const ClosestPointQuery onP(P.V, P.F);
  try {
    const FitResult r = fit(P, a.options, progress, &onP);
    printer->finish();
    writeFit(a, P, onP, r, true);
  } catch (const FitError& e) {
    printer->finish();
    if (!e.bestEffort) throw;
    if (!a.keepBest) {
      std::ostringstream s;
      s << e.what() << " The closest valid result reached has a max strain of "
        << 100 * e.bestEffort->stages.back().maxStrain << " %; rerun with --keep-best to write it.";
      throw FitError(s.str());
    }
    std::fprintf(stderr, "flatfit: fit failed: %s\nflatfit: --keep-best: writing the closest valid "
                 "result, which is OVER the strain limit\n", e.what());
    writeFit(a, P, onP, *e.bestEffort, false);
    return kExitInvalid;
  } catch (...) {
    printer->finish();
    throw;
  }
  return 0;
}

struct ExportArgs {
  std::string input, svg, dxf, pdf, unit = "mm", grain = "up", up = "y", tile = "none", name, note;
  double unitScale = 1.0, seamAllowance = -1, overlap = -1, gap = -1, sheetWidth = 0, notchSpacing = -1;
  bool strainColours = false, noTestRectangle = false, noSeamLine = false;
};

int runExport(const ExportArgs& a) {
  if (a.svg.empty() && a.dxf.empty() && a.pdf.empty())
    throw std::invalid_argument("nothing to write: give --svg, --dxf and/or --pdf");
  // Pieces written together share their seams' vertices with a vt per side: one vertex per side.
  const MeshData result = splitAtTexcoordSeams(readMesh(a.input));
  if (!result.hasTexcoords())
    throw std::runtime_error("'" + a.input +
                             "' has no pattern: a result needs one 'vt u v' line per 'v' line and "
                             "faces written as 'f a/a b/b c/c'");
  ExportOptions o;
  o.unit = parseLengthUnit(a.unit);
  const double mmPerUnit = millimetresPer(o.unit);  // lengths given on the command line are in --unit
  o.pieces.unitScale = a.unitScale;
  if (a.seamAllowance >= 0) o.pieces.seamAllowance = a.seamAllowance * mmPerUnit;
  if (a.overlap >= 0) o.overlap = a.overlap * mmPerUnit;
  if (a.gap >= 0) o.pieces.gap = a.gap * mmPerUnit;
  if (a.notchSpacing >= 0) o.pieces.notchSpacing = a.notchSpacing * mmPerUnit;
  o.pieces.sheetWidth = a.sheetWidth * mmPerUnit;
  if (a.grain != "principal") {
    o.pieces.principalGrain = false;
    try {
      o.pieces.grainAngle = a.grain == "up" ? 90.0 : std::stod(a.grain);
    } catch (const std::exception&) {
      throw std::invalid_argument("--grain takes 'up', 'principal' or an angle in degrees, not '" + a.grain + "'");
    }
  }
  std::string stem = a.input.substr(a.input.find_last_of('/') + 1);
  stem = stem.substr(0, stem.find_last_of('.'));
  o.pieces.namePrefix = a.name.empty() ? stem : a.name;
  o.strainColours = a.strainColours;
  o.pieces.testRectangle = !a.noTestRectangle;
  o.seamLine = !a.noSeamLine;
  o.note = a.note;
  o.tile = parseTilePaper(a.tile);
  const MatrixX2d U = upright(result.U, result.V, result.F, a.up);
  warnPieceSize(U, a.unitScale);
  const ExportResult r = exportPattern(U, result.F, result.V, o, a.svg, a.dxf, a.pdf);
  const double u = mmPerUnit;
  std::printf("%s: %d piece(s) on a %.2f x %.2f %s sheet, seam allowance %.4g %s\n", a.input.c_str(),
              static_cast<int>(r.layout.pieces.size()), r.layout.sheetWidth / u, r.layout.sheetHeight / u,
              a.unit.c_str(), r.layout.seamAllowance / u, a.unit.c_str());
  for (const auto& p : r.layout.pieces)
    std::printf("  %-16s seam line %.2f %s, area %.6g %s^2, grain %.1f deg\n", p.name.c_str(),
                p.seamLength / u, a.unit.c_str(), p.area / (u * u), a.unit.c_str(), p.grainAngle);
  for (const Seam& seam : r.layout.seams)
    std::printf("  seam %-4s %.2f %s in 3D; %s %.2f, %s %.2f; %d notches a side\n", seam.label.c_str(),
                seam.length / u, a.unit.c_str(), r.layout.pieces[seam.sides[0].piece].name.c_str(),
                seam.sides[0].patternLength / u, r.layout.pieces[seam.sides[1].piece].name.c_str(),
                seam.sides[1].patternLength / u, static_cast<int>(seam.notchArc.size()));
  for (const auto& path : r.written) std::printf("  wrote %s\n", path.c_str());
  if (r.pdfPages > 0) std::printf("  pdf: %d page(s) of %.1f x %.1f pt\n", r.pdfPages, r.pageWidth, r.pageHeight);
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"flatfit: strain-controlled flattenable surface fitting"};
  app.require_subcommand(1);

  std::string checkPath;
  auto* check = app.add_subcommand("check", "validate a patch: disk topology, no degenerate faces");
  check->add_option("input", checkPath, "mesh file (.obj .ply .off .stl)")->required();

  std::string metricsPatch, metricsResult;
  auto* metrics = app.add_subcommand("metrics", "all quality metrics of a result against its patch, as JSON");
  metrics->add_option("patch", metricsPatch, "the input patch P")->required();
  metrics->add_option("result", metricsResult, "a result OBJ (v = M, vt = D, f a/a b/b c/c)")->required();

  FitArgs fa;
  auto* fitCmd = app.add_subcommand("fit", "fit a strain-controlled flattenable mesh and its pattern");
  fitCmd->add_option("input", fa.input, "the patch P (.obj .ply .off .stl)")->required();
  fitCmd->add_option("-o,--output", fa.output, "result OBJ: v = M, vt = pattern D, f a/a b/b c/c")->required();
  fitCmd->add_option("--method", fa.options.method,
                     "fl (flattenable mesh only), direct, multiscale (coarse-to-fine, dense patches) "
                     "or auto (multiscale above --multiscale-above faces; else a strain-limited fit on P's "
                     "own mesh, and direct where that cannot reach the limit)")
      ->check(CLI::IsMember({"fl", "direct", "multiscale", "auto"}))
      ->capture_default_str();
  fitCmd->add_option("--multiscale-above", fa.options.multiscaleAboveFaces,
                     "method auto: use multiscale for patches with more faces than this")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  fitCmd->add_option("--max-strain", fa.options.maxStrain, "strain limit: " + strainLimitRange() + ", or 5%")
      ->transform(strainLimitValidator())
      ->capture_default_str();
  auto* maxStrainOption = fitCmd->get_option("--max-strain");
  fitCmd->add_option("--warp", fa.options.woven.warp,
                     "woven fabric: strain limit along the grain (the pattern's +v, the model's --up), "
                     "e.g. 0.01 or 1%; alone or with --weft / --shear")
      ->transform(strainLimitValidator());
  fitCmd->add_option("--weft", fa.options.woven.weft, "woven fabric: strain limit across the grain, e.g. 3%")
      ->transform(strainLimitValidator());
  fitCmd->add_option("--shear", fa.options.woven.shearDegrees,
                     "woven fabric: most the angle between warp and weft may change, in degrees (0 to 45)")
      ->check(CLI::Range(0.0, 45.0));
  fitCmd->add_option("--grain-angle", fa.options.woven.grainDegrees,
                     "woven fabric: the grain's angle in the pattern, degrees from the u axis (90: +v)")
      ->capture_default_str();
  fitCmd->add_option("--strain-measure", fa.options.strainMeasure,
                     "what the limit bounds: triangle (every triangle's principal strains, in every "
                     "direction) or edge (every edge's length, the paper's measure)")
      ->check(CLI::IsMember({"triangle", "edge"}))
      ->capture_default_str();
  fitCmd->add_option("--report", fa.report, "write a JSON report (metrics, stages, timings)");
  fitCmd->add_option("--svg", fa.svg, "write the pattern as an SVG cutting pattern at true scale, in --unit");
  fitCmd->add_option("--unit", fa.unit, "unit of the SVG's size: mm or in")
      ->check(CLI::IsMember({"mm", "in"}))
      ->capture_default_str();
  fitCmd->add_option("--unit-scale", fa.unitScale, "metres per unit of the input mesh (1: metres, 0.01: cm)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  fitCmd->add_option("--up", fa.up, "the model's up axis: the pattern (vt, --svg) has it along +v (none: as laid)")
      ->check(CLI::IsMember(kUpChoices))
      ->capture_default_str();
  fitCmd->add_option("--fit-tolerance", fa.options.fit.strainTolerance,
                     "strain tolerance of the isometric fitting (Sec. 2.1)")
      ->check(CLI::Range(1e-3, 0.5))
      ->capture_default_str();
  fitCmd->add_option("--w1", fa.options.fit.fitWeight, "fitting force weight (Eq. 4)")->capture_default_str();
  fitCmd->add_option("--w2", fa.options.fit.boundaryWeight, "boundary force weight (Eq. 5)")->capture_default_str();
  fitCmd->add_option("--bending", fa.options.fit.bendingStiffness, "bending (smoothing) stiffness")
      ->capture_default_str();
  fitCmd->add_option("--constrained-stages", fa.options.constrainedFit.stages,
                     "barrier stages of the final strain-constrained fitting (0 = none)")
      ->check(CLI::Range(0, 20))
      ->capture_default_str();
  fitCmd->add_option("--perturbations", fa.options.perturbations, "N*: perturbed copies tried besides P (Sec. 2.2)")
      ->check(CLI::Range(0, 1000))
      ->capture_default_str();
  fitCmd->add_option("--seed", fa.options.perturb.seed, "random seed of the perturbation")->capture_default_str();
  fitCmd->add_option("--perturb-magnitude", fa.options.perturb.magnitude,
                     "max anchor displacement, fraction of the bounding-box diagonal")
      ->check(CLI::Range(0.0, 0.5))
      ->capture_default_str();
  fitCmd->add_option("--anchors", fa.options.perturb.anchors, "anchor count (0 = about sqrt(interior vertices))")
      ->capture_default_str();
  fitCmd->add_option("--threads", fa.options.threads, "worker threads (0 = all cores)")->capture_default_str();
  fitCmd->add_option("--remesh-levels", fa.options.multiscale.refinement.remeshLevels,
                     "method multiscale: area-equalising remeshing in D at refinement levels 1..N (0 = off)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  fitCmd->add_option("--inflation-levels", fa.options.multiscale.refinement.inflationLevels,
                     "method multiscale: V-spring inflation at refinement levels 1..N (0 = off)")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  fitCmd->add_flag("-q,--quiet", fa.quiet, "no progress lines on stderr");
  fitCmd->add_flag("--keep-best", fa.keepBest,
                   "if the strain limit cannot be met, still write the closest valid result (exit code 1)");

  ExportArgs ea;
  auto* exportCmd = app.add_subcommand("export", "write a result's pattern for cutting: SVG, DXF (R12), PDF at 1:1");
  exportCmd->add_option("input", ea.input, "a result OBJ (vt = pattern D at true scale)")->required();
  exportCmd->add_option("--svg", ea.svg, "write an SVG (width/height in --unit, one <g> per piece)");
  exportCmd->add_option("--dxf", ea.dxf, "write an ASCII R12 DXF (one layer per piece)");
  exportCmd->add_option("--pdf", ea.pdf, "write a PDF (one page at 1:1, or tiles with --tile)");
  exportCmd->add_option("--unit", ea.unit, "unit of the files and of the lengths below: mm or in")
      ->check(CLI::IsMember({"mm", "in"}))
      ->capture_default_str();
  exportCmd->add_option("--unit-scale", ea.unitScale, "metres per pattern unit of the OBJ (1: the OBJ is in metres)")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  exportCmd->add_option("--seam-allowance", ea.seamAllowance, "cut line offset from the seam line, in --unit (default 10 mm; 0: none)")
      ->check(CLI::NonNegativeNumber);
  exportCmd->add_option("--grain", ea.grain, "grain line: up (along the model's up, the pattern's +v), principal (the piece's long axis) or an angle in degrees from the u axis")
      ->capture_default_str();
  exportCmd->add_option("--up", ea.up, "the model's up axis (v lines of the OBJ): each piece is turned to have it along +v (none: as in the file)")
      ->check(CLI::IsMember(kUpChoices))
      ->capture_default_str();
  exportCmd->add_flag("--strain-colours", ea.strainColours, "fill the triangles by strain (SVG, PDF)");
  exportCmd->add_flag("--no-test-rectangle", ea.noTestRectangle, "leave out the 10 cm x 5 cm scale check");
  exportCmd->add_flag("--no-seam-line", ea.noSeamLine, "draw only the cut line");
  exportCmd->add_option("--tile", ea.tile, "PDF paper: none (one page), a4 or letter (tiles)")
      ->check(CLI::IsMember({"none", "a4", "letter"}))
      ->capture_default_str();
  exportCmd->add_option("--overlap", ea.overlap, "overlap of PDF tiles, in --unit (default 10 mm)")->check(CLI::NonNegativeNumber);
  exportCmd->add_option("--gap", ea.gap, "space between pieces on the sheet, in --unit (default 10 mm)")->check(CLI::NonNegativeNumber);
  exportCmd->add_option("--notch-spacing", ea.notchSpacing,
                        "pieces sharing a seam (the same 3D points): notches at its ends and every this much of "
                        "its 3D length, in --unit (default 100 mm; 0: ends only)")
      ->check(CLI::NonNegativeNumber);
  exportCmd->add_option("--sheet-width", ea.sheetWidth, "width to place the pieces in, in --unit (0: about square)")
      ->check(CLI::NonNegativeNumber);
  exportCmd->add_option("--note", ea.note,
                        "a line under every piece's name, e.g. the woven limits: \"warp 1 %, weft 3 %, shear 8 deg\"");
  exportCmd->add_option("--name", ea.name, "piece name (several pieces: NAME_1, NAME_2, ...; default: the file's name)");

  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    if (e.get_exit_code() == static_cast<int>(CLI::ExitCodes::Success)) return app.exit(e);  // --help
    // One line that says what is wrong, and where the allowed forms are listed.
    const std::vector<CLI::App*> given = app.get_subcommands();
    if (given.empty()) {
      const std::string first = argc > 1 ? argv[1] : "";
      std::cerr << "flatfit: "
                << (first.empty() ? "a command is required"
                    : first[0] == '-' ? "'" + first + "' is not an option of flatfit itself"
                                      : "'" + first + "' is not a flatfit command")
                << ": use check, fit, metrics or export (see 'flatfit --help')\n";
    } else {
      std::cerr << "flatfit: " << e.what() << " (see 'flatfit " << given.front()->get_name() << " --help')\n";
    }
    return kExitUsage;
  }
  try {
    if (*check) return runCheck(checkPath);
    if (*metrics) return runMetrics(metricsPatch, metricsResult);
    if (*fitCmd) {
      if (fa.options.woven.enabled()) {
        // Woven limits alone: no isotropic limit beyond what they imply.
        if (maxStrainOption->count() == 0) fa.options.maxStrain = kMaxStrainLimit;
        if (fa.up != "none") fa.options.woven.up = parseUpAxis(fa.up);
      }
      return runFit(fa);
    }
    if (*exportCmd) return runExport(ea);
  } catch (const FitError& e) {
    std::cerr << "flatfit: fit failed: " << e.what() << "\n";
    return kExitInvalid;
  } catch (const MeshError& e) {
    std::cerr << "flatfit: invalid patch: " << e.what() << "\n";
    return kExitInvalid;
  } catch (const std::exception& e) {
    std::cerr << "flatfit: " << e.what() << "\n";
    return kExitFile;
  }
  return 0;
}
