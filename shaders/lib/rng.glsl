// Random numbers, bit-identical in GLSL and C++ (integer arithmetic only): the pcg4d hash of
// Jarzynski and Olano, "Hash Functions for GPU Rendering" (JCGT 2020), and the samplers built
// on it (SampleStream).
#ifndef SRBF_RNG_GLSL
#define SRBF_RNG_GLSL
#include "common.glsl"

SRBF_BEGIN

SRBF_FN uvec4 pcg4d(uvec4 v) {
    v = v * 1664525u + 1013904223u;
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    v ^= v >> 16u;
    v.x += v.y * v.w;
    v.y += v.z * v.x;
    v.z += v.x * v.y;
    v.w += v.y * v.z;
    return v;
}

// The top 24 bits as a float in [0, 1): exact in fp32, so both sides agree bit for bit.
SRBF_FN float uintToUnitFloat(uint x) {
    return float(x >> 8u) * (1.0f / 16777216.0f);
}

// Four uniforms in [0,1) for (pixel or item index, sample index, dimension, seed).
SRBF_FN vec4 rand4(uint index, uint sampleIndex, uint dimension, uint seed) {
    uvec4 h = pcg4d(uvec4(index, sampleIndex, dimension, seed));
    return vec4(uintToUnitFloat(h.x), uintToUnitFloat(h.y), uintToUnitFloat(h.z), uintToUnitFloat(h.w));
}

SRBF_FN uint reverseBits(uint x) {
#ifdef __cplusplus
    x = (x << 16u) | (x >> 16u);
    x = ((x & 0x00ff00ffu) << 8u) | ((x >> 8u) & 0x00ff00ffu);
    x = ((x & 0x0f0f0f0fu) << 4u) | ((x >> 4u) & 0x0f0f0f0fu);
    x = ((x & 0x33333333u) << 2u) | ((x >> 2u) & 0x33333333u);
    x = ((x & 0x55555555u) << 1u) | ((x >> 1u) & 0x55555555u);
    return x;
#else
    return bitfieldReverse(x);
#endif
}

// A random permutation of 32-bit integers in which bit k of the result depends only on bits
// 0..k of x (every step is an add, an odd multiply, or an xor with an even multiple): applied
// to bit-reversed digits it is a nested uniform (Owen) scramble in base 2. The constants are
// Vegdahl's improvement (2021) of the Laine-Karras hash that Burley (2020, "Practical
// Hash-based Owen Scrambling") uses.
SRBF_FN uint owenHash(uint x, uint seed) {
    x ^= x * 0x3d20adeau;
    x += seed;
    x *= (seed >> 16u) | 1u;
    x ^= x * 0x05526c56u;
    x ^= x * 0x53a22864u;
    return x;
}

// Owen scrambling of a 32-bit binary fraction x / 2^32.
SRBF_FN uint owenScramble(uint x, uint seed) { return reverseBits(owenHash(reverseBits(x), seed)); }

// The first two dimensions of the Sobol' sequence as 32-bit fractions, without tables or loops:
// the first is the van der Corput sequence (the bits of i reversed); the second's generator
// matrix is Pascal's triangle mod 2, so (Lucas) its digit j is the xor of the bits k of i with
// j a subset of k, a superset transform in five steps. Together they are a (0,2)-sequence: every
// aligned block of 2^m points has one point in each elementary interval of area 2^-m.
SRBF_FN uint sobol0(uint i) { return reverseBits(i); }
SRBF_FN uint sobol1(uint i) {
    i ^= (i >> 1u) & 0x55555555u;
    i ^= (i >> 2u) & 0x33333333u;
    i ^= (i >> 4u) & 0x0f0f0f0fu;
    i ^= (i >> 8u) & 0x00ff00ffu;
    i ^= (i >> 16u) & 0x0000ffffu;
    return reverseBits(i);
}

