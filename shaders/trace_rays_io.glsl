// The rays and hits of trace_rays*.comp, as RGBA32UI storage texel buffers (lavapipe reads a
// storage buffer one invocation and one component at a time, a texel buffer a texel per
// invocation): ray i is texels 2i and 2i + 1 (struct Ray's bits, std430: origin and tMin, dir
// and tMax); hit i is one texel (t, prim, bary) as bits.
layout(binding = 2, rgba32ui) uniform readonly restrict uimageBuffer uRays;
layout(binding = 3, rgba32ui) uniform writeonly restrict uimageBuffer uHits;
layout(push_constant) uniform Push { uint count; uint anyHit; } pc;

Ray loadRay(uint i) {
    uvec4 a = imageLoad(uRays, int(2u * i));
    uvec4 b = imageLoad(uRays, int(2u * i + 1u));
    Ray r;
    r.origin = uintBitsToFloat(a.xyz);
    r.tMin = uintBitsToFloat(a.w);
    r.dir = uintBitsToFloat(b.xyz);
    r.tMax = uintBitsToFloat(b.w);
    return r;
}

void storeHit(uint i, Hit h) { imageStore(uHits, int(i), uvec4(floatBitsToUint(h.t), h.prim, floatBitsToUint(h.bary))); }
