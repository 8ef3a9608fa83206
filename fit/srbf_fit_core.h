#pragma once
// The stages of every SRBF fit (Tsai et al. 2008, section 4), shared by the env fitter
// (fit/env_fit.cpp) and the BRDF fitter (fit/brdf_fit.cpp): the paper's alternation of
// (1) the centres, (2) the bandwidths with the coefficients, (2b) all three together, and
// (3) the exact coefficients, each over the variables of an SrbfObjective. A fitter supplies
// the sample set (directions, weights, targets: SrbfObjective) and how its lobes are bounded
// (LobeSpace); the stages, their variable scaling and the round loop are here.
//
// Contract of every stage: the lobes change only to a point with a lower E (the coefficient
// stage: see CoefficientSolve), every sharpness stays in [space.lambdaMin, space.lambdaCap(axis)]
// (stage 2 first clamps the lobes into it), rgb stays >= 0 and axes stay unit (in the plane
// y = 0 with space.planeAxes, if they start there).
#include <chrono>
#include <cstddef>
#include <functional>
#include <vector>

#include <Eigen/Core>
#include <glm/glm.hpp>

#include "fit/objective.h"
#include "fit/srbf_lobe.h"

namespace srbf::fit {

// A sample where lambda (1 - dot) exceeds this gets exp(-40) ~ 4e-18 of a lobe's peak: below
// fp32 resolution of any sum it joins, so it is skipped (value and derivatives).
inline constexpr float kLobeCutoff = 40.0f;

// E = sum_i w_i |sum_j rgb_j G(d_i; xi_j, lambda_j) - D_i|^2 over a fitter's sample set, with
// G = sgKernel (shaders/lib/sg.glsl), culled at kLobeCutoff.
class SrbfObjective {
public:
    virtual ~SrbfObjective() = default;
    // E and, per `flags` (EvalFlags), its derivatives and Gauss-Newton diagonals. out.error must
    // not depend on the flags (bit for bit), so that a stage starts from the error of the round.
    virtual void evaluate(const std::vector<SrbfLobe>& lobes, unsigned flags, EvalOut& out) const = 0;
    // The normal equations of the coefficients over the same culled kernels: the lower triangle
    // of G_jl = sum_i w_i k_ij k_il (m x m) and B_jc = sum_i w_i k_ij D_ic (m x 3).
    virtual void normalEquations(const std::vector<SrbfLobe>& lobes, Eigen::MatrixXd& gram,
                                 Eigen::MatrixXd& rhs) const = 0;
    double error(const std::vector<SrbfLobe>& lobes) const;
};

// How a fit's lobes are parameterised and bounded.
struct LobeSpace {
    // Axes kept in the plane y = 0 (a BRDF's plane of incidence): two variables per axis, x and z.
    bool planeAxes = false;
    float lambdaMin = 0.05f;
    // The sharpest lobe allowed with its axis there (at least lambdaMin).
    std::function<float(glm::vec3 axis)> lambdaCap;
};

enum class CoefficientSolve {
    // Lawson and Hanson's active set (fit/nnls.h) per channel, exact; kept only if E does not
    // rise. For the tens of lobes of a BRDF bin.
    ActiveSet,
    // L-BFGS-B with rgb >= 0 on the Gram problem per channel, then a projected-Newton polish on
    // the free set; per channel the starting point is kept unless it lowers the quadratic. For
    // the hundreds to thousands of lobes of an env map.
    Iterative,
};

struct StageSettings {
    int iterations = 25;  // L-BFGS-B iterations of stages 1, 2 and 2b
    double delta = 1e-9;  // stageParam's stopping decrease
    CoefficientSolve coefficients = CoefficientSolve::Iterative;
    bool trace = false;   // StageTrace lines on stderr
};

// With `on`, prints the stage's evaluation count and time to stderr when it ends.
struct StageTrace {
    const char* name;
    bool on;
    std::chrono::steady_clock::time_point t0 = std::chrono::steady_clock::now();
    int evals = 0;
    StageTrace(const char* n, bool enabled) : name(n), on(enabled) {}
    ~StageTrace();
};

// SRBF_FIT_TRACE=1 (or any value but 0) in the environment: the env fit's trace on stderr.
bool fitTraceOn();

double secondsSince(std::chrono::steady_clock::time_point since);

// Stage 1: the centres, with bandwidths and coefficients held. Variables: the unnormalised
// axes v (xi = v / |v|), scaled by the square root of the Gauss-Newton diagonal so that a
// bright lobe and a dim one are equally well conditioned.
void optimizeCenters(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                     const StageSettings& st);

// Each lobe's cap where its axis is now (space.lambdaCap), the sharpness clamped into
// [space.lambdaMin, cap].
std::vector<float> clampSharpnessToCaps(std::vector<SrbfLobe>& lobes, const LobeSpace& space);

// Stage 2: ln lambda in [ln lambda_min, ln cap] and rgb >= 0 together (a sharper lobe needs a
// larger coefficient to keep its energy, so the two move together), each lobe's cap that of
// its (now fixed) axis.
void optimizeSharpnessAndCoefficients(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                                      const StageSettings& st);

// Stage 2b: centres, bandwidths and coefficients together, each with the scaling of its own
// stage. Lobes that overlap (a sun of a few texels) must move together: a centre step changes
// what sharpness and coefficient fit, so the alternation of stages 1 and 2 crawls there. Each
// sharpness is capped by its starting axis and by where its axis is at each evaluation, so that
// a lobe cannot slide between samples with a growing coefficient.
void optimizeJoint(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                   const StageSettings& st);

// Stage 3: the coefficients alone, exactly (E is quadratic in them), by st.coefficients.
void optimizeCoefficients(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const StageSettings& st);

// The alternation from error e (of `lobes`): (1), (2), with `joint` (2b), then (3); stops when a
// round lowers E by less than `threshold` of it, or after maxRounds. A round whose coefficient
// stage raised E (round-off) keeps the lobes before that stage where they are better. Returns
// the final error; `rounds` counts on; afterRound(lobes, error) after each round.
double runRounds(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, double e, const LobeSpace& space,
                 const StageSettings& st, int maxRounds, double threshold, bool joint, int& rounds,
                 const std::function<void(const std::vector<SrbfLobe>&, double)>& afterRound = {});

// Throws std::runtime_error naming the option (--max-rounds, --threshold, stage iterations,
// --threads) when one is out of its range: the checks every fitter's options share.
void validateStageOptions(int maxRounds, double threshold, int stageIterations, int threads);

// The sharpness candidates of a greedy pursuit: 24 log-spaced over [lambdaMin, lambdaMax].
std::vector<float> sharpnessCandidates(float lambdaMin, float lambdaMax);

// The rgb >= 0 of a new lobe of kernel k on a residual R that removes the most squared error,
// from kr = sum w k R and kk = sum w k^2: rgb = max(kr / kk, 0). Returns the error it removes,
// 2 rgb.kr - |rgb|^2 kk (0, rgb untouched, when kk is not positive).
double projectionGain(const glm::dvec3& kr, double kk, glm::dvec3& rgb);

}  // namespace srbf::fit
