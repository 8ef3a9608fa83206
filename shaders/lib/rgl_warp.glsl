// RGL measured BSDFs (Dupuy and Jakob 2018; io/rgl_bsdf.h) through the file's own
// parameterisation, on the GPU and the CPU alike (io::RglBsdf in float):
//   - rglEval: f = S(R^-1(u_m)) D(u_m) / (4 sigma(u_o) cos theta_i), the file's reflectance S
//     (`rgb`) looked up at the half vector's preimage under the VNDF warp R;
//   - rglSample: a 2D uniform point warped by the `luminance` distribution, then by R to a half
//     vector, which wo is reflected about;
//   - rglPdf: the exact solid-angle density of that map, so that the pair can be mixed and
//     MIS-weighted like any other technique.
//
// `vndf` and `luminance` are io::Warp2D distributions: values at the nodes of a regular nx x ny
// grid on [0,1]^2 (x fastest), bilinear in between, normalised per slice, with a marginal (ny
// values per slice) and a conditional (nx x ny values per slice, cumulative along x) table;
// slices are conditioned on (phi_o, theta_o) and interpolated linearly between the file's phi_i
// and theta_i. `rgb` has the same slices, three channels each; `ndf` and `sigma` are single
// bilinear tables.
//
// The data of every RGL material lies in one float array (PreparedScene::rgl), a block per
// material at `base` (MaterialGpu.rglOffset): kRglHeaderSize words, then the arrays. The header
// words are counts and offsets held as float values (exact: a block is below kRglMaxBlock
// floats; bit patterns could be flushed as denormals), offsets counted from the block's start:
//   kRglPhiCount, kRglThetaCount   the parameter grid's sizes (phi_i: 1 or 2, theta_i: >= 1)
//   kRglPhiAt, kRglThetaAt         where their values are
//   kRglVndf, kRglLuminance        each warp: nx, ny, then where its data, marginal and
//                                  conditional tables are (5 words)
//   kRglRgb, kRglNdf, kRglSigma    each table: nx, ny, where its data is (3 words)
// Slice k = iPhi * thetaCount + iTheta (rgb: 3 k + channel); a table's slice k starts at k x
// its slice size.
//
// The array is read through RGL_FETCH(i):
//   C++:  the functions take a leading `const float* rgl` (RGL_PARAM);
//   GLSL: the includer defines RGL_FETCH(i) before including (an R32F texel buffer read).
// Directions are unit vectors in the local shading frame (z = normal), pointing away.
#ifndef SRBF_RGL_WARP_GLSL
#define SRBF_RGL_WARP_GLSL
#include "common.glsl"

#ifdef __cplusplus
#define RGL_PARAM const float *rgl,
#define RGL_ARG rgl,
#define RGL_FETCH(i) rgl[i]
#else
#define RGL_PARAM
#define RGL_ARG
#endif
#define RGL_UINT(i) uint(RGL_FETCH(i))

SRBF_BEGIN

#ifdef __cplusplus
using std::floor;
#endif

const uint kRglPhiCount = 0u;
const uint kRglThetaCount = 1u;
const uint kRglPhiAt = 2u;
const uint kRglThetaAt = 3u;
const uint kRglVndf = 4u;
const uint kRglLuminance = 9u;
const uint kRglRgb = 14u;
const uint kRglNdf = 17u;
const uint kRglSigma = 20u;
const uint kRglHeaderSize = 23u;
const uint kRglMaxBlock = 16777216u;  // 2^24: every integer below it is a float

// One warp of a block, with absolute offsets.
struct RglWarp {
    uint nx;
    uint ny;
    uint data;
    uint marginal;
    uint conditional;
};

// The parameter slices around (phi_o, theta_o): count (1, 2 or 4) slices with their weights.
struct RglSlices {
    uvec4 slice;
    vec4 weight;
    uint count;
};

SRBF_FN RglWarp rglWarp(RGL_PARAM uint base, uint header) {
    RglWarp w;
    w.nx = RGL_UINT(base + header);
    w.ny = RGL_UINT(base + header + 1u);
    w.data = base + RGL_UINT(base + header + 2u);
    w.marginal = base + RGL_UINT(base + header + 3u);
    w.conditional = base + RGL_UINT(base + header + 4u);
    return w;
}

// The t in [0, 1] where the integral of the linear density a0 (1 - t) + a1 t from 0 reaches s
// (the root of a0 t + (a1 - a0) t^2 / 2 = s in the form without cancellation).
SRBF_FN float rglSolveLinear(float a0, float a1, float s) {
    float d = a0 + sqrt(max(0.0f, a0 * a0 + 2.0f * s * (a1 - a0)));
    return d > 0.0f ? clamp(2.0f * s / d, 0.0f, 1.0f) : 0.0f;
}

