#version 460
// Traces a batch of rays through the BVH: closest hit or any hit (shadow rays).
// Used by tests/test_trace.cpp and `srbf bench rays`, built twice (shaders/CMakeLists.txt):
// SRBF_ANY_HIT = 0 (_closest) or 1 (_any) fixes the kind. lavapipe executes both sides of every
// branch under a mask, and each loop's body at least once, so a kernel holding both traversals
// pays for a pass of the unused one on every subgroup. Built without SRBF_ANY_HIT (as `--spirv`
// variants may be), it reads the kind from pc.anyHit.
#extension GL_GOOGLE_include_directive : require
layout(binding = 0, rgba32ui) uniform readonly restrict uimageBuffer uBvhNodes;
layout(binding = 1, rgba32ui) uniform readonly restrict uimageBuffer uBvhTris;
#include "lib/bvh.glsl"
#include "trace_rays_io.glsl"

layout(local_size_x = 64) in;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Ray r = loadRay(i);
#ifdef SRBF_ANY_HIT
    storeHit(i, traceBvh(r, SRBF_ANY_HIT != 0));
#else
    // Two inlined copies with anyHit constant: a run-time anyHit inside the traversal would cost
    // on every step.
    storeHit(i, pc.anyHit != 0u ? traceBvh(r, true) : traceBvh(r, false));
#endif
}
