// Resampled importance sampling of the unshadowed product (Talbot et al. 2005), and the BRDF
// technique it shares with mis: the material's table or its fitted SRBF lobes.
#ifndef SRBF_RIS_GLSL
#define SRBF_RIS_GLSL
#include "env.glsl"
#include "brdf_technique.glsl"
#include "rng.glsl"
#include "sampling.glsl"
#include "scene.glsl"
#include "sg.glsl"

SRBF_BEGIN

// MIS weight of a sample drawn with density pdfA when the other technique has density pdfB
// (Veach's balance or power heuristic, one sample per technique).
// Written with r = pdfB / pdfA so that squares of large pdfs (suns) cannot overflow.
SRBF_FN float misWeight(uint heuristic, float pdfA, float pdfB) {
    if (!(pdfA > 0.0f)) return 0.0f;
    float r = pdfB / pdfA;
    return heuristic == kHeuristicPower ? 1.0f / (1.0f + r * r) : 1.0f / (1.0f + r);
}

// What a shading point's RIS needs: its BRDF technique (the BRDF half of the candidates) and
// its target; or, in mis mode, that it is mis (risSample).
struct RisShading {
    SurfacePoint s;
    BrdfShading b;
    uint envCompensated;  // of the K/2 env candidates, how many come from the compensated distributions
    uint target;          // kRisTarget*
    bool mis;             // mis mode: one env and one BRDF sample, both kept, MIS-weighted
    uint heuristic;       // mis mode's kHeuristic*
};

SRBF_FN RisShading risShading(SCENE_PARAM SurfacePoint s, MaterialGpu m, vec3 wo, uint target, uint proposal,
                              uint envLobes, uint envCompensated, bool mis, uint heuristic) {
    RisShading r;
    r.s = s;
    r.envCompensated = envCompensated;
    r.mis = mis;
    r.heuristic = heuristic;
#ifdef SRBF_RIS_TARGET
    // A kernel of one target (render_ris.comp; renderer.cpp runs it only with that target): a
    // constant, so that the other targets' code, which lavapipe would run under a mask, drops out.
    r.target = SRBF_RIS_TARGET;
#else
    r.target = target;
    // A Lambert's table target (L x cos) is already the exact unshadowed product: no lobes.
    if (target == kRisTargetSrbf && !(m.kind != kMaterialLambert && m.lobeBins != 0u)) r.target = kRisTargetTable;
#endif
#ifdef SRBF_RIS_PROPOSAL
    // A kernel of one proposal (render_srbf_ris.comp): brdfShading sets the table for a Lambert,
    // whose lobe proposal (no lobes: the cosine) is the same sampler.
    r.b = brdfShading(SCENE_ARG m, wo, SRBF_RIS_PROPOSAL, r.target == kRisTargetSrbf, envLobes);
    r.b.proposal = SRBF_RIS_PROPOSAL;
#else
    r.b = brdfShading(SCENE_ARG m, wo, proposal, r.target == kRisTargetSrbf, envLobes);
#endif
    return r;
}

// The reservoir of kMethodRis: two candidates kept by systematic resampling, their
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
    vec2 u;  // the uniforms of the two picks (risPickUniforms), rescaled after every candidate (risKeep)
};