// Sobol' dimensions 2 and 3 (Joe and Kuo's direction numbers: primitive polynomials x^2 + x + 1
// and x^3 + x + 1, initial m = (1, 3) and (1, 3, 1)) as 32-bit fractions, both at once: x is
// the xor of the direction numbers v_k over the set bits k of i, the v_k made by the polynomial's
// recurrence as the loop goes (no table: lavapipe turns a dynamic index into a constant array
// into a chain of selects).
SRBF_FN uvec2 sobol23(uint i) {
    uint x2 = 0u;
    uint x3 = 0u;
    // v_k of dimension 2 needs v_k-1 and v_k-2; of dimension 3, v_k-1, v_k-2 and v_k-3.
    uint a1 = 0x80000000u;  // v_1 of dimension 2
    uint a2 = 0u;
    uint b1 = 0x80000000u;  // v_1 of dimension 3
    uint b2 = 0u;
    uint b3 = 0u;
    for (uint k = 1u; k <= 32u; ++k) {
        uint bit = 0u - ((i >> (k - 1u)) & 1u);
        x2 ^= a1 & bit;
        x3 ^= b1 & bit;
        // v_k+1 from the recurrences (k + 1 = 2 and 3 are initial values).
        uint a = k == 1u ? 0xc0000000u : a1 ^ a2 ^ (a2 >> 2u);
        uint b = k == 1u ? 0xc0000000u : k == 2u ? 0x20000000u : b2 ^ b3 ^ (b3 >> 3u);
        a2 = a1;
        a1 = a;
        b3 = b2;
        b2 = b1;
        b1 = b;
    }
    return uvec2(x2, x3);
}

// Samplers (--sampler): where the uniforms of one sample of one pixel come from.
const uint kSamplerIndependent = 0u;  // pcg4d of (pixel, sample, dimension, seed)
// Sobol' padded per dimension (Burley 2020): each 1D or 2D dimension is the Owen-scrambled
// first Sobol' dimension(s), its sample index shuffled by an Owen scramble of its own, all
// seeded by (pixel, dimension, seed). The first 2^m samples of every pixel stratify every 2D
// dimension in all 2^m elementary intervals, at any sample count, in any pass split.
const uint kSamplerSobol = 1u;
// kSamplerSobol, except that the pixel position is stratified jointly with the env and BRDF
// directions: dimensions 0 to 2 (kDimCamera, kDimEnv, kDimBrdf) share one index shuffle per
// pixel; the camera's point is Sobol' dimensions 2-3 at that index, the env's and the BRDF's
// dimensions 0-1, each with its own scramble. So (camera, env) and (camera, BRDF) are 4D Sobol'
// points, where padding pairs them at random: the error from position and direction together
// (a highlight or a shadow edge crossing the pixel) falls faster. The directions keep the (0, 2)
// pair, which the smooth part of the integrand needs most. Env and BRDF are not stratified
// together, which their MIS sum does not need. The other consumers (resampling, products) stay
// padded: the shared index made srbf's resampling worse (README, Samplers).
const uint kSamplerSobolJoint = 2u;

// One sample of one pixel: each consumer draws from its own dimension ids (render_layout.glsl)
// so that adding a consumer changes no other's numbers.
struct SampleStream {
    uint pixel;
    uint index;  // the sample index within the pixel
    uint seed;
    uint kind;   // kSampler*
    uint joint;  // kSamplerSobolJoint: the pixel's shuffled index shared by dimensions 0-2
};

SRBF_FN SampleStream sampleStream(uint pixel, uint index, uint seed, uint kind) {
    SampleStream s;
    s.pixel = pixel;
    s.index = index;
    s.seed = seed;
    s.kind = kind;
    s.joint = kind == kSamplerSobolJoint ? owenScramble(index, pcg4d(uvec4(pixel, seed, 0x50b01u, 0x10147u)).x) : 0u;
    return s;
}

// Dimension `dim` as (1D, 2D): x an independent stratified uniform for a discrete choice, yz a
// stratified 2D point.
SRBF_FN vec3 sample3D(SampleStream s, uint dim) {
    if (s.kind == kSamplerIndependent) return vec3(rand4(s.pixel, s.index, dim, s.seed));
    uvec4 h = pcg4d(uvec4(s.pixel, dim, s.seed, 0x50b01u));
    uvec2 p;  // the 2D point before its scramble
    if (s.kind == kSamplerSobolJoint && dim <= 2u) {
        p = dim == 0u ? sobol23(s.joint) : uvec2(sobol0(s.joint), sobol1(s.joint));
        // The env's and the BRDF's points are scrambles of one Sobol' point: each is first shifted
        // (xor) by random words of its own, without which the hash scrambles leave the two
        // correlated across pixels (Sobol.ScramblesAreUniformAndUncorrelatedAcrossPixels).
        uvec4 g = pcg4d(h);
        p ^= uvec2(g.x, g.y);
    } else {
        uint j = owenScramble(s.index, h.x);
        p = uvec2(sobol0(j), sobol1(j));
    }
    return vec3(uintToUnitFloat(owenScramble(sobol0(s.index), h.w)), uintToUnitFloat(owenScramble(p.x, h.y)),
                uintToUnitFloat(owenScramble(p.y, h.z)));
}

SRBF_FN vec2 sample2D(SampleStream s, uint dim) {
    vec3 u = sample3D(s, dim);
    return vec2(u.y, u.z);
}

SRBF_END

#endif
