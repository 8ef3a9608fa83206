#pragma once
// Fitting a measured isotropic BRDF with N scattered Gaussian SRBF lobes per outgoing
// elevation (Tsai et al. 2008, section 4, eq. 9): for each theta_o bin, with wo in the local
// frame at phi_o = 0, wo = (sin theta_o, 0, cos theta_o), minimise
//   E_b = sum_i dOmega_i sum_rgb | D_b(w_i) - sum_k c_k G(w_i; xi_k, lambda_k) |^2,
//   D_b(w_i) = rho(w_i, wo_b) cos theta_i
// over the upper hemisphere, with G = sgKernel (shaders/lib/sg.glsl) and c_k RGB >= 0.
//
// Layout (BrdfBinLayout): B bins uniform in theta_o over [0, pi/2), bin b has its centre at
// theta_o = (b + 1/2) / B * pi/2 (default B = 32, 2.8 degrees a bin); a renderer picks the
// bin floor(theta_o / (pi/2) * B) (or interpolates between neighbours) and rotates the lobes
// by phi_o about z (frame.glsl's rotateZ).
//
// Mirror symmetry: an isotropic BRDF at phi_o = 0 is symmetric under phi_i -> -phi_i (y -> -y),
// so the lobe axes are kept in the plane of incidence (axis.y = 0: every lobe is its own
// mirror image, and the free fit converged there anyway) and the incident grid covers only
// phi_i in [0, pi]: gridTheta rows uniform in theta_i over [0, pi/2], gridPhi columns uniform
// in phi_i over [0, pi] (default 40 x 80: 2.25 degrees both ways at the horizon), each point
// weighted by twice its cell's exact solid angle 2 (cos t0 - cos t1) dphi (the cell and its
// mirror image). For any mirror-symmetric model (these lobes, the Lafortune model) the sums
// over this half grid equal those over the full hemisphere grid, at half the cost. Axes may
// lean below the horizon; the product is only evaluated on the hemisphere.
//
// The fit (per bin) is the paper's alternation, with LBFGSpp's L-BFGS-B and analytic
// gradients: (1) the centres, (2) ln lambda in [ln lambda_min, ln lambda_max] together with
// the RGB coefficients >= 0, then the exact non-negative least-squares coefficients; stop
// when a round lowers E_b by less than `threshold` of it or after maxRounds rounds. The
// objective is evaluated on both cores (the grid split in two).
// Bin 0 starts from a greedy pursuit (first lobe at the mirror direction or the residual's
// peak, whichever removes more error; the others at the residual's peaks, projected on the
// plane of incidence; sharpness from 24 log-spaced values in [lambda_min, lambda_max] and RGB
// by projection, each the pair that removes the most error), then NNLS. Every later bin
// warm-starts from the previous bin's lobes, so the lobes move smoothly with theta_o; lobes
// that died (RGB = 0) are re-seeded by the pursuit on the residual of the others.
#include <cstdint>
#include <functional>
#include <span>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "fit/srbf_lobe.h"
#include "io/brdf.h"