// Offers candidate direction wi (world), with the env radiance L and the env pdfs there (full,
// compensated), to the reservoir. `counts` are the numbers of candidates from
// the full env distributions, the compensated ones and the BRDF proposal, so that the
// candidates' density is their count-weighted sum (the balance heuristic over the techniques).
// In mis mode the candidate is not resampled: the env sample (fromEnv) takes the first slot, the
// BRDF sample the second, each with target = its pdf / its MIS weight, so that with weightSum 2
// risSample's mean over the two slots is mis's sum of the two weighted samples.
SRBF_FN void risOffer(SCENE_PARAM RisShading r, vec3 counts, bool fromEnv, vec3 wi, vec3 L, vec2 pdfE,
                      INOUT(RisReservoir) res) {
    vec3 wiL = frameToLocal(r.s.ns, wi);
    if (!(wiL.z > 0.0f) || !(dot(wi, r.s.ng) > 0.0f)) return;
    vec2 partsB;
    float lobes = 0.0f;
    float pdfB;
    if (r.b.proposal == kRisProposalSrbf) {
        lobes = brdfLobes(SCENE_ARG r.b, wiL);
        partsB = vec2(0.0f, pdfCosineHemisphere(wiL.z));
        pdfB = pdfBrdfLobes(r.b, lobes, partsB.y);
    } else {
        partsB = materialPdfParts(SCENE_ARG r.b.m, r.b.ms, wiL);
        pdfB = materialPdfMix(r.b.m, partsB);
        if (r.target == kRisTargetSrbf) lobes = brdfLobes(SCENE_ARG r.b, wiL);
    }
    float source = counts.x * pdfE.x + counts.y * pdfE.y + counts.z * pdfB;
    if (!(source > 0.0f)) return;
    vec3 value = L;
    float t;
    if (r.target == kRisTargetTrue) {
        value = materialEval(SCENE_ARG r.b.m, wiL, r.b.wo) * wiL.z * L;
        t = luminance(value);
    } else if (r.target == kRisTargetSrbf) {
        t = luminance(L) * (lobes + kRisDefensive * r.b.lobeAlbedo * partsB.y);
    } else {
        // The table's rho cos alone: its cosine share keeps sampling safe but, as a target,
        // would rank a sun far from the BRDF's peak far above its true weight.
        t = luminance(L) * (partsB.x + kRisDefensive * partsB.y);
    }
    if (!(t > 0.0f)) return;
    if (r.mis) {
        float pdfEnv = r.envCompensated != 0u ? pdfE.y : pdfE.x;
        float own = fromEnv ? pdfEnv : pdfB;
        float weight = misWeight(r.heuristic, own, fromEnv ? pdfB : pdfEnv);
        if (!(weight > 0.0f)) return;
        if (fromEnv) {
            res.wi = wi;
            res.value = value;
            res.target = own / weight;
        } else {
            res.wi2 = wi;
            res.value2 = value;
            res.target2 = own / weight;
        }
        return;
    }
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
        value *= materialEval(SCENE_ARG r.b.m, wiL, r.b.wo) * wiL.z;
    }
    return value * (weightSum / target);
}

// One kMethodRis sample: `candidates` (even) directions, alternately from env and BRDF
// sampling, `picks` (1 or 2) of them kept in proportion to their resampling weights (two by
// systematic resampling, risPickUniforms), one shadow ray each. Returns the mean over the picks of f cos L V / target x
// weightSum (0 if no candidate has a positive target): unbiased for any target positive
// wherever f cos L is. A BRDF evaluation per pick (the true target evaluates one per candidate
// instead). A second pick shares the candidates' cost and halves the choice's own variance,
// and in partial shadow a second chance to pass the occluders.
// In mis mode (r.mis) it is mis instead: the first pair of candidates, both kept (risOffer).
// Being the same code, not a branch of its own, matters on lavapipe, which runs both sides of
// every branch under a mask: a separate mis path cost every sample of srbf's kernel (README).
SRBF_FN vec3 risSample(SCENE_PARAM RisShading r, uint envCount, uint candidates, uint picks, SampleStream stream) {
    RisReservoir res;
    res.wi = res.wi2 = vec3(0.0f, 0.0f, 1.0f);
    res.value = res.value2 = vec3(0.0f);
    res.target = res.target2 = 1.0f;
    res.weightSum = 0.0f;
    res.u = risPickUniforms(sample2D(stream, kDimRisPicks).x);
    uint halfK = r.mis ? 1u : candidates / 2u;
    uint compensated = min(r.envCompensated, halfK);
    vec3 counts = vec3(float(halfK - compensated), float(compensated), float(halfK));
    for (uint j = 0u; j < halfK; ++j) {
        // Pair 0 draws from the env and BRDF dimensions, which kSamplerSobolJoint stratifies
        // with the pixel position; the others from their own.
        uint dimA = j == 0u ? kDimEnv : kDimRisFirst + 2u * (j - 1u);
        vec3 a = sample3D(stream, dimA);
        vec3 b = sample3D(stream, j == 0u ? kDimBrdf : dimA + 1u);
        vec3 wE;
        vec3 L;
        vec2 pdfE;
        if (sampleEnvRadiance(SCENE_ARG envCount, j < compensated, a, wE, L, pdfE))
            risOffer(SCENE_ARG r, counts, true, wE, L, pdfE, res);
        vec3 wB = frameToWorld(r.s.ns, sampleBrdf(SCENE_ARG r.b, b));
        L = envRadiancePdfs(SCENE_ARG envCount, wB, pdfE);
        risOffer(SCENE_ARG r, counts, false, wB, L, pdfE, res);
    }
    if (r.mis) {
        res.weightSum = 2.0f;
        picks = 2u;
    }
    if (!(res.weightSum > 0.0f)) return vec3(0.0f);
    vec3 result = risContribution(SCENE_ARG r, res.wi, res.value, res.target, res.weightSum);
    if (picks < 2u) return result;
    return 0.5f * (result + risContribution(SCENE_ARG r, res.wi2, res.value2, res.target2, res.weightSum));
}

SRBF_END

#endif
