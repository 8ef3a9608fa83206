#version 460
// trace_rays.comp on the 4-wide layout (lib/wide_bvh.glsl): the unit array is bound to both
// texel buffers. Used by tests/test_trace.cpp and `srbf bench rays`.
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
layout(binding = 0) uniform usamplerBuffer uBvhNodes;
layout(binding = 1) uniform usamplerBuffer uBvhTris;
#include "lib/wide_bvh.glsl"

layout(local_size_x = 64) in;
layout(std430, binding = 2) readonly buffer Rays { Ray rays[]; };
layout(std430, binding = 3) writeonly buffer Hits { vec4 hits[]; };  // t, prim (bits), bary
layout(push_constant) uniform Push { uint count; uint anyHit; } pc;

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    // Two inlined copies with anyHit constant, as in trace_rays.comp.
    Hit h = pc.anyHit != 0u ? traceWideBvh(rays[i], true) : traceWideBvh(rays[i], false);
    hits[i] = vec4(h.t, uintBitsToFloat(h.prim), h.bary);
}
