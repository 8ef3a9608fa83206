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

// Samplers (--sampler): where the uniforms of one sample of one pixel come from.
const uint kSamplerIndependent = 0u;  // pcg4d of (pixel, sample, dimension, seed)
// Sobol' padded per dimension (Burley 2020): each 1D or 2D dimension is the Owen-scrambled
// first Sobol' dimension(s), its sample index shuffled by an Owen scramble of its own, all
// seeded by (pixel, dimension, seed). The first 2^m samples of every pixel stratify every 2D
// dimension in all 2^m elementary intervals, at any sample count, in any pass split.
const uint kSamplerSobol = 1u;

// One sample of one pixel: each consumer draws from its own dimension ids (render_layout.glsl)
// so that adding a consumer changes no other's numbers.
struct SampleStream {
    uint pixel;
    uint index;  // the sample index within the pixel
    uint seed;
    uint kind;  // kSampler*
};

SRBF_FN SampleStream sampleStream(uint pixel, uint index, uint seed, uint kind) {
    SampleStream s;
    s.pixel = pixel;
    s.index = index;
    s.seed = seed;
    s.kind = kind;
    return s;
}

// Dimension `dim` as (1D, 2D): x an independent stratified uniform for a discrete choice, yz a
// stratified 2D point.
SRBF_FN vec3 sample3D(SampleStream s, uint dim) {
    if (s.kind == kSamplerIndependent) return vec3(rand4(s.pixel, s.index, dim, s.seed));
    uvec4 h = pcg4d(uvec4(s.pixel, dim, s.seed, 0x50b01u));
    uint j = owenScramble(s.index, h.x);
    return vec3(uintToUnitFloat(owenScramble(sobol0(s.index), h.w)), uintToUnitFloat(owenScramble(sobol0(j), h.y)),
                uintToUnitFloat(owenScramble(sobol1(j), h.z)));
}

SRBF_FN vec2 sample2D(SampleStream s, uint dim) {
    vec3 u = sample3D(s, dim);
    return vec2(u.y, u.z);
}

SRBF_END

#endif
