// The per-sample integrator: camera ray, closest hit, shading, estimators, AOVs. Run by the
// render kernels (shaders/render*.comp) on the GPU and by the tests on the CPU through the
// same code; it composes the techniques of lib/env.glsl, material.glsl, brdf_technique.glsl,
// products.glsl and ris.glsl, and reaches the scene as lib/scene.glsl says.
#ifndef SRBF_INTEGRATOR_GLSL
#define SRBF_INTEGRATOR_GLSL
#include "env.glsl"
#include "material.glsl"
#include "products.glsl"
#include "brdf_technique.glsl"
#include "ris.glsl"
#include "scene.glsl"

// SRBF_PRODUCTS (default 1) compiles kMethodSrbf's products technique in; render.comp sets it
// to 0, because the product set's arrays, live across the sample loop, slow every other method
// many times over on lavapipe. render_srbf.comp sets 1.
#ifndef SRBF_PRODUCTS
#define SRBF_PRODUCTS 1
#endif
// SRBF_ONLY_METHOD, where an includer defines it (render_<method>.comp; renderer.cpp runs each
// only for its method without an AOV), makes the method and the AOV compile-time constants, so
// that the compiler drops the other estimators' code: lavapipe runs both sides of a branch under
// a mask, so that code would otherwise cost every sample.

SRBF_BEGIN

// What a direction wi (world; wiL the same in the local frame) drawn with density pdf adds:
// weight x f cos L / pdf where it counts (pdf > 0, above both horizons, f non-zero and, when
// shadows are traced, unoccluded), else 0. The true BRDF and radiance are always evaluated;
// the techniques' pdfs only shape where samples go.
SRBF_FN vec3 directLight(SCENE_PARAM SurfacePoint s, MaterialGpu m, vec3 wo, uint envCount, bool shadows, vec3 wi,
                         vec3 wiL, float pdf, float weight) {
    if (!(pdf > 0.0f) || !(wiL.z > 0.0f) || !(dot(wi, s.ng) > 0.0f)) return vec3(0.0f);
    vec3 f = materialEval(SCENE_ARG m, wiL, wo);
    if (!(f.x > 0.0f || f.y > 0.0f || f.z > 0.0f) || (shadows && occluded(SCENE_ARG s, wi))) return vec3(0.0f);
    return weight * f * wiL.z * envRadiance(SCENE_ARG envCount, wi) / pdf;
}

// Where srbf's ris technique takes risSample's mis mode (kFlagBroadToMis): a Lambert point, or
// one whose theta_o bin's fitted lobes are all broader than RenderPush.minBrdfSharpness.
SRBF_FN bool srbfPointIsBroad(SCENE_PARAM RenderPush pc, MaterialGpu m, vec3 wo) {
    return m.kind == kMaterialLambert || brdfBinMaxSharpness(SCENE_ARG m, wo, pc.envLobes) < pc.minBrdfSharpness;
}

// Whether the centre of `pixel` sees the sky, the back of a surface or a broad point
// (srbfPointIsBroad): Renderer::renderPass renders srbf's pixels where this holds for the pixel
// and its neighbours (srbfBroadPixels) with mis's kernel, which is the same estimator there
// without the resampling code that lavapipe runs for every lane.
SRBF_FN bool srbfPixelIsBroad(SCENE_PARAM RenderPush pc, uvec2 pixel) {
    Ray ray = cameraRay(pc, vec2(pixel) + vec2(0.5f));
    Hit hit = traceWideBvh(SCENE_BVH ray, false);
    if (hit.prim == kNoHit) return true;
    SurfacePoint s = surfacePoint(SCENE_ARG ray, hit);
    vec3 wo = frameToLocal(s.ns, -ray.dir);
    return !(wo.z > 0.0f) || srbfPointIsBroad(SCENE_ARG pc, SCENE_MATERIAL(s.material), wo);
}

