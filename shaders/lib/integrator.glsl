// The per-sample integrator: camera ray, closest hit, shading, estimators, AOVs. Run by
// shaders/render.comp on the GPU and by the CPU reference (src/render/cpu_reference.cpp)
// through the same code; scene data is reached through the SCENE_* accessors below.
//
// GLSL includers declare, before including: uBvhNodes, uBvhTris (usamplerBuffer),
// uEnvTexels (samplerBuffer, RGBA32F), and buffers holding `TriangleAttr attrs[]`,
// `MaterialGpu materials[]`, `EnvMapGpu envmaps[]`, `float dist[]` (every sampling
// distribution, with `#define DIST_FETCH(i) dist[i]`) and `vec3 brdfTableFetch(uint)`
// reading the measured BRDF tables, and `SgLobeGpu lobeFetch(uint)` reading the SRBF lobes
// (env lobes first, then every material's BRDF lobes).
#ifndef SRBF_INTEGRATOR_GLSL
#define SRBF_INTEGRATOR_GLSL
#include "brdf_table.glsl"
#include "bvh.glsl"
#include "common.glsl"
#include "distribution.glsl"
#include "frame.glsl"
#include "latlong.glsl"
#include "render_layout.glsl"
#include "rng.glsl"
#include "sampling.glsl"
#include "sg.glsl"

// SRBF_PRODUCTS (default 1) compiles kMethodSrbf in; render.comp sets it to 0, because the
// product set's arrays, live across the sample loop, slow every other method ~30x on lavapipe
// (measured: mis 1.1 s -> 38 s for the same image). render_srbf.comp sets 1.
#ifndef SRBF_PRODUCTS
#define SRBF_PRODUCTS 1
#endif
// SRBF_ONLY_SRBF (render_srbf.comp: renderer.cpp runs it only for kMethodSrbf without an AOV)
// makes the method and the AOV compile-time constants, so that the compiler drops the other
// estimators' code: lavapipe runs both sides of a branch under a mask, so that code would
// otherwise cost every srbf sample (measured, grace 64x64 64 spp, 16 per pass: mis run in the
// srbf kernel 218-328 ms against 138-177 ms in its own; srbf 253-314 ms with this, 282-331
// without).
#ifndef SRBF_ONLY_SRBF
#define SRBF_ONLY_SRBF 0
#endif

SRBF_BEGIN

#ifdef __cplusplus
struct SceneView {
    BvhView bvh;
    const TriangleAttr* attrs;
    const MaterialGpu* materials;
    const vec4* envTexels;
    const EnvMapGpu* envmaps;
    const float* dist;
    std::span<const float> brdfTexels;
    const SgLobeGpu* lobes;
};
#define SCENE_PARAM const SceneView &scene,
#define SCENE_ARG scene,
#define SCENE_BVH scene.bvh,
#define SCENE_ATTR(i) scene.attrs[i]
#define SCENE_MATERIAL(i) scene.materials[i]
#define SCENE_ENV_TEXEL(i) scene.envTexels[i]
#define SCENE_ENVMAP(i) scene.envmaps[i]
#define SCENE_TRI(i) scene.bvh.tris[i]
#define SCENE_DIST scene.dist,
#define SCENE_BRDF scene.brdfTexels,
#define SCENE_LOBE(i) scene.lobes[i]
#else
#define SCENE_LOBE(i) lobeFetch(i)
#define SCENE_DIST
#define SCENE_BRDF
#define SCENE_PARAM
#define SCENE_ARG
#define SCENE_BVH
#define SCENE_ATTR(i) attrs[i]
#define SCENE_MATERIAL(i) materials[i]
#define SCENE_ENV_TEXEL(i) texelFetch(uEnvTexels, int(i))
#define SCENE_ENVMAP(i) envmaps[i]
#define SCENE_TRI(i) texelFetch(uBvhTris, int(i))
#endif

