// Data shared by the renderer's host code and its kernels: push constants, materials,
// environment maps, per-triangle shading attributes. Every struct is built of 16-byte groups
// (a vec4, a vec3 and a scalar, or four scalars), so that std430 and C++ agree (checked by
// static_asserts in src/render/prepared_scene.cpp).
#ifndef SRBF_RENDER_LAYOUT_GLSL
#define SRBF_RENDER_LAYOUT_GLSL
#include "common.glsl"

SRBF_BEGIN

// Estimators (`--method`) and AOVs (`--aov`).
const uint kMethodCosine = 0u;  // cosine-weighted hemisphere
const uint kMethodEnv = 1u;     // environment-map importance sampling
const uint kMethodBrdf = 2u;    // BRDF importance sampling
const uint kMethodMis = 3u;     // env + BRDF, one sample each, multiple importance sampling
const uint kMethodSrbf = 4u;    // SRBF: kSrbfRis, or the paper's product lobes (eq. 10, 16) + BRDF, MIS (eq. 15)
const uint kMethodRis = 5u;     // resampled product: K env + BRDF candidates, one kept by a target, one shadow ray
const uint kMethodOracle = 6u;  // benchmark only (host side): kMethodRis, true target, kOracleCandidates
const uint kMethodBrdfSrbf = 7u;  // the paper's baseline: env + SRBF-lobe BRDF sampling, one sample each, MIS

// Targets of kMethodRis (RenderPush.risSettings & 0xff): what the candidates are resampled by. Any target
// that is positive wherever the integrand is keeps the estimator unbiased; the closer to the
// integrand, the lower the variance.
const uint kRisTargetTable = 0u;  // lum(L) x the tabulated rho cos density (+ kRisDefensive cosine)
const uint kRisTargetSrbf = 1u;   // lum(L) x the fitted SRBF rho cos lobes (+ kRisDefensive lobe albedo x cosine)
const uint kRisTargetTrue = 2u;   // lum(L f cos): the integrand without visibility (kMethodOracle)
// Proposals of kMethodRis for its BRDF half of the candidates (RenderPush.risSettings >> 8; the
// other half: env sampling).
const uint kRisProposalTable = 0u;  // materialSample: the tabulated rho cos or RGL warps (+ cosine share)
const uint kRisProposalSrbf = 1u;   // the fitted SRBF rho cos lobes as a mixture (+ cosine share)
// The table and SRBF targets add this share of a cosine density so that they are positive on the
// whole hemisphere, wherever the BRDF could be (the table's cells and the sharp lobes can be 0).
// A support guarantee of those two non-default targets, fixed rather than an option: any share
// > 0 keeps them unbiased.
const float kRisDefensive = 0.01f;
// Sample dimensions (SampleStream, rng.glsl), one per consumer: a 2D point, or a 1D choice and
// a 2D point (sample3D). A technique that chooses before it warps (env map, cosine share, lobe)
// chooses with the 2D point's first coordinate (reuseAfterChoice), so that its x is unused.
const uint kDimCamera = 0u;     // 2D: the position in the pixel
const uint kDimEnv = 1u;        // env sampling (which map and direction, yz); cosine sampling
const uint kDimBrdf = 2u;       // BRDF sampling (cosine share or table/lobes, and direction, yz)
#ifdef __cplusplus
static_assert(kDimCamera == 0u && kDimEnv == 1u && kDimBrdf == 2u, "kSamplerSobolJoint (rng.glsl) joins dimensions 0-2");
#endif
// (3 is unused: it held the products technique's env-or-products choice.)
const uint kDimProductLobe = 4u;    // srbf products' technique A: env or products, which map or lobe, direction
const uint kDimRisPicks = 5u;       // kMethodRis: the uniforms of its first and second pick (2D)
// kMethodRis: candidate pair 0 draws from kDimEnv and kDimBrdf; pair j > 0 its env candidate
// from kDimRisFirst + 2 (j - 1), its BRDF one from + 1.
const uint kDimRisFirst = 6u;
const uint kMaxRisCandidates = 4096u;  // < 2^16: RenderPush.risCandidates packs it
const uint kRisDefaultCandidates = 4u;
// kMethodOracle: as K grows, RIS with the true target samples exactly in proportion to the
// unshadowed integrand; this many candidates put it close to that limit.
const uint kOracleCandidates = 64u;
// kMethodSrbf's techniques (host side: RenderOptions::srbfTechnique).
const uint kSrbfProducts = 0u;  // the paper's: sample the kept product lobes (eq. 16) + BRDF, MIS
const uint kSrbfRis = 1u;       // kMethodRis with the fitted lobes as its BRDF proposal (RenderOptions)
// The default share of kSrbfRis's env candidates drawn from the MIS-compensated distributions,
// the rest from the full ones: compensated candidates find small bright lamps, full ones keep
// the sky below the mean covered under a sun (README, measured).
const float kSrbfCompensation = 0.5f;
// The default number of candidates kSrbfRis keeps per sample, each with its shadow ray: the
// second shares the candidates' cost and gives partly shadowed points a second chance past the
// occluders (README, measured).
const uint kSrbfPicks = 2u;