// p clamped to [0, 1], NaN to 0, before it becomes a cell index.
SRBF_FN float rglUnitClamp(float p) { return p >= 0.0f ? min(p, 1.0f) : 0.0f; }

// Splits each slice of s between parameter nodes i and i + 1 (stride apart in the slice index),
// with weight w1 on i + 1.
SRBF_FN void rglSplit(INOUT(RglSlices) s, uint stride, uint i, float w1) {
    for (uint c = 0u; c < s.count; ++c) {
        s.slice[c + s.count] = s.slice[c] + stride * (i + 1u);
        s.weight[c + s.count] = s.weight[c] * w1;
        s.slice[c] += stride * i;
        s.weight[c] *= 1.0f - w1;
    }
    s.count *= 2u;
}

// The node interval [i, i + 1] of n > 1 increasing values at `at` that holds p (the ends extend
// outwards), and the weight of node i + 1, clamped to [0, 1].
SRBF_FN float rglParamWeight(RGL_PARAM uint at, uint n, float p, OUT(uint) i) {
    uint lo = 0u;
    uint hi = n - 1u;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) / 2u;
        if (RGL_FETCH(at + mid) <= p) lo = mid;
        else hi = mid;
    }
    i = min(lo, n - 2u);
    float v0 = RGL_FETCH(at + i);
    return clamp((p - v0) / (RGL_FETCH(at + i + 1u) - v0), 0.0f, 1.0f);
}

SRBF_FN RglSlices rglSlices(RGL_PARAM uint base, float phiO, float thetaO) {
    RglSlices s;
    s.slice = uvec4(0u);
    s.weight = vec4(1.0f, 0.0f, 0.0f, 0.0f);
    s.count = 1u;
    uint nPhi = RGL_UINT(base + kRglPhiCount);
    uint nTheta = RGL_UINT(base + kRglThetaCount);
    uint i;
    if (nPhi > 1u) {
        float w1 = rglParamWeight(RGL_ARG base + RGL_UINT(base + kRglPhiAt), nPhi, phiO, i);
        rglSplit(s, nTheta, i, w1);
    }
    if (nTheta > 1u) {
        float w1 = rglParamWeight(RGL_ARG base + RGL_UINT(base + kRglThetaAt), nTheta, thetaO, i);
        rglSplit(s, 1u, i, w1);
    }
    return s;
}

// Entry `at` of a table whose slices are sliceSize long, interpolated between the slices.
SRBF_FN float rglLookup(RGL_PARAM RglSlices s, uint table, uint sliceSize, uint at) {
    float v = 0.0f;
    for (uint c = 0u; c < s.count; ++c) v += s.weight[c] * RGL_FETCH(table + s.slice[c] * sliceSize + at);
    return v;
}

// Entry `at` of a table (nx x ny nodes per slice) interpolated between the slices and between
// its row and the next (weight ty on the next).
SRBF_FN float rglRowLerp(RGL_PARAM RglSlices s, uint table, uint nx, uint ny, uint at, float ty) {
    return (1.0f - ty) * rglLookup(RGL_ARG s, table, nx * ny, at) + ty * rglLookup(RGL_ARG s, table, nx * ny, at + nx);
}

// The bilinear value at p of a table of nx x ny nodes per slice, interpolated between the slices.
SRBF_FN float rglBilinear(RGL_PARAM RglSlices s, uint table, uint nx, uint ny, vec2 p) {
    float x = rglUnitClamp(p.x) * float(nx - 1u);
    float y = rglUnitClamp(p.y) * float(ny - 1u);
    uint col = min(uint(x), nx - 2u);
    uint row = min(uint(y), ny - 2u);
    float tx = x - float(col);
    float ty = y - float(row);
    uint at = row * nx + col;
    return (1.0f - tx) * rglRowLerp(RGL_ARG s, table, nx, ny, at, ty) + tx * rglRowLerp(RGL_ARG s, table, nx, ny, at + 1u, ty);
}

// A table of the block that is not conditioned on wo (ndf, sigma) at p.
SRBF_FN float rglTableEval(RGL_PARAM uint base, uint header, vec2 p) {
    RglSlices one;
    one.slice = uvec4(0u);
    one.weight = vec4(1.0f, 0.0f, 0.0f, 0.0f);
    one.count = 1u;
    return rglBilinear(RGL_ARG one, base + RGL_UINT(base + header + 2u), RGL_UINT(base + header), RGL_UINT(base + header + 1u), p);
}

