// The per-sample integrator: camera ray, closest hit, shading, estimators, AOVs. Run by
// shaders/render.comp on the GPU and by the CPU reference (src/render/cpu_reference.cpp)
// through the same code; scene data is reached through the SCENE_* accessors below.
//
// GLSL includers declare, before including: uBvhNodes, uBvhTris (usamplerBuffer),
// uEnvTexels (samplerBuffer, RGBA32F), and buffers holding `TriangleAttr attrs[]`,
// `MaterialGpu materials[]`, `EnvMapGpu envmaps[]`, every sampling distribution behind
// `#define DIST_FETCH(i)` (lib/distribution.glsl), and `vec3 brdfTableFetch(uint)`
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
// SRBF_ONLY_METHOD, where an includer defines it (render_<method>.comp; renderer.cpp runs each
// only for its method without an AOV), makes the method and the AOV compile-time constants, so
// that the compiler drops the other estimators' code: lavapipe runs both sides of a branch under
// a mask, so that code would otherwise cost every sample (measured, grace 64x64 64 spp, 16 per pass: mis run in the
// srbf kernel 218-328 ms against 138-177 ms in its own; srbf 253-314 ms with this, 282-331
// without).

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

// The texel (x, y) of map e at lat-long position uv.
SRBF_FN uvec2 envCell(EnvMapGpu e, vec2 uv) {
    return uvec2(min(uint(uv.x * float(e.extent.y)), e.extent.y - 1u), min(uint(uv.y * float(e.extent.z)), e.extent.z - 1u));
}

// Radiance arriving from direction w (unit, world space): the sum of every map, each looked
// up piecewise-constant (nearest texel), which is what env importance sampling integrates.
SRBF_FN vec3 envRadiance(SCENE_PARAM uint count, vec3 w) {
    vec3 radiance = vec3(0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        vec2 uv = directionToLatlong(envToMap(e, w));
        uvec2 c = envCell(e, uv);
        radiance += e.scale.x * vec3(SCENE_ENV_TEXEL(e.extent.x + c.y * e.extent.y + c.x));
    }
    return radiance;
}

// The offset of a map's sampling distribution: proportional to luminance x solid angle, or
// (compensated, for MIS with BRDF sampling; Karlik et al. 2019, as pbrt-v4) to
// max(0, luminance - its mean) x solid angle, which leaves the dim texels to the BRDF samples.
SRBF_FN uint envDistOffset(EnvMapGpu e, bool compensated) { return compensated ? e.sampling.x : e.extent.w; }

// Solid-angle pdf of sampleEnv for direction w: the mixture over maps of
// P(map) * p_map(u, v) / (2 pi^2 sin theta), theta that of w in the map's frame.
SRBF_FN float pdfEnv(SCENE_PARAM uint count, bool compensated, vec3 w) {
    float pdf = 0.0f;
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (e.scale.y <= 0.0f) continue;
        vec3 d = envToMap(e, w);
        float sinTheta = sqrt(d.x * d.x + d.z * d.z);
        if (sinTheta <= 0.0f) continue;
        vec2 uv = directionToLatlong(d);
        uvec2 c = envCell(e, uv);
        float pdfUv = distPdfCell(SCENE_DIST envDistOffset(e, compensated), e.extent.y, e.extent.z, c.x, c.y);
        pdf += e.scale.y * latlongPdfToSolidAngle(pdfUv, sinTheta);
    }
    return pdf;
}

// envRadiance and pdfEnv of one direction, sharing each map's lookup (the RIS candidates need
// both): pdfs.x is the full distributions' pdf, pdfs.y the compensated ones'.
SRBF_FN vec3 envRadiancePdfs(SCENE_PARAM uint count, vec3 w, OUT(vec2) pdfs) {
    vec3 radiance = vec3(0.0f);
    pdfs = vec2(0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        vec3 d = envToMap(e, w);
        vec2 uv = directionToLatlong(d);
        uvec2 c = envCell(e, uv);
        radiance += e.scale.x * vec3(SCENE_ENV_TEXEL(e.extent.x + c.y * e.extent.y + c.x));
        float sinTheta = sqrt(d.x * d.x + d.z * d.z);
        if (e.scale.y > 0.0f && sinTheta > 0.0f) {
            vec2 pdfUv = vec2(distPdfCell(SCENE_DIST e.extent.w, e.extent.y, e.extent.z, c.x, c.y),
                              distPdfCell(SCENE_DIST e.sampling.x, e.extent.y, e.extent.z, c.x, c.y));
            pdfs += e.scale.y * vec2(latlongPdfToSolidAngle(pdfUv.x, sinTheta), latlongPdfToSolidAngle(pdfUv.y, sinTheta));
        }
    }
    return radiance;
}