// The camera ray of one sample of `pixel` (through its centre for the AOVs, else jittered by the
// sample's camera dimensions), and the sample's stream for the rest of it.
SRBF_FN Ray pixelSampleRay(RenderPush pc, uvec2 pixel, uint sampleIndex, bool centre, OUT(SampleStream) stream) {
    stream = sampleStream(pixel.y * pc.width + pixel.x, sampleIndex, pc.seed, (pc.flags >> kSamplerShift) & 0xffu);
    return cameraRay(pc, centre ? vec2(pixel) + vec2(0.5f) : vec2(pixel) + sample2D(stream, kDimCamera));
}

// One sample of pixel `pixel`: returns radiance (rgb) for the estimators, or the AOV value.
// Non-finite results are replaced by 0 (w = 1 flags that it happened).
//
// `products`/`productsMaterial` carry the SRBF product set between the samples of one pixel
// in one pass: building it costs M x N lobe products, so it is built at the first sample's
// shading point and reused by later samples on the same material. Any distribution chosen
// independently of the sample direction keeps the estimator unbiased, as long as sampling
// and its pdf use the same one, which they do.
#if SRBF_PRODUCTS
#define PRODUCTS_PARAM , INOUT(ProductSet) products, INOUT(uint) productsMaterial
#define PRODUCTS_ARG , products, productsMaterial
#else
#define PRODUCTS_PARAM
#define PRODUCTS_ARG
#endif
SRBF_FN vec4 renderSample(SCENE_PARAM RenderPush pc, uvec2 pixel, uint sampleIndex PRODUCTS_PARAM) {
#ifdef SRBF_ONLY_METHOD
    uint aov = kAovNone;
    uint method = SRBF_ONLY_METHOD;
#else
    uint aov = pc.aov;
    uint method = pc.method;
#endif
    uint envCount = pc.envCount;
    SampleStream stream;
    Ray ray = pixelSampleRay(pc, pixel, sampleIndex, aov != kAovNone, stream);
    Hit hit = traceWideBvh(SCENE_BVH ray, false);

    if (aov != kAovNone) {
        if (hit.prim == kNoHit) return aov == kAovPrimitive ? vec4(-1.0f, -1.0f, -1.0f, 0.0f) : vec4(0.0f);
        if (aov == kAovDepth) return vec4(hit.t, hit.t, hit.t, 0.0f);
        if (aov == kAovPrimitive) return vec4(float(hit.prim), float(hit.prim), float(hit.prim), 0.0f);
        SurfacePoint s = surfacePoint(SCENE_ARG ray, hit);
        return vec4(s.ns, 0.0f);
    }

    if (hit.prim == kNoHit) return vec4(envRadiance(SCENE_ARG envCount, ray.dir), 0.0f);
    SurfacePoint s = surfacePoint(SCENE_ARG ray, hit);
    MaterialGpu m = SCENE_MATERIAL(s.material);
#if SRBF_LAMBERT_ONLY
    m.kind = kMaterialLambert;  // a constant, so that the other kinds' code drops out (material.glsl)
#endif
    uint heuristic = pc.heuristic;
    bool compensated = (pc.flags & kFlagMisCompensation) != 0u;
    bool shadows = (pc.flags & kFlagNoShadows) == 0u;
    vec3 uEnv = sample3D(stream, kDimEnv);
    vec3 wo = frameToLocal(s.ns, -ray.dir);
    vec3 result = vec3(0.0f);
    // mis and brdf-srbf differ only in their BRDF technique: the table (a Lambert's cosine), or
    // the fitted lobes (the paper's SRBF-based BRDF importance sampling).
    bool lobeBrdf = method == kMethodBrdfSrbf;
    if (lobeBrdf) method = kMethodMis;
    BrdfShading brdf = brdfShading(SCENE_ARG m, wo, lobeBrdf ? kRisProposalSrbf : kRisProposalTable, false, pc.envLobes);
    // Each technique draws one direction, which adds f cos L V / pdf times its MIS weight (1 for
    // a technique used alone; directLight).
    if (method == kMethodCosine) {
        vec3 wiL = sampleCosineHemisphere(vec2(uEnv.y, uEnv.z));
        result += directLight(SCENE_ARG s, m, wo, envCount, shadows, frameToWorld(s.ns, wiL), wiL,
                              pdfCosineHemisphere(wiL.z), 1.0f);
    }
    if (method == kMethodEnv || method == kMethodMis) {
        vec3 wi;
        float pdfE;
        if (sampleEnv(SCENE_ARG envCount, method == kMethodMis && compensated, uEnv, wi, pdfE)) {
            vec3 wiL = frameToLocal(s.ns, wi);
            float weight = method == kMethodMis ? misWeight(heuristic, pdfE, pdfBrdf(SCENE_ARG brdf, wiL)) : 1.0f;
            result += directLight(SCENE_ARG s, m, wo, envCount, shadows, wi, wiL, pdfE, weight);
        }
    }
    if (method == kMethodRis && wo.z > 0.0f) {
        // kFlagBroadToMis (srbf's ris technique): where the material is Lambert, or the theta_o
        // bin's fitted lobes are all broader than the minimum sharpness, the product has little for
        // resampling to find that MIS does not (on a Lambert scene even the oracle is close to
        // compensated mis, at several times its cost; README), so the point uses mis, with the
        // table's BRDF sampling (risSample's mis mode).
        bool broad = (pc.flags & kFlagBroadToMis) != 0u && srbfPointIsBroad(SCENE_ARG pc, m, wo);
        RisShading r = risShading(SCENE_ARG s, m, wo, pc.risSettings & 0xffu, broad ? kRisProposalTable : (pc.risSettings >> 8u) & 0xffu,
                                  pc.envLobes, broad ? (compensated ? 1u : 0u) : pc.risCandidates >> 16u, broad, heuristic);
        result = risSample(SCENE_ARG r, envCount, pc.risCandidates & 0xffffu, (pc.risSettings >> 16u) + 1u, stream);
    }
#if SRBF_PRODUCTS
    if (method == kMethodSrbf) {
        // The products technique and BRDF sampling (the table's, with its cosine share), one
        // sample each, combined by MIS (eq. 15).
        if (productsMaterial != s.material) {
            // Only BRDF lobes sharper than the env's own structure make products worth sampling
            // (RenderPush.minBrdfSharpness); otherwise the set stays empty and the technique is env sampling.
            bool sharp = brdfBinMaxSharpness(SCENE_ARG m, wo, pc.envLobes) >= pc.minBrdfSharpness;
            products = buildProductsCulled(SCENE_ARG m, s.ns, wo, pc.envLobes, sharp ? pc.keepProducts : 0u,
                                           (pc.flags & kFlagEnvLobesSorted) != 0u);
            productsMaterial = s.material;
        }
        float envShare = pc.envShare;
        vec3 wi;
        float pdfA;
        if (sampleSrbfProducts(SCENE_ARG products, envShare, envCount, sample2D(stream, kDimProductLobe), wi, pdfA)) {
            vec3 wiL = frameToLocal(s.ns, wi);
            result += directLight(SCENE_ARG s, m, wo, envCount, true, wi, wiL, pdfA,
                                  misWeight(heuristic, pdfA, pdfBrdf(SCENE_ARG brdf, wiL)));
        }
        vec3 wbL = sampleBrdf(SCENE_ARG brdf, sample3D(stream, kDimBrdf));
        vec3 wb = frameToWorld(s.ns, wbL);
        float pdfB = pdfBrdf(SCENE_ARG brdf, wbL);
        result += directLight(SCENE_ARG s, m, wo, envCount, true, wb, wbL, pdfB,
                              misWeight(heuristic, pdfB, pdfSrbfProducts(SCENE_ARG products, envShare, envCount, wb)));
    }
#endif
    if (method == kMethodBrdf || method == kMethodMis) {
        vec3 wiL = sampleBrdf(SCENE_ARG brdf, sample3D(stream, kDimBrdf));
        vec3 wi = frameToWorld(s.ns, wiL);
        float pdfB = pdfBrdf(SCENE_ARG brdf, wiL);
        float weight = method == kMethodMis ? misWeight(heuristic, pdfB, pdfEnv(SCENE_ARG envCount, compensated, wi)) : 1.0f;
        result += directLight(SCENE_ARG s, m, wo, envCount, shadows, wi, wiL, pdfB, weight);
    }
    bool finite = !(any(isnan(result)) || any(isinf(result)));
    return finite ? vec4(result, 0.0f) : vec4(0.0f, 0.0f, 0.0f, 1.0f);
}