// SRBF product sampling keeps at most this many of the M x N product lobes (the strongest).
const uint kMaxKeptProducts = 16u;
// ... and by default (RenderOptions::srbfEnvShare, --srbf-env-share) mixes in this share of
// env-map sampling: a fit by eq. 7 spends its lobes where the
// squared error is, on a sun, and leaves broad sky light unmodelled; the texel distribution
// covers it. The fitted env lobes are a much worse density for L than its texels (grace.hdr,
// M = 97: relative variance of L / p over the sphere 8.1 with the lobes alone, 0.23 mixed
// 50/50 with the texels; pedestrian_overpass 0.54 / 0.08), so the texels get the larger share.
// Measured (64x64, 16 spp, mean of 8 seeds, relMSE on the bunny's pixels, Lambert floor
// without products as below): share 0.25 / 0.5 / 0.75 / 0.9 gave grace 0.0035 / 0.0023 /
// 0.0019 / 0.0018 and pedestrian_overpass (0.5) 0.0041 / (0.75) 0.0035 / (0.9) 0.0036;
// mis 0.0020 and 0.0037.
const float kSrbfEnvShare = 0.75f;
// The default of RenderOptions::srbfMinBrdfSharpness (--srbf-min-sharpness): a theta_o bin
// whose BRDF lobes are all broader than this forms no products (technique A is
// then env-map sampling alone): the products of such lobes with the env lobes are the env lobes
// again, a worse density for the light than the texels, while BRDF sampling already covers
// the cosine. A Lambert fit has lambda ~ 1.9 (and a weak ~ 11); Garnet Red 2.9 to 2594.
// Measured on the Lambert floor (relMSE share of the image, grace / pedestrian_overpass):
// with products 0.0143 / 0.0077, without 0.0091 / 0.0058 (mis 0.0091 / 0.0058).
const float kSrbfMinBrdfSharpness = 20.0f;
// RenderPush.flags bits.
const uint kFlagEnvLobesSorted = 1u;    // env lobes in decreasing sgLogIntegralBound (buildProductsCulled)
const uint kFlagMisCompensation = 2u;   // mis, brdf-srbf: env sampling from the MIS-compensated distributions
const uint kFlagNoShadows = 4u;         // cosine, env, brdf, mis: no shadow rays (the unshadowed image, for the benchmark)
const uint kFlagBroadToMis = 8u;        // ris: mis where the BRDF is broad (renderSample; srbf's ris technique)
const uint kFlagResumePass = 16u;       // the pass's samples resume at each pixel's progress (render_body.glsl)
const uint kFlagPixelList = 32u;        // the dispatch renders the pixels of its list (kBindPixels), not the region's grid
const uint kSamplerShift = 8u;          // RenderPush.flags >> kSamplerShift & 0xff: kSampler* (rng.glsl)
const uint kHeuristicBalance = 0u;
const uint kHeuristicPower = 1u;
const uint kAovNone = 0u;
const uint kAovNormal = 1u;
const uint kAovDepth = 2u;
const uint kAovPrimitive = 3u;

const uint kMaterialLambert = 0u;
const uint kMaterialMeasured = 1u;  // dense RGB table (brdf_table.glsl)
// An RGL .bsdf, evaluated and importance-sampled through the file's own parameterisation
// (rgl_warp.glsl); its dense table (brdf_table.glsl) serves the SRBF fit.
const uint kMaterialRgl = 2u;

// BRDF importance sampling of measured tables: for each of kBrdfThetaOBins bins of theta_o, a
// piecewise-constant distribution of rho * cos over the incident hemisphere on a grid of
// kBrdfPhiBins (phi_i - phi_o over [0, 2 pi)) x kBrdfThetaBins (theta_i over [0, pi/2]);
// mixed with cosine sampling (by default weight kBrdfDefensive: MaterialGpu.cosineShare) so that
// every direction where the BRDF is non-zero has a non-zero pdf, whatever the grid missed.
const uint kBrdfThetaOBins = 32u;
const uint kBrdfThetaBins = 64u;
const uint kBrdfPhiBins = 128u;
const float kBrdfDefensive = 0.1f;

const uint kRenderGroupSize = 8u;  // workgroups of 8 x 8 pixels

// The uniform buffers' fixed arrays (render_body.glsl): 16 KiB of materials and 6 KiB of env
// maps, within the 16 KiB of uniform buffer range that every Vulkan device offers.
const uint kMaxMaterials = 256u;
const uint kMaxEnvMaps = 64u;

