#include "render/brdf_sampling.h"

#include <cmath>
#include <span>
#include <string>

#include "lib/render_layout.glsl"
#include "lib/rgl_warp.glsl"
#include "render/distribution.h"

namespace srbf::render {

std::uint32_t appendBrdfSamplingDistributions(const io::BrdfTable& table, std::vector<float>& out) {
    const double halfPi = 0.5 * M_PI;
    const std::size_t start = out.size();
    std::vector<double> weights(std::size_t(kBrdfPhiBins) * kBrdfThetaBins);
    for (std::uint32_t bin = 0; bin < kBrdfThetaOBins; ++bin) {
        const double thetaO = (bin + 0.5) / kBrdfThetaOBins * halfPi;
        const glm::vec3 wo(float(std::sin(thetaO)), 0.0f, float(std::cos(thetaO)));
        for (std::uint32_t y = 0; y < kBrdfThetaBins; ++y)
            for (std::uint32_t x = 0; x < kBrdfPhiBins; ++x) {
                double w = 0.0;
                for (int sy = 0; sy < 2; ++sy)
                    for (int sx = 0; sx < 2; ++sx) {
                        const double theta = (y + 0.25 + 0.5 * sy) / kBrdfThetaBins * halfPi;
                        const double phi = (x + 0.25 + 0.5 * sx) / kBrdfPhiBins * 2.0 * M_PI;
                        const glm::vec3 wi(float(std::sin(theta) * std::cos(phi)), float(std::sin(theta) * std::sin(phi)),
                                           float(std::cos(theta)));
                        const glm::vec3 f = table.eval(wi, wo);
                        w += double(luminance(f)) * std::cos(theta) * std::sin(theta);
                    }
                weights[std::size_t(y) * kBrdfPhiBins + x] = w;
            }
        appendDistribution2D(weights, kBrdfPhiBins, kBrdfThetaBins, out);
    }
    return std::uint32_t((out.size() - start) / kBrdfThetaOBins);
}

std::uint32_t appendRglWarps(const io::RglBsdf& bsdf, const std::filesystem::path& file, std::vector<float>& out) {
    const std::size_t base = out.size();
    std::vector<float> block(kRglHeaderSize, 0.0f);
    auto put = [&](std::uint32_t word, std::size_t value) { block[word] = float(value); };
    auto append = [&](const std::vector<float>& v) {
        const std::size_t at = block.size();
        block.insert(block.end(), v.begin(), v.end());
        return at;
    };
    // The warps and rgb are conditioned on the same (phi_i, theta_i) grid (rgb: then the channel).
    const std::vector<std::vector<float>>& params = bsdf.vndf().params();
    put(kRglPhiCount, params[0].size());
    put(kRglThetaCount, params[1].size());
    put(kRglPhiAt, append(params[0]));
    put(kRglThetaAt, append(params[1]));
    for (auto [header, warp] : {std::pair{kRglVndf, &bsdf.vndf()}, std::pair{kRglLuminance, &bsdf.luminance()},
                                std::pair{kRglRgb, &bsdf.rgb()}, std::pair{kRglNdf, &bsdf.ndf()},
                                std::pair{kRglSigma, &bsdf.sigma()}}) {
        put(header, warp->nx());
        put(header + 1, warp->ny());
        put(header + 2, append(warp->data()));
        if (header == kRglVndf || header == kRglLuminance) {
            put(header + 3, append(warp->marginal()));
            put(header + 4, append(warp->conditional()));
        }
    }
    if (block.size() >= kRglMaxBlock)
        throw io::BrdfError(file.string() + ": its warps and tables hold " + std::to_string(block.size()) +
                            " floats, more than the renderer addresses per RGL material (" + std::to_string(kRglMaxBlock) + ")");
    out.insert(out.end(), block.begin(), block.end());
    return std::uint32_t(base);
}

}  // namespace srbf::render
