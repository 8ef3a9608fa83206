// The environment maps: radiance lookups, and the env technique (sampleEnv / pdfEnv):
// importance sampling of the maps' texel distributions, full or MIS-compensated. A map's
// distributions may be on a coarser grid than its texels (EnvMapGpu.distWidth/distHeight): a
// cell's probability is then spread uniformly in (u, v) over it, and the pdf stays exact.
#ifndef SRBF_ENV_GLSL
#define SRBF_ENV_GLSL
#include "distribution.glsl"
#include "latlong.glsl"
#include "sampling.glsl"
#include "scene.glsl"

SRBF_BEGIN

SRBF_FN vec3 envToMap(EnvMapGpu e, vec3 w) {
    return vec3(dot(vec3(e.toMap0), w), dot(vec3(e.toMap1), w), dot(vec3(e.toMap2), w));
}

SRBF_FN vec3 envFromMap(EnvMapGpu e, vec3 d) {
    // The rows of toMap are the columns of its inverse (a rotation).
    return d.x * vec3(e.toMap0) + d.y * vec3(e.toMap1) + d.z * vec3(e.toMap2);
}

// The texel (x, y) of map e at lat-long position uv.
SRBF_FN uvec2 envCell(EnvMapGpu e, vec2 uv) {
    return uvec2(min(uint(uv.x * float(e.width)), e.width - 1u), min(uint(uv.y * float(e.height)), e.height - 1u));
}

// The cell of map e's sampling distributions (distWidth x distHeight) at position uv.
SRBF_FN uvec2 envDistCell(EnvMapGpu e, vec2 uv) {
    return uvec2(min(uint(uv.x * float(e.distWidth)), e.distWidth - 1u),
                 min(uint(uv.y * float(e.distHeight)), e.distHeight - 1u));
}

// Radiance arriving from direction w (unit, world space): the sum of every map, each looked
// up piecewise-constant (nearest texel), which is what env importance sampling integrates.
SRBF_FN vec3 envRadiance(SCENE_PARAM uint count, vec3 w) {
    vec3 radiance = vec3(0.0f);
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        vec2 uv = directionToLatlong(envToMap(e, w));
        uvec2 c = envCell(e, uv);
        radiance += e.radianceScale * vec3(SCENE_ENV_TEXEL(e.firstTexel + c.y * e.width + c.x));
    }
    return radiance;
}

// The offset of a map's sampling distribution: proportional to luminance x solid angle, or
// (compensated, for MIS with BRDF sampling; Karlik et al. 2019, as pbrt-v4) to
// max(0, luminance - its mean) x solid angle, which leaves the dim texels to the BRDF samples.
SRBF_FN uint envDistOffset(EnvMapGpu e, bool compensated) { return compensated ? e.compensatedDistOffset : e.distOffset; }

// Solid-angle pdf of sampleEnv for direction w: the mixture over maps of
// P(map) * p_map(u, v) / (2 pi^2 sin theta), theta that of w in the map's frame.
SRBF_FN float pdfEnv(SCENE_PARAM uint count, bool compensated, vec3 w) {
    float pdf = 0.0f;
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (e.choiceProbability <= 0.0f) continue;
        vec3 d = envToMap(e, w);
        float sinTheta = sqrt(d.x * d.x + d.z * d.z);
        if (sinTheta <= 0.0f) continue;
        vec2 uv = directionToLatlong(d);
        uvec2 c = envDistCell(e, uv);
        float pdfUv = distPdfCell(SCENE_DIST envDistOffset(e, compensated), e.distWidth, e.distHeight, c.x, c.y);
        pdf += e.choiceProbability * latlongPdfToSolidAngle(pdfUv, sinTheta);
    }
    return pdf;
}

// Map e's radiance and both pdfs (x: full distributions, y: compensated) at direction w,
// added to `pdfs`.
SRBF_FN vec3 envMapRadiancePdfs(SCENE_PARAM EnvMapGpu e, vec3 w, INOUT(vec2) pdfs) {
    vec3 d = envToMap(e, w);
    vec2 uv = directionToLatlong(d);
    uvec2 c = envCell(e, uv);
    float sinTheta = sqrt(d.x * d.x + d.z * d.z);
    if (e.choiceProbability > 0.0f && sinTheta > 0.0f) {
        uvec2 cd = envDistCell(e, uv);
        vec2 pdfUv = vec2(distPdfCell(SCENE_DIST e.distOffset, e.distWidth, e.distHeight, cd.x, cd.y),
                          distPdfCell(SCENE_DIST e.compensatedDistOffset, e.distWidth, e.distHeight, cd.x, cd.y));
        pdfs += e.choiceProbability * vec2(latlongPdfToSolidAngle(pdfUv.x, sinTheta), latlongPdfToSolidAngle(pdfUv.y, sinTheta));
    }
    return e.radianceScale * vec3(SCENE_ENV_TEXEL(e.firstTexel + c.y * e.width + c.x));
}