// lavapipe (llvmpipe) silently ends every loop of a shader invocation once that invocation has
// run 65,535 loop iterations in all (gallivm's LP_MAX_TGSI_LOOP_ITERATIONS); a sample during
// which that happens is wrong (rays stop short), and the samples after it never run. This loop
// of `two` (= 2, passed in so that no compiler unrolls it) iterations completes only while the
// budget lasts; on the CPU and on other drivers it always does.
SRBF_FN bool loopBudgetLeft(uint two) {
    uint n = 0u;
    for (uint i = 0u; i < two; ++i) ++n;
    return n == two;
}

// The sum of samples pc.firstSample + first .. pc.firstSample + pc.samples - 1 of one pixel, up to the
// first sample that ran out of loop budget (see loopBudgetLeft): `done` is the index within the
// pass after the last sample summed, pc.samples when all were.
SRBF_FN vec4 renderPixelPass(SCENE_PARAM RenderPush pc, uvec2 pixel, uint first, OUT(uint) done) {
#if SRBF_PRODUCTS
    ProductSet products;
    products.count = 0u;
    uint productsMaterial = 0xffffffffu;
#endif
    uint two = 2u + (pc.samples >> 31u);
    vec4 sum = vec4(0.0f);
    done = first;
    for (uint k = first; k < pc.samples; ++k) {
        vec4 value = renderSample(SCENE_ARG pc, pixel, pc.firstSample + k PRODUCTS_ARG);
        if (!loopBudgetLeft(two)) break;
        sum += value;
        done = k + 1u;
    }
    return sum;
}

