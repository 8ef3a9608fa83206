// Data shared by the renderer's host code and its kernels: push constants, materials,
// environment maps, per-triangle shading attributes. Every struct is built of vec4/uvec4
// so that std430 and C++ agree (checked by static_asserts in src/render/renderer.cpp).
#ifndef SRBF_RENDER_LAYOUT_GLSL
#define SRBF_RENDER_LAYOUT_GLSL
#include "common.glsl"

SRBF_BEGIN

// Estimators (`--method`) and AOVs (`--aov`).
const uint kMethodCosine = 0u;  // cosine-weighted hemisphere
const uint kMethodEnv = 1u;     // environment-map importance sampling
const uint kMethodBrdf = 2u;    // BRDF importance sampling
const uint kMethodMis = 3u;     // env + BRDF, one sample each, multiple importance sampling
const uint kMethodSrbf = 4u;    // the paper's: SRBF product lobes (eq. 10, 16) + BRDF sampling, MIS (eq. 15)

// SRBF product sampling keeps at most this many of the M x N product lobes (the strongest).
const uint kMaxKeptProducts = 16u;
// ... and mixes in this share of env-map sampling: a fit by eq. 7 spends its lobes where the
// squared error is, on a sun, and leaves broad sky light unmodelled; the texel distribution
// covers it. The fitted env lobes are a much worse density for L than its texels (grace.hdr,
// M = 97: relative variance of L / p over the sphere 8.1 with the lobes alone, 0.23 mixed
// 50/50 with the texels; pedestrian_overpass 0.54 / 0.08), so the texels get the larger share.
// Measured (64x64, 16 spp, mean of 8 seeds, relMSE on the bunny's pixels, Lambert floor
// without products as below): share 0.25 / 0.5 / 0.75 / 0.9 gave grace 0.0035 / 0.0023 /
// 0.0019 / 0.0018 and pedestrian_overpass (0.5) 0.0041 / (0.75) 0.0035 / (0.9) 0.0036;
// mis 0.0020 and 0.0037.
const float kSrbfEnvShare = 0.75f;
// A theta_o bin whose BRDF lobes are all broader than this forms no products (technique A is
// then env-map sampling alone): the products of such lobes with the env lobes are the env lobes
// again, a worse density for the light than the texels, while BRDF sampling already covers
// the cosine. A Lambert fit has lambda ~ 1.9 (and a weak ~ 11); Garnet Red 2.9 to 2594.
// Measured on the Lambert floor (relMSE share of the image, grace / pedestrian_overpass):
// with products 0.0143 / 0.0077, without 0.0091 / 0.0058 (mis 0.0091 / 0.0058).
const float kSrbfMinBrdfSharpness = 20.0f;
const uint kHeuristicBalance = 0u;
const uint kHeuristicPower = 1u;
const uint kAovNone = 0u;
const uint kAovNormal = 1u;
const uint kAovDepth = 2u;
const uint kAovPrimitive = 3u;

const uint kMaterialLambert = 0u;
const uint kMaterialMeasured = 1u;  // dense RGB table (brdf_table.glsl)

// BRDF importance sampling of measured tables: for each of kBrdfThetaOBins bins of theta_o, a
// piecewise-constant distribution of rho * cos over the incident hemisphere on a grid of
// kBrdfPhiBins (phi_i - phi_o over [0, 2 pi)) x kBrdfThetaBins (theta_i over [0, pi/2]);
// mixed with cosine sampling (weight kBrdfDefensive) so that every direction where the BRDF
// is non-zero has a non-zero pdf, whatever the grid missed.
const uint kBrdfThetaOBins = 32u;
const uint kBrdfThetaBins = 64u;
const uint kBrdfPhiBins = 128u;
const float kBrdfDefensive = 0.1f;

const uint kRenderGroupSize = 8u;  // workgroups of 8 x 8 pixels

struct RenderPush {
    vec4 eye;        // xyz, tan(fovY / 2) in w
    vec4 right;      // camera basis; right.w = aspect (width / height)
    vec4 up;
    vec4 forward;
    uvec4 image;     // width, height, first sample index of this pass, samples in this pass
    uvec4 options;   // method, aov, seed, number of environment maps
    uvec4 options2;  // MIS heuristic, number of env lobes, product lobes kept (n), 1 if the env lobes
                     // are in decreasing sgLogIntegralBound (buildProductsCulled)
};

struct MaterialGpu {
    vec4 albedo;     // Lambert: rgb, w unused
    uvec4 kind;      // x: kMaterial*; measured: y = offset of its kBrdfThetaOBins sampling
                     // distributions in the distribution array, each z floats long
    uvec4 table;     // measured: its BrdfTableDesc (nThetaH, nThetaD, nPhiD, first texel)
    uvec4 srbf;      // its fitted rho * cos lobes: first lobe, theta_o bins (uniform over
                     // [0, pi/2)), lobes per bin; the lobes of a bin are in the local frame
                     // with phi_o = 0
};

// A spherical Gaussian lobe rgb * exp(sharpness (dot(w, axis) - 1)) for product sampling;
// w of the second vec4 is ln of the lobe's luminance amplitude (-inf style -1e30 if black).
struct SgLobeGpu {
    vec4 axisSharpness;
    vec4 rgbLogLum;
};

// One lat-long map inside the shared texel array; its direction convention is latlong.glsl's.
struct EnvMapGpu {
    vec4 toMap0;     // rows of the world-to-map rotation (the transpose of the scene's rotation)
    vec4 toMap1;
    vec4 toMap2;
    uvec4 extent;    // first texel, width, height, offset of its distribution in the distribution array
    vec4 scale;      // x: radiance scale; y: probability of choosing this map when sampling,
                     // z, w: its interval [z, w) of the map-choice CDF (zero width: never sampled)
};

struct TriangleAttr {
    vec4 n0;         // shading normals at the vertices; n0.w = material index (bits)
    vec4 n1;
    vec4 n2;
};

SRBF_END

#endif
