#pragma once
// The sampling distributions of a measured BRDF table (see kBrdfThetaOBins in
// shaders/lib/render_layout.glsl): for each theta_o bin, rho * cos over the incident hemisphere;
// and an RGL file's own warps and tables as the kernels read them (shaders/lib/rgl_warp.glsl).
#include <cstdint>
#include <filesystem>
#include <vector>

#include "io/brdf.h"
#include "io/rgl_bsdf.h"

namespace srbf::render {

// Appends kBrdfThetaOBins distributions (distribution.glsl layout) to `out`; returns the
// length of one, in floats. Each cell's weight is the luminance of rho * cos at 2 x 2 points
// inside it (theta_o at the bin centre, phi_o = 0), times sin(theta_i) for the (u, v) measure.
std::uint32_t appendBrdfSamplingDistributions(const io::BrdfTable& table, std::vector<float>& out);

// Appends the block of `bsdf`'s warps and tables (rgl_warp.glsl's layout) to `out`; returns its
// offset (MaterialGpu.rglOffset). Throws io::BrdfError naming `file` for a block of kRglMaxBlock
// floats or more.
std::uint32_t appendRglWarps(const io::RglBsdf& bsdf, const std::filesystem::path& file, std::vector<float>& out);

}  // namespace srbf::render