SRBF_FN vec3 envToMap(EnvMapGpu e, vec3 w) {
    return vec3(dot(vec3(e.toMap0), w), dot(vec3(e.toMap1), w), dot(vec3(e.toMap2), w));
}

SRBF_FN vec3 envFromMap(EnvMapGpu e, vec3 d) {
    // The rows of toMap are the columns of its inverse (a rotation).
    return d.x * vec3(e.toMap0) + d.y * vec3(e.toMap1) + d.z * vec3(e.toMap2);
}

// Radiance arriving from direction w (unit, world space): the sum of every map, each looked
// up piecewise-constant (nearest texel), which is what env importance sampling integrates.
SRBF_FN vec3 envRadiance(SCENE_PARAM uint count, vec3 w) {
    vec3 radiance = vec3(0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        vec2 uv = directionToLatlong(envToMap(e, w));
        uint x = min(uint(uv.x * float(e.extent.y)), e.extent.y - 1u);
        uint y = min(uint(uv.y * float(e.extent.z)), e.extent.z - 1u);
        radiance += e.scale.x * vec3(SCENE_ENV_TEXEL(e.extent.x + y * e.extent.y + x));
    }
    return radiance;
}

// Solid-angle pdf of sampleEnv for direction w: the mixture over maps of
// P(map) * p_map(u, v) / (2 pi^2 sin theta), theta that of w in the map's frame.
SRBF_FN float pdfEnv(SCENE_PARAM uint count, vec3 w) {
    float pdf = 0.0f;
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (e.scale.y <= 0.0f) continue;
        vec3 d = envToMap(e, w);
        float sinTheta = sqrt(d.x * d.x + d.z * d.z);
        if (sinTheta <= 0.0f) continue;
        vec2 uv = directionToLatlong(d);
        uint x = min(uint(uv.x * float(e.extent.y)), e.extent.y - 1u);
        uint y = min(uint(uv.y * float(e.extent.z)), e.extent.z - 1u);
        float pdfUv = distPdfCell(SCENE_DIST e.extent.w, e.extent.y, e.extent.z, x, y);
        pdf += e.scale.y * latlongPdfToSolidAngle(pdfUv, sinTheta);
    }
    return pdf;
}

// Picks a map by u.x (proportional to its power), then a direction inside it by u.yz.
// Returns false when no map can be chosen (wi is then (0, 1, 0)). Its pdf is pdfEnv's.
SRBF_FN bool sampleEnvDirection(SCENE_PARAM uint count, vec3 u, OUT(vec3) wi) {
    wi = vec3(0.0f, 1.0f, 0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (u.x >= e.scale.z && u.x < e.scale.w) {
            float pdfUv;
            vec2 uv = distSample(SCENE_DIST e.extent.w, e.extent.y, e.extent.z, vec2(u.y, u.z), pdfUv);
            wi = envFromMap(e, latlongToDirection(uv));
            return true;
        }
    }
    return false;
}

// sampleEnvDirection with its pdf (pdfEnv). Returns false when no map can be sampled (all
// black) or the pdf is 0.
SRBF_FN bool sampleEnv(SCENE_PARAM uint count, vec3 u, OUT(vec3) wi, OUT(float) pdf) {
    pdf = 0.0f;
    if (!sampleEnvDirection(SCENE_ARG count, u, wi)) return false;
    pdf = pdfEnv(SCENE_ARG count, wi);
    return pdf > 0.0f;
}

// Camera ray through image position (px, py) in pixels (row 0 at the top).
SRBF_FN Ray cameraRay(RenderPush pc, vec2 pixelPos) {
    float tanHalf = pc.eye.w;
    float aspect = pc.right.w;
    float sx = (2.0f * pixelPos.x / float(pc.image.x) - 1.0f) * tanHalf * aspect;
    float sy = (1.0f - 2.0f * pixelPos.y / float(pc.image.y)) * tanHalf;
    Ray r;
    r.origin = vec3(pc.eye);
    r.dir = normalize(vec3(pc.forward) + sx * vec3(pc.right) + sy * vec3(pc.up));
    r.tMin = 0.0f;
    r.tMax = 3.0e38f;
    return r;
}