// envRadiance and pdfEnv of one direction, sharing each map's lookup (the RIS candidates need
// both): pdfs.x is the full distributions' pdf, pdfs.y the compensated ones'.
SRBF_FN vec3 envRadiancePdfs(SCENE_PARAM uint count, vec3 w, OUT(vec2) pdfs) {
    vec3 radiance = vec3(0.0f);
    pdfs = vec2(0.0f);
    for (uint m = 0u; m < count; ++m) radiance += envMapRadiancePdfs(SCENE_ARG SCENE_ENVMAP(m), w, pdfs);
    return radiance;
}

// The map whose share of [0, 1) (its power over the maps') holds u, or count if none can be
// sampled (all black). Only the choice is in the loop over the maps: lavapipe would run a draw
// inside it once per map, under a mask.
SRBF_FN uint envChoose(SCENE_PARAM uint count, float u) {
    uint chosen = count;
    for (uint m = 0u; m < count; ++m) {
        EnvMapGpu e = SCENE_ENVMAP(m);
        if (u >= e.choiceLo && u < e.choiceHi) chosen = m;
    }
    return chosen;
}

// A direction in map e, chosen by envChoose with u.y, from the stratified point u.yz
// (reuseAfterChoice), and its place uv in the map with the density pdfUv there.
SRBF_FN vec3 envSampleMap(SCENE_PARAM EnvMapGpu e, bool compensated, vec3 u, OUT(vec2) uv, OUT(float) pdfUv) {
    uv = distSample(SCENE_DIST envDistOffset(e, compensated), e.distWidth, e.distHeight,
                    reuseAfterChoice(vec2(u.y, u.z), e.choiceLo, e.choiceHi), pdfUv);
    return envFromMap(e, latlongToDirection(uv));
}

// Picks a map by u.y (proportional to its power), then a direction inside it by u.yz.
// Returns false when no map can be chosen (wi is then (0, 1, 0)). Its pdf is pdfEnv's.
SRBF_FN bool sampleEnvDirection(SCENE_PARAM uint count, bool compensated, vec3 u, OUT(vec3) wi) {
    wi = vec3(0.0f, 1.0f, 0.0f);
    uint m = envChoose(SCENE_ARG count, u.y);
    if (m == count) return false;
    vec2 uv;
    float pdfUv;
    wi = envSampleMap(SCENE_ARG SCENE_ENVMAP(m), compensated, u, uv, pdfUv);
    return true;
}

// sampleEnvDirection (from the compensated distributions or the full ones) with the radiance
// and both pdfs there (envRadiancePdfs): the chosen map's are read off the sampled cell, without
// a second lookup (the same values but where a direction on a cell edge rounds into the
// neighbour, a set of measure zero), the other maps' looked up.
SRBF_FN bool sampleEnvRadiance(SCENE_PARAM uint count, bool compensated, vec3 u, OUT(vec3) wi, OUT(vec3) L,
                               OUT(vec2) pdfs) {
    wi = vec3(0.0f, 1.0f, 0.0f);
    L = vec3(0.0f);
    pdfs = vec2(0.0f);
    uint chosen = envChoose(SCENE_ARG count, u.y);
    if (chosen == count) return false;
    EnvMapGpu e = SCENE_ENVMAP(chosen);
    vec2 uv;
    float pdfUv;
    wi = envSampleMap(SCENE_ARG e, compensated, u, uv, pdfUv);
    uvec2 c = envCell(e, uv);
    L = e.radianceScale * vec3(SCENE_ENV_TEXEL(e.firstTexel + c.y * e.width + c.x));
    uvec2 cd = envDistCell(e, uv);
    float other = distPdfCell(SCENE_DIST envDistOffset(e, !compensated), e.distWidth, e.distHeight, cd.x, cd.y);
    float sinTheta = sin(kPi * uv.y);
    if (sinTheta > 0.0f) {
        vec2 pdfsUv = compensated ? vec2(other, pdfUv) : vec2(pdfUv, other);
        pdfs = e.choiceProbability * vec2(latlongPdfToSolidAngle(pdfsUv.x, sinTheta), latlongPdfToSolidAngle(pdfsUv.y, sinTheta));
    }
    for (uint m = 0u; m < count; ++m)
        if (m != chosen) L += envMapRadiancePdfs(SCENE_ARG SCENE_ENVMAP(m), wi, pdfs);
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

SRBF_END

#endif
