#include "render/prepared_scene.h"

#include "io/files.h"

#include <algorithm>
#include <optional>
#include <cstddef>
#include <cmath>
#include <limits>
#include <span>
#include <string>
#include <vector>

#include <glm/gtc/packing.hpp>

#include "lib/latlong.glsl"
#include <cstdio>
#include <stdexcept>

#include "io/image.h"
#include "io/brdf.h"
#include "render/brdf_sampling.h"
#include "render/distribution.h"

namespace srbf::render {

static_assert(sizeof(RenderPush) == 128, "RenderPush must match the GLSL push-constant block");
static_assert(offsetof(RenderPush, tanHalfFovY) == 12 && offsetof(RenderPush, regionSize) == 60 &&
                  offsetof(RenderPush, width) == 64 && offsetof(RenderPush, minBrdfSharpness) == 124,
              "RenderPush's vec3s must each pair with a scalar, as std430 packs them");
static_assert(sizeof(MaterialGpu) == 64, "MaterialGpu must match std430");
static_assert(sizeof(EnvMapGpu) == 96, "EnvMapGpu must match std430");
static_assert(offsetof(MaterialGpu, kind) == 12 && offsetof(MaterialGpu, firstLobe) == 48, "MaterialGpu's std430 offsets");
static_assert(offsetof(EnvMapGpu, firstTexel) == 48 && offsetof(EnvMapGpu, compensatedDistOffset) == 80, "EnvMapGpu's std430 offsets");
static_assert(sizeof(TriangleAttr) == 48, "TriangleAttr must match std430");

namespace {

std::string mebibytes(std::uint64_t bytes) {
    char s[32];
    std::snprintf(s, sizeof s, "%.1f MiB", double(bytes) / double(1u << 20));
    return s;
}

// Rounds a map's texels to half floats after dividing them by 2^k, k bringing the largest value
// into [2^14, 2^15) (or 0 for a black map); returns 2^k and counts the non-zero values that
// half flushes to 0.
float roundToHalf(std::span<glm::vec4> texels, std::size_t& flushed) {
    float largest = 0.0f;
    for (const glm::vec4& t : texels) largest = std::max({largest, t.x, t.y, t.z});
    const float scale = largest > 0.0f ? std::ldexp(1.0f, std::ilogb(largest) - 14) : 1.0f;
    for (glm::vec4& t : texels)
        for (int c = 0; c < 3; ++c) {
            const float h = glm::unpackHalf1x16(glm::packHalf1x16(t[c] / scale));
            if (h == 0.0f && t[c] > 0.0f) ++flushed;
            t[c] = h;
        }
    return scale;
}

}  // namespace

PreparedScene prepareScene(const scene::Scene& scene, std::vector<io::Image>* envImages, const PrepareOptions& options) {
    PreparedScene p;
    p.camera = scene.camera;
    const glm::vec3 view = scene.camera.target - scene.camera.eye;
    if (!(glm::length(view) > 0.0f) || !(glm::length(glm::cross(glm::normalize(view), scene.camera.up)) > 1e-6f))
        throw std::runtime_error(scene.file.string() + ": camera: eye equals target, or up is parallel to the view");
    const scene::Mesh& mesh = scene.mesh;
    p.bvh = accel::buildWideBvh(mesh.positions, mesh.triangles);

    p.attrs.resize(mesh.triangles.size());
    for (std::size_t i = 0; i < mesh.triangles.size(); ++i) {
        const glm::uvec3 t = mesh.triangles[i];
        auto normal = [&](std::uint32_t v) { return v < mesh.normals.size() ? mesh.normals[v] : glm::vec3(0.0f); };
        const std::uint32_t material = i < mesh.material.size() ? mesh.material[i] : 0u;
        p.attrs[i].n0 = glm::vec4(normal(t.x), glm::uintBitsToFloat(material));
        p.attrs[i].n1 = glm::vec4(normal(t.y), 0.0f);
        p.attrs[i].n2 = glm::vec4(normal(t.z), 0.0f);
    }

    // Materials that name the same file (after links), converted alike, share its table and
    // distributions.
    std::vector<std::pair<const scene::Material*, MaterialGpu>> loaded;
    for (const scene::Material& m : scene.materials) {
        MaterialGpu g{};
        g.cosineShare = kBrdfDefensive;
        g.albedo = m.albedo;
        g.kind = kMaterialLambert;
        const auto same = std::find_if(loaded.begin(), loaded.end(), [&](const auto& l) {
            return l.first->spectrumToRgb == m.spectrumToRgb && io::sameFile(l.first->file, m.file);
        });
        if (m.type == scene::Material::Type::Measured && same != loaded.end()) {
            g = same->second;
            g.albedo = m.albedo;
        } else if (m.type == scene::Material::Type::Measured) {
            // RGL files are evaluated and sampled through their own warps (their table feeds the
            // SRBF fit), the other formats through the table.
            const bool rgl = io::measuredExtension(m.file) == ".bsdf";
            std::optional<io::RglBsdf> rglBsdf;
            if (rgl) rglBsdf.emplace(m.file);
            io::BrdfTable table = rgl ? io::tabulateRgl(*rglBsdf, m.file) : io::loadMeasured(m.file, m.spectrumToRgb);
            table.lookup = options.brdfLookup;
            const std::uint32_t base = std::uint32_t(p.brdfTexels.size() / 3);
            p.brdfTexels.insert(p.brdfTexels.end(), table.rgb.begin(), table.rgb.end());
            std::string sampling;  // what the material samples through, and its size
            if (rgl) {
                g.kind = kMaterialRgl;
                g.rglOffset = appendRglWarps(*rglBsdf, m.file, p.rgl);
                sampling = "RGL warps " + mebibytes(std::uint64_t(p.rgl.size() - g.rglOffset) * 4);
            } else {
                g.kind = kMaterialMeasured;
                g.distOffset = std::uint32_t(p.dist.size());
                g.distLength = appendBrdfSamplingDistributions(table, p.dist);
                sampling = "sampling distributions " + mebibytes(std::uint64_t(p.dist.size() - g.distOffset) * 4);
            }
            g.nThetaH = table.nThetaH;
            g.nThetaD = table.nThetaD;
            g.nPhiD = table.nPhiD;
            g.firstTexel = base;
            g.brdfLookup = table.lookup;
            loaded.emplace_back(&m, g);
            std::printf("material %s: %s, table %ux%ux%u (%s), %s\n", m.name.c_str(), m.file.string().c_str(),
                        table.nThetaH, table.nThetaD, table.nPhiD,
                        mebibytes(std::uint64_t(table.rgb.size() / 3) * 16).c_str(), sampling.c_str());
        }
        p.materials.push_back(g);
    }
    if (p.materials.empty()) {
        MaterialGpu grey{};
        grey.albedo = glm::vec3(0.8f);
        grey.kind = kMaterialLambert;
        grey.cosineShare = kBrdfDefensive;
        p.materials.push_back(grey);
    }
    p.lobes.push_back(SgLobeGpu{});  // keep the binding valid until setSrbfLobes

    for (const scene::EnvMap& e : scene.envmaps) {
        io::TexelReport report;
        io::Image img = io::readImage(e.file, io::TexelPolicy::Radiance, &report);
        if (report.negative > 0)
            std::fprintf(stderr, "srbf: %s: %zu negative texel values (min %g) clamped to 0\n", e.file.string().c_str(),
                         report.negative, double(report.minValue));
        EnvMapGpu g{};
        const glm::mat3 toMap = glm::transpose(e.rotation);  // rotations: inverse = transpose
        // glm is column-major: row r of toMap is (toMap[0][r], toMap[1][r], toMap[2][r]).
        g.toMap0 = glm::vec4(toMap[0][0], toMap[1][0], toMap[2][0], 0.0f);
        g.toMap1 = glm::vec4(toMap[0][1], toMap[1][1], toMap[2][1], 0.0f);
        g.toMap2 = glm::vec4(toMap[0][2], toMap[1][2], toMap[2][2], 0.0f);
        g.firstTexel = std::uint32_t(p.envTexels.size());
        g.width = std::uint32_t(img.width);
        g.height = std::uint32_t(img.height);
        g.distOffset = std::uint32_t(p.dist.size());
        g.radianceScale = e.scale;
        std::vector<double> weights(std::size_t(img.width) * std::size_t(img.height));
        double power = 0.0;  // sum of luminance x solid angle, for choosing between maps
        for (int y = 0; y < img.height; ++y)
            for (int x = 0; x < img.width; ++x) {
                const float* t = img.texel(x, y);
                p.envTexels.emplace_back(t[0], t[1], t[2], 0.0f);
                const double w = double(luminance(glm::vec3(t[0], t[1], t[2]))) *
                                 double(latlongTexelSolidAngle(y, img.width, img.height));
                weights[std::size_t(y) * std::size_t(img.width) + std::size_t(x)] = w;
                power += w;
            }
        // The sampling grid: the texels', halved until it has at most maxEnvSamplingCells cells.
        std::uint32_t dw = g.width, dh = g.height;
        while (std::uint64_t(dw) * dh > std::max<std::uint64_t>(options.maxEnvSamplingCells, 1) && (dw > 1 || dh > 1)) {
            dw = (dw + 1) / 2;
            dh = (dh + 1) / 2;
        }
        g.distWidth = dw;
        g.distHeight = dh;
        auto appendOnGrid = [&](const std::vector<double>& w) {
            if (dw == g.width && dh == g.height) appendDistribution2D(w, dw, dh, p.dist);
            else appendDistribution2D(resampleGrid(w, g.width, g.height, dw, dh), dw, dh, p.dist);
        };
        appendOnGrid(weights);
        // The MIS-compensated distribution: luminance minus its mean over the sphere, clamped at
        // 0 (a map with nothing above its mean, a constant one, keeps the full distribution).
        const double mean = power / (4.0 * kPi);
        double compensatedSum = 0.0;
        for (int y = 0; y < img.height; ++y) {
            const double solidAngle = double(latlongTexelSolidAngle(y, img.width, img.height));
            for (int x = 0; x < img.width; ++x) {
                double& w = weights[std::size_t(y) * std::size_t(img.width) + std::size_t(x)];
                w = std::max(0.0, w / solidAngle - mean) * solidAngle;
                compensatedSum += w;
            }
        }
        g.compensatedDistOffset = g.distOffset;
        if (compensatedSum > 0.0) {
            g.compensatedDistOffset = std::uint32_t(p.dist.size());
            appendOnGrid(weights);
        }
        g.choiceProbability = float(power * double(std::abs(e.scale)));  // normalised below
        p.envmaps.push_back(g);
        if (envImages) envImages->push_back(std::move(img));
    }
    // Half-float texels (PrepareOptions::envTexels), then each map's memory.
    p.envTexelsHalf = options.envTexels == EnvTexels::Half ||
                      (options.envTexels == EnvTexels::Auto && p.envTexels.size() > kHalfEnvTexelsAbove);
    for (std::size_t m = 0; m < p.envmaps.size(); ++m) {
        EnvMapGpu& g = p.envmaps[m];
        const std::uint64_t texels = std::uint64_t(g.width) * g.height;
        std::size_t flushed = 0;
        if (p.envTexelsHalf)
            g.radianceScale *= roundToHalf(std::span<glm::vec4>(p.envTexels).subspan(g.firstTexel, texels), flushed);
        const std::uint64_t distBytes = 4 * ((std::uint64_t(g.distWidth) + 1) * g.distHeight + g.distHeight + 1);
        std::printf("env map %s: %ux%u, texels %s (%s floats), sampling on %ux%u (%s%s)\n",
                    scene.envmaps[m].file.string().c_str(), g.width, g.height,
                    mebibytes(texels * (p.envTexelsHalf ? 8 : 16)).c_str(), p.envTexelsHalf ? "half" : "32-bit",
                    g.distWidth, g.distHeight, mebibytes(distBytes).c_str(),
                    g.compensatedDistOffset != g.distOffset ? " each, full and compensated" : "");
        if (flushed > 0)
            std::fprintf(stderr, "srbf: %s: %zu texel values below half-float range flushed to 0\n",
                         scene.envmaps[m].file.string().c_str(), flushed);
    }
    // Map-choice probabilities and their CDF intervals.
    double totalPower = 0.0;
    for (const EnvMapGpu& g : p.envmaps) totalPower += g.choiceProbability;
    double acc = 0.0;
    for (EnvMapGpu& g : p.envmaps) {
        const double prob = totalPower > 0.0 ? g.choiceProbability / totalPower : 0.0;
        g.choiceProbability = float(prob);
        g.choiceLo = float(acc);
        acc += prob;
        g.choiceHi = prob > 0.0 ? float(acc) : g.choiceLo;
    }
    for (auto it = p.envmaps.rbegin(); it != p.envmaps.rend(); ++it)
        if (it->choiceProbability > 0.0f) {
            it->choiceHi = 1.0f;  // the last sampled map closes the CDF exactly
            break;
        }
    if (p.envTexels.empty()) p.envTexels.emplace_back(0.0f);  // keep the bindings valid
    if (p.dist.empty()) p.dist.push_back(0.0f);
    if (p.brdfTexels.empty()) p.brdfTexels.assign(3, 0.0f);
    if (p.rgl.empty()) p.rgl.push_back(0.0f);
    return p;
}

glm::uvec4 renderRegion(const scene::Camera& camera, const RenderOptions& options) {
    const glm::uvec4 c = options.crop;
    const auto w = std::uint32_t(camera.width), h = std::uint32_t(camera.height);
    if (c == glm::uvec4(0u)) return glm::uvec4(0u, 0u, w, h);
    if (!(c.x < c.z && c.y < c.w && c.z <= w && c.w <= h))
        throw std::invalid_argument("crop " + std::to_string(c.x) + " " + std::to_string(c.y) + " " + std::to_string(c.z) +
                                    " " + std::to_string(c.w) + ": must satisfy x0 < x1 <= " + std::to_string(w) +
                                    " and y0 < y1 <= " + std::to_string(h));
    return glm::uvec4(c.x, c.y, c.z - c.x, c.w - c.y);
}

RenderPush makeRenderPush(const PreparedScene& scene, const RenderOptions& options, std::uint32_t firstSample,
                          std::uint32_t samples) {
    const scene::Camera& camera = scene.camera;
    const glm::vec3 forward = glm::normalize(camera.target - camera.eye);
    const glm::vec3 right = glm::normalize(glm::cross(forward, camera.up));
    const glm::vec3 up = glm::cross(right, forward);
    RenderPush pc{};
    pc.eye = camera.eye;
    pc.tanHalfFovY = std::tan(0.5f * camera.fovYDegrees * kPi / 180.0f);
    pc.right = right;
    pc.aspect = float(camera.width) / float(camera.height);
    pc.up = up;
    pc.forward = forward;
    const glm::uvec4 region = renderRegion(camera, options);
    pc.regionOrigin = region.x | region.y << 16;
    pc.regionSize = region.z | region.w << 16;
    pc.width = std::uint32_t(camera.width);
    pc.height = std::uint32_t(camera.height);
    pc.firstSample = firstSample;
    pc.samples = samples;
    pc.method = options.method;
    pc.aov = options.aov;
    pc.seed = options.seed;
    pc.envCount = std::uint32_t(scene.envmaps.size());
    pc.heuristic = options.heuristic;
    pc.envLobes = scene.envLobeCount;
    pc.keepProducts = std::min(options.keepProducts, kMaxKeptProducts);
    pc.flags = (scene.envLobesSorted ? kFlagEnvLobesSorted : 0u) | (options.noShadows ? kFlagNoShadows : 0u) |
               options.sampler << kSamplerShift;
    // The oracle and srbf's ris technique are kMethodRis in the kernel, with their own settings.
    const bool srbfRis = options.method == kMethodSrbf && options.srbfTechnique == kSrbfRis;
    std::uint32_t risTarget = options.risTarget, proposal = kRisProposalTable, candidates = options.risCandidates;
    std::uint32_t picks = options.risPicks;
    if (options.method == kMethodOracle) {
        pc.method = kMethodRis;
        risTarget = kRisTargetTrue;
        candidates = options.oracleCandidates;
    } else if (srbfRis && options.srbfBroadToMis && !(scene.brdfLobeMaxSharpness >= options.srbfMinBrdfSharpness)) {
        // Every shading point of the scene is broad (renderSample's kFlagBroadToMis): the
        // technique is mis throughout, run as such (in mis's own kernel).
        pc.method = kMethodMis;
    } else if (srbfRis) {
        pc.method = kMethodRis;
        risTarget = options.srbfTarget;
        proposal = options.srbfProposal;
        picks = options.srbfPicks;
    }
    const float compensatedShare = srbfRis ? options.srbfCompensation : options.misCompensation ? 1.0f : 0.0f;
    const std::uint32_t compensatedEnv = std::uint32_t(std::lround(compensatedShare * float(candidates / 2)));
    if (compensatedShare > 0.0f) pc.flags |= kFlagMisCompensation;
    if (srbfRis && options.srbfBroadToMis) pc.flags |= kFlagBroadToMis;
    pc.risCandidates = candidates | compensatedEnv << 16u;
    pc.risSettings = risTarget | proposal << 8u | (picks - 1u) << 16u;
    pc.envShare = options.srbfEnvShare;
    pc.minBrdfSharpness = options.srbfMinBrdfSharpness;
    return pc;
}

namespace {

SgLobeGpu toGpu(const SrbfLobe& l, const char* what) {
    if (!std::isfinite(l.sharpness) || l.sharpness < 0.0f || !std::isfinite(l.rgb.x) || !std::isfinite(l.rgb.y) ||
        !std::isfinite(l.rgb.z) || l.rgb.x < 0.0f || l.rgb.y < 0.0f || l.rgb.z < 0.0f || !(glm::length(l.axis) > 0.0f))
        throw std::invalid_argument(std::string("setSrbfLobes: a non-finite or negative ") + what + " lobe");
    const float lum = luminance(l.rgb);
    SgLobeGpu g;
    g.axisSharpness = glm::vec4(glm::normalize(l.axis), l.sharpness);
    g.rgbLogLum = glm::vec4(l.rgb, lum > 0.0f ? std::log(lum) : -1.0e30f);
    return g;
}

}  // namespace

void setSrbfLobes(PreparedScene& p, const std::vector<SrbfLobe>& envWorld,
                  const std::vector<std::vector<std::vector<SrbfLobe>>>& materialBins) {
    if (materialBins.size() > p.materials.size())
        throw std::invalid_argument("setSrbfLobes: lobes for more materials than the scene has");
    p.lobes.clear();
    for (const SrbfLobe& l : envWorld) p.lobes.push_back(toGpu(l, "env"));
    // Strongest first (the bound buildProductsCulled stops on): the order of the env lobes does
    // not change the kept products, only how soon the weak ones can be skipped.
    std::stable_sort(p.lobes.begin(), p.lobes.end(), [](const SgLobeGpu& a, const SgLobeGpu& b) {
        return sgLogIntegralBound(a.rgbLogLum.w, a.axisSharpness.w) > sgLogIntegralBound(b.rgbLogLum.w, b.axisSharpness.w);
    });
    p.envLobeCount = std::uint32_t(envWorld.size());
    p.brdfLobeMaxSharpness = 0.0f;
    p.brdfBinMinSharpness = std::numeric_limits<float>::infinity();
    p.srbfLobesSet = true;
    p.envLobesSorted = true;
    for (std::size_t m = 0; m < p.materials.size(); ++m) {
        p.materials[m].firstLobe = p.materials[m].lobeBins = p.materials[m].lobesPerBin = 0u;
        const bool measured = p.materials[m].kind != kMaterialLambert;
        if (m >= materialBins.size() || materialBins[m].empty()) {
            if (measured) p.brdfBinMinSharpness = -1.0f;
            continue;
        }
        const auto& bins = materialBins[m];
        const std::size_t perBin = bins[0].size();
        const std::uint32_t first = std::uint32_t(p.lobes.size()) - p.envLobeCount;
        for (const auto& bin : bins) {
            if (bin.size() != perBin) throw std::invalid_argument("setSrbfLobes: theta_o bins with different lobe counts");
            float sharpest = 0.0f;
            for (const SrbfLobe& l : bin) {
                p.lobes.push_back(toGpu(l, "BRDF"));
                if (luminance(l.rgb) > 0.0f) sharpest = std::max(sharpest, l.sharpness);
            }
            if (measured) {
                p.brdfLobeMaxSharpness = std::max(p.brdfLobeMaxSharpness, sharpest);
                p.brdfBinMinSharpness = std::min(p.brdfBinMinSharpness, sharpest);
            }
        }
        p.materials[m].firstLobe = first;
        p.materials[m].lobeBins = std::uint32_t(bins.size());
        p.materials[m].lobesPerBin = std::uint32_t(perBin);
    }
    if (p.lobes.empty()) p.lobes.push_back(SgLobeGpu{});
}

}  // namespace srbf::render