// Where a ray hit, with both normals turned towards the side the ray came from.
struct SurfacePoint {
    vec3 p;
    vec3 ng;   // geometric normal, unit
    vec3 ns;   // shading normal, unit, same hemisphere as ng
    uint material;
};

SRBF_FN SurfacePoint surfacePoint(SCENE_PARAM Ray ray, Hit hit) {
    vec3 v0 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot)));
    vec3 v1 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot + 1u)));
    vec3 v2 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot + 2u)));
    float b0 = 1.0f - hit.bary.x - hit.bary.y;
    SurfacePoint s;
    // Barycentric interpolation of the vertices: more accurate than origin + t dir.
    s.p = b0 * v0 + hit.bary.x * v1 + hit.bary.y * v2;
    s.ng = normalize(cross(v1 - v0, v2 - v0));
    TriangleAttr a = SCENE_ATTR(hit.prim);
    vec3 ns = b0 * vec3(a.n0) + hit.bary.x * vec3(a.n1) + hit.bary.y * vec3(a.n2);
    float len = length(ns);
    s.ns = len > 0.0f ? ns / len : s.ng;
    if (dot(s.ng, ray.dir) > 0.0f) s.ng = -s.ng;  // two-sided: face the viewer
    if (dot(s.ns, s.ng) < 0.0f) s.ns = -s.ns;
    s.material = floatBitsToUint(a.n0.w);
    return s;
}

SRBF_FN bool occluded(SCENE_PARAM SurfacePoint s, vec3 wi) {
    Ray shadow;
    shadow.origin = offsetRayOrigin(s.p, s.ng);
    shadow.dir = wi;
    shadow.tMin = 0.0f;
    shadow.tMax = 3.0e38f;
    return traceBvh(SCENE_BVH shadow, true).prim != kNoHit;
}

// ---- materials, in the local shading frame (z = shading normal) ----------------------------

// f_r(wi, wo) in 1/sr; 0 unless both are above the shading horizon.
SRBF_FN vec3 materialEval(SCENE_PARAM MaterialGpu m, vec3 wi, vec3 wo) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return vec3(0.0f);
    if (m.kind.x == kMaterialLambert) return vec3(m.albedo) * kInvPi;
    BrdfTableDesc t;
    t.nThetaH = m.table.x;
    t.nThetaD = m.table.y;
    t.nPhiD = m.table.z;
    t.base = m.table.w;
    return brdfTableEval(SCENE_BRDF t, wi, wo);
}

// The theta_o bin of a measured material's sampling distributions, and phi_o.
SRBF_FN uint brdfBin(vec3 wo) {
    float thetaO = atan(length(vec2(wo.x, wo.y)), wo.z);
    return min(uint(thetaO / (0.5f * kPi) * float(kBrdfThetaOBins)), kBrdfThetaOBins - 1u);
}

// Solid-angle pdf of materialSample.
SRBF_FN float materialPdf(SCENE_PARAM MaterialGpu m, vec3 wi, vec3 wo) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return 0.0f;
    float pdfCos = pdfCosineHemisphere(wi.z);
    if (m.kind.x == kMaterialLambert) return pdfCos;
    float sinThetaI = length(vec2(wi.x, wi.y));
    if (sinThetaI <= 0.0f) return kBrdfDefensive * pdfCos;
    float thetaI = atan(sinThetaI, wi.z);
    float phi = atan(wi.y, wi.x) - atan(wo.y, wo.x);
    if (phi < 0.0f) phi += kTwoPi;
    if (phi >= kTwoPi) phi -= kTwoPi;
    uint x = min(uint(phi * kInvTwoPi * float(kBrdfPhiBins)), kBrdfPhiBins - 1u);
    uint y = min(uint(thetaI / (0.5f * kPi) * float(kBrdfThetaBins)), kBrdfThetaBins - 1u);
    uint offset = m.kind.y + brdfBin(wo) * m.kind.z;
    float pdfUv = distPdfCell(SCENE_DIST offset, kBrdfPhiBins, kBrdfThetaBins, x, y);
    // (u, v) = (phi / 2 pi, theta / (pi / 2)): d omega = pi^2 sin(theta) du dv.
    return (1.0f - kBrdfDefensive) * pdfUv / (kPi * kPi * sinThetaI) + kBrdfDefensive * pdfCos;
}

