// Materials in the local shading frame (z = shading normal): evaluation, and their own
// importance sampling (materialSample / materialPdf: a Lambert's cosine, a measured table's
// tabulated rho cos or an RGL file's own warps, mixed with the cosine).
#ifndef SRBF_MATERIAL_GLSL
#define SRBF_MATERIAL_GLSL
#include "brdf_table.glsl"
#include "distribution.glsl"
#include "frame.glsl"
#include "rgl_warp.glsl"
#include "sampling.glsl"
#include "scene.glsl"

// SRBF_RGL 0 compiles the RGL materials' branches out (lavapipe runs both sides of every branch
// under a mask, so they would cost every material's evaluation and pdf); the renderer runs such
// kernels on scenes without RGL materials. SRBF_LAMBERT_ONLY 1 also drops the measured tables'
// (renderSample takes every material as a Lambert), for scenes of Lambert materials alone. The
// CPU side always has them all.
#ifndef SRBF_LAMBERT_ONLY
#define SRBF_LAMBERT_ONLY 0
#endif
#ifndef SRBF_RGL
#define SRBF_RGL !SRBF_LAMBERT_ONLY
#endif

SRBF_BEGIN

// f_r(wi, wo) in 1/sr; 0 unless both are above the shading horizon.
SRBF_FN vec3 materialEval(SCENE_PARAM MaterialGpu m, vec3 wi, vec3 wo) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return vec3(0.0f);
    if (m.kind == kMaterialLambert) return m.albedo * kInvPi;
#if SRBF_RGL
    if (m.kind == kMaterialRgl) return rglEval(SCENE_RGL m.rglOffset, wo, wi);
#endif
    BrdfTableDesc t;
    t.nThetaH = m.nThetaH;
    t.nThetaD = m.nThetaD;
    t.nPhiD = m.nPhiD;
    t.base = m.firstTexel;
    t.lookup = m.brdfLookup;
    return brdfTableEval(SCENE_BRDF t, wi, wo);
}

// The theta_o bin of a measured material's sampling distributions, and phi_o.
SRBF_FN uint brdfBin(vec3 wo) {
    float thetaO = atan(length(vec2(wo.x, wo.y)), wo.z);
    return min(uint(thetaO / (0.5f * kPi) * float(kBrdfThetaOBins)), kBrdfThetaOBins - 1u);
}

// What materialPdf and materialSample need of wo, computed once per shading point: the
// offset of the theta_o bin's sampling distribution (measured), or of the material's warps
// (RGL), phi_o and wo.
struct MaterialSampling {
    uint offset;
    float phiO;
    vec3 wo;
};

SRBF_FN MaterialSampling materialSampling(MaterialGpu m, vec3 wo) {
    MaterialSampling ms;
    ms.phiO = atan(wo.y, wo.x);
    ms.wo = wo;
    ms.offset = m.kind == kMaterialLambert ? 0u
                : m.kind == kMaterialRgl   ? m.rglOffset
                                           : m.distOffset + brdfBin(wo) * m.distLength;
    return ms;
}

// The two parts of materialSample's solid-angle pdf at wi (wo above the horizon: ms is
// materialSampling's for it): x, the tabulated rho cos distribution (Lambert: the cosine; RGL:
// its warps' density, rglPdf), and y, the cosine's; the pdf is materialPdfMix of them.
SRBF_FN vec2 materialPdfParts(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 wi) {
    if (wi.z <= 0.0f) return vec2(0.0f);
    float pdfCos = pdfCosineHemisphere(wi.z);
    if (m.kind == kMaterialLambert) return vec2(pdfCos);
#if SRBF_RGL
    if (m.kind == kMaterialRgl) return vec2(rglPdf(SCENE_RGL ms.offset, ms.wo, wi), pdfCos);
#endif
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
    return m.kind == kMaterialLambert ? parts.x : (1.0f - m.cosineShare) * parts.x + m.cosineShare * parts.y;
}

SRBF_FN float materialPdfAt(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 wi) {
    return materialPdfMix(m, materialPdfParts(SCENE_ARG m, ms, wi));
}

SRBF_FN float materialPdf(SCENE_PARAM MaterialGpu m, vec3 wi, vec3 wo) {
    if (wo.z <= 0.0f) return 0.0f;
    return materialPdfAt(SCENE_ARG m, materialSampling(m, wo), wi);
}

// Importance-samples wi (local frame) from the stratified 2D point u.yz (the cosine share
// chosen with u.y, reuseAfterChoice).
SRBF_FN vec3 materialSampleAt(SCENE_PARAM MaterialGpu m, MaterialSampling ms, vec3 u) {
    if (m.kind == kMaterialLambert) return sampleCosineHemisphere(vec2(u.y, u.z));
    if (u.y < m.cosineShare) return sampleCosineHemisphere(reuseAfterChoice(vec2(u.y, u.z), 0.0f, m.cosineShare));
    vec2 p = reuseAfterChoice(vec2(u.y, u.z), m.cosineShare, 1.0f);
    float pdfUv;
#if SRBF_RGL
    if (m.kind == kMaterialRgl) return rglSample(SCENE_RGL ms.offset, ms.wo, p, pdfUv);
#endif
    vec2 uv = distSample(SCENE_DIST ms.offset, kBrdfPhiBins, kBrdfThetaBins, p, pdfUv);
    float phi = kTwoPi * uv.x + ms.phiO;
    float theta = 0.5f * kPi * uv.y;
    float st = sin(theta);
    return vec3(st * cos(phi), st * sin(phi), cos(theta));
}

SRBF_FN vec3 materialSample(SCENE_PARAM MaterialGpu m, vec3 wo, vec3 u) {
    return materialSampleAt(SCENE_ARG m, materialSampling(m, wo), u);
}

SRBF_END

#endif
