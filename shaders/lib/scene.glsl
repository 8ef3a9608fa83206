// How the shared shading code reaches the scene, on the GPU and on the CPU, and what it first
// does with it: camera rays, hit points, shadow rays.
//
// GLSL includers enable GL_KHR_shader_subgroup_vote and declare, before including: uBvhNodes
// and uBvhTris (rgba32ui uimageBuffer; both read the 4-wide BVH's units, lib/wide_bvh.glsl),
// uEnvTexels (samplerBuffer, RGBA32F), `TriangleAttr attrFetch(uint)`, buffers holding
// `MaterialGpu materials[]` and `EnvMapGpu envmaps[]`, every sampling distribution behind
// `#define DIST_FETCH(i)` (lib/distribution.glsl), and `vec3 brdfTableFetch(uint)`
// reading the measured BRDF tables, and `SgLobeGpu lobeFetch(uint)` reading the SRBF lobes
// (env lobes first, then every material's BRDF lobes), and `#define RGL_FETCH(i)` reading the
// RGL materials' warps (lib/rgl_warp.glsl). C++ callers pass a SceneView first
// (SCENE_PARAM / SCENE_ARG).
#ifndef SRBF_SCENE_GLSL
#define SRBF_SCENE_GLSL
#include "wide_bvh.glsl"
#include "common.glsl"
#include "ray.glsl"
#include "render_layout.glsl"

SRBF_BEGIN

#ifdef __cplusplus
struct SceneView {
    BvhView bvh;
    const TriangleAttr* attrs;
    const MaterialGpu* materials;
    const vec4* envTexels;
    const EnvMapGpu* envmaps;
    const float* dist;
    std::span<const float> brdfTexels;
    const SgLobeGpu* lobes;
    const float* rgl;
};
#define SCENE_PARAM const SceneView &scene,
#define SCENE_ARG scene,
#define SCENE_BVH scene.bvh,
#define SCENE_ATTR(i) scene.attrs[i]
#define SCENE_MATERIAL(i) scene.materials[i]
#define SCENE_ENV_TEXEL(i) scene.envTexels[i]
#define SCENE_ENVMAP(i) scene.envmaps[i]
#define SCENE_TRI(i) scene.bvh.tris[i]
#define SCENE_DIST scene.dist,
#define SCENE_BRDF scene.brdfTexels,
#define SCENE_LOBE(i) scene.lobes[i]
#define SCENE_RGL scene.rgl,
#else
#define SCENE_RGL
#define SCENE_LOBE(i) lobeFetch(i)
#define SCENE_DIST
#define SCENE_BRDF
#define SCENE_PARAM
#define SCENE_ARG
#define SCENE_BVH
#define SCENE_ATTR(i) attrFetch(i)
#define SCENE_MATERIAL(i) materials[i]
#define SCENE_ENV_TEXEL(i) texelFetch(uEnvTexels, int(i))
#define SCENE_ENVMAP(i) envmaps[i]
#define SCENE_TRI(i) imageLoad(uBvhTris, int(i))
#endif

// Camera ray through image position (px, py) in pixels (row 0 at the top).
SRBF_FN Ray cameraRay(RenderPush pc, vec2 pixelPos) {
    float tanHalf = pc.tanHalfFovY;
    float aspect = pc.aspect;
    float sx = (2.0f * pixelPos.x / float(pc.width) - 1.0f) * tanHalf * aspect;
    float sy = (1.0f - 2.0f * pixelPos.y / float(pc.height)) * tanHalf;
    Ray r;
    r.origin = pc.eye;
    r.dir = normalize(pc.forward + sx * pc.right + sy * pc.up);
    r.tMin = 0.0f;
    r.tMax = 3.0e38f;
    return r;
}

// Where a ray hit, with both normals turned towards the side the ray came from.
struct SurfacePoint {
    vec3 p;
    vec3 ng;   // geometric normal, unit
    vec3 ns;   // shading normal, unit, same hemisphere as ng
    uint material;
};

SRBF_FN SurfacePoint surfacePoint(SCENE_PARAM Ray ray, Hit hit) {
    vec3 v0 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot)));
    vec3 v1 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot + 1u)));
    vec3 v2 = uintBitsToFloat(uvec3(SCENE_TRI(3u * hit.slot + 2u)));
    float b0 = 1.0f - hit.bary.x - hit.bary.y;
    SurfacePoint s;
    // Barycentric interpolation of the vertices: more accurate than origin + t dir.
    s.p = b0 * v0 + hit.bary.x * v1 + hit.bary.y * v2;
    s.ng = normalize(cross(v1 - v0, v2 - v0));
    TriangleAttr a = SCENE_ATTR(hit.prim);
    vec3 ns = b0 * vec3(a.n0) + hit.bary.x * vec3(a.n1) + hit.bary.y * vec3(a.n2);
    float len = length(ns);
    s.ns = len > 0.0f ? ns / len : s.ng;
    if (dot(s.ng, ray.dir) > 0.0f) s.ng = -s.ng;  // two-sided: face the viewer
    if (dot(s.ns, s.ng) < 0.0f) s.ns = -s.ns;
    s.material = floatBitsToUint(a.n0.w);
    return s;
}

SRBF_FN bool occluded(SCENE_PARAM SurfacePoint s, vec3 wi) {
    Ray shadow;
    shadow.origin = offsetRayOrigin(s.p, s.ng);
    shadow.dir = wi;
    shadow.tMin = 0.0f;
    shadow.tMax = 3.0e38f;
    return traceWideBvh(SCENE_BVH shadow, true).prim != kNoHit;
}

SRBF_END

#endif