// Importance-samples wi for wo (local frame) from u in [0,1)^3.
SRBF_FN vec3 materialSample(SCENE_PARAM MaterialGpu m, vec3 wo, vec3 u) {
    if (m.kind.x == kMaterialLambert) return sampleCosineHemisphere(vec2(u.y, u.z));
    if (u.x < kBrdfDefensive) return sampleCosineHemisphere(vec2(u.y, u.z));
    float pdfUv;
    uint offset = m.kind.y + brdfBin(wo) * m.kind.z;
    vec2 uv = distSample(SCENE_DIST offset, kBrdfPhiBins, kBrdfThetaBins, vec2(u.y, u.z), pdfUv);
    float phi = kTwoPi * uv.x + atan(wo.y, wo.x);
    float theta = 0.5f * kPi * uv.y;
    float st = sin(theta);
    return vec3(st * cos(phi), st * sin(phi), cos(theta));
}

// ---- SRBF product sampling (Tsai et al. 2008, section 5) -----------------------------------

// The strongest products of env lobes and BRDF lobes at one shading point (world space),
// with the probability of choosing each: proportional to its integral over the sphere (eq. 16).
struct ProductSet {
    vec4 lobe[kMaxKeptProducts];  // axis, sharpness
    float weight[kMaxKeptProducts];
    float expm1Neg2L[kMaxKeptProducts];  // expm1Stable(-2 sharpness): sgPdfExpm1, sgSampleExpm1
    uint count;
};

// The theta_o bin of wo (local frame) among `bins` uniform over [0, pi/2) (fit/brdf_fit.h).
SRBF_FN uint brdfLobeBin(uint bins, vec3 wo) {
    float thetaO = atan(length(vec2(wo.x, wo.y)), wo.z);
    return min(uint(thetaO / (0.5f * kPi) * float(bins)), bins - 1u);
}

