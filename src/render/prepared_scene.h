#pragma once
// A scene turned into the arrays the kernels read (BVH, triangle attributes, materials,
// environment texels), on the CPU. The GPU renderer uploads it; the CPU reference reads it
// directly through the same shared code.
#include <cstdint>
#include <vector>

#include "accel/bvh.h"
#include "fit/srbf_lobe.h"
#include "io/image.h"
#include "lib/integrator.glsl"
#include "scene/scene.h"

namespace srbf::render {

struct PreparedScene {
    accel::WideBvh bvh;
    std::vector<TriangleAttr> attrs;
    std::vector<MaterialGpu> materials;
    std::vector<glm::vec4> envTexels;  // as the kernels read them (half-rounded where envTexelsHalf)
    bool envTexelsHalf = false;         // the GPU holds envTexels as half floats (PrepareOptions)
    std::vector<EnvMapGpu> envmaps;
    std::vector<float> dist;        // every sampling distribution (distribution.glsl layout)
    std::vector<float> brdfTexels;  // every measured BRDF table, RGB interleaved
    std::vector<float> rgl;         // every RGL material's sampling warps (rgl_warp.glsl layout)
    std::vector<SgLobeGpu> lobes;   // SRBF lobes: the env lobes (world space) first, then materials'
    std::uint32_t envLobeCount = 0;
    bool envLobesSorted = false;    // in decreasing sgLogIntegralBound (setSrbfLobes sorts them)
    bool srbfLobesSet = false;      // setSrbfLobes was called (a black map has no env lobes)
    float brdfLobeMaxSharpness = 0.0f;  // the sharpest (non-black) BRDF lobe of the measured materials
    // The least over the measured (and RGL) materials' theta_o bins of each bin's sharpest lobe
    // (brdfBinMaxSharpness): -1 if one has no lobes, infinity if the scene has no such material.
    float brdfBinMinSharpness = 0.0f;
    scene::Camera camera;

