// Spherical Gaussian SRBF lobes: G(w) = a * exp(lambda * (dot(w, xi) - 1)).
// Shared by the GPU kernels, the CPU reference, the fitter and the tests.
// Every pdf here is with respect to solid angle on S^2.
#ifndef SRBF_SG_GLSL
#define SRBF_SG_GLSL
#include "common.glsl"
#include "frame.glsl"

SRBF_BEGIN

// A scalar lobe with its amplitude held as a logarithm, so that products of many sharp
// lobes (eq. 10) and their ranking never overflow or underflow fp32.
struct SgLog {
    vec3 axis;         // xi, unit length
    float sharpness;   // lambda >= 0
    float logAmp;      // ln a; -inf (or very negative) for a zero lobe
};

// Below this |v| a product of two lobes is treated as uniform (opposed, equal lobes).
const float kSgUniformSharpness = 1e-6f;

// Unit-amplitude kernel exp(lambda * (dot(w, xi) - 1)); never exp(-lambda) * exp(lambda * dot),
// which overflows past lambda ~ 88 in fp32.
SRBF_FN float sgKernel(vec3 axis, float sharpness, vec3 w) {
    return exp(-sharpness * oneMinusDot(w, axis));
}

SRBF_FN float sgEval(vec3 axis, float sharpness, float amplitude, vec3 w) {
    return amplitude * sgKernel(axis, sharpness, w);
}

// sgNormTerm given expm1Stable(-2 lambda) (which sgSample needs too): a lobe set that is
// evaluated many times (the kept products) computes it once.
SRBF_FN float sgNormTermExpm1(float sharpness, float expm1Neg2L) {
    if (sharpness < 1e-7f) return 2.0f - 2.0f * sharpness;
    return -expm1Neg2L / sharpness;
}

// (1 - exp(-2 lambda)) / lambda, -> 2 as lambda -> 0, without cancellation.
SRBF_FN float sgNormTerm(float sharpness) {
    return sgNormTermExpm1(sharpness, expm1Stable(-2.0f * sharpness));
}

// Integral of the unit-amplitude kernel over S^2: 2 pi (1 - exp(-2 lambda)) / lambda.
SRBF_FN float sgIntegral(float sharpness) {
    return kTwoPi * sgNormTerm(sharpness);
}

// ln of the integral of a lobe over S^2.
SRBF_FN float sgLogIntegral(SgLog g) {
    return g.logAmp + log(sgIntegral(g.sharpness));
}

// Product of two lobes is again a lobe (paper eq. 10):
//   v = l1 x1 + l2 x2, lp = |v|, xp = v / lp,
//   ln ap = ln a1 + ln a2 - 2 l1 l2 (1 - dot(x1, x2)) / (l1 + l2 + lp),
// the last term being lp - l1 - l2 rewritten without cancellation.
SRBF_FN SgLog sgProduct(SgLog g1, SgLog g2) {
    vec3 v = g1.sharpness * g1.axis + g2.sharpness * g2.axis;
    float lp = length(v);
    float sum = g1.sharpness + g2.sharpness;
    SgLog p;
    p.logAmp = g1.logAmp + g2.logAmp -
               2.0f * g1.sharpness * g2.sharpness * oneMinusDot(g1.axis, g2.axis) / max(sum + lp, 1e-30f);
    if (lp < kSgUniformSharpness) {
        // Degenerates to a constant: the axis no longer matters.
        p.axis = g1.sharpness >= g2.sharpness ? g1.axis : g2.axis;
        p.sharpness = 0.0f;
    } else {
        p.axis = v / lp;
        p.sharpness = lp;
    }
    return p;
}

// A lower bound on ln(x) for a normal float x > 0, without a transcendental: the bits of x
// read as an integer are 2^23 (e + m - 1) + const for x = 2^e m, m in [1, 2), and
// m - 1 <= log2(m). Off by at most 0.06 (plus ~1e-5 from rounding the integer to float).
SRBF_FN float logLowerBound(float x) {
    return (float(floatBitsToInt(x)) * (1.0f / 8388608.0f) - 127.0f) * 0.69314718055994530942f;
}

// Upper bounds on sgLogIntegral for ranking without exp or log (buildProductsCulled culls
// with them). Each includes an allowance of 1e-4 relative (plus 1.6e-3) for the rounding of the
// exact value (a few ulp, and log's absolute error of 2^-21 on lavapipe), so a value these
// bound strictly below a threshold is below it as computed too.
SRBF_FN float sgRoundingAllowance(float a, float b, float c) {
    return 1.0e-4f * (16.0f + abs(a) + abs(b) + abs(c));
}

// ln of a lobe's integral is at most logAmp + min(ln 4 pi, ln 2 pi - ln lambda).
SRBF_FN float sgLogIntegralBound(float logAmp, float sharpness) {
    return logAmp + min(2.53102424696929079f, 1.83787706640934548f - logLowerBound(max(sharpness, 1.0e-30f)));
}

