// The body of the render kernels (render*.comp): one pass of samples per pixel, added to the
// accumulation buffer. The includer sets SRBF_PRODUCTS, and SRBF_ONLY_METHOD for a kernel of
// one method (see lib/integrator.glsl); SRBF_BACKGROUND 1 makes the background pass instead
// (backgroundPixelPass), which leaves the progress counts to the method's kernel after it.
#ifndef SRBF_BACKGROUND
#define SRBF_BACKGROUND 0
#endif
#include "lib/render_layout.glsl"
// The tables are storage texel buffers read with imageLoad, which lavapipe inlines; it reads a
// storage buffer one invocation and one component at a time, and calls a function for each
// texelFetch of a format other than RGBA8. The env texels stay a uniform texel buffer: their
// format (RGBA32F or RGBA16F, PreparedScene::envTexelsHalf) is chosen at run time, and an image
// needs its format in the shader.
layout(binding = kBindBvhNodes, rgba32ui) uniform readonly restrict uimageBuffer uBvhNodes;
layout(binding = kBindBvhTris, rgba32ui) uniform readonly restrict uimageBuffer uBvhTris;
layout(binding = kBindEnvTexels) uniform samplerBuffer uEnvTexels;
// The triangles' shading normals and materials, TriangleAttr's three vec4s as RGBA32UI texels.
layout(binding = kBindAttrs, rgba32ui) uniform readonly restrict uimageBuffer uAttrs;
TriangleAttr attrFetch(uint i) {
    TriangleAttr a;
    a.n0 = uintBitsToFloat(imageLoad(uAttrs, int(3u * i)));
    a.n1 = uintBitsToFloat(imageLoad(uAttrs, int(3u * i + 1u)));
    a.n2 = uintBitsToFloat(imageLoad(uAttrs, int(3u * i + 2u)));
    return a;
}
// Materials and env maps in uniform buffers (std140 lays these structs out as std430 does):
// lavapipe reads a uniform buffer with one load per invocation, or one for all where the index
// is uniform, but a storage buffer in a loop over the invocations, one component at a time.
layout(std140, binding = kBindMaterials) uniform Materials { MaterialGpu materials[kMaxMaterials]; };
layout(std140, binding = kBindEnvMaps) uniform EnvMaps { EnvMapGpu envmaps[kMaxEnvMaps]; };
// Every sampling distribution (lib/distribution.glsl), one R32F texel per float.
layout(binding = kBindDist, r32f) uniform readonly restrict imageBuffer uDist;
#define DIST_FETCH(i) imageLoad(uDist, int(i)).x
// The measured BRDF tables, one RGBA32F texel per cell (texel buffers reach further than storage
// buffers).
layout(binding = kBindBrdfTexels, rgba32f) uniform readonly restrict imageBuffer uBrdfTexels;
// The SRBF lobes, two texels each (buildProducts reads ~300 lobes per pixel).
layout(binding = kBindLobes, rgba32f) uniform readonly restrict imageBuffer uLobes;
SgLobeGpu lobeFetch(uint i) {
    SgLobeGpu l;
    l.axisSharpness = imageLoad(uLobes, int(2u * i));
    l.rgbLogLum = imageLoad(uLobes, int(2u * i + 1u));
    return l;
}
vec3 brdfTableFetch(uint i) { return imageLoad(uBrdfTexels, int(i)).rgb; }
// The RGL materials' warps and tables (lib/rgl_warp.glsl), one R32F texel per float.
layout(binding = kBindRgl, r32f) uniform readonly restrict imageBuffer uRgl;
#define RGL_FETCH(i) imageLoad(uRgl, int(i)).x
layout(std430, binding = kBindAccum) buffer Accum { vec4 accum[]; };  // rgb sum, number of dropped non-finite samples
// How far each pixel got in this pass (renderPixelPass) and how many pixels did not finish, or
// made no progress at all in this dispatch; the host dispatches the pass again (kFlagResumePass)
// until every pixel has all its samples.
layout(std430, binding = kBindProgress) buffer Progress { uint incomplete; uint stuck; uint pad0; uint pad1; uint done[]; };
#include "lib/integrator.glsl"

// The pixel list of a kFlagPixelList dispatch (R32UI): its length, then each pixel's place in
// the region as x | y << 16 (Renderer::renderPass: srbf's split, the background pass).
layout(binding = kBindPixels, r32ui) uniform readonly restrict uimageBuffer uPixels;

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
        if (entry >= imageLoad(uPixels, 0).x) return;
        uint packed = imageLoad(uPixels, int(entry + 1u)).x;
        local = uvec2(packed & 0xffffu, packed >> 16u);
    }
    if (local.x >= (size & 0xffffu) || local.y >= (size >> 16u)) return;
    uvec2 pixel = local + uvec2(origin & 0xffffu, origin >> 16u);
    uint i = local.y * (size & 0xffffu) + local.x;
#if SRBF_BACKGROUND
    uint last;
    vec4 sum = backgroundPixelPass(pc, pixel, last);
    done[i] = last;
    if (last < pc.samples) atomicAdd(incomplete, 1u);
    accum[i] += sum;
#else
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
#endif
}
