// The BRDF technique (sampleBrdf / pdfBrdf) of brdf, mis, brdf-srbf, the products technique's
// partner and the RIS candidates: the material's own importance sampling (materialSample: a
// Lambert's cosine, a measured table's rho cos or an RGL file's warps, with a cosine share), or the fitted SRBF rho cos
// lobes of the theta_o bin as a mixture with the material's cosine share (the paper's
// SRBF-based BRDF importance sampling). Directions and pdfs are in the local shading frame.
#ifndef SRBF_BRDF_TECHNIQUE_GLSL
#define SRBF_BRDF_TECHNIQUE_GLSL
#include "material.glsl"
#include "products.glsl"
#include "sampling.glsl"
#include "scene.glsl"
#include "sg.glsl"

SRBF_BEGIN

// What the BRDF technique needs of a shading point, computed once per point.
struct BrdfShading {
    MaterialGpu m;
    vec3 wo;             // local frame
    MaterialSampling ms;
    uint proposal;       // kRisProposalTable (materialSample) or kRisProposalSrbf (the lobes)
    uint lobeFirst;      // the fitted lobes of the theta_o bin of wo (where wanted): first, count
    uint lobeCount;
    float lobeAlbedo;    // their integral over the sphere (luminance); 0 without lobes
};

// The BRDF technique at a point: `proposal`, falling back to the table where the material has
// no fitted lobes (a Lambert's cosine is already its exact density); the bin's lobes are read
// where the proposal or `wantLobes` (a caller's lobe target) needs them.
SRBF_FN BrdfShading brdfShading(SCENE_PARAM MaterialGpu m, vec3 wo, uint proposal, bool wantLobes, uint envLobes) {
    BrdfShading b;
    b.m = m;
    b.wo = wo;
    b.ms = materialSampling(m, wo);
    b.proposal = proposal;
    b.lobeFirst = 0u;
    b.lobeCount = 0u;
    b.lobeAlbedo = 0.0f;
    bool lobes = m.kind != kMaterialLambert && m.lobeBins != 0u;
    if (!lobes) b.proposal = kRisProposalTable;
    if (lobes && (wantLobes || b.proposal == kRisProposalSrbf)) {
        b.lobeFirst = envLobes + m.firstLobe + brdfLobeBin(m.lobeBins, wo) * m.lobesPerBin;
        b.lobeCount = m.lobesPerBin;
        for (uint k = 0u; k < b.lobeCount; ++k) {
            SgLobeGpu l = SCENE_LOBE(b.lobeFirst + k);
            if (l.rgbLogLum.w >= -1.0e29f) b.lobeAlbedo += exp(l.rgbLogLum.w) * sgIntegral(l.axisSharpness.w);
        }
    }
    return b;
}

// The fitted rho cos lobes of the shading point's bin at wiL, as luminance.
SRBF_FN float brdfLobes(SCENE_PARAM BrdfShading b, vec3 wiL) {
    vec3 wr = rotateZ(wiL, -b.ms.phiO);  // into the bin's frame, where phi_o = 0
    float sum = 0.0f;
    for (uint k = 0u; k < b.lobeCount; ++k) {
        SgLobeGpu l = SCENE_LOBE(b.lobeFirst + k);
        sum += exp(l.rgbLogLum.w + l.axisSharpness.w * (dot(wr, vec3(l.axisSharpness)) - 1.0f));
    }
    return sum;
}

// The lobe mixture: each lobe chosen in proportion to its integral over the sphere, then
// sampled exactly, with the material's cosine share; it can sample below the horizon, where
// nothing is added. The choices are made with u.y (reuseAfterChoice), the direction from u.yz.
SRBF_FN vec3 sampleBrdfLobes(SCENE_PARAM BrdfShading b, vec3 u) {
    vec2 p = vec2(u.y, u.z);
    if (p.x < b.m.cosineShare || !(b.lobeAlbedo > 0.0f))
        return sampleCosineHemisphere(b.lobeAlbedo > 0.0f ? reuseAfterChoice(p, 0.0f, b.m.cosineShare) : p);
    p = reuseAfterChoice(p, b.m.cosineShare, 1.0f);
    float pick = p.x * b.lobeAlbedo;
    SgLobeGpu chosen = SCENE_LOBE(b.lobeFirst);
    float lo = 0.0f;
    float hi = 0.0f;
    for (uint k = 0u; k < b.lobeCount; ++k) {
        SgLobeGpu l = SCENE_LOBE(b.lobeFirst + k);
        if (l.rgbLogLum.w < -1.0e29f) continue;
        chosen = l;
        lo = hi;
        hi += exp(l.rgbLogLum.w) * sgIntegral(l.axisSharpness.w);
        if (pick < hi) break;
    }
    if (hi > lo) p = reuseAfterChoice(vec2(pick, p.y), lo, hi);
    return rotateZ(sgSample(vec3(chosen.axisSharpness), chosen.axisSharpness.w, p), b.ms.phiO);
}

// sampleBrdfLobes's solid-angle pdf, given brdfLobes(wiL) and the cosine pdf at wiL.
SRBF_FN float pdfBrdfLobes(BrdfShading b, float lobes, float pdfCos) {
    if (!(b.lobeAlbedo > 0.0f)) return pdfCos;
    return (1.0f - b.m.cosineShare) * lobes / b.lobeAlbedo + b.m.cosineShare * pdfCos;
}

SRBF_FN vec3 sampleBrdf(SCENE_PARAM BrdfShading b, vec3 u) {
    return b.proposal == kRisProposalSrbf ? sampleBrdfLobes(SCENE_ARG b, u) : materialSampleAt(SCENE_ARG b.m, b.ms, u);
}

SRBF_FN float pdfBrdf(SCENE_PARAM BrdfShading b, vec3 wiL) {
    if (b.proposal == kRisProposalSrbf) return pdfBrdfLobes(b, brdfLobes(SCENE_ARG b, wiL), pdfCosineHemisphere(wiL.z));
    return materialPdfAt(SCENE_ARG b.m, b.ms, wiL);
}

SRBF_END

#endif