// Bound on sgLogIntegral(sgProduct(g1, g2)) from one dot product, without the product's
// exp, log, sqrt or normalisation. With S = l1 + l2 and u = 1 - dot(x1, x2), the product's
// integral is a1 a2 4 pi e^-S sinh(lp) / lp, increasing in lp, and
// lp = sqrt(S^2 - 2 l1 l2 u) <= L = S - q, q = l1 l2 u / S (concavity of sqrt). At L the
// log-integral is ln a1 + ln a2 - q + ln(2 pi (1 - e^-2L) / L)
//   <= ln a1 + ln a2 - q + min(ln 4 pi, ln 2 pi - ln L).
// Rounding allowance included (threshold: the value the bound is compared with).
SRBF_FN float sgProductLogIntegralBound(SgLog g1, SgLog g2, float threshold) {
    float s = g1.sharpness + g2.sharpness;
    float q = g1.sharpness * g2.sharpness * oneMinusDot(g1.axis, g2.axis) / max(s, 1.0e-30f);
    float lnInt = min(2.53102424696929079f, 1.83787706640934548f - logLowerBound(max(s - q, 1.0e-30f)));
    return g1.logAmp + g2.logAmp - q + lnInt + sgRoundingAllowance(g1.logAmp, g2.logAmp, threshold);
}

// Exact sampling of the normalised lobe (von Mises-Fisher on S^2), after Jakob 2012,
// "Numerically stable sampling of the von Mises-Fisher distribution on S^2":
//   s = 1 - cos(theta) = -log1p(u0 * expm1(-2 lambda)) / lambda,  sin^2 = s (2 - s) = s r.
// s is accurate near the axis; near the antipode (s > 1, only reachable for lambda < 20) its
// complement r = 2 - s is computed directly from the same u, r = log1p((1 - u0) expm1(2 lambda)) / lambda,
// so that wide lobes keep full precision there too. u in [0,1)^2. Returns a unit direction.
// This form takes expm1Neg2L = expm1Stable(-2 sharpness) (sgSample below computes it).
SRBF_FN vec3 sgSampleExpm1(vec3 axis, float sharpness, float expm1Neg2L, vec2 u) {
    float s;
    float r;
    if (sharpness < 1e-7f) {
        s = 2.0f * u.x;  // uniform on the sphere
        r = 2.0f * (1.0f - u.x);
    } else {
        float t = u.x * expm1Neg2L;
        // Once 1 + t < 1/2, forming it from the rounded t loses digits (lambda = 5, u0 near 1:
        // 1e-6 relative in s); (1 - u0) + u0 exp(-2 lambda) is the same number without the
        // cancellation (1 - u0 is exact), and its log is well conditioned there.
        s = t > -0.5f ? -log1pStable(t) / sharpness
                      : -log((1.0f - u.x) + u.x * exp(-2.0f * sharpness)) / sharpness;
        s = clamp(s, 0.0f, 2.0f);
        r = 2.0f - s;
        if (s > 1.0f && sharpness < 20.0f) {
            r = clamp(log1pStable((1.0f - u.x) * expm1Stable(2.0f * sharpness)) / sharpness, 0.0f, 2.0f);
        }
    }
    float cosTheta = s <= 1.0f ? 1.0f - s : r - 1.0f;
    float sinTheta = sqrt(max(0.0f, s * r));
    float phi = kTwoPi * u.y;
    vec3 local = vec3(sinTheta * cos(phi), sinTheta * sin(phi), cosTheta);
    return normalize(frameToWorld(axis, local));
}

SRBF_FN vec3 sgSample(vec3 axis, float sharpness, vec2 u) {
    return sgSampleExpm1(axis, sharpness, expm1Stable(-2.0f * sharpness), u);
}

// sgPdf given expm1Neg2L = expm1Stable(-2 sharpness).
SRBF_FN float sgPdfExpm1(vec3 axis, float sharpness, float expm1Neg2L, vec3 w) {
    return sgKernel(axis, sharpness, w) / (kTwoPi * sgNormTermExpm1(sharpness, expm1Neg2L));
}

// Solid-angle pdf of sgSample: lambda exp(lambda (dot - 1)) / (2 pi (1 - exp(-2 lambda))).
SRBF_FN float sgPdf(vec3 axis, float sharpness, vec3 w) {
    return sgKernel(axis, sharpness, w) / sgIntegral(sharpness);
}

// Inverse of sgSample: the u that maps to direction w (w unit).
SRBF_FN vec2 sgInvert(vec3 axis, float sharpness, vec3 w) {
    vec3 local = frameToLocal(axis, w);
    float s = oneMinusDot(w, axis);
    float ux;
    if (sharpness < 1e-7f) {
        ux = 0.5f * s;
    } else {
        // s = -log1p(u expm1(-2l)) / l  <=>  u = expm1(-l s) / expm1(-2 l)
        ux = expm1Stable(-sharpness * s) / expm1Stable(-2.0f * sharpness);
    }
    float phi = atan(local.y, local.x);
    if (phi < 0.0f) phi += kTwoPi;
    float uy = phi * kInvTwoPi;
    if (uy >= 1.0f) uy = 0.0f;  // keep u in [0, 1): phi = -0 rounds up to 2 pi
    return vec2(clamp(ux, 0.0f, 1.0f), uy);
}

SRBF_END

#endif
