// Standard warps with their solid-angle pdfs, shared by GLSL and C++ (Mitsuba's warp.h triads).
#ifndef SRBF_SAMPLING_GLSL
#define SRBF_SAMPLING_GLSL
#include "common.glsl"

SRBF_BEGIN

// Shirley-Chiu concentric map of [0,1)^2 onto the unit disk.
SRBF_FN vec2 sampleConcentricDisk(vec2 u) {
    vec2 o = 2.0f * u - vec2(1.0f);
    if (o.x == 0.0f && o.y == 0.0f) return vec2(0.0f);
    float r;
    float theta;
    if (abs(o.x) > abs(o.y)) {
        r = o.x;
        theta = (kPi / 4.0f) * (o.y / o.x);
    } else {
        r = o.y;
        theta = (kPi / 2.0f) - (kPi / 4.0f) * (o.x / o.y);
    }
    return r * vec2(cos(theta), sin(theta));
}

// Cosine-weighted direction on the hemisphere around +z (Malley's method).
SRBF_FN vec3 sampleCosineHemisphere(vec2 u) {
    vec2 d = sampleConcentricDisk(u);
    float z = sqrt(max(0.0f, 1.0f - dot(d, d)));
    return vec3(d, z);
}

// A discrete choice made with the first coordinate of a stratified 2D point u, where the chosen
// outcome owns [lo, hi) of it: u with x stretched back to [0, 1), so that the points each outcome
// receives stay stratified (a separate uniform would hand each a random subset).
SRBF_FN vec2 reuseAfterChoice(vec2 u, float lo, float hi) {
    return vec2(min((u.x - lo) / (hi - lo), 0.99999994f), u.y);
}

// Streaming resampling (ris.glsl): keeps a candidate of probability p = w / weightSum with the
// uniform u, and rescales u to a fresh uniform given the outcome: one uniform drives the whole
// streaming choice, each candidate owning intervals of it of total length w / sum, so a
// stratified u gives a stratified choice, where a fresh uniform per candidate would not.
SRBF_FN bool risKeep(float p, INOUT(float) u) {
    bool keep = u < p;
    u = keep ? u / p : (u - p) / (1.0f - p);
    u = min(u, 0.99999994f);
    return keep;
}

// The uniforms of two picks from one uniform u: the second is the first shifted by one half
// (systematic sampling of the choice's uniform in two strata). Each pick on its own is chosen
// in proportion to the weights, so their mean stays unbiased, and the two are negatively
// correlated where independent picks are not.
SRBF_FN vec2 risPickUniforms(float u) { return vec2(u, min(fract(u + 0.5f), 0.99999994f)); }

// pdf per steradian of sampleCosineHemisphere, given the cosine with +z.
SRBF_FN float pdfCosineHemisphere(float cosTheta) {
    return cosTheta > 0.0f ? cosTheta * kInvPi : 0.0f;
}

SRBF_END

#endif