// A warp's density on [0,1]^2 at p.
SRBF_FN float rglWarpEval(RGL_PARAM RglWarp w, RglSlices s, vec2 p) {
    return rglBilinear(RGL_ARG s, w.data, w.nx, w.ny, p) * float(w.nx - 1u) * float(w.ny - 1u);
}

// Warps the uniform point u to p on [0,1]^2; pdf: p's density (Warp2D::sample).
SRBF_FN vec2 rglWarpSample(RGL_PARAM RglWarp w, RglSlices s, vec2 u, OUT(float) pdf) {
    u = clamp(u, vec2(0.0f), vec2(0.99999994f));
    // The row, from the marginal cdf; then the position in it, where the row totals vary linearly.
    uint lo = 0u;
    uint hi = w.ny - 1u;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) / 2u;
        if (rglLookup(RGL_ARG s, w.marginal, w.ny, mid) < u.y) lo = mid;
        else hi = mid;
    }
    uint row = min(lo, w.ny - 2u);
    uint rowAt = row * w.nx;
    float r0 = rglLookup(RGL_ARG s, w.conditional, w.nx * w.ny, rowAt + w.nx - 1u);
    float r1 = rglLookup(RGL_ARG s, w.conditional, w.nx * w.ny, rowAt + 2u * w.nx - 1u);
    float ty = rglSolveLinear(r0, r1, u.y - rglLookup(RGL_ARG s, w.marginal, w.ny, row));
    // The column, from the conditional cdf interpolated at that position.
    float target = u.x * ((1.0f - ty) * r0 + ty * r1);
    lo = 0u;
    hi = w.nx - 1u;
    while (hi - lo > 1u) {
        uint mid = (lo + hi) / 2u;
        if (rglRowLerp(RGL_ARG s, w.conditional, w.nx, w.ny, rowAt + mid, ty) < target) lo = mid;
        else hi = mid;
    }
    uint at = rowAt + min(lo, w.nx - 2u);
    float c0 = rglRowLerp(RGL_ARG s, w.data, w.nx, w.ny, at, ty);
    float c1 = rglRowLerp(RGL_ARG s, w.data, w.nx, w.ny, at + 1u, ty);
    float tx = rglSolveLinear(c0, c1, target - rglRowLerp(RGL_ARG s, w.conditional, w.nx, w.ny, at, ty));
    pdf = ((1.0f - tx) * c0 + tx * c1) * float(w.nx - 1u) * float(w.ny - 1u);
    return vec2((float(at - rowAt) + tx) / float(w.nx - 1u), (float(row) + ty) / float(w.ny - 1u));
}

// The uniform point that rglWarpSample maps to p; pdf: p's density (Warp2D::invert).
SRBF_FN vec2 rglWarpInvert(RGL_PARAM RglWarp w, RglSlices s, vec2 p, OUT(float) pdf) {
    float x = rglUnitClamp(p.x) * float(w.nx - 1u);
    float y = rglUnitClamp(p.y) * float(w.ny - 1u);
    uint col = min(uint(x), w.nx - 2u);
    uint row = min(uint(y), w.ny - 2u);
    float tx = x - float(col);
    float ty = y - float(row);
    uint rowAt = row * w.nx;
    uint at = rowAt + col;
    float c0 = rglRowLerp(RGL_ARG s, w.data, w.nx, w.ny, at, ty);
    float c1 = rglRowLerp(RGL_ARG s, w.data, w.nx, w.ny, at + 1u, ty);
    float r0 = rglLookup(RGL_ARG s, w.conditional, w.nx * w.ny, rowAt + w.nx - 1u);
    float r1 = rglLookup(RGL_ARG s, w.conditional, w.nx * w.ny, rowAt + 2u * w.nx - 1u);
    float rowTotal = (1.0f - ty) * r0 + ty * r1;
    float ux = tx * (c0 + 0.5f * tx * (c1 - c0)) + rglRowLerp(RGL_ARG s, w.conditional, w.nx, w.ny, at, ty);
    ux = rowTotal > 0.0f ? ux / rowTotal : 0.0f;
    float uy = ty * (r0 + 0.5f * ty * (r1 - r0)) + rglLookup(RGL_ARG s, w.marginal, w.ny, row);
    pdf = ((1.0f - tx) * c0 + tx * c1) * float(w.nx - 1u) * float(w.ny - 1u);
    return vec2(ux, uy);
}

// d omega_m / d u of the half vector's unit-square coordinates u = (sqrt(theta_m 2/pi),
// (phi_m - phi_o) / 2 pi + 1/2) is 2 pi^2 u.x sin(theta_m); kept from 0 at the pole as the CPU does.
SRBF_FN float rglHalfJacobian(float ux, float sinThetaM) { return max(2.0f * kPi * kPi * ux * sinThetaM, 1.0e-6f); }