// Picks a map by u.x (proportional to its power), then a direction inside it by u.yz.
// Returns false when no map can be chosen (wi is then (0, 1, 0)). Its pdf is pdfEnv's.
SRBF_FN bool sampleEnvDirection(SCENE_PARAM uint count, bool compensated, vec3 u, OUT(vec3) wi) {
    wi = vec3(0.0f, 1.0f, 0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (u.x >= e.scale.z && u.x < e.scale.w) {
            float pdfUv;
            vec2 uv = distSample(SCENE_DIST envDistOffset(e, compensated), e.extent.y, e.extent.z, vec2(u.y, u.z), pdfUv);
            wi = envFromMap(e, latlongToDirection(uv));
            return true;
        }
    }
    return false;
}

// sampleEnvDirection (from the compensated distributions or the full ones) with the radiance
// and both pdfs there (envRadiancePdfs). With one map they are read off the sampled cell,
// without a second lookup (the same values but where a direction on a cell edge rounds into
// the neighbour, a set of measure zero).
SRBF_FN bool sampleEnvRadiance(SCENE_PARAM uint count, bool compensated, vec3 u, OUT(vec3) wi, OUT(vec3) L,
                               OUT(vec2) pdfs) {
    if (count != 1u) {
        bool ok = sampleEnvDirection(SCENE_ARG count, compensated, u, wi);
        L = envRadiancePdfs(SCENE_ARG count, wi, pdfs);
        return ok;
    }
    EnvMapGpu e = SCENE_ENVMAP(0u);
    wi = vec3(0.0f, 1.0f, 0.0f);
    L = vec3(0.0f);
    pdfs = vec2(0.0f);
    if (!(e.scale.y > 0.0f)) return false;
    float pdfUv;
    vec2 uv = distSample(SCENE_DIST envDistOffset(e, compensated), e.extent.y, e.extent.z, vec2(u.y, u.z), pdfUv);
    wi = envFromMap(e, latlongToDirection(uv));
    uvec2 c = envCell(e, uv);
    L = e.scale.x * vec3(SCENE_ENV_TEXEL(e.extent.x + c.y * e.extent.y + c.x));
    float other = distPdfCell(SCENE_DIST envDistOffset(e, !compensated), e.extent.y, e.extent.z, c.x, c.y);
    float sinTheta = sin(kPi * uv.y);
    if (sinTheta > 0.0f) {
        vec2 pdfsUv = compensated ? vec2(other, pdfUv) : vec2(pdfUv, other);
        pdfs = e.scale.y * vec2(latlongPdfToSolidAngle(pdfsUv.x, sinTheta), latlongPdfToSolidAngle(pdfsUv.y, sinTheta));
    }
    return true;
}