// The background pass (render_background.comp, before each pass's method kernels; Renderer::
// renderPass): samples pc.firstSample + 0, 1, ... of one pixel while their camera rays miss the
// scene, each worth the env radiance renderSample gives it, up to the first that hits (or runs
// out of loop budget); `done` is that sample's index within the pass, and the method's kernel
// resumes the pixel there. It is renderSample's own code for those samples, so each sample's
// value is the same; the pass only spares the sky's pixels the method's code, which lavapipe
// would run for every lane of a subgroup that has one surface pixel, and its loop for all
// samples of a subgroup that has none.
SRBF_FN vec4 backgroundPixelPass(SCENE_PARAM RenderPush pc, uvec2 pixel, OUT(uint) done) {
    uint two = 2u + (pc.samples >> 31u);
    vec4 sum = vec4(0.0f);
    done = 0u;
    for (uint k = 0u; k < pc.samples; ++k) {
        SampleStream stream;
        Ray ray = pixelSampleRay(pc, pixel, pc.firstSample + k, false, stream);
        Hit hit = traceWideBvh(SCENE_BVH ray, false);
        if (hit.prim != kNoHit || !loopBudgetLeft(two)) break;
        sum += vec4(envRadiance(SCENE_ARG pc.envCount, ray.dir), 0.0f);
        done = k + 1u;
    }
    return sum;
}

SRBF_END

#endif