// Forms the M x N products (eq. 10, in log space) of the env lobes with the material's BRDF
// lobes for wo (theta_o bin, rotated by phi_o into the shading frame around ns), and keeps
// the `keep` largest integrals. Amplitudes are luminances: the products only shape the pdf.
//
// Once `keep` products are held, a product is formed only where sgProductLogIntegralBound
// (one dot product, no exp/log) says it could beat the weakest kept one, and with
// `envLobesSorted` (the env lobes in decreasing sgLogIntegralBound, as setSrbfLobes orders
// them) the env loop stops where even the direction-free bound a_b * (integral of the env
// lobe) cannot. Both only skip products that would not have been kept (the bounds include an
// allowance for rounding): the kept set, its order and its weights are those of forming all
// M x N, bit for bit. Measured on garnet_red x grace / pedestrian_overpass (M = 97 / 100,
// N = 5, n = 8, random shading points): 21 / 22 of 485 / 500 products formed, 300 / 335
// bounds evaluated.
SRBF_FN ProductSet buildProductsCulled(SCENE_PARAM MaterialGpu m, vec3 ns, vec3 wo, uint envLobes, uint keep,
                                       bool envLobesSorted) {
    ProductSet ps;
    ps.count = 0u;
    float lnI[kMaxKeptProducts];
    for (uint i = 0u; i < kMaxKeptProducts; ++i) {
        ps.lobe[i] = vec4(0.0f, 0.0f, 1.0f, 0.0f);
        ps.weight[i] = 0.0f;
        ps.expm1Neg2L[i] = 0.0f;
        lnI[i] = -3.0e38f;
    }
    uint bins = m.srbf.y;
    uint perBin = m.srbf.z;
    keep = min(keep, kMaxKeptProducts);
    if (bins == 0u || perBin == 0u || envLobes == 0u || keep == 0u) return ps;
    uint bin = brdfLobeBin(bins, wo);
    float phiO = atan(wo.y, wo.x);
    bool full = false;          // ps.count == keep
    float threshold = -3.0e38f;  // lnI[keep - 1] once full
    for (uint k = 0u; k < perBin; ++k) {
        SgLobeGpu b = SCENE_LOBE(envLobes + m.srbf.x + bin * perBin + k);
        if (b.rgbLogLum.w < -1.0e29f) continue;
        SgLog gb;
        gb.axis = normalize(frameToWorld(ns, rotateZ(vec3(b.axisSharpness), phiO)));
        gb.sharpness = b.axisSharpness.w;
        gb.logAmp = b.rgbLogLum.w;
        uint j = 0u;
        while (true) {
            // Advance, on the bounds alone, to the next env lobe whose product could be kept, in a
            // loop of its own: lavapipe runs both sides of every branch under a mask, so a
            // product skipped inside this loop costs its bound, where a `continue` past
            // sgProduct would still cost sgProduct.
            bool found = false;
            while (j < envLobes) {
                SgLobeGpu e = SCENE_LOBE(j);
                if (e.rgbLogLum.w < -1.0e29f) {
                    if (envLobesSorted) j = envLobes;  // only black lobes follow
                    else j += 1u;
                    continue;
                }
                SgLog ge;
                ge.axis = vec3(e.axisSharpness);
                ge.sharpness = e.axisSharpness.w;
                ge.logAmp = e.rgbLogLum.w;
                if (!full) {
                    found = true;
                    break;
                }
                // The product's integral is at most a_b times the env lobe's; sorted, so are
                // those of every later env lobe.
                if (envLobesSorted && gb.logAmp + sgLogIntegralBound(ge.logAmp, ge.sharpness) +
                                              sgRoundingAllowance(gb.logAmp, ge.logAmp, threshold) <=
                                          threshold) {
                    j = envLobes;
                    continue;
                }
                if (sgProductLogIntegralBound(ge, gb, threshold) > threshold) {
                    found = true;
                    break;
                }
                j += 1u;
            }
            if (!found) break;
            SgLobeGpu e = SCENE_LOBE(j);
            j += 1u;
            SgLog ge;
            ge.axis = vec3(e.axisSharpness);
            ge.sharpness = e.axisSharpness.w;
            ge.logAmp = e.rgbLogLum.w;
            SgLog p = sgProduct(ge, gb);
            float li = sgLogIntegral(p);
            uint pos;
            if (!full) {
                pos = ps.count;
                ps.count += 1u;
            } else if (li > threshold) {
                pos = keep - 1u;
            } else {
                continue;
            }
            while (pos > 0u && lnI[pos - 1u] < li) {  // insertion into the sorted list
                lnI[pos] = lnI[pos - 1u];
                ps.lobe[pos] = ps.lobe[pos - 1u];
                pos -= 1u;
            }
            lnI[pos] = li;
            ps.lobe[pos] = vec4(p.axis, p.sharpness);
            full = ps.count == keep;
            if (full) threshold = lnI[keep - 1u];
        }
    }
    float sum = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) {
        ps.weight[i] = exp(lnI[i] - lnI[0]);  // relative to the largest: no overflow
        sum += ps.weight[i];
    }
    for (uint i = 0u; i < ps.count; ++i) {
        ps.weight[i] /= sum;
        ps.expm1Neg2L[i] = expm1Stable(-2.0f * ps.lobe[i].w);
    }
    return ps;
}

