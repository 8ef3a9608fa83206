#version 460
// Runs lib/rgl_warp.glsl on inputs made by the CPU (tests/test_render.cpp): per item,
// in[2i] = (wo, u.x), in[2i + 1] = (a direction wi, u.y); out[3i] = (rglSample(wo, u), its pdf),
// out[3i + 1] = (rglPdf at the sample, rglPdf at wi, 0, 0), out[3i + 2] = (rglEval(wo, wi), 0).
#extension GL_GOOGLE_include_directive : require
layout(local_size_x = 64) in;
layout(binding = 0) uniform samplerBuffer uRgl;  // as the render kernels read it
layout(std430, binding = 1) readonly buffer Inputs { vec4 inputs[]; };
layout(std430, binding = 2) writeonly buffer Outputs { vec4 outputs[]; };
layout(push_constant) uniform Push { uint base; uint count; } pc;
#define RGL_FETCH(i) texelFetch(uRgl, int(i)).x
#include "lib/rgl_warp.glsl"

void main() {
    uint i = gl_GlobalInvocationID.x;
    if (i >= pc.count) return;
    vec4 a = inputs[2u * i];
    vec4 b = inputs[2u * i + 1u];
    float pdf;
    vec3 wi = rglSample(pc.base, vec3(a), vec2(a.w, b.w), pdf);
    outputs[3u * i] = vec4(wi, pdf);
    outputs[3u * i + 1u] = vec4(rglPdf(pc.base, vec3(a), wi), rglPdf(pc.base, vec3(a), vec3(b)), 0.0f, 0.0f);
    outputs[3u * i + 2u] = vec4(rglEval(pc.base, vec3(a), vec3(b)), 0.0f);
}
