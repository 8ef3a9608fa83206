#version 460
// Traces a batch of rays through the BVH: closest hit or any hit (shadow rays).
// Used by tests/test_trace.cpp and `srbf bench rays`.
#extension GL_GOOGLE_include_directive : require
layout(binding = 0, rgba32ui) uniform readonly restrict uimageBuffer uBvhNodes;
layout(binding = 1, rgba32ui) uniform readonly restrict uimageBuffer uBvhTris;
#include "lib/bvh.glsl"
#include "trace_rays_io.glsl"

layout(local_size_x = 64) in;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    // Two inlined copies with anyHit constant: lavapipe executes both sides of every branch
    // under a mask, so a run-time anyHit inside the traversal would cost on every step.
    Ray r = loadRay(i);
    storeHit(i, pc.anyHit != 0u ? traceBvh(r, true) : traceBvh(r, false));
}
