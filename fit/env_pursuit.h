#pragma once
// The env fit's lobe insertion (internal to fit/: env_fit.cpp): where new lobes go and which
// lobes a fit may trade for them. None of these solves for coefficients; the driver does
// (fit/env_fit.cpp) once the lobes are placed.
#include <cstddef>
#include <vector>

#include "fit/env_grid.h"
#include "fit/srbf_lobe.h"

namespace srbf::fit::envfit {

// The initial guess (our version of the pursuit of reference [28], see fit/README.md), also
// the residual-driven insertion of every later stage: appends lobes to `lobes` until there are
// `target` of them, each on the brightest texel of the remaining (positive) residual of g,
// with the sharpness from sharpnessCandidates up to what that texel resolves (bounds.cap) and
// rgb >= 0 by projection, as the pair that removes the most squared error. One lobe per texel;
// stops early when no positive residual is left.
void greedyAdd(const Grid& g, std::vector<SrbfLobe>& lobes, int target, const Bounds& bounds, int threads);

// The naive start the pursuit is measured against: `count` lobes on a Fibonacci lattice, one
// sharpness (0.44 count, clamped into [lambdaMin, lambdaMax]; neighbours overlap at half
// height), rgb = 0.
std::vector<SrbfLobe> naiveStart(int count, float lambdaMin, float lambdaMax);

// By index: the lobes whose energy (integral times rgb summed) is at most `fraction` of the total.
std::vector<char> negligibleLobes(const std::vector<SrbfLobe>& lobes, double fraction);

// `lobes` without the k of least energy, in their order.
std::vector<SrbfLobe> withoutWeakest(const std::vector<SrbfLobe>& lobes, std::size_t k);

}  // namespace srbf::fit::envfit
