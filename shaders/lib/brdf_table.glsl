// Dense isotropic RGB BRDF tables, evaluated by the GPU kernels and the CPU reference alike.
//
// Parameterisation: Rusinkiewicz's half/difference angles (theta_h, theta_d, phi_d) in MERL's
// layout (Matusik et al. 2003): cell (ih, id, ip) is texel ((ih * nThetaD + id) * nPhiD + ip),
// phi_d fastest, with
//   ih = floor(sqrt(theta_h / (pi/2)) * nThetaH)   (non-linear: dense near the specular peak)
//   id = floor(theta_d / (pi/2) * nThetaD)
//   ip = floor(phi_d / pi * nPhiD), phi_d folded into [0, pi] by reciprocity (phi_d + pi
//        is the same configuration with wi and wo swapped)
// each clamped to the table. A cell's value belongs to its centre (index + 0.5 in each of these
// coordinates): tables made from a model are evaluated there, and MERL's bins are read the same
// way. A texel is three floats (RGB, 1/sr). A negative channel marks missing data (MERL's
// convention). MERL's own files are 90 x 90 x 180; makeLambert uses a single cell.
//
// Two lookups (BrdfTableDesc.lookup):
//   - kBrdfLookupNearest: the cell's value (nearest bin, as MERL's reference reader does); a
//     missing cell evaluates to 0.
//   - kBrdfLookupLinear: trilinear interpolation between the 8 cell centres around the point in
//     (ih, id, ip) coordinates, clamped at the ends of theta_h and theta_d and periodic in phi_d
//     (period pi, by reciprocity). Missing corners are left out and the others' weights
//     renormalised (0 where all 8 are missing), so that the grazing cells next to the horizon
//     keep the measured values instead of fading towards 0.
//
// The texels are read through brdfTableFetch(index), where index counts texels (not floats)
// from the start of the buffer that holds every table (BrdfTableDesc.base is this table's
// first texel):
//   - C++:  the functions take a leading std::span<const float> (interleaved RGB) and read it;
//           call brdfTableEval(span, desc, wi, wo).
//   - GLSL: the including file defines `vec3 brdfTableFetch(uint index)` BEFORE including this
//           header (from a storage buffer, a texel buffer, ...); call brdfTableEval(desc, wi, wo).
// SRBF_BRDF_TABLE_PARAM / SRBF_BRDF_TABLE_ARG / SRBF_BRDF_TABLE_FETCH hide the difference.
//
// Directions are unit vectors in the local shading frame (z = normal), both pointing away from
// the surface.
#ifndef SRBF_BRDF_TABLE_GLSL
#define SRBF_BRDF_TABLE_GLSL
#include "common.glsl"

#ifdef __cplusplus
#include <span>
#endif

SRBF_BEGIN

#ifdef __cplusplus
using std::floor;
#endif

const float kBrdfHalfPi = 1.57079632679489661923f;

const uint kBrdfLookupNearest = 0u;
const uint kBrdfLookupLinear = 1u;

// One table inside the shared texel buffer, and how it is looked up.
struct BrdfTableDesc {
    uint nThetaH;
    uint nThetaD;
    uint nPhiD;
    uint base;    // index of the table's first texel in the buffer
    uint lookup;  // kBrdfLookup*
};

#ifdef __cplusplus
SRBF_FN vec3 brdfTableFetch(std::span<const float> table, uint index) {
    return vec3(table[3u * index], table[3u * index + 1u], table[3u * index + 2u]);
}
#define SRBF_BRDF_TABLE_PARAM std::span<const float> brdfTableTexels,
#define SRBF_BRDF_TABLE_ARG brdfTableTexels,
#define SRBF_BRDF_TABLE_FETCH(i) brdfTableFetch(brdfTableTexels, i)
#else
#define SRBF_BRDF_TABLE_PARAM
#define SRBF_BRDF_TABLE_ARG
#define SRBF_BRDF_TABLE_FETCH(i) brdfTableFetch(i)
#endif

