// SRBF product sampling (Tsai et al. 2008, section 5): the products of the fitted env and BRDF
// lobes at a shading point, the strongest kept, sampled through the CDF of their integrals.
#ifndef SRBF_PRODUCTS_GLSL
#define SRBF_PRODUCTS_GLSL
#include "env.glsl"
#include "frame.glsl"
#include "scene.glsl"
#include "sg.glsl"

SRBF_BEGIN

// The strongest products of env lobes and BRDF lobes at one shading point (world space),
// with the probability of choosing each: proportional to its integral over the sphere (eq. 16).
struct ProductSet {
    vec4 lobe[kMaxKeptProducts];  // axis, sharpness
    float weight[kMaxKeptProducts];
    float expm1Neg2L[kMaxKeptProducts];  // expm1Stable(-2 sharpness): sgPdfExpm1, sgSampleExpm1
    uint count;
};

// The theta_o bin of wo (local frame) among `bins` uniform over [0, pi/2) (fit/brdf_fit.h).
SRBF_FN uint brdfLobeBin(uint bins, vec3 wo) {
    float thetaO = atan(length(vec2(wo.x, wo.y)), wo.z);
    return min(uint(thetaO / (0.5f * kPi) * float(bins)), bins - 1u);
}

// Forms the M x N products (eq. 10, in log space) of the env lobes with the material's BRDF
// lobes for wo (theta_o bin, rotated by phi_o into the shading frame around ns), and keeps
// the `keep` largest integrals. Amplitudes are luminances: the products only shape the pdf.
//
// Once `keep` products are held, a product is formed only where sgProductLogIntegralBound
// (one dot product, no exp/log) says it could beat the weakest kept one, and with
// `envLobesSorted` (the env lobes in decreasing sgLogIntegralBound, as setSrbfLobes orders
// them) the env loop stops where even the direction-free bound a_b * (integral of the env
// lobe) cannot. Both only skip products that would not have been kept (the bounds include an
// allowance for rounding): the kept set, its order and its weights are those of forming all
// M x N, bit for bit. Measured on garnet_red x grace / pedestrian_overpass (M = 97 / 100,
// N = 5, n = 8, random shading points): 21 / 22 of 485 / 500 products formed, 300 / 335
// bounds evaluated.
SRBF_FN ProductSet buildProductsCulled(SCENE_PARAM MaterialGpu m, vec3 ns, vec3 wo, uint envLobes, uint keep,
                                       bool envLobesSorted) {
    ProductSet ps;
    ps.count = 0u;
    float lnI[kMaxKeptProducts];
    for (uint i = 0u; i < kMaxKeptProducts; ++i) {
        ps.lobe[i] = vec4(0.0f, 0.0f, 1.0f, 0.0f);
        ps.weight[i] = 0.0f;
        ps.expm1Neg2L[i] = 0.0f;
        lnI[i] = -3.0e38f;
    }
    uint bins = m.lobeBins;
    uint perBin = m.lobesPerBin;
    keep = min(keep, kMaxKeptProducts);
    if (bins == 0u || perBin == 0u || envLobes == 0u || keep == 0u) return ps;
    uint bin = brdfLobeBin(bins, wo);
    float phiO = atan(wo.y, wo.x);
    bool full = false;          // ps.count == keep
    float threshold = -3.0e38f;  // lnI[keep - 1] once full
    for (uint k = 0u; k < perBin; ++k) {
        SgLobeGpu b = SCENE_LOBE(envLobes + m.firstLobe + bin * perBin + k);
        if (b.rgbLogLum.w < -1.0e29f) continue;
        SgLog gb;
        gb.axis = normalize(frameToWorld(ns, rotateZ(vec3(b.axisSharpness), phiO)));
        gb.sharpness = b.axisSharpness.w;
        gb.logAmp = b.rgbLogLum.w;
        uint j = 0u;
        while (true) {
            // Advance, on the bounds alone, to the next env lobe whose product could be kept, in a
            // loop of its own: lavapipe runs both sides of every branch under a mask, so a
            // product skipped inside this loop costs its bound, where a `continue` past
            // sgProduct would still cost sgProduct.
            bool found = false;
            while (j < envLobes) {
                SgLobeGpu e = SCENE_LOBE(j);
                if (e.rgbLogLum.w < -1.0e29f) {
                    if (envLobesSorted) j = envLobes;  // only black lobes follow
                    else j += 1u;
                    continue;
                }
                SgLog ge;
                ge.axis = vec3(e.axisSharpness);
                ge.sharpness = e.axisSharpness.w;
                ge.logAmp = e.rgbLogLum.w;
                if (!full) {
                    found = true;
                    break;
                }
                // The product's integral is at most a_b times the env lobe's; sorted, so are
                // those of every later env lobe.
                if (envLobesSorted && gb.logAmp + sgLogIntegralBound(ge.logAmp, ge.sharpness) +
                                              sgRoundingAllowance(gb.logAmp, ge.logAmp, threshold) <=
                                          threshold) {
                    j = envLobes;
                    continue;
                }
                if (sgProductLogIntegralBound(ge, gb, threshold) > threshold) {
                    found = true;
                    break;
                }
                j += 1u;
            }
            if (!found) break;
            SgLobeGpu e = SCENE_LOBE(j);
            j += 1u;
            SgLog ge;
            ge.axis = vec3(e.axisSharpness);
            ge.sharpness = e.axisSharpness.w;
            ge.logAmp = e.rgbLogLum.w;
            SgLog p = sgProduct(ge, gb);
            float li = sgLogIntegral(p);
            uint pos;
            if (!full) {
                pos = ps.count;
                ps.count += 1u;
            } else if (li > threshold) {
                pos = keep - 1u;
            } else {
                continue;
            }
            while (pos > 0u && lnI[pos - 1u] < li) {  // insertion into the sorted list
                lnI[pos] = lnI[pos - 1u];
                ps.lobe[pos] = ps.lobe[pos - 1u];
                pos -= 1u;
            }
            lnI[pos] = li;
            ps.lobe[pos] = vec4(p.axis, p.sharpness);
            full = ps.count == keep;
            if (full) threshold = lnI[keep - 1u];
        }
    }
    float sum = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) {
        ps.weight[i] = exp(lnI[i] - lnI[0]);  // relative to the largest: no overflow
        sum += ps.weight[i];
    }
    for (uint i = 0u; i < ps.count; ++i) {
        ps.weight[i] /= sum;
        ps.expm1Neg2L[i] = expm1Stable(-2.0f * ps.lobe[i].w);
    }
    return ps;
}

