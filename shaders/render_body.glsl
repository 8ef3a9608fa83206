// The body of the render kernels (render*.comp): one pass of samples per pixel, added to the
// accumulation buffer. The includer sets SRBF_PRODUCTS, and SRBF_ONLY_METHOD for a kernel of
// one method (see lib/integrator.glsl).
#include "lib/render_layout.glsl"
layout(binding = kBindBvhNodes) uniform usamplerBuffer uBvhNodes;
layout(binding = kBindBvhTris) uniform usamplerBuffer uBvhTris;
layout(binding = kBindEnvTexels) uniform samplerBuffer uEnvTexels;
layout(std430, binding = kBindAttrs) readonly buffer Attrs { TriangleAttr attrs[]; };
layout(std430, binding = kBindMaterials) readonly buffer Materials { MaterialGpu materials[]; };
layout(std430, binding = kBindEnvMaps) readonly buffer EnvMaps { EnvMapGpu envmaps[]; };
// Every sampling distribution (lib/distribution.glsl), one R32F texel per float: lavapipe reads
// texel buffers faster than storage buffers, and they reach further.
layout(binding = kBindDist) uniform samplerBuffer uDist;
#define DIST_FETCH(i) texelFetch(uDist, int(i)).x
// The measured BRDF tables, one RGBA32F texel per cell (texel buffers reach further than storage
// buffers and read faster on lavapipe).
layout(binding = kBindBrdfTexels) uniform samplerBuffer uBrdfTexels;
// The SRBF lobes, two texels each: a uniform texel buffer, as the BVH, because lavapipe reads
// those much faster than a storage buffer (buildProducts reads ~300 lobes per pixel).
layout(binding = kBindLobes) uniform samplerBuffer uLobes;
SgLobeGpu lobeFetch(uint i) {
    SgLobeGpu l;
    l.axisSharpness = texelFetch(uLobes, int(2u * i));
    l.rgbLogLum = texelFetch(uLobes, int(2u * i + 1u));
    return l;
}
vec3 brdfTableFetch(uint i) { return texelFetch(uBrdfTexels, int(i)).rgb; }
// The RGL materials' warps and tables (lib/rgl_warp.glsl), one R32F texel per float: lavapipe
// reads texel buffers faster than storage buffers (README: measured on an RGL scene).
layout(binding = kBindRgl) uniform samplerBuffer uRgl;
#define RGL_FETCH(i) texelFetch(uRgl, int(i)).x
layout(std430, binding = kBindAccum) buffer Accum { vec4 accum[]; };  // rgb sum, number of dropped non-finite samples
// How far each pixel got in this pass (renderPixelPass) and how many pixels did not finish, or
// made no progress at all in this dispatch; the host dispatches the pass again (kFlagResumePass)
// until every pixel has all its samples.
layout(std430, binding = kBindProgress) buffer Progress { uint incomplete; uint stuck; uint pad0; uint pad1; uint done[]; };
#include "lib/integrator.glsl"

// The pixel list of a kFlagPixelList dispatch (R32UI): its length, then each pixel's place in
// the region as x | y << 16 (Renderer::renderPass splits srbf's pixels between two kernels).
layout(binding = kBindPixels) uniform usamplerBuffer uPixels;

layout(local_size_x = 8, local_size_y = 8) in;
layout(push_constant) uniform Push { RenderPush pc; };

void main() {
    // The invocation's place in the region rendered (RenderPush.regionOrigin, .regionSize), which indexes
    // the accumulation; the pixel's place in the image keys its samples. A list dispatch takes
    // 64 list entries per workgroup, in row-major order of its workgroups.
    uint origin = pc.regionOrigin, size = pc.regionSize;
    uvec2 local = gl_GlobalInvocationID.xy;
    if ((pc.flags & kFlagPixelList) != 0u) {
        uint entry = (gl_WorkGroupID.y * gl_NumWorkGroups.x + gl_WorkGroupID.x) * (kRenderGroupSize * kRenderGroupSize) +
                     gl_LocalInvocationIndex;
        if (entry >= texelFetch(uPixels, 0).x) return;
        uint packed = texelFetch(uPixels, int(entry + 1u)).x;
        local = uvec2(packed & 0xffffu, packed >> 16u);
    }
    if (local.x >= (size & 0xffffu) || local.y >= (size >> 16u)) return;
    uvec2 pixel = local + uvec2(origin & 0xffffu, origin >> 16u);
    uint i = local.y * (size & 0xffffu) + local.x;
    uint first = (pc.flags & kFlagResumePass) != 0u ? done[i] : 0u;
    if (first >= pc.samples) return;
    uint last;
    vec4 sum = renderPixelPass(pc, pixel, first, last);
    done[i] = last;
    if (last < pc.samples) {
        atomicAdd(incomplete, 1u);
        if (last == first) atomicAdd(stuck, 1u);
    }
    if (pc.aov != kAovNone) {
        if (last == pc.samples) accum[i] = sum / float(pc.samples);
    } else {
        accum[i] += sum;
    }
}