SRBF_FN uint brdfTableCellCount(BrdfTableDesc t) {
    return t.nThetaH * t.nThetaD * t.nPhiD;
}

// (theta_h, theta_d, phi_d) of a pair of directions, phi_d in [-pi, pi]. Requires wi + wo != 0
// (always true when both are above the horizon). No trigonometry for the rotation into the
// half-vector frame: d = R_y(-theta_h) R_z(-phi_h) wi, with the sines and cosines of theta_h
// and phi_h read off h itself (so h == z, where phi_h is undefined, needs no special case
// beyond phi_h = 0).
SRBF_FN vec3 brdfHalfDiffAngles(vec3 wi, vec3 wo) {
    vec3 h = normalize(wi + wo);
    float sinThetaH = length(vec2(h.x, h.y));
    float cosPhiH = 1.0f;
    float sinPhiH = 0.0f;
    if (sinThetaH > 0.0f) {
        cosPhiH = h.x / sinThetaH;
        sinPhiH = h.y / sinThetaH;
    }
    float u = cosPhiH * wi.x + sinPhiH * wi.y;
    vec3 d = vec3(h.z * u - sinThetaH * wi.z, cosPhiH * wi.y - sinPhiH * wi.x,
                  sinThetaH * u + h.z * wi.z);
    float thetaH = atan(sinThetaH, h.z);
    float thetaD = atan(length(vec2(d.x, d.y)), d.z);
    // GLSL leaves atan(0, 0) undefined: wi == wo has no phi_d, call it 0.
    float phiD = (d.x == 0.0f && d.y == 0.0f) ? 0.0f : atan(d.y, d.x);
    return vec3(thetaH, thetaD, phiD);
}

// The inverse, with phi_h = 0: the directions (wi, wo) whose half/difference angles are
// (thetaH, thetaD, phiD). wi = R_y(theta_h) d, wo = reflect wi about h.
SRBF_FN void brdfDirectionsFromHalfDiff(vec3 angles, OUT(vec3) wi, OUT(vec3) wo) {
    float sinThetaD = sin(angles.y);
    vec3 d = vec3(sinThetaD * cos(angles.z), sinThetaD * sin(angles.z), cos(angles.y));
    float c = cos(angles.x);
    float s = sin(angles.x);
    wi = vec3(c * d.x + s * d.z, d.y, c * d.z - s * d.x);
    vec3 h = vec3(s, 0.0f, c);
    wo = 2.0f * dot(wi, h) * h - wi;
}

// Centre of cell (ih, id, ip) in index space, as angles (theta_h, theta_d, phi_d). Tables are
// made by evaluating a model here, so that the nearest-bin lookup is unbiased.
SRBF_FN vec3 brdfTableCellCenter(BrdfTableDesc t, uint ih, uint id, uint ip) {
    float x = (float(ih) + 0.5f) / float(t.nThetaH);
    return vec3(x * x * kBrdfHalfPi, (float(id) + 0.5f) / float(t.nThetaD) * kBrdfHalfPi,
                (float(ip) + 0.5f) / float(t.nPhiD) * kPi);
}

// (theta_h, theta_d, phi_d) in index space: cell (ih, id, ip) spans [ih, ih + 1) x [id, id + 1)
// x [ip, ip + 1); phi_d folded into [0, pi].
SRBF_FN vec3 brdfTableCoords(BrdfTableDesc t, vec3 angles) {
    float phiD = angles.z < 0.0f ? angles.z + kPi : angles.z;
    return vec3(sqrt(max(angles.x, 0.0f) / kBrdfHalfPi) * float(t.nThetaH),
                max(angles.y, 0.0f) / kBrdfHalfPi * float(t.nThetaD), max(phiD, 0.0f) / kPi * float(t.nPhiD));
}

SRBF_FN uint brdfTableCell(BrdfTableDesc t, uint ih, uint id, uint ip) {
    return t.base + (ih * t.nThetaD + id) * t.nPhiD + ip;
}

