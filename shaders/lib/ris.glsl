// Resampled importance sampling of the unshadowed product (Talbot et al. 2005), and the BRDF
// technique it shares with mis: the material's table or its fitted SRBF lobes.
#ifndef SRBF_RIS_GLSL
#define SRBF_RIS_GLSL
#include "env.glsl"
#include "material.glsl"
#include "products.glsl"
#include "rng.glsl"
#include "scene.glsl"
#include "sg.glsl"

SRBF_BEGIN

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

SRBF_END

#endif