// buildProductsCulled for env lobes in any order.
SRBF_FN ProductSet buildProducts(SCENE_PARAM MaterialGpu m, vec3 ns, vec3 wo, uint envLobes, uint keep) {
    return buildProductsCulled(SCENE_ARG m, ns, wo, envLobes, keep, false);
}

// The sharpest of the material's BRDF lobes in the theta_o bin of wo (0 without lobes):
// renderSample forms no products below kSrbfMinBrdfSharpness.
SRBF_FN float brdfBinMaxSharpness(SCENE_PARAM MaterialGpu m, vec3 wo, uint envLobes) {
    uint bins = m.srbf.y;
    if (bins == 0u) return 0.0f;
    uint bin = brdfLobeBin(bins, wo);
    float sharpest = 0.0f;
    for (uint k = 0u; k < m.srbf.z; ++k) {
        SgLobeGpu b = SCENE_LOBE(envLobes + m.srbf.x + bin * m.srbf.z + k);
        if (b.rgbLogLum.w >= -1.0e29f) sharpest = max(sharpest, b.axisSharpness.w);
    }
    return sharpest;
}

// Solid-angle pdf of sampleProducts: the mixture of the kept (normalised) lobes.
SRBF_FN float pdfProducts(ProductSet ps, vec3 w) {
    float pdf = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) pdf += ps.weight[i] * sgPdfExpm1(vec3(ps.lobe[i]), ps.lobe[i].w, ps.expm1Neg2L[i], w);
    return pdf;
}

// Picks a lobe through the CDF of the weights (u.x), then a direction in it (u.yz, exact
// vMF sampling). ps.count must be > 0.
SRBF_FN vec3 sampleProducts(ProductSet ps, vec3 u) {
    uint chosen = ps.count - 1u;
    float cdf = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) {
        cdf += ps.weight[i];
        if (u.x < cdf) {
            chosen = i;
            break;
        }
    }
    return sgSampleExpm1(vec3(ps.lobe[chosen]), ps.lobe[chosen].w, ps.expm1Neg2L[chosen], vec2(u.y, u.z));
}

// MIS weight of a sample drawn with density pdfA when the other technique has density pdfB
// (Veach's balance or power heuristic, one sample per technique).
// Written with r = pdfB / pdfA so that squares of large pdfs (suns) cannot overflow.
SRBF_FN float misWeight(uint heuristic, float pdfA, float pdfB) {
    if (!(pdfA > 0.0f)) return 0.0f;
    float r = pdfB / pdfA;
    return heuristic == kHeuristicPower ? 1.0f / (1.0f + r * r) : 1.0f / (1.0f + r);
}