namespace srbf::fit {

// One lobe in the local frame of its bin: rgb * exp(sharpness * (dot(wi, axis) - 1)).

struct BrdfBinLayout {
    int bins = 32;        // theta_o bins, uniform in theta_o over [0, pi/2)
    int gridTheta = 40;   // incident grid rows over theta_i in [0, pi/2]
    int gridPhi = 80;     // incident grid columns over phi_i in [0, pi] (mirror-folded)
    // The domain of the data: grid rows with theta_i above it get weight 0 (the fit and the
    // metric ignore them) and bins with theta_o above it get outgoing weight 0 (the metric and
    // the Lafortune fit ignore them; their lobes are still fitted, on theta_i <= maxThetaDeg,
    // so that a renderer has lobes everywhere).
    // The domain policy of every fit of a table, wherever it runs, is this default: the whole
    // hemisphere, for every format. The render's fit cache fits on a default layout and
    // `srbf fit brdf --max-theta` defaults to it, so that both fit the same lobes. The renderer
    // samples the whole hemisphere; for a Cornell file, measured up to 80 degrees (theta_i and
    // theta_s), the target beyond is the loader's interpolation of the nearest measurements.
    // A narrower domain is an explicit setting (--max-theta; bench_brdf_fit's Table 1 uses 80).
    double maxThetaDeg = 90.0;
};

// Centre of bin b and the bin holding theta_o (clamped to the table).
double brdfBinThetaO(int bin, int bins);
int brdfBinIndex(double thetaO, int bins);

// The incident grid, mirror-folded: directions (cell centres, phi_i in [0, pi]) and twice
// the cells' exact solid angles (see the top of this file). Sums over it equal sums over the
// full hemisphere for functions symmetric in y.
struct HemisphereGrid {
    int nTheta = 0;
    int nPhi = 0;
    double delta = 0;  // radians between neighbouring rows: what the grid resolves (pi/2 / nTheta)
    std::vector<glm::vec3> dir;
    std::vector<double> weight;
    std::size_t size() const { return dir.size(); }
};
HemisphereGrid makeHemisphereGrid(int nTheta, int nPhi);

// The sharpest lobe the grid resolves: e^-2 of its peak one row (grid.delta) away.
// The fit's lambda_max is capped to it.
float hemisphereLambdaCap(const HemisphereGrid& grid);

// Everything both models are fitted to and measured on: the targets rho * cos theta_i at
// every (bin, grid point), and each bin's outgoing solid angle 2 pi (cos t0 - cos t1).
struct BrdfFitData {
    BrdfBinLayout layout;
    HemisphereGrid grid;
    std::vector<double> thetaO;     // per bin (centre)
    std::vector<glm::vec3> wo;      // per bin, (sin theta_o, 0, cos theta_o)
    std::vector<double> binWeight;  // per bin, outgoing solid angle of the bin's ring
    std::vector<glm::vec3> target;  // bins x points, point fastest
    // bins x points: grid.weight, or 0 where the bin has no datum (beyond maxThetaDeg, or a
    // configuration that was not measured). Every fit and metric weighs points by it.
    std::vector<double> pointWeight;
    std::string source;
    std::uint64_t inputHash = 0;    // hashBrdfTable of the table (0 for a function)
    std::span<const glm::vec3> binTarget(int bin) const {
        return {target.data() + std::size_t(bin) * grid.size(), grid.size()};
    }
    double weight(int bin, std::size_t point) const { return pointWeight[std::size_t(bin) * grid.size() + point]; }
    HemisphereGrid binGrid(int bin) const;  // the grid with this bin's pointWeight
};

// Throws std::runtime_error naming the parameter on a bad layout.
void validateLayout(const BrdfBinLayout& layout);
BrdfFitData makeBrdfFitData(const io::BrdfFunction& f, const BrdfBinLayout& layout, int threads = 2);
BrdfFitData makeBrdfFitData(const io::BrdfTable& table, const BrdfBinLayout& layout, int threads = 2);

// The measurements themselves, no interpolation (Table 1). A Cornell file measures, for each
// of a few fixed directions at phi = 0 (theta 10..80 degrees by 10), rings of scattered
// directions over half the hemisphere (190 of them, phi_s in [-pi, pi] folded to |phi_s|),
// except the retro-reflection configurations near the fixed direction. By reciprocity the
// fixed direction is wo (one bin each, theta_o = its theta) and the scattered one wi, so the
// target is rho * cos theta_s, as in the renderer.
// - grid: the union of the scattered directions in phi in [0, pi]; each weighs twice the
//   solid angle of its cell (ring boundaries halfway between rings, the outer ring as wide
//   outwards as inwards; in a ring, halfway to the azimuthal neighbours). grid.delta is the
//   mean ring spacing (8.8 degrees: lambda <= 170).
// - bins: each weighs the solid angle of its ring of theta_o (boundaries halfway between the
//   fixed thetas, the outer ones as wide outwards as inwards).
// - A configuration missing from a bin has pointWeight 0; one measured twice (or with its
//   mirror image) gets the mean.
// Throws std::runtime_error naming `source` on no samples, a fixed phi other than 0, or
// scattered directions on fewer than 2 rings.
BrdfFitData makeMeasuredBrdfFitData(const std::vector<io::CornellSample>& samples, const std::string& source);

// The error metric of both models (Table 1):
//   sqrt( sum_b dOmega_o(b) sum_i dOmega_i |D - D~|^2  /  sum_b dOmega_o(b) sum_i dOmega_i |D|^2 )
// the quadrature of the integral over wi and wo of the squared error of rho * cos theta_i,
// relative to the same integral of the data itself; |.|^2 sums the three channels.
// model(bin, point) is the model's rho * cos theta_i there.
using BrdfModelFn = std::function<glm::dvec3(int bin, std::size_t point)>;
double brdfRelativeError(const BrdfFitData& data, const BrdfModelFn& model, int threads = 2);

struct BrdfFitProgress {
    int bin = 0;
    int bins = 0;
    int rounds = 0;             // of this bin
    double relativeError = 0;   // of this bin
    double seconds = 0;         // since the fit started
};

struct BrdfFitOptions {
    int lobes = 5;
    float lambdaMin = 0.05f;
    float lambdaMax = 10000.0f;  // further capped to hemisphereLambdaCap of the grid
    int maxRounds = 30;
    double threshold = 1e-3;     // stop when a round lowers E_b by less than this fraction
    int stageIterations = 25;    // L-BFGS-B iterations per stage and round
    int threads = 2;
    std::function<void(const BrdfFitProgress&)> progress;  // after each bin
};
inline constexpr int kMaxBrdfLobes = 64;

void validateOptions(const BrdfFitOptions& options);

struct LobeFitResult {
    std::vector<SrbfLobe> lobes;  // exactly options.lobes (unused ones have rgb = 0)
    double relativeError = 0;     // sqrt(E / sum dOmega |D|^2) on the grid
    double initRelativeError = 0; // after the initial guess (or warm start) and its NNLS
    int rounds = 0;
};

// One target on the (mirror-folded) grid; lobe axes stay in the plane y = 0. `warm`: start from these lobes (any count; trimmed or
// extended by the pursuit to options.lobes). `mirror`: the first pursuit axis candidate.
LobeFitResult fitHemisphereLobes(const HemisphereGrid& grid, std::span<const glm::vec3> target,
                                 const BrdfFitOptions& options, const std::vector<SrbfLobe>* warm,
                                 glm::vec3 mirror = glm::vec3(0.0f, 0.0f, 1.0f));

struct BrdfBinFit {
    double thetaO = 0;
    std::vector<SrbfLobe> lobes;
    double relativeError = 0;
    int rounds = 0;
};

struct BrdfFitResult {
    std::vector<BrdfBinFit> bins;
    double relativeError = 0;  // brdfRelativeError over all bins
    int rounds = 0;            // summed over bins
    float lambdaMax = 0;       // the effective upper bound (after the grid cap)
    double seconds = 0;
};

// Throws std::runtime_error on bad options (naming the parameter).
BrdfFitResult fitBrdf(const BrdfFitData& data, const BrdfFitOptions& options);

// The relative error of a whole fit (bins of `fit` must match `data`'s layout).
double brdfLobesRelativeError(const BrdfFitData& data, const std::vector<BrdfBinFit>& fit, int threads = 2);

// Reads what `srbf fit brdf` accepts: FILE.brdf (Cornell), FILE.binary (MERL), or
// `lambert:R,G,B` (albedo per channel in [0, 1], or `lambert:A` for grey). Throws
// std::runtime_error (or io::BrdfError) naming the input on anything else.
io::BrdfTable loadBrdfInput(const std::string& spec);

// 64-bit FNV-1a over the table's dimensions and float bits: the input hash of a lobe file.
std::uint64_t hashBrdfTable(const io::BrdfTable& table);

namespace detail {
// E = sum dOmega |model - D|^2 on the grid and its analytic derivatives (dE/d axis in R^3,
// before the projection on the tangent plane, and dE/d sharpness, dE/d rgb). For the tests.
double hemisphereSquaredError(const HemisphereGrid& grid, std::span<const glm::vec3> target,
                              const std::vector<SrbfLobe>& lobes, std::vector<glm::dvec3>* gradAxis,
                              std::vector<double>* gradSharpness, std::vector<glm::dvec3>* gradRgb,
                              int threads = 2);
}  // namespace detail

}  // namespace srbf::fit
