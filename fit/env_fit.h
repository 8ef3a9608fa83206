#pragma once
// Fitting an HDR environment map with M scattered Gaussian SRBF lobes (Tsai et al. 2008,
// section 4, eq. 7): minimise the solid-angle-weighted squared error over the sphere
//   E = sum_texels dOmega(t) * sum_rgb | D(t) - sum_j c_j G(w_t; xi_j, lambda_j) |^2
// with G = sgKernel from shaders/lib/sg.glsl and texel directions and solid angles from
// shaders/lib/latlong.glsl. See fit/README.md for the algorithm and its choices.
#include <cstdint>
#include <functional>
#include <string>
#include <vector>

#include <glm/glm.hpp>

#include "fit/srbf_lobe.h"
#include "io/image.h"

namespace srbf::fit {

// One lobe: rgb * exp(sharpness * (dot(w, axis) - 1)), rgb >= 0, axis unit.

// How the lobes start (see README): the greedy residual-peak pursuit, or a naive start
// (Fibonacci-lattice centres, one common sharpness), both followed by the same NNLS solve.
enum class EnvInit { Greedy, Naive };

const char* toString(EnvInit init);
EnvInit parseEnvInit(const std::string& name);  // throws std::runtime_error

struct EnvFitProgress {
    int lobes = 0;
    int round = 0;             // 0: after the initial guess
    double relativeError = 0;  // on the fitting grid
    double seconds = 0;        // since the fit started
    int gridWidth = 0;         // of the grid being fitted
};

struct EnvFitOptions {
    // Number of lobes; with maxError > 0, the largest count the search may use.
    int lobes = 100;
    // > 0: choose the smallest lobe count whose relative error (of the finished fit, on the
    // full map) is at most this ("model only what a scene needs"); see README for the search.
    double maxError = 0.0;
    float lambdaMin = 0.05f;
    float lambdaMax = 1e6f;
    // The initial guess and the rounds run on the map box-filtered (solid-angle weighted)
    // down to at most this width by halvings; 0 = full resolution. Then refineRounds more
    // rounds on each finer level up to refineWidth (0 = the full map). The error is always
    // also reported on the full map.
    int fitWidth = 128;
    int refineWidth = 0;
    int refineRounds = 4;
    int maxRounds = 20;
    // Stop when a round lowers the squared error by less than this fraction.
    double threshold = 1e-3;
    // L-BFGS-B iterations per stage (centres, sharpness) and round.
    int stageIterations = 25;
    EnvInit init = EnvInit::Greedy;
    int threads = 2;
    // Lobes whose energy (integral over the sphere, summed over rgb) is below this
    // fraction of the total are dropped at the end.
    double dropEnergy = 1e-6;
    // On the full map, lobes may be sharper than the isotropic cap 8 / delta^2 (delta = pi / H)
    // where the texels are narrower than delta (towards the poles): by default up to
    // 8 / (delta delta_phi), delta_phi = (2 pi / W) sin(theta) the texel width of the lobe's
    // row, so that a lobe's integral stays ~0.785 of its texel's solid angle on every row (the
    // energy the sampler uses). true: up to 8 / min(delta, delta_phi)^2, so that one lobe models
    // a single texel (much lower relative error on maps of one-texel lamps near a pole, e.g.
    // scenes/envmaps/grace.hdr), but such a lobe's integral is only ~0.785 sin(theta) of its
    // texel's energy. See fit/README.md.
    bool narrowTexelLobes = false;
    // Called after the initial guess and after each round.
    std::function<void(const EnvFitProgress&)> progress;
};

struct EnvFitResult {
    std::vector<SrbfLobe> lobes;
    double relativeError = 0;     // sqrt(E / sum dOmega |D|^2) on the full map
    double fitRelativeError = 0;  // the same on the finest fitting grid
    double initRelativeError = 0; // after the initial guess, on the coarse grid
    int coarseWidth = 0;          // the grid of the initial guess and the first rounds
    int fitWidth = 0;             // the finest grid fitted on (fitRelativeError's)
    int fitHeight = 0;
    int rounds = 0;
    double seconds = 0;
    bool reachedMaxError = true;  // maxError mode: false if even options.lobes lobes miss it (full map)
};

// Throws std::runtime_error on bad options (naming the parameter) or a bad map (NaN, Inf or
// negative texels, empty map).
EnvFitResult fitEnv(const io::Image& map, const EnvFitOptions& options);

// Warm start: the fit starts from `initial` (e.g. a fit with fewer lobes) and adds lobes by
// the greedy pursuit on its residual up to options.lobes; the error after the initial guess
// (initRelativeError, on the coarse grid) is then never above that of `initial`, nor is the
// final error when there is a single grid (ignores options.maxError).
EnvFitResult fitEnvFrom(const io::Image& map, const EnvFitOptions& options,
                        const std::vector<SrbfLobe>& initial);

// Halves the map (2x2 box filter weighted by solid angle, so the integral is kept) while it
// is wider than maxWidth and both sides are even: the fit's pyramid.
io::Image downsampleEnvMap(const io::Image& map, int maxWidth);

// sqrt(E / sum dOmega |D|^2) of `lobes` against `map` (0 for a black map fitted by nothing).
double envRelativeError(const io::Image& map, const std::vector<SrbfLobe>& lobes, int threads = 2);

// The map rendered from the lobes at the texel centres of a width x height lat-long map.
io::Image renderEnvLobes(const std::vector<SrbfLobe>& lobes, int width, int height);

// Rejects NaN/Inf/negative texels and empty maps, naming `what` (a file name or "map").
void validateEnvMap(const io::Image& map, const std::string& what);

// 64-bit FNV-1a over the size and the texels' float bits: the input hash of a lobe file.
std::uint64_t hashImage(const io::Image& map);

namespace detail {
// The objective of the fit on `map` at full resolution: E = sum dOmega |model - D|^2 and, if
// asked, its analytic derivatives dE/d axis (in R^3, before the projection on the tangent
// plane) and dE/d sharpness. Exposed for the gradient tests.
double envSquaredError(const io::Image& map, const std::vector<SrbfLobe>& lobes, std::vector<glm::dvec3>* gradAxis,
                       std::vector<double>* gradSharpness, int threads = 2);
}  // namespace detail

}  // namespace srbf::fit