// One sample of pixel `pixel`: returns radiance (rgb) for the estimators, or the AOV value.
// Non-finite results are replaced by 0 (w = 1 flags that it happened).
//
// `products`/`productsMaterial` carry the SRBF product set between the samples of one pixel
// in one pass: building it costs M x N lobe products, so it is built at the first sample's
// shading point and reused by later samples on the same material. Any distribution chosen
// independently of the sample direction keeps the estimator unbiased, as long as sampling
// and its pdf use the same one, which they do.
#if SRBF_PRODUCTS
#define PRODUCTS_PARAM , INOUT(ProductSet) products, INOUT(uint) productsMaterial
#define PRODUCTS_ARG , products, productsMaterial
#else
#define PRODUCTS_PARAM
#define PRODUCTS_ARG
#endif
SRBF_FN vec4 renderSample(SCENE_PARAM RenderPush pc, uvec2 pixel, uint sampleIndex PRODUCTS_PARAM) {
    uint pixelIndex = pixel.y * pc.image.x + pixel.x;
#if SRBF_ONLY_SRBF
    uint aov = kAovNone;
#else
    uint aov = pc.options.y;
#endif
    uint seed = pc.options.z;
    uint envCount = pc.options.w;
    vec4 jitter = rand4(pixelIndex, sampleIndex, 0u, seed);
    vec2 pos = aov != kAovNone ? vec2(pixel) + vec2(0.5f) : vec2(pixel) + vec2(jitter);
    Ray ray = cameraRay(pc, pos);
    Hit hit = traceBvh(SCENE_BVH ray, false);

    if (aov != kAovNone) {
        if (hit.prim == kNoHit) return aov == kAovPrimitive ? vec4(-1.0f, -1.0f, -1.0f, 0.0f) : vec4(0.0f);
        if (aov == kAovDepth) return vec4(hit.t, hit.t, hit.t, 0.0f);
        if (aov == kAovPrimitive) return vec4(float(hit.prim), float(hit.prim), float(hit.prim), 0.0f);
        SurfacePoint s = surfacePoint(SCENE_ARG ray, hit);
        return vec4(s.ns, 0.0f);
    }

    if (hit.prim == kNoHit) return vec4(envRadiance(SCENE_ARG envCount, ray.dir), 0.0f);
    SurfacePoint s = surfacePoint(SCENE_ARG ray, hit);
    MaterialGpu m = SCENE_MATERIAL(s.material);
#if SRBF_ONLY_SRBF
    uint method = kMethodSrbf;
#else
    uint method = pc.options.x;
#endif
    uint heuristic = pc.options2.x;
    vec4 u2 = rand4(pixelIndex, sampleIndex, 1u, seed);
    vec3 wo = frameToLocal(s.ns, -ray.dir);
    vec3 result = vec3(0.0f);
    // Each technique draws wi, and the sample adds f cos L V / pdf times its MIS weight
    // (1 when the technique is used alone). The true BRDF and the true radiance are always
    // evaluated; the pdfs only shape where samples go.
    if (method == kMethodCosine) {
        vec3 wiL = sampleCosineHemisphere(vec2(jitter.z, jitter.w));
        vec3 wi = frameToWorld(s.ns, wiL);
        float pdf = pdfCosineHemisphere(wiL.z);
        if (pdf > 0.0f && dot(wi, s.ng) > 0.0f && !occluded(SCENE_ARG s, wi))
            result = materialEval(SCENE_ARG m, wiL, wo) * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdf;
    }
    if (method == kMethodEnv || method == kMethodMis) {
        vec3 wi;
        float pdfE;
        if (sampleEnv(SCENE_ARG envCount, vec3(jitter.z, jitter.w, u2.x), wi, pdfE)) {
            vec3 wiL = frameToLocal(s.ns, wi);
            vec3 f = materialEval(SCENE_ARG m, wiL, wo);
            if (wiL.z > 0.0f && dot(wi, s.ng) > 0.0f && (f.x > 0.0f || f.y > 0.0f || f.z > 0.0f) &&
                !occluded(SCENE_ARG s, wi)) {
                float weight = method == kMethodMis ? misWeight(heuristic, pdfE, materialPdf(SCENE_ARG m, wiL, wo)) : 1.0f;
                result += weight * f * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdfE;
            }
        }
    }
#if SRBF_PRODUCTS
    if (method == kMethodSrbf) {
        // Technique A: the product lobes (with an env share); technique B: BRDF sampling
        // (which keeps a cosine share); one sample each, combined by MIS (eq. 15).
        if (productsMaterial != s.material) {
            // Only BRDF lobes sharper than the env's own structure make products worth sampling
            // (kSrbfMinBrdfSharpness); otherwise the set stays empty and A is env sampling.
            bool sharp = brdfBinMaxSharpness(SCENE_ARG m, wo, pc.options2.y) >= kSrbfMinBrdfSharpness;
            products = buildProductsCulled(SCENE_ARG m, s.ns, wo, pc.options2.y, sharp ? pc.options2.z : 0u,
                                           pc.options2.w != 0u);
            productsMaterial = s.material;
        }
        vec4 u3 = rand4(pixelIndex, sampleIndex, 2u, seed);
        // Technique A draws from the product lobes, or (share kSrbfEnvShare, or always when no
        // product survives) from the env maps' texel distribution; its pdf is the mixture's.
        float envShare = products.count > 0u ? kSrbfEnvShare : 1.0f;
        vec3 wi;
        bool sampled = true;
        bool fromEnv = u3.w < envShare;
        if (fromEnv) {
            sampled = sampleEnvDirection(SCENE_ARG envCount, vec3(jitter.z, jitter.w, u2.x), wi);
        } else {
            wi = sampleProducts(products, vec3(jitter.z, jitter.w, u2.x));
        }
        // One pdfEnv for both (sampleEnv would evaluate it once more); an env sample where it
        // is 0 is dropped, as sampleEnv drops it.
        float pdfEnvA = pdfEnv(SCENE_ARG envCount, wi);
        if (fromEnv && !(pdfEnvA > 0.0f)) sampled = false;
        float pdfA = sampled ? envShare * pdfEnvA + (1.0f - envShare) * pdfProducts(products, wi) : 0.0f;
        if (pdfA > 0.0f) {
            vec3 wiL = frameToLocal(s.ns, wi);
            vec3 f = materialEval(SCENE_ARG m, wiL, wo);
            if (wiL.z > 0.0f && dot(wi, s.ng) > 0.0f && (f.x > 0.0f || f.y > 0.0f || f.z > 0.0f) &&
                !occluded(SCENE_ARG s, wi)) {
                float weight = misWeight(heuristic, pdfA, materialPdf(SCENE_ARG m, wiL, wo));
                result += weight * f * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdfA;
            }
        }
        vec3 wbL = materialSample(SCENE_ARG m, wo, vec3(u3.x, u3.y, u3.z));
        vec3 wb = frameToWorld(s.ns, wbL);
        float pdfB = materialPdf(SCENE_ARG m, wbL, wo);
        if (pdfB > 0.0f && dot(wb, s.ng) > 0.0f && !occluded(SCENE_ARG s, wb)) {
            float envShareB = products.count > 0u ? kSrbfEnvShare : 1.0f;
            float pdfAB = envShareB * pdfEnv(SCENE_ARG envCount, wb) + (1.0f - envShareB) * pdfProducts(products, wb);
            float weight = misWeight(heuristic, pdfB, pdfAB);
            result += weight * materialEval(SCENE_ARG m, wbL, wo) * wbL.z * envRadiance(SCENE_ARG envCount, wb) / pdfB;
        }
    }
#endif
    if (method == kMethodBrdf || method == kMethodMis) {
        vec3 wiL = materialSample(SCENE_ARG m, wo, vec3(u2.y, u2.z, u2.w));
        vec3 wi = frameToWorld(s.ns, wiL);
        float pdfB = materialPdf(SCENE_ARG m, wiL, wo);
        if (pdfB > 0.0f && dot(wi, s.ng) > 0.0f && !occluded(SCENE_ARG s, wi)) {
            float weight = method == kMethodMis ? misWeight(heuristic, pdfB, pdfEnv(SCENE_ARG envCount, wi)) : 1.0f;
            result += weight * materialEval(SCENE_ARG m, wiL, wo) * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdfB;
        }
    }
    bool finite = !(any(isnan(result)) || any(isinf(result)));
    return finite ? vec4(result, 0.0f) : vec4(0.0f, 0.0f, 0.0f, 1.0f);
}

// The sum of the pass's samples pc.image.z .. pc.image.z + pc.image.w - 1 of one pixel.
SRBF_FN vec4 renderPixelPass(SCENE_PARAM RenderPush pc, uvec2 pixel) {
#if SRBF_PRODUCTS
    ProductSet products;
    products.count = 0u;
    uint productsMaterial = 0xffffffffu;
#endif
    vec4 sum = vec4(0.0f);
    for (uint k = 0u; k < pc.image.w; ++k) sum += renderSample(SCENE_ARG pc, pixel, pc.image.z + k PRODUCTS_ARG);
    return sum;
}

SRBF_END

#endif