// buildProductsCulled for env lobes in any order.
SRBF_FN ProductSet buildProducts(SCENE_PARAM MaterialGpu m, vec3 ns, vec3 wo, uint envLobes, uint keep) {
    return buildProductsCulled(SCENE_ARG m, ns, wo, envLobes, keep, false);
}

// The sharpest of the material's BRDF lobes in the theta_o bin of wo (0 without lobes):
// renderSample forms no products below its minimum sharpness (RenderPush.minBrdfSharpness).
SRBF_FN float brdfBinMaxSharpness(SCENE_PARAM MaterialGpu m, vec3 wo, uint envLobes) {
    uint bins = m.lobeBins;
    if (bins == 0u) return 0.0f;
    uint bin = brdfLobeBin(bins, wo);
    float sharpest = 0.0f;
    for (uint k = 0u; k < m.lobesPerBin; ++k) {
        SgLobeGpu b = SCENE_LOBE(envLobes + m.firstLobe + bin * m.lobesPerBin + k);
        if (b.rgbLogLum.w >= -1.0e29f) sharpest = max(sharpest, b.axisSharpness.w);
    }
    return sharpest;
}

// Solid-angle pdf of sampleProducts: the mixture of the kept (normalised) lobes.
SRBF_FN float pdfProducts(ProductSet ps, vec3 w) {
    float pdf = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) pdf += ps.weight[i] * sgPdfExpm1(vec3(ps.lobe[i]), ps.lobe[i].w, ps.expm1Neg2L[i], w);
    return pdf;
}

// Picks a lobe through the CDF of the weights (u.x), then a direction in it (u.yz, exact
// vMF sampling). ps.count must be > 0.
SRBF_FN vec3 sampleProducts(ProductSet ps, vec2 u) {
    uint chosen = ps.count - 1u;
    float lo = 0.0f;
    float hi = 0.0f;
    for (uint i = 0u; i < ps.count; ++i) {
        lo = hi;
        hi += ps.weight[i];
        if (u.x < hi) {
            chosen = i;
            break;
        }
    }
    if (hi > lo) u = reuseAfterChoice(u, lo, hi);
    return sgSampleExpm1(vec3(ps.lobe[chosen]), ps.lobe[chosen].w, ps.expm1Neg2L[chosen], u);
}

// The products technique (technique A of the paper's eq. 15): the kept product lobes, mixed
// with share envShare of env-texel sampling (the full distributions), all of it when no
// product survives. sampleSrbfProducts draws everything from one stratified 2D point u (env or
// lobes, which map or which lobe, the direction: reuseAfterChoice), and returns its pdf as
// pdfSrbfProducts does; false (pdf 0) where an env draw fails or lands where pdfEnv is 0, as
// sampleEnv does.
SRBF_FN float srbfProductsEnvShare(ProductSet ps, float envShare) { return ps.count > 0u ? envShare : 1.0f; }

SRBF_FN float pdfSrbfProducts(SCENE_PARAM ProductSet ps, float envShare, uint envCount, vec3 w) {
    float share = srbfProductsEnvShare(ps, envShare);
    return share * pdfEnv(SCENE_ARG envCount, false, w) + (1.0f - share) * pdfProducts(ps, w);
}

SRBF_FN bool sampleSrbfProducts(SCENE_PARAM ProductSet ps, float envShare, uint envCount, vec2 u, OUT(vec3) wi,
                                OUT(float) pdf) {
    float share = srbfProductsEnvShare(ps, envShare);
    bool fromEnv = u.x < share;
    bool sampled = true;
    if (fromEnv) {
        sampled = sampleEnvDirection(SCENE_ARG envCount, false, vec3(0.0f, reuseAfterChoice(u, 0.0f, share)), wi);
    } else {
        wi = sampleProducts(ps, reuseAfterChoice(u, share, 1.0f));
    }
    // One pdfEnv for the mixture and the env draw's check.
    float pdfE = pdfEnv(SCENE_ARG envCount, false, wi);
    if (fromEnv && !(pdfE > 0.0f)) sampled = false;
    pdf = sampled ? share * pdfE + (1.0f - share) * pdfProducts(ps, wi) : 0.0f;
    return sampled;
}

SRBF_END

#endif
