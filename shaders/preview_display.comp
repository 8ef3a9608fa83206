#version 460
// The interactive preview's display step: accumulated sums (render_body.glsl's accumulation
// buffer) to letterboxed 8-bit sRGB pixels of the swapchain's size and byte order, which the
// host then copies into the swapchain image (src/preview/display.cpp).
#extension GL_GOOGLE_include_directive : require
#extension GL_KHR_shader_subgroup_vote : require
#include "lib/display.glsl"

layout(local_size_x = 8, local_size_y = 8) in;
layout(std430, binding = 0) readonly buffer Accum { vec4 accum[]; };
layout(std430, binding = 1) writeonly buffer Pixels { uint pixels[]; };
layout(push_constant) uniform Push { DisplayPush pc; };

void main() {
    uvec2 t = gl_GlobalInvocationID.xy;
    if (t.x >= pc.target.x || t.y >= pc.target.y) return;
    uvec2 s;
    uint pixel = kDisplayBackground;
    if (displaySource(pc, t, s)) pixel = displayPixel(accum[s.y * pc.source.x + s.x].rgb * pc.scale.x, pc.target.z);
    pixels[t.y * pc.target.x + t.x] = pixel;
}