// The render kernels' bindings (render_body.glsl declares each resource and its type; the host
// binds its buffers by these numbers and reads the types from the SPIR-V).
const uint kBindBvhNodes = 0u;
const uint kBindBvhTris = 1u;
const uint kBindAttrs = 2u;
const uint kBindMaterials = 3u;
const uint kBindEnvTexels = 4u;
const uint kBindEnvMaps = 5u;
const uint kBindAccum = 6u;
const uint kBindDist = 7u;
const uint kBindBrdfTexels = 8u;
const uint kBindLobes = 9u;
const uint kBindProgress = 10u;
const uint kBindRgl = 11u;  // every RGL material's warps and tables (rgl_warp.glsl)
const uint kBindPixels = 12u;  // kFlagPixelList: the count, then the pixels' places in the region (x | y << 16)
const uint kRenderBindings = 13u;

struct RenderPush {
    vec3 eye;
    float tanHalfFovY;
    vec3 right;         // the camera basis
    float aspect;       // width / height
    vec3 up;
    uint regionOrigin;  // the region rendered: its origin x | y << 16
    vec3 forward;
    uint regionSize;    // its width | height << 16
    uint width;         // the image
    uint height;
    uint firstSample;   // the first sample index of this pass, and the samples in it
    uint samples;
    uint method;        // kMethod* the kernel runs (kMethodRis for the oracle and srbf's ris technique)
    uint aov;           // kAov*
    uint seed;
    uint envCount;      // environment maps
    uint heuristic;     // kHeuristic*
    uint envLobes;      // env lobes (the BRDF lobes follow them)
    uint keepProducts;  // kMethodSrbf's products: kept per shading point (n)
    uint flags;         // kFlag* bits, and the sampler << kSamplerShift
    uint risCandidates; // kMethodRis: K (even) | (how many of the K/2 env candidates are drawn from
                        // the compensated distributions) << 16
    uint risSettings;   // kMethodRis: kRisTarget* | kRisProposal* << 8 | (picks - 1) << 16
    float envShare;     // kMethodSrbf's products technique: its share of env-texel sampling
    float minBrdfSharpness;  // kMethodSrbf: no products (ris: mis) where the bin's lobes are all broader
};

struct MaterialGpu {
    vec3 albedo;          // Lambert: rgb
    uint kind;            // kMaterial*
    uint distOffset;      // measured: its kBrdfThetaOBins sampling distributions in the
    uint distLength;      // distribution array, each distLength floats long (RGL: none)
    float cosineShare;    // of its BRDF technique: the cosine share mixed into the table's or the
                          // fitted lobes' sampling (kBrdfDefensive unless --brdf-cosine-share)
    uint brdfLookup;      // measured: its table's lookup (kBrdfLookup*, --brdf-lookup)
    uint nThetaH;         // measured: its table (BrdfTableDesc)
    uint nThetaD;
    uint nPhiD;
    uint firstTexel;
    uint firstLobe;       // its fitted rho * cos lobes: the first, the theta_o bins (uniform over
    uint lobeBins;        // [0, pi/2)), lobes per bin (0 bins: none); a bin's lobes are in the
    uint lobesPerBin;     // local frame with phi_o = 0
    uint rglOffset;       // kMaterialRgl: its block in the RGL array (rgl_warp.glsl)
};

// A spherical Gaussian lobe rgb * exp(sharpness (dot(w, axis) - 1)) for product sampling;
// w of the second vec4 is ln of the lobe's luminance amplitude (-inf style -1e30 if black).
struct SgLobeGpu {
    vec4 axisSharpness;
    vec4 rgbLogLum;
};

// One lat-long map inside the shared texel array; its direction convention is latlong.glsl's.
struct EnvMapGpu {
    vec4 toMap0;          // rows of the world-to-map rotation (the transpose of the scene's rotation)
    vec4 toMap1;
    vec4 toMap2;
    uint firstTexel;      // its texels in the shared texel array
    uint width;
    uint height;
    uint distOffset;      // its distribution in the distribution array
    float radianceScale;
    float choiceProbability;  // of choosing this map when sampling, and its interval
    float choiceLo;           // [choiceLo, choiceHi) of the map-choice CDF (zero width: never sampled)
    float choiceHi;
    uint compensatedDistOffset;  // its MIS-compensated distribution (envDistOffset); the map-choice
                                 // probabilities are the same for both distributions
    uint distWidth;              // the distributions' grid: width x height, or coarser (each cell
    uint distHeight;             // the texels it overlaps; uniform in (u, v) inside it)
    uint pad0;
};

struct TriangleAttr {
    vec4 n0;         // shading normals at the vertices; n0.w = material index (bits)
    vec4 n1;
    vec4 n2;
};

SRBF_END

#endif
