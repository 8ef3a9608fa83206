#pragma once
// The Lafortune model (Lafortune et al. 1997; Tsai et al. 2008, eq. 17), the yardstick of
// Table 1: rho(u, v) = sum_i rgb_i * max(0, Cx_i (ux vx + uy vy) + Cz_i uz vz)^n_i
// (isotropic, so Cx = Cy; u = wi, v = wo in the local frame).
//
// Choices:
// - No separate diffuse term: eq. 17 has none, and a lobe with n = 0 is one (n may reach 0).
// - RGB per lobe: each lobe has one shape (Cx, Cz, n) and an RGB factor, which is eq. 17 per
//   channel with C scaled per channel (rgb_c = k_c^n for C_c = k_c C). It matches the SRBF
//   lobes' shared axis/sharpness with RGB coefficients, and both are measured with the same
//   RGB metric (brdfRelativeError).
// - Parameters: the direction of (Cx, Cz) as an angle alpha, normalised so that
//   max(|Cx|, |Cz|) = 1 (then the base is at most 1 and rgb carries the magnitude: the
//   redundancy of eq. 17 between |C| and the exponent is removed), ln(1 + n) in
//   [0, ln(1 + nMax)], rgb >= 0.
// - Fit: L-BFGS-B with analytic gradients from `restarts` random starts (fixed seed; alpha
//   uniform in [0, pi], ln(1 + n) uniform, rgb by NNLS for that shape) on a coarse copy of
//   the data, then the best `polish` of them refined on the full data; the best on the
//   full data wins. The error is brdfRelativeError, the same function as the SRBF fit's.
#include <cstdint>
#include <functional>
#include <vector>

#include <glm/glm.hpp>

#include "fit/brdf_fit.h"

namespace srbf::fit {

struct LafortuneLobe {
    double cx = -1.0;  // Cx = Cy
    double cz = 1.0;
    double n = 10.0;
    glm::dvec3 rgb{0.0};
};

struct LafortuneModel {
    std::vector<LafortuneLobe> lobes;
    // rho(wi, wo) (1/sr, no cosine); 0 when either direction is below the horizon.
    glm::dvec3 eval(const glm::dvec3& wi, const glm::dvec3& wo) const;
};

struct LafortuneFitProgress {
    int restartsDone = 0;
    int restarts = 0;
    double bestCoarseRelativeError = 0;
    double seconds = 0;
};

struct LafortuneFitOptions {
    int lobes = 3;
    int restarts = 100;
    std::uint64_t seed = 2008;
    int iterations = 200;        // L-BFGS-B iterations per restart (coarse data)
    int polish = 3;              // how many of the best restarts are refined on the full data
    int polishIterations = 400;
    BrdfBinLayout coarse{8, 16, 32};
    double nMax = 0;             // 0: the full grid's sharpness cap (hemisphereLambdaCap)
    int threads = 2;
    std::function<void(const LafortuneFitProgress&)> progress;
};

struct LafortuneFitResult {
    LafortuneModel model;
    double relativeError = 0;        // brdfRelativeError on the full data
    double coarseRelativeError = 0;  // of the winner before its polish, on the coarse data
    int restarts = 0;
    double seconds = 0;
};

// `brdf` is evaluated again on the coarse layout; `data` is the full data (as made by
// makeBrdfFitData from the same function). Throws std::runtime_error on bad options.
LafortuneFitResult fitLafortune(const io::BrdfFunction& brdf, const BrdfFitData& data,
                                const LafortuneFitOptions& options);
LafortuneFitResult fitLafortune(const io::BrdfTable& table, const BrdfFitData& data,
                                const LafortuneFitOptions& options);
// The restarts on `coarse`, the polish on `data` (options.coarse unused). Small data, such as
// the measurements themselves (makeMeasuredBrdfFitData), can be passed as both.
LafortuneFitResult fitLafortune(const BrdfFitData& coarse, const BrdfFitData& data,
                                const LafortuneFitOptions& options);

double lafortuneRelativeError(const BrdfFitData& data, const LafortuneModel& model, int threads = 2);

namespace detail {
// The fit's objective E / sum w |D|^2 over `data` in its variables, 5 per lobe: alpha,
// ln(1 + n), and rgb / rhoScale (rhoScale: a typical rho of the data, returned), with the
// analytic gradient if asked. For the gradient tests.
double lafortuneObjective(const BrdfFitData& data, const std::vector<double>& x, std::vector<double>* grad,
                          double* rhoScale = nullptr);
LafortuneModel lafortuneModelOf(const std::vector<double>& x, double rhoScale);
}  // namespace detail

}  // namespace srbf::fit