// Samples wi for wo (above the horizon) from the uniform point u; pdf is the sample's
// solid-angle density, 0 where the half vector reflects wo below the horizon (wi.z <= 0 then:
// no sample).
SRBF_FN vec3 rglSample(RGL_PARAM uint base, vec3 wo, vec2 u, OUT(float) pdf) {
    float phiO = atan(wo.y, wo.x);
    RglSlices s = rglSlices(RGL_ARG base, phiO, atan(length(vec2(wo.x, wo.y)), wo.z));
    float pdfL;
    float pdfV;
    vec2 l = rglWarpSample(RGL_ARG rglWarp(RGL_ARG base, kRglLuminance), s, u, pdfL);
    vec2 v = rglWarpSample(RGL_ARG rglWarp(RGL_ARG base, kRglVndf), s, l, pdfV);
    float thetaM = v.x * v.x * (0.5f * kPi);
    float phiM = (2.0f * v.y - 1.0f) * kPi + phiO;
    float sinThetaM = sin(thetaM);
    vec3 wm = vec3(sinThetaM * cos(phiM), sinThetaM * sin(phiM), cos(thetaM));
    float cosOM = dot(wo, wm);
    vec3 wi = 2.0f * cosOM * wm - wo;
    bool ok = wi.z > 0.0f && cosOM > 0.0f;
    pdf = ok ? pdfV * pdfL / (4.0f * cosOM * rglHalfJacobian(v.x, sinThetaM)) : 0.0f;
    return ok ? wi : vec3(0.0f, 0.0f, -1.0f);
}

// What rglEval and rglPdf share for (wi, wo), both above the horizon: wo's slices, the half
// vector's unit-square coordinates um, sin theta_m and cos(wo, wm), and um's preimage under the
// VNDF warp with um's VNDF density.
struct RglHalf {
    RglSlices s;
    vec2 um;
    float sinThetaM;
    float cosOM;
    vec2 ui;
    float pdfV;
};

SRBF_FN RglHalf rglHalf(RGL_PARAM uint base, vec3 wo, vec3 wi) {
    RglHalf h;
    vec3 wm = normalize(wi + wo);
    float phiO = atan(wo.y, wo.x);
    h.s = rglSlices(RGL_ARG base, phiO, atan(length(vec2(wo.x, wo.y)), wo.z));
    h.sinThetaM = length(vec2(wm.x, wm.y));
    h.cosOM = dot(wo, wm);
    h.um = vec2(sqrt(atan(h.sinThetaM, wm.z) * (2.0f / kPi)), (atan(wm.y, wm.x) - phiO) * kInvTwoPi + 0.5f);
    h.um.y -= floor(h.um.y);
    h.ui = rglWarpInvert(RGL_ARG rglWarp(RGL_ARG base, kRglVndf), h.s, h.um, h.pdfV);
    return h;
}

// f_r(wi, wo) in 1/sr (io::RglBsdf::eval); 0 unless both are above the horizon.
SRBF_FN vec3 rglEval(RGL_PARAM uint base, vec3 wo, vec3 wi) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return vec3(0.0f);
    RglHalf h = rglHalf(RGL_ARG base, wo, wi);
    uint nx = RGL_UINT(base + kRglRgb);
    uint ny = RGL_UINT(base + kRglRgb + 1u);
    uint rgb = base + RGL_UINT(base + kRglRgb + 2u);
    vec3 f;
    for (uint c = 0u; c < 3u; ++c) {
        RglSlices sc = h.s;
        sc.slice = h.s.slice * 3u + uvec4(c);
        f[c] = max(0.0f, rglBilinear(RGL_ARG sc, rgb, nx, ny, h.ui));
    }
    float thetaO = atan(length(vec2(wo.x, wo.y)), wo.z);
    vec2 uo = vec2(sqrt(thetaO * (2.0f / kPi)), atan(wo.y, wo.x) * kInvTwoPi + 0.5f);
    return f * (rglTableEval(RGL_ARG base, kRglNdf, h.um) / (4.0f * rglTableEval(RGL_ARG base, kRglSigma, uo) * wi.z));
}

// rglSample's solid-angle density at wi, for wo; 0 unless both are above the horizon.
SRBF_FN float rglPdf(RGL_PARAM uint base, vec3 wo, vec3 wi) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return 0.0f;
    RglHalf h = rglHalf(RGL_ARG base, wo, wi);
    float lum = rglWarpEval(RGL_ARG rglWarp(RGL_ARG base, kRglLuminance), h.s, h.ui);
    return h.pdfV * lum / (4.0f * h.cosOM * rglHalfJacobian(h.um.x, h.sinThetaM));
}

SRBF_END

#endif