// Texel index (including t.base) of the cell holding these half/difference angles.
SRBF_FN uint brdfTableIndex(BrdfTableDesc t, vec3 angles) {
    vec3 x = brdfTableCoords(t, angles);
    int ih = clamp(int(floor(x.x)), 0, int(t.nThetaH) - 1);
    int id = clamp(int(floor(x.y)), 0, int(t.nThetaD) - 1);
    int ip = clamp(int(floor(x.z)), 0, int(t.nPhiD) - 1);
    return brdfTableCell(t, uint(ih), uint(id), uint(ip));
}

SRBF_FN bool brdfTexelMissing(vec3 v) {
    return v.x < 0.0f || v.y < 0.0f || v.z < 0.0f;
}

SRBF_FN void brdfLerpCorner(SRBF_BRDF_TABLE_PARAM BrdfTableDesc t, uint ih, uint id, uint ip, float w,
                            INOUT(vec3) sum, INOUT(float) weight) {
    vec3 v = SRBF_BRDF_TABLE_FETCH(brdfTableCell(t, ih, id, ip));
    if (w > 0.0f && !brdfTexelMissing(v)) {
        sum += w * v;
        weight += w;
    }
}

// kBrdfLookupLinear's value at these angles (the header's contract).
SRBF_FN vec3 brdfTableLerp(SRBF_BRDF_TABLE_PARAM BrdfTableDesc t, vec3 angles) {
    vec3 x = brdfTableCoords(t, angles) - vec3(0.5f);
    vec3 lo = floor(x);
    vec3 w = x - lo;
    int nh = int(t.nThetaH);
    int nd = int(t.nThetaD);
    int np = int(t.nPhiD);
    uint h0 = uint(clamp(int(lo.x), 0, nh - 1));
    uint h1 = uint(clamp(int(lo.x) + 1, 0, nh - 1));
    uint d0 = uint(clamp(int(lo.y), 0, nd - 1));
    uint d1 = uint(clamp(int(lo.y) + 1, 0, nd - 1));
    int p = int(lo.z);  // in [-1, np - 1]: phi_d in [0, pi]
    p = p < 0 ? p + np : min(p, np - 1);
    uint p0 = uint(p);
    uint p1 = uint(p + 1 >= np ? p + 1 - np : p + 1);
    vec3 sum = vec3(0.0f);
    float weight = 0.0f;
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h0, d0, p0, (1.0f - w.x) * (1.0f - w.y) * (1.0f - w.z), sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h1, d0, p0, w.x * (1.0f - w.y) * (1.0f - w.z), sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h0, d1, p0, (1.0f - w.x) * w.y * (1.0f - w.z), sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h1, d1, p0, w.x * w.y * (1.0f - w.z), sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h0, d0, p1, (1.0f - w.x) * (1.0f - w.y) * w.z, sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h1, d0, p1, w.x * (1.0f - w.y) * w.z, sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h0, d1, p1, (1.0f - w.x) * w.y * w.z, sum, weight);
    brdfLerpCorner(SRBF_BRDF_TABLE_ARG t, h1, d1, p1, w.x * w.y * w.z, sum, weight);
    return weight > 0.0f ? sum / weight : vec3(0.0f);
}

// f_r(wi, wo) in 1/sr (no cosine) by the table's lookup. 0 below the horizon and where the
// table has no data.
SRBF_FN vec3 brdfTableEval(SRBF_BRDF_TABLE_PARAM BrdfTableDesc t, vec3 wi, vec3 wo) {
    if (wi.z <= 0.0f || wo.z <= 0.0f) return vec3(0.0f);
    vec3 angles = brdfHalfDiffAngles(wi, wo);
    if (t.lookup == kBrdfLookupLinear) return brdfTableLerp(SRBF_BRDF_TABLE_ARG t, angles);
    vec3 v = SRBF_BRDF_TABLE_FETCH(brdfTableIndex(t, angles));
    return brdfTexelMissing(v) ? vec3(0.0f) : v;
}

SRBF_END

#endif