    SceneView view() const {
        return SceneView{bvh.view(),    attrs.data(), materials.data(),
                         envTexels.data(), envmaps.data(), dist.data(),
                         std::span<const float>(brdfTexels), lobes.data(), rgl.data()};
    }
};

struct RenderOptions {
    std::uint32_t method = kMethodMis;
    std::uint32_t aov = kAovNone;
    std::uint32_t spp = 16;
    // Samples per dispatch: larger passes render faster on lavapipe (README), smaller ones give
    // finer steps of progress, --time and resume.
    std::uint32_t sppPerPass = 16;
    std::uint32_t seed = 0;
    std::uint32_t sampler = kSamplerSobolJoint;  // kSampler* (rng.glsl)
    double gpuBudgetMs = 0.0;      // > 0: passes until their GPU time reaches this (at least one), not spp
    std::uint32_t heuristic = kHeuristicPower;  // for kMethodMis and kMethodSrbf
    bool misCompensation = false;  // mis, brdf-srbf, ris: env samples from the compensated distributions
    bool noShadows = false;        // kMethodEnv, kMethodBrdf, kMethodMis: the unshadowed image
    std::uint32_t keepProducts = 8;             // n of kMethodSrbf, at most kMaxKeptProducts
    // kMethodSrbf: the paper's product lobes (kSrbfProducts) or RIS whose target is the fitted
    // lobes times the radiance (kSrbfRis); the share of env-texel sampling mixed into the
    // product lobes, and the BRDF sharpness below which no products are formed.
    std::uint32_t srbfTechnique = kSrbfRis;
    float srbfEnvShare = kSrbfEnvShare;
    float srbfMinBrdfSharpness = kSrbfMinBrdfSharpness;
    std::uint32_t risCandidates = kRisDefaultCandidates;     // K of kMethodRis and kSrbfRis (even)
    std::uint32_t risTarget = kRisTargetTrue;                // kMethodRis (its proposals: env + table)
    std::uint32_t risPicks = 1;                              // kMethodRis: candidates kept per sample (1, 2)
    std::uint32_t srbfPicks = kSrbfPicks;                    // kSrbfRis: the same
    std::uint32_t srbfTarget = kRisTargetTrue;               // kSrbfRis: its target, its BRDF proposal and
    std::uint32_t srbfProposal = kRisProposalSrbf;           // the share of its env candidates drawn from
    float srbfCompensation = kSrbfCompensation;              // the compensated distributions
    bool srbfBroadToMis = true;  // kSrbfRis: mis where the bin's lobes are broader than srbfMinBrdfSharpness
    // kSrbfRis with srbfBroadToMis: pixels whose centre and neighbours' centres are broad or see
    // the sky render in mis's kernel, the others in srbf's (Renderer::renderPass, srbfBroadPixels),
    // so that they do not pay for the resampling code under lavapipe's masks.
    bool srbfSplit = true;
    // Each pass renders the sky's pixels (skyPixels) first in render_background.comp, their
    // samples while the camera rays miss, before the method's kernel takes the rest.
    bool backgroundPass = true;
    std::uint32_t oracleCandidates = kOracleCandidates;  // K of kMethodOracle
    // The pixels rendered: x0, y0, x1, y1 (x0 <= x < x1, y0 <= y < y1, row 0 at the top), or all
    // zero for the whole image. A pixel gets the same samples as in the whole image.
    glm::uvec4 crop{0u};
    // The most pixels one dispatch renders (0: as many as one storage buffer holds, the
    // device's limit); larger regions render in bands of rows. Tests set it small.
    std::uint64_t maxBandPixels = 0;
};

// The region options.crop names in this camera's image: x0, y0, width, height (the whole image
// for a zero crop). Throws std::invalid_argument for an empty region or one outside the image.
glm::uvec4 renderRegion(const scene::Camera& camera, const RenderOptions& options);

using fit::SrbfLobe;

// Installs the lobes kMethodSrbf samples with: the env lobes in world space (every map's lobes,
// rotated and scaled by the scene; stored strongest first, by sgLogIntegralBound, so that
// buildProductsCulled can stop early), and for each material (in scene order) its rho * cos lobes
// per theta_o bin (bins uniform over [0, pi/2), local frame with phi_o = 0, the same count in
// every bin). Throws std::invalid_argument on mismatched counts or non-finite/negative values.
void setSrbfLobes(PreparedScene& scene, const std::vector<SrbfLobe>& envWorld,
                  const std::vector<std::vector<std::vector<SrbfLobe>>>& materialBins);

// How prepareScene stores the environment maps (render's --env-texels, --env-sampling-cells).
enum class EnvTexels { Auto, Float, Half };
// Auto stores half floats once the scene's maps hold more texels than this (8192 x 4096; as
// 32-bit floats, 512 MiB): a 16384 x 8192 map takes 2 GiB as floats, lavapipe's whole heap.
constexpr std::uint64_t kHalfEnvTexelsAbove = std::uint64_t(1) << 25;
// The default most cells of a map's sampling distributions: 4096 x 2048 (34 MB each).
constexpr std::uint64_t kDefaultEnvSamplingCells = std::uint64_t(1) << 23;
struct PrepareOptions {
    // Texels as 32-bit floats, or as half floats of each map divided by a power of two that
    // brings its largest value into [2^14, 2^15) (folded into its radiance scale: 11
    // significant bits over a dynamic range of 5e8, smaller values flushed to 0 and counted).
    EnvTexels envTexels = EnvTexels::Auto;
    // A map with more texels builds its sampling distributions on a grid halved (each side,
    // rounding up) until it has at most this many cells; the pdf stays exact.
    std::uint64_t maxEnvSamplingCells = kDefaultEnvSamplingCells;
    // How the kernels look up measured tables (kBrdfLookup*, brdf_table.glsl).
    std::uint32_t brdfLookup = kBrdfLookupLinear;
};

// Reads the environment maps (texel policy of srbf::io::readImage: NaN/Inf is an error,
// negative texels are clamped and reported on stderr), builds their sampling distributions
// (luminance x sin theta per texel; maps chosen in proportion to their scaled power), loads the
// measured BRDFs (io::loadMeasured) with their sampling distributions (RGL files: their own
// warps, appendRglWarps), and builds the BVH.
// envImages, if given, receives the decoded maps (in scene order), so that the SRBF fits need
// not decode them again (prepareSrbfLobes). Prints each map's and measured table's memory.
PreparedScene prepareScene(const scene::Scene& scene, std::vector<io::Image>* envImages = nullptr,
                           const PrepareOptions& options = {});

// Push constants for a pass of `samples` samples starting at sample `firstSample`.
RenderPush makeRenderPush(const PreparedScene& scene, const RenderOptions& options, std::uint32_t firstSample,
                          std::uint32_t samples);

}  // namespace srbf::render
