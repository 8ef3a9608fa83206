#version 460
// trace_rays.comp on the 4-wide layout (lib/wide_bvh.glsl): the unit array is bound to both
// texel buffers. Built twice as trace_rays.comp is (SRBF_ANY_HIT).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
layout(binding = 0, rgba32ui) uniform readonly restrict uimageBuffer uBvhNodes;
layout(binding = 1, rgba32ui) uniform readonly restrict uimageBuffer uBvhTris;
#include "lib/wide_bvh.glsl"
#include "trace_rays_io.glsl"

layout(local_size_x = 64) in;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    Ray r = loadRay(i);
#ifdef SRBF_ANY_HIT
    storeHit(i, traceWideBvh(r, SRBF_ANY_HIT != 0));
#else
    storeHit(i, pc.anyHit != 0u ? traceWideBvh(r, true) : traceWideBvh(r, false));
#endif
}
