#version 460
// trace_rays.comp on the 4-wide layout (lib/wide_bvh.glsl): the unit array is bound to both
// texel buffers. Used by tests/test_trace.cpp and `srbf bench rays`.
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
    // Two inlined copies with anyHit constant, as in trace_rays.comp.
    Ray r = loadRay(i);
    storeHit(i, pc.anyHit != 0u ? traceWideBvh(r, true) : traceWideBvh(r, false));
}
