#pragma once
// The env fit's sample set (internal to fit/: env_fit.cpp, env_pursuit.cpp): a lat-long map
// prepared for fitting (texel directions, per-row solid angles, values), its objective
// E = sum dOmega |model - D|^2 with every lobe culled to the rows and texels it can reach
// (EnvObjective, the SrbfObjective of fit/srbf_fit_core.h), and the sharpness bounds its texels
// resolve (Bounds). Everything here is a pure function of the grid and the lobes.
#include <vector>

#include <glm/glm.hpp>

#include "fit/env_fit.h"
#include "fit/srbf_fit_core.h"
#include "io/image.h"

namespace srbf::fit::envfit {

// A lat-long map prepared for fitting: texel directions, per-row solid angles, values.
struct Grid {
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> dir;
    std::vector<glm::vec3> value;
    std::vector<double> rowWeight;  // solid angle of each texel of the row
    std::vector<float> rowTheta;
    double norm2 = 0;  // sum dOmega |D|^2
    // The full-resolution map (the grid the error is judged on): lobes centred on a texel may
    // be as sharp as that texel is narrow (see Bounds).
    bool texelCaps = false;
};

Grid makeGrid(const io::Image& map);

// For each row, the lobes that can reach it (|theta_row - theta_axis| within the cutoff radius).
std::vector<std::vector<int>> activeRows(const Grid& g, const std::vector<SrbfLobe>& lobes);

// E on grid g, the work split by rows over `threads`. The lobe values are sgKernel's; with
// s = oneMinusDot(w, xi) = |w - xi|^2 / 2 and k = exp(-lambda s):
//   dk/dxi = lambda k (w - xi),   dk/dlambda = -s k.
class EnvObjective final : public SrbfObjective {
public:
    EnvObjective(const Grid& grid, int threads) : g_(grid), threads_(threads) {}
    void evaluate(const std::vector<SrbfLobe>& lobes, unsigned flags, EvalOut& out) const override;
    void normalEquations(const std::vector<SrbfLobe>& lobes, Eigen::MatrixXd& gram, Eigen::MatrixXd& rhs) const override;

private:
    const Grid& g_;
    int threads_;
};

double evaluateError(const Grid& g, const std::vector<SrbfLobe>& lobes, int threads);

// The sharpness bounds on a grid. lo = lambda_min; hi = min(lambda_max, 8 / delta^2), the
// isotropic cap of gridLambdaCap (delta = pi / H, the row spacing), which every lobe may
// reach wherever its axis is. Near the poles the texels are much narrower than delta
// (delta_phi = (2 pi / W) sin(theta) wide), and a lamp one texel wide there cannot be modelled
// by lobes at the isotropic cap, nor by any sum of them with rgb >= 0: measured on
// scenes/envmaps/grace.hdr (lamps on rows 7-8 of 128, sin(theta) ~ 0.2), relative error 0.55
// whatever M, even with one lobe on each of the 200 brightest texels. So on the full-resolution
// map (texelCaps, the grid the error is judged on), a lobe may be sharper, by its row:
//  - by default up to 8 / (delta delta_phi): its integral at the cap is then 0.785 of its
//    texel's solid angle on every row (what the isotropic cap gives at the equator), so a lamp
//    keeps its energy (what the sampler uses; tested by SunOverSky). One lobe per brightest
//    texel at this cap: 0.244 on grace.hdr; the fit reaches 0.09.
//  - with narrowTexelLobes, up to 8 / min(delta, delta_phi)^2: a lobe on a texel centre has its
//    nearest neighbours at e^-4 both ways, so it models that one texel (one lobe per brightest
//    texel: 0.012 at M = 100), but its integral is only ~0.785 sin(theta) of the texel's energy.
// Either way a lobe must stay seen by the grid: it may be only as sharp as keeps it at e^-2
// or more at its nearest texel centre (2 / s_nearest), so that a lobe between texel centres
// cannot hide there with an inflated coefficient. Coarser grids keep the isotropic cap: their
// lobes must stay visible on the finer grids, whose texel centres are not theirs.
struct Bounds {
    float lo = 0.05f;
    float hi = 1e6f;      // the isotropic cap, min(lambda_max, 8 / delta^2)
    float userHi = 1e6f;  // lambda_max
    bool texel = false;
    bool narrow = false;  // EnvFitOptions::narrowTexelLobes

    float cap(const Grid& g, glm::vec3 axis) const;
};

// The sharpest lobe a grid can support: one whose value one texel (delta = pi / H) away is
// still e^-4 of its peak (lambda = 8 / delta^2, i.e. a standard deviation of 0.35 texel).
// Sharper lobes fall between texel centres, where the squared error on the grid cannot see
// them, and their integral (what the sampler uses) no longer matches the energy of the texels
// they model. At the cap, a lobe centred on a texel has an integral within ~25% of its texel sum.
float gridLambdaCap(const Grid& g);

// The sharpness bounds on g of options `o` (uncapped: o.lambdaMax is the user's bound).
Bounds boundsFor(const Grid& g, const EnvFitOptions& o);

// The stages' view of b on g (fit/srbf_fit_core.h); refers to both, which must outlive it.
LobeSpace lobeSpace(const Grid& g, const Bounds& b);

}  // namespace srbf::fit::envfit