// sampleEnvDirection with its pdf (pdfEnv). Returns false when no map can be sampled (all
// black) or the pdf is 0.
SRBF_FN bool sampleEnv(SCENE_PARAM uint count, bool compensated, vec3 u, OUT(vec3) wi, OUT(float) pdf) {
    pdf = 0.0f;
    if (!sampleEnvDirection(SCENE_ARG count, compensated, u, wi)) return false;
    pdf = pdfEnv(SCENE_ARG count, compensated, wi);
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

// What materialPdf and materialSample need of wo, computed once per shading point: the
// offset of the theta_o bin's sampling distribution (measured) and phi_o.
struct MaterialSampling {
    uint offset;
    float phiO;
};

SRBF_FN MaterialSampling materialSampling(MaterialGpu m, vec3 wo) {
    MaterialSampling ms;
    ms.phiO = atan(wo.y, wo.x);
    ms.offset = m.kind.x == kMaterialLambert ? 0u : m.kind.y + brdfBin(wo) * m.kind.z;
    return ms;
}

// The two parts of materialSample's solid-angle pdf at wi (wo above the horizon: ms is
// materialSampling's for it): x, the tabulated rho cos distribution (Lambert: the cosine), and
// y, the cosine's; the pdf is materialPdfMix of them.
SRBF_FN vec2 materialPdfParts(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 wi) {
    if (wi.z <= 0.0f) return vec2(0.0f);
    float pdfCos = pdfCosineHemisphere(wi.z);
    if (m.kind.x == kMaterialLambert) return vec2(pdfCos);
    float sinThetaI = length(vec2(wi.x, wi.y));
    if (sinThetaI <= 0.0f) return vec2(0.0f, pdfCos);
    float thetaI = atan(sinThetaI, wi.z);
    float phi = atan(wi.y, wi.x) - ms.phiO;
    if (phi < 0.0f) phi += kTwoPi;
    if (phi >= kTwoPi) phi -= kTwoPi;
    uint x = min(uint(phi * kInvTwoPi * float(kBrdfPhiBins)), kBrdfPhiBins - 1u);
    uint y = min(uint(thetaI / (0.5f * kPi) * float(kBrdfThetaBins)), kBrdfThetaBins - 1u);
    float pdfUv = distPdfCell(SCENE_DIST ms.offset, kBrdfPhiBins, kBrdfThetaBins, x, y);
    // (u, v) = (phi / 2 pi, theta / (pi / 2)): d omega = pi^2 sin(theta) du dv.
    return vec2(pdfUv / (kPi * kPi * sinThetaI), pdfCos);
}

SRBF_FN float materialPdfMix(MaterialGpu m, vec2 parts) {
    return m.kind.x == kMaterialLambert ? parts.x : (1.0f - kBrdfDefensive) * parts.x + kBrdfDefensive * parts.y;
}

SRBF_FN float materialPdfAt(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 wi) {
    return materialPdfMix(m, materialPdfParts(SCENE_ARG m, ms, wi));
}

SRBF_FN float materialPdf(SCENE_PARAM MaterialGpu m, vec3 wi, vec3 wo) {
    if (wo.z <= 0.0f) return 0.0f;
    return materialPdfAt(SCENE_ARG m, materialSampling(m, wo), wi);
}

// Importance-samples wi (local frame) from u in [0,1)^3.
SRBF_FN vec3 materialSampleAt(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 u) {
    if (m.kind.x == kMaterialLambert) return sampleCosineHemisphere(vec2(u.y, u.z));
    if (u.x < kBrdfDefensive) return sampleCosineHemisphere(vec2(u.y, u.z));
    float pdfUv;
    vec2 uv = distSample(SCENE_DIST ms.offset, kBrdfPhiBins, kBrdfThetaBins, vec2(u.y, u.z), pdfUv);
    float phi = kTwoPi * uv.x + ms.phiO;
    float theta = 0.5f * kPi * uv.y;
    float st = sin(theta);
    return vec3(st * cos(phi), st * sin(phi), cos(theta));
}

SRBF_FN vec3 materialSample(SCENE_PARAM MaterialGpu m, vec3 wo, vec3 u) {
    return materialSampleAt(SCENE_ARG m, materialSampling(m, wo), u);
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
// renderSample forms no products below its minimum sharpness (RenderPush.options3.w).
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

// ---- resampled importance sampling of the unshadowed product (Talbot et al. 2005) ----------

// What a shading point's RIS needs to know of its material.
struct RisShading {
    SurfacePoint s;
    MaterialGpu m;
    vec3 wo;           // local frame
    MaterialSampling ms;
    uint envCompensated;  // of the K/2 env candidates, how many come from the compensated distributions
    uint target;       // kRisTarget*
    uint proposal;     // kRisProposal*: the BRDF half of the candidates
    uint lobeFirst;    // SRBF target or proposal: first lobe of the theta_o bin of wo, lobe count
    uint lobeCount;
    float lobeAlbedo;  // SRBF target or proposal: the bin's lobes integrated over the sphere (luminance)
};

SRBF_FN RisShading risShading(SCENE_PARAM SurfacePoint s, MaterialGpu m, vec3 wo, uint target, uint proposal,
                              uint envLobes, uint envCompensated) {
    RisShading r;
    r.envCompensated = envCompensated;
    r.proposal = proposal;
    r.s = s;
    r.m = m;
    r.wo = wo;
    r.ms = materialSampling(m, wo);
    r.target = target;
    r.lobeFirst = 0u;
    r.lobeCount = 0u;
    r.lobeAlbedo = 0.0f;
    // A Lambert's table target (L x cos) is already the exact unshadowed product, and its
    // cosine sampling the exact BRDF density: no lobes for it.
    bool lobes = m.kind.x != kMaterialLambert && m.srbf.y != 0u;
    if (!lobes) {
        if (target == kRisTargetSrbf) r.target = kRisTargetTable;
        r.proposal = kRisProposalTable;
    }
    if (lobes && (r.target == kRisTargetSrbf || r.proposal == kRisProposalSrbf)) {
        r.lobeFirst = envLobes + m.srbf.x + brdfLobeBin(m.srbf.y, wo) * m.srbf.z;
        r.lobeCount = m.srbf.z;
        for (uint k = 0u; k < r.lobeCount; ++k) {
            SgLobeGpu b = SCENE_LOBE(r.lobeFirst + k);
            if (b.rgbLogLum.w >= -1.0e29f) r.lobeAlbedo += exp(b.rgbLogLum.w) * sgIntegral(b.axisSharpness.w);
        }
    }
    return r;
}

// The fitted rho cos lobes of the shading point's bin at wiL (local frame), as luminance.
SRBF_FN float risLobes(SCENE_PARAM RisShading r, vec3 wiL) {
    vec3 wr = rotateZ(wiL, -r.ms.phiO);  // into the bin's frame, where phi_o = 0
    float sum = 0.0f;
    for (uint k = 0u; k < r.lobeCount; ++k) {
        SgLobeGpu b = SCENE_LOBE(r.lobeFirst + k);
        sum += exp(b.rgbLogLum.w + b.axisSharpness.w * (dot(wr, vec3(b.axisSharpness)) - 1.0f));
    }
    return sum;
}

// The SRBF BRDF proposal: the bin's lobes as a mixture (each chosen in proportion to its
// integral over the sphere, then sampled exactly), with a kBrdfDefensive cosine share; samples
// below the horizon have no target and are dropped. Returns wi in the local frame.
SRBF_FN vec3 risLobeSample(SCENE_PARAM RisShading r, vec3 u) {
    if (u.x < kBrdfDefensive || !(r.lobeAlbedo > 0.0f)) return sampleCosineHemisphere(vec2(u.y, u.z));
    float pick = (u.x - kBrdfDefensive) / (1.0f - kBrdfDefensive) * r.lobeAlbedo;
    SgLobeGpu chosen = SCENE_LOBE(r.lobeFirst);
    float cdf = 0.0f;
    for (uint k = 0u; k < r.lobeCount; ++k) {
        SgLobeGpu b = SCENE_LOBE(r.lobeFirst + k);
        if (b.rgbLogLum.w < -1.0e29f) continue;
        chosen = b;
        cdf += exp(b.rgbLogLum.w) * sgIntegral(b.axisSharpness.w);
        if (pick < cdf) break;
    }
    return rotateZ(sgSample(vec3(chosen.axisSharpness), chosen.axisSharpness.w, vec2(u.y, u.z)), r.ms.phiO);
}

// risLobeSample's solid-angle pdf, given risLobes(wiL) and the cosine pdf at wiL.
SRBF_FN float risLobePdf(RisShading r, float lobes, float pdfCos) {
    if (!(r.lobeAlbedo > 0.0f)) return pdfCos;
    return (1.0f - kBrdfDefensive) * lobes / r.lobeAlbedo + kBrdfDefensive * pdfCos;
}

// The solid-angle pdf of the shading point's BRDF proposal at wiL (local frame).
SRBF_FN float risBrdfPdf(SCENE_PARAM RisShading r, vec3 wiL) {
    if (r.proposal == kRisProposalSrbf) return risLobePdf(r, risLobes(SCENE_ARG r, wiL), pdfCosineHemisphere(wiL.z));
    return materialPdfAt(SCENE_ARG r.m, r.ms, wiL);
}

// A direction from the shading point's BRDF proposal (local frame).
SRBF_FN vec3 risBrdfSample(SCENE_PARAM RisShading r, vec3 u) {
    return r.proposal == kRisProposalSrbf ? risLobeSample(SCENE_ARG r, u) : materialSampleAt(SCENE_ARG r.m, r.ms, u);
}

// The reservoir of kMethodRis: two candidates kept independently (with replacement), their
// target values, and the sum of the candidates' resampling weights target / (sum over
// techniques of count x pdf).
struct RisReservoir {
    vec3 wi;
    vec3 value;  // L at wi (true target: f cos L)
    float target;
    vec3 wi2;
    vec3 value2;
    float target2;
    float weightSum;
    vec2 u;  // the uniforms of the two picks, rescaled after every candidate (risKeep)
};

// Keeps a candidate of probability p = w / weightSum with the uniform u, and rescales u to a
// fresh uniform given the outcome: one uniform drives the whole streaming choice, which is then
// the inverse CDF of the weights (last candidate first), so a stratified u gives a stratified
// choice, where a fresh uniform per candidate would not.
SRBF_FN bool risKeep(float p, INOUT(float) u) {
    bool keep = u < p;
    u = keep ? u / p : (u - p) / (1.0f - p);
    u = min(u, 0.99999994f);
    return keep;
}

// Offers candidate direction wi (world), with the env radiance L and the env pdfs there (full,
// compensated), to the reservoir. `counts` are the numbers of candidates from
// the full env distributions, the compensated ones and the BRDF proposal, so that the
// candidates' density is their count-weighted sum (the balance heuristic over the techniques).
SRBF_FN void risOffer(SCENE_PARAM RisShading r, vec3 counts, vec3 wi, vec3 L, vec2 pdfE, INOUT(RisReservoir) res) {
    vec3 wiL = frameToLocal(r.s.ns, wi);
    if (!(wiL.z > 0.0f) || !(dot(wi, r.s.ng) > 0.0f)) return;
    vec2 partsB;
    float lobes = 0.0f;
    float pdfB;
    if (r.proposal == kRisProposalSrbf) {
        lobes = risLobes(SCENE_ARG r, wiL);
        partsB = vec2(0.0f, pdfCosineHemisphere(wiL.z));
        pdfB = risLobePdf(r, lobes, partsB.y);
    } else {
        partsB = materialPdfParts(SCENE_ARG r.m, r.ms, wiL);
        pdfB = materialPdfMix(r.m, partsB);
        if (r.target == kRisTargetSrbf) lobes = risLobes(SCENE_ARG r, wiL);
    }
    float source = counts.x * pdfE.x + counts.y * pdfE.y + counts.z * pdfB;
    if (!(source > 0.0f)) return;
    vec3 value = L;
    float t;
    if (r.target == kRisTargetTrue) {
        value = materialEval(SCENE_ARG r.m, wiL, r.wo) * wiL.z * L;
        t = luminance(value);
    } else if (r.target == kRisTargetSrbf) {
        t = luminance(L) * (lobes + kRisDefensive * r.lobeAlbedo * partsB.y);
    } else {
        // The table's rho cos alone: its cosine share keeps sampling safe but, as a target,
        // would rank a sun far from the BRDF's peak far above its true weight.
        t = luminance(L) * (partsB.x + kRisDefensive * partsB.y);
    }
    if (!(t > 0.0f)) return;
    float w = t / source;
    res.weightSum += w;
    float p = w / res.weightSum;
    if (risKeep(p, res.u.x)) {
        res.wi = wi;
        res.value = value;
        res.target = t;
    }
    if (risKeep(p, res.u.y)) {
        res.wi2 = wi;
        res.value2 = value;
        res.target2 = t;
    }
}

// The contribution of a kept candidate: f cos L V / target x weightSum.
SRBF_FN vec3 risContribution(SCENE_PARAM RisShading r, vec3 wi, vec3 value, float target, float weightSum) {
    if (occluded(SCENE_ARG r.s, wi)) return vec3(0.0f);
    if (r.target != kRisTargetTrue) {
        vec3 wiL = frameToLocal(r.s.ns, wi);
        value *= materialEval(SCENE_ARG r.m, wiL, r.wo) * wiL.z;
    }
    return value * (weightSum / target);
}

// One kMethodRis sample: `candidates` (even) directions, alternately from env and BRDF
// sampling, `picks` (1 or 2) of them kept independently in proportion to their resampling
// weights, one shadow ray each. Returns the mean over the picks of f cos L V / target x
// weightSum (0 if no candidate has a positive target): unbiased for any target positive
// wherever f cos L is. A BRDF evaluation per pick (the true target evaluates one per candidate
// instead). A second pick shares the candidates' cost and halves the choice's own variance,
// and in partial shadow a second chance to pass the occluders.
SRBF_FN vec3 risSample(SCENE_PARAM RisShading r, uint envCount, uint candidates, uint picks, SampleStream stream) {
    RisReservoir res;
    res.wi = res.wi2 = vec3(0.0f, 0.0f, 1.0f);
    res.value = res.value2 = vec3(0.0f);
    res.target = res.target2 = 0.0f;
    res.weightSum = 0.0f;
    res.u = sample2D(stream, kDimRisPicks);
    uint halfK = candidates / 2u;
    uint compensated = min(r.envCompensated, halfK);
    vec3 counts = vec3(float(halfK - compensated), float(compensated), float(halfK));
    for (uint j = 0u; j < halfK; ++j) {
        vec3 a = sample3D(stream, kDimRisFirst + 2u * j);
        vec3 b = sample3D(stream, kDimRisFirst + 2u * j + 1u);
        vec3 wE;
        vec3 L;
        vec2 pdfE;
        if (sampleEnvRadiance(SCENE_ARG envCount, j < compensated, a, wE, L, pdfE))
            risOffer(SCENE_ARG r, counts, wE, L, pdfE, res);
        vec3 wB = frameToWorld(r.s.ns, risBrdfSample(SCENE_ARG r, b));
        L = envRadiancePdfs(SCENE_ARG envCount, wB, pdfE);
        risOffer(SCENE_ARG r, counts, wB, L, pdfE, res);
    }
    if (!(res.weightSum > 0.0f)) return vec3(0.0f);
    vec3 result = risContribution(SCENE_ARG r, res.wi, res.value, res.target, res.weightSum);
    if (picks < 2u) return result;
    return 0.5f * (result + risContribution(SCENE_ARG r, res.wi2, res.value2, res.target2, res.weightSum));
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
#ifdef SRBF_ONLY_METHOD
    uint aov = kAovNone;
#else
    uint aov = pc.options.y;
#endif
    uint envCount = pc.options.w;
    SampleStream stream = sampleStream(pixelIndex, sampleIndex, pc.options.z, (pc.options2.w >> kSamplerShift) & 0xffu);
    vec2 pos = aov != kAovNone ? vec2(pixel) + vec2(0.5f) : vec2(pixel) + sample2D(stream, kDimCamera);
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
#ifdef SRBF_ONLY_METHOD
    uint method = SRBF_ONLY_METHOD;
#else
    uint method = pc.options.x;
#endif
    uint heuristic = pc.options2.x;
    bool compensated = (pc.options2.w & kFlagMisCompensation) != 0u;
    bool shadows = (pc.options2.w & kFlagNoShadows) == 0u;
    vec3 uEnv = sample3D(stream, kDimEnv);
    vec3 wo = frameToLocal(s.ns, -ray.dir);
    vec3 result = vec3(0.0f);
    // kFlagBroadToMis (srbf's ris technique): where the material is Lambert, or the theta_o
    // bin's fitted lobes are all broader than the minimum sharpness, the product has little for
    // resampling to find that MIS does not (on a Lambert scene even the oracle is close to
    // compensated mis, at several times its cost; README), so the point uses mis.
    if (method == kMethodRis && (pc.options2.w & kFlagBroadToMis) != 0u &&
        (m.kind.x == kMaterialLambert ||
         brdfBinMaxSharpness(SCENE_ARG m, wo, pc.options2.y) < uintBitsToFloat(pc.options3.w)))
        method = kMethodMis;
    // mis and brdf-srbf differ only in their BRDF technique: the table (a Lambert's cosine), or
    // the fitted lobes (the paper's SRBF-based BRDF importance sampling).
    bool lobeBrdf = method == kMethodBrdfSrbf;
    if (lobeBrdf) method = kMethodMis;
    RisShading brdfTechnique =
        risShading(SCENE_ARG s, m, wo, kRisTargetTrue, lobeBrdf ? kRisProposalSrbf : kRisProposalTable, pc.options2.y, 0u);
    // Each technique draws wi, and the sample adds f cos L V / pdf times its MIS weight
    // (1 when the technique is used alone). The true BRDF and the true radiance are always
    // evaluated; the pdfs only shape where samples go.
    if (method == kMethodCosine) {
        vec3 wiL = sampleCosineHemisphere(vec2(uEnv.y, uEnv.z));
        vec3 wi = frameToWorld(s.ns, wiL);
        float pdf = pdfCosineHemisphere(wiL.z);
        if (pdf > 0.0f && dot(wi, s.ng) > 0.0f && !occluded(SCENE_ARG s, wi))
            result = materialEval(SCENE_ARG m, wiL, wo) * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdf;
    }
    if (method == kMethodEnv || method == kMethodMis) {
        vec3 wi;
        float pdfE;
        if (sampleEnv(SCENE_ARG envCount, method == kMethodMis && compensated, uEnv, wi, pdfE)) {
            vec3 wiL = frameToLocal(s.ns, wi);
            vec3 f = materialEval(SCENE_ARG m, wiL, wo);
            if (wiL.z > 0.0f && dot(wi, s.ng) > 0.0f && (f.x > 0.0f || f.y > 0.0f || f.z > 0.0f) &&
                (!shadows || !occluded(SCENE_ARG s, wi))) {
                float weight = method == kMethodMis ? misWeight(heuristic, pdfE, risBrdfPdf(SCENE_ARG brdfTechnique, wiL)) : 1.0f;
                result += weight * f * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdfE;
            }
        }
    }
    if (method == kMethodRis && wo.z > 0.0f) {
        RisShading r = risShading(SCENE_ARG s, m, wo, pc.options3.y & 0xffu, (pc.options3.y >> 8u) & 0xffu, pc.options2.y,
                                  pc.options3.x >> 16u);
        result = risSample(SCENE_ARG r, envCount, pc.options3.x & 0xffffu, (pc.options3.y >> 16u) + 1u, stream);
    }
#if SRBF_PRODUCTS
    if (method == kMethodSrbf) {
        float srbfEnvShare = uintBitsToFloat(pc.options3.z);
        // Technique A: the product lobes (with an env share); technique B: BRDF sampling
        // (which keeps a cosine share); one sample each, combined by MIS (eq. 15).
        if (productsMaterial != s.material) {
            // Only BRDF lobes sharper than the env's own structure make products worth sampling
            // (RenderPush.options3.w); otherwise the set stays empty and A is env sampling.
            bool sharp = brdfBinMaxSharpness(SCENE_ARG m, wo, pc.options2.y) >= uintBitsToFloat(pc.options3.w);
            products = buildProductsCulled(SCENE_ARG m, s.ns, wo, pc.options2.y, sharp ? pc.options2.z : 0u,
                                           (pc.options2.w & kFlagEnvLobesSorted) != 0u);
            productsMaterial = s.material;
        }
        // Technique A draws from the product lobes, or (share srbfEnvShare, or always when no
        // product survives) from the env maps' texel distribution; its pdf is the mixture's.
        float envShare = products.count > 0u ? srbfEnvShare : 1.0f;
        vec3 wi;
        bool sampled = true;
        bool fromEnv = sample3D(stream, kDimProductChoice).x < envShare;
        if (fromEnv) {
            sampled = sampleEnvDirection(SCENE_ARG envCount, false, uEnv, wi);
        } else {
            wi = sampleProducts(products, sample3D(stream, kDimProductLobe));
        }
        // One pdfEnv for both (sampleEnv would evaluate it once more); an env sample where it
        // is 0 is dropped, as sampleEnv drops it.
        float pdfEnvA = pdfEnv(SCENE_ARG envCount, false, wi);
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
        vec3 wbL = materialSample(SCENE_ARG m, wo, sample3D(stream, kDimBrdf));
        vec3 wb = frameToWorld(s.ns, wbL);
        float pdfB = materialPdf(SCENE_ARG m, wbL, wo);
        if (pdfB > 0.0f && dot(wb, s.ng) > 0.0f && !occluded(SCENE_ARG s, wb)) {
            float envShareB = products.count > 0u ? srbfEnvShare : 1.0f;
            float pdfAB = envShareB * pdfEnv(SCENE_ARG envCount, false, wb) + (1.0f - envShareB) * pdfProducts(products, wb);
            float weight = misWeight(heuristic, pdfB, pdfAB);
            result += weight * materialEval(SCENE_ARG m, wbL, wo) * wbL.z * envRadiance(SCENE_ARG envCount, wb) / pdfB;
        }
    }
#endif
    if (method == kMethodBrdf || method == kMethodMis) {
        vec3 wiL = risBrdfSample(SCENE_ARG brdfTechnique, sample3D(stream, kDimBrdf));
        vec3 wi = frameToWorld(s.ns, wiL);
        float pdfB = risBrdfPdf(SCENE_ARG brdfTechnique, wiL);
        // (The lobes can sample below the horizon, where the table's pdf is 0.)
        if (wo.z > 0.0f && wiL.z > 0.0f && pdfB > 0.0f && dot(wi, s.ng) > 0.0f && (!shadows || !occluded(SCENE_ARG s, wi))) {
            float weight = method == kMethodMis ? misWeight(heuristic, pdfB, pdfEnv(SCENE_ARG envCount, compensated, wi)) : 1.0f;
            result += weight * materialEval(SCENE_ARG m, wiL, wo) * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdfB;
        }
    }
    bool finite = !(any(isnan(result)) || any(isinf(result)));
    return finite ? vec4(result, 0.0f) : vec4(0.0f, 0.0f, 0.0f, 1.0f);
}

// lavapipe (llvmpipe) silently ends every loop of a shader invocation once that invocation has
// run 65,535 loop iterations in all (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS); a sample during
// which that happens is wrong (rays stop short), and the samples after it never run. This loop
// of `two` (= 2, passed in so that no compiler unrolls it) iterations completes only while the
// budget lasts; on the CPU and on other drivers it always does.
SRBF_FN bool loopBudgetLeft(uint two) {
    uint n = 0u;
    for (uint i = 0u; i < two; ++i) ++n;
    return n == two;
}

// The sum of samples pc.image.z + first .. pc.image.z + pc.image.w - 1 of one pixel, up to the
// first sample that ran out of loop budget (see loopBudgetLeft): `done` is the index within the
// pass after the last sample summed, pc.image.w when all were.
SRBF_FN vec4 renderPixelPass(SCENE_PARAM RenderPush pc, uvec2 pixel, uint first, OUT(uint) done) {
#if SRBF_PRODUCTS
    ProductSet products;
    products.count = 0u;
    uint productsMaterial = 0xffffffffu;
#endif
    uint two = 2u + (pc.image.w >> 31u);
    vec4 sum = vec4(0.0f);
    done = first;
    for (uint k = first; k < pc.image.w; ++k) {
        vec4 value = renderSample(SCENE_ARG pc, pixel, pc.image.z + k PRODUCTS_ARG);
        if (!loopBudgetLeft(two)) break;
        sum += value;
        done = k + 1u;
    }
    return sum;
}

SRBF_END

#endif
