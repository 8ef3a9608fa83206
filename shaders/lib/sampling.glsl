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

// pdf per steradian of sampleCosineHemisphere, given the cosine with +z.
SRBF_FN float pdfCosineHemisphere(float cosTheta) {
    return cosTheta > 0.0f ? cosTheta * kInvPi : 0.0f;
}

SRBF_END

#endif
