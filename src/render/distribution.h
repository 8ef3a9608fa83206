#pragma once
// Builds the flat piecewise-constant 2D distributions that shaders/lib/distribution.glsl samples.
#include <cstdint>
#include <span>
#include <vector>

namespace srbf::render {

// Appends the distribution of non-negative weights (row-major, width x height) to `out`;
// returns the sum of the weights. Rows (or a whole grid) of zero weight get uniform CDFs,
// so every CDF is well defined; a zero sum means the distribution must not be sampled.
// CDFs are accumulated in double and stored monotone with exact 0 and 1 ends.
double appendDistribution2D(std::span<const double> weights, std::uint32_t width, std::uint32_t height,
                            std::vector<float>& out);

// Resamples a width x height grid of weights (row-major) to outWidth x outHeight cells of the
// same unit square: each output cell gets every input cell's weight in proportion to the share
// of that cell's area that lies in it (sums are preserved).
std::vector<double> resampleGrid(std::span<const double> weights, std::uint32_t width, std::uint32_t height,
                                 std::uint32_t outWidth, std::uint32_t outHeight);

}  // namespace srbf::render
