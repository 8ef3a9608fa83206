// CPU tests of the math shared by the GLSL kernels and the C++ side (shaders/lib/*.glsl):
// common.glsl (expm1Stable, log1pStable), frame.glsl (makeFrame, rotateZ), sg.glsl
// (spherical Gaussian lobes: kernel, integral, product, sampler triad) and rng.glsl (pcg4d).
//
// Every reference is computed in double from the float inputs the function received, and
// every tolerance is written as a multiple of the fp32 unit roundoff u = 2^-24 times the
// condition of the quantity being checked (so a bound says why it is what it is).
// Statistical tests (chi-square, correlation) use fixed seeds, state their sample counts,
// and test at significance 0.01 with a Sidak correction over the tests of one family.
// Each test prints what it measured (max error / bound, p-values) on stdout.
#include <gtest/gtest.h>

#include "stats_util.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <functional>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "lib/common.glsl"
#include "lib/frame.glsl"
#include "lib/rng.glsl"
#include "lib/sampling.glsl"
#include "lib/sg.glsl"

namespace {

using namespace srbf::test;
using glm::dvec3;
using srbf::SgLog;
using srbf::uvec4;
using srbf::vec2;
using srbf::vec3;
using srbf::vec4;

constexpr double kU = 0x1p-24;        // fp32 unit roundoff (half an ulp of 1)
constexpr float kUMax = 1.0f - 0x1p-24f;  // the largest u a 24-bit generator produces
constexpr double kPiD = 3.14159265358979323846;
constexpr double kAlpha = 0.01;

// ---------------------------------------------------------------------------------------
// Helpers

dvec3 toD(vec3 v) { return dvec3(v.x, v.y, v.z); }
vec3 toF(dvec3 v) { return vec3(float(v.x), float(v.y), float(v.z)); }

bool finite3(vec3 v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

// 1 - cos(angle between a and b) for unit doubles, without cancellation.
double omdD(dvec3 a, dvec3 b) {
    dvec3 d = a - b;
    return 0.5 * glm::dot(d, d);
}

// An orthonormal frame in double, built independently of srbf::makeFrame.
struct DFrame {
    dvec3 t, b, n;
};
DFrame dframe(dvec3 n) {
    n = glm::normalize(n);
    dvec3 h = std::fabs(n.x) < 0.6 ? dvec3(1, 0, 0) : dvec3(0, 1, 0);
    dvec3 t = glm::normalize(h - n * glm::dot(h, n));
    return {t, glm::cross(n, t), n};
}
// Direction at s = 1 - cos(theta) and azimuth phi about f.n.
dvec3 dirAt(const DFrame& f, double s, double phi) {
    double sinT = std::sqrt(std::max(0.0, s * (2.0 - s)));
    return f.n * (1.0 - s) + sinT * (std::cos(phi) * f.t + std::sin(phi) * f.b);
}

dvec3 randomUnit(std::mt19937_64& rng) {
    std::normal_distribution<double> g;
    for (;;) {
        dvec3 v(g(rng), g(rng), g(rng));
        double l = glm::length(v);
        if (l > 1e-6) return v / l;
    }
}
// A float unit vector (normalised in float, as the renderer's data is).
vec3 randomUnitF(std::mt19937_64& rng) { return glm::normalize(toF(randomUnit(rng))); }

// 24-bit uniforms in [0, 1), the same lattice the GPU rng produces.
float u24(std::mt19937_64& rng) { return float(rng() >> 40) * 0x1p-24f; }

double logUniform(std::mt19937_64& rng, double lo, double hi) {
    std::uniform_real_distribution<double> d(std::log(lo), std::log(hi));
    return std::exp(d(rng));
}

// Size of one fp32 ulp at |x|.
double floatUlp(double x) {
    x = std::fabs(x);
    if (x < double(std::numeric_limits<float>::min())) return double(std::numeric_limits<float>::denorm_min());
    int e;
    std::frexp(x, &e);
    return std::ldexp(1.0, e - 24);
}

// Gauss-Legendre nodes and weights on [-1, 1] (Newton on the Legendre recurrence).
struct Gl {
    std::vector<double> x, w;
};
Gl gaussLegendre(int n) {
    Gl g;
    g.x.resize(n);
    g.w.resize(n);
    for (int i = 0; i < n; ++i) {
        double z = std::cos(kPiD * (i + 0.75) / (n + 0.5)), pp = 0.0;
        for (int it = 0; it < 100; ++it) {
            double p1 = 1.0, p2 = 0.0;
            for (int j = 1; j <= n; ++j) {
                double p3 = p2;
                p2 = p1;
                p1 = ((2.0 * j - 1.0) * z * p2 - (j - 1.0) * p3) / j;
            }
            pp = n * (z * p1 - p2) / (z * z - 1.0);
            double z1 = z;
            z = z1 - p1 / pp;
            if (std::fabs(z - z1) < 1e-15) break;
        }
        g.x[i] = z;
        g.w[i] = 2.0 / ((1.0 - z * z) * pp * pp);
    }
    return g;
}

// Integral over S^2 of f(w) for a lobe of sharpness lambda about fr.n, in (s = 1 - cos, phi):
// dOmega = ds dphi. s is split into geometric panels [0, s0], [s0, 2 s0], ... up to 2 with
// s0 <= 1e-3 / lambda, so that every panel sees exp(-lambda s) vary by a bounded factor;
// 16-point Gauss-Legendre per panel; phi by the periodic trapezoid rule.
template <class F>
double sphereQuad(const DFrame& fr, double lambda, int nPhi, F&& f) {
    static const Gl gl = gaussLegendre(16);
    std::vector<double> edges{0.0};
    for (double x = 1e-3 / std::max(lambda, 1.0); x < 2.0; x *= 2.0) edges.push_back(x);
    edges.push_back(2.0);
    double sum = 0.0, dphi = 2.0 * kPiD / nPhi;
    for (size_t p = 0; p + 1 < edges.size(); ++p) {
        double mid = 0.5 * (edges[p] + edges[p + 1]), half = 0.5 * (edges[p + 1] - edges[p]);
        for (size_t i = 0; i < gl.x.size(); ++i) {
            double s = mid + half * gl.x[i], inner = 0.0;
            for (int j = 0; j < nPhi; ++j) inner += f(s, dirAt(fr, s, (j + 0.5) * dphi));
            sum += gl.w[i] * half * dphi * inner;
        }
    }
    return sum;
}

// The axes every per-lobe test runs on: the poles exactly, just off the poles, just on
// either side of the equator (makeFrame switches branch on the sign of z), x, y, random.
std::vector<vec3> testAxes() {
    return {vec3(0, 0, 1),
            vec3(0, 0, -1),
            glm::normalize(vec3(1e-4f, 2e-4f, 1.0f)),
            glm::normalize(vec3(-3e-5f, 1e-5f, -1.0f)),
            glm::normalize(vec3(1e-7f, 0.0f, -1.0f)),
            vec3(1, 0, 0),
            vec3(0, 1, 0),
            glm::normalize(vec3(0.6f, 0.8f, -1e-7f)),
            glm::normalize(vec3(0.3f, -0.5f, 0.8f))};
}

std::string str(vec3 v) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "(%.8g, %.8g, %.8g)", v.x, v.y, v.z);
    return buf;
}

// ---------------------------------------------------------------------------------------
// common.glsl

// expm1Stable / log1pStable against libm in double: error in fp32 ulps of the true value.
// Bound: 3 ulp (exp/log are correctly rounded to < 1 ulp in glibc's float versions; the
// Kahan correction and the subtraction add at most about one ulp each).
TEST(Common, Expm1StableMatchesLibm) {
    double maxUlp = 0.0, worstX = 0.0;
    auto check = [&](float x) {
        double ref = std::expm1(double(x));
        double got = srbf::expm1Stable(x);
        if (!(ref > -1.0)) ref = -1.0;  // rounds to -1 in float
        double e = std::fabs(got - ref) / floatUlp(ref);
        if (!(e <= maxUlp)) {
            maxUlp = e;
            worstX = x;
        }
    };
    // |x| from 1e-38 to 88 (exp overflows fp32 at 88.7), geometric, both signs.
    for (double a = 1e-38; a < 88.0; a *= 1.0001) {
        check(float(a));
        check(float(-a));
    }
    std::mt19937_64 rng(1);
    std::uniform_real_distribution<float> d(-2.0f, 2.0f);
    for (int i = 0; i < 1000000; ++i) check(d(rng));
    std::printf("[measured] expm1Stable: max error %.3f ulp at x = %.9g (bound 3)\n", maxUlp, worstX);
    EXPECT_LE(maxUlp, 3.0) << "at x = " << worstX;
    EXPECT_EQ(srbf::expm1Stable(0.0f), 0.0f);
    EXPECT_TRUE(std::signbit(srbf::expm1Stable(-0.0f)));
    EXPECT_EQ(srbf::expm1Stable(-1e4f), -1.0f);
    EXPECT_EQ(srbf::expm1Stable(-std::numeric_limits<float>::infinity()), -1.0f);
    EXPECT_EQ(srbf::expm1Stable(std::numeric_limits<float>::infinity()), std::numeric_limits<float>::infinity());
}

TEST(Common, Log1pStableMatchesLibm) {
    double maxUlp = 0.0, worstX = 0.0;
    auto check = [&](float x) {
        double ref = std::log1p(double(x));
        double got = srbf::log1pStable(x);
        double e = std::fabs(got - ref) / floatUlp(ref);
        if (!(e <= maxUlp)) {
            maxUlp = e;
            worstX = x;
        }
    };
    for (double a = 1e-38; a < 1e38; a *= 1.0001) {
        check(float(a));
        if (a < 1.0) check(float(-a));
    }
    // Towards -1: x = -1 + k 2^-24 (1 - 2^-24 is the closest float above -1).
    for (int k = 1; k < 1 << 16; ++k) check(-1.0f + float(k) * 0x1p-24f);
    std::mt19937_64 rng(2);
    std::uniform_real_distribution<float> d(-0.999f, 2.0f);
    for (int i = 0; i < 1000000; ++i) check(d(rng));
    std::printf("[measured] log1pStable: max error %.3f ulp at x = %.9g (bound 3)\n", maxUlp, worstX);
    EXPECT_LE(maxUlp, 3.0) << "at x = " << worstX;
    EXPECT_EQ(srbf::log1pStable(0.0f), 0.0f);
    EXPECT_TRUE(std::signbit(srbf::log1pStable(-0.0f)));
    EXPECT_EQ(srbf::log1pStable(-1.0f), -std::numeric_limits<float>::infinity());
}

// oneMinusDot is the geometric 1 - cos(angle) to a few u relative even though float "unit"
// vectors have |v|^2 = 1 +- a few u: |a-b|^2 = (|a|-|b|)^2 + 2|a||b|(1 - cos), and the
// first term is O(u^2). (The literal 1 - dot(a, b) is off by O(u) absolute, which is a
// relative error lambda * u in a lobe: 1e-3 at lambda = 1e4.)
TEST(Common, OneMinusDotIsGeometric) {
    std::mt19937_64 rng(3);
    double worst = 0.0;
    for (int i = 0; i < 200000; ++i) {
        vec3 a = randomUnitF(rng);
        double ang = logUniform(rng, 1e-6, 3.0);
        DFrame fr = dframe(toD(a));
        std::uniform_real_distribution<double> ph(0, 2 * kPiD);
        vec3 b = glm::normalize(toF(dirAt(fr, 1.0 - std::cos(ang), ph(rng))));
        dvec3 ad = glm::normalize(toD(a)), bd = glm::normalize(toD(b));
        double ref = omdD(ad, bd);
        double got = srbf::oneMinusDot(a, b);
        // relative 8u, plus u^2-level absolute from the norm mismatch
        double tol = 8 * kU * ref + 16 * kU * kU;
        worst = std::max(worst, std::fabs(got - ref) / tol);
    }
    std::printf("[measured] oneMinusDot: max error / bound = %.3f\n", worst);
    EXPECT_LE(worst, 1.0);
}

// ---------------------------------------------------------------------------------------
// frame.glsl

// makeFrame: t, b unit, mutually orthogonal and orthogonal to n, cross(t, b) = n.
// Bound 4u per quantity (Duff et al. report errors of a few u for this construction).
TEST(Frame, MakeFrameOrthonormalRightHanded) {
    std::vector<vec3> normals;
    for (vec3 a : testAxes()) normals.push_back(a);
    std::mt19937_64 rng(4);
    std::uniform_real_distribution<double> ph(0, 2 * kPiD);
    for (double zs : {1.0, -1.0}) {
        // Within 1e-8 .. 1 radian of each pole, and within 1e-8 .. 1e-2 of the equator on both sides.
        for (int i = 0; i < 20000; ++i) {
            double ang = logUniform(rng, 1e-8, 1.0), p = ph(rng);
            normals.push_back(glm::normalize(toF(dvec3(std::sin(ang) * std::cos(p), std::sin(ang) * std::sin(p), zs * std::cos(ang)))));
            double z = zs * logUniform(rng, 1e-8, 1e-2);
            normals.push_back(glm::normalize(toF(dvec3(std::sqrt(1 - z * z) * std::cos(p), std::sqrt(1 - z * z) * std::sin(p), z))));
        }
    }
    for (int i = 0; i < 200000; ++i) normals.push_back(randomUnitF(rng));
    double worst = 0.0;
    vec3 worstN(0);
    for (vec3 n : normals) {
        vec3 t, b;
        srbf::makeFrame(n, t, b);
        dvec3 td = toD(t), bd = toD(b), nd = toD(n);
        double nn = std::fabs(glm::length(nd) - 1.0);  // the input's own deviation
        double e = std::max({std::fabs(glm::length(td) - 1.0), std::fabs(glm::length(bd) - 1.0),
                             std::fabs(glm::dot(td, bd)), std::fabs(glm::dot(td, nd)),
                             std::fabs(glm::dot(bd, nd)), glm::length(glm::cross(td, bd) - nd)});
        double r = e / (4 * kU + 2 * nn);
        if (!(r <= worst)) {
            worst = r;
            worstN = n;
        }
        ASSERT_TRUE(finite3(t) && finite3(b)) << str(n);
    }
    std::printf("[measured] makeFrame: %zu normals, max orthonormality error / (4u + 2|1-|n||) = %.3f at n = %s\n",
                normals.size(), worst, str(worstN).c_str());
    EXPECT_LE(worst, 1.0) << "at n = " << str(worstN);
}

// frameToLocal(frameToWorld(v)) = F^T F v: F's columns are orthonormal to 4u each (above),
// so |F^T F - I| <= ~8u, plus two 3-term dot products of about 2u each: bound 16u.
TEST(Frame, LocalWorldRoundTrip) {
    std::mt19937_64 rng(5);
    double worst = 0.0;
    std::vector<vec3> normals = testAxes();
    for (int i = 0; i < 1000; ++i) normals.push_back(randomUnitF(rng));
    for (vec3 n : normals)
        for (int k = 0; k < 100; ++k) {
            vec3 v = randomUnitF(rng);
            vec3 r = srbf::frameToLocal(n, srbf::frameToWorld(n, v));
            worst = std::max(worst, glm::length(toD(r) - toD(v)) / (16 * kU));
            // local z is the component along n
            vec3 l = srbf::frameToLocal(n, v);
            worst = std::max(worst, std::fabs(double(l.z) - glm::dot(toD(n), toD(v))) / (16 * kU));
        }
    std::printf("[measured] frameToLocal(frameToWorld(v)) - v: max / 16u = %.3f\n", worst);
    EXPECT_LE(worst, 1.0);
}

// rotateZ: length and z preserved (c^2 + s^2 = 1 to about 2u), the angle advances by phi.
TEST(Frame, RotateZPreservesLength) {
    std::mt19937_64 rng(6);
    std::uniform_real_distribution<float> ph(float(-4 * kPiD), float(4 * kPiD));
    double worstLen = 0.0, worstRot = 0.0;
    for (int i = 0; i < 500000; ++i) {
        vec3 v = randomUnitF(rng) * float(logUniform(rng, 1e-3, 1e3));
        float phi = ph(rng);
        vec3 r = srbf::rotateZ(v, phi);
        dvec3 vd = toD(v);
        double len = glm::length(vd);
        worstLen = std::max(worstLen, std::fabs(glm::length(toD(r)) - len) / (4 * kU * len));
        EXPECT_EQ(r.z, v.z);
        double c = std::cos(double(phi)), s = std::sin(double(phi));
        dvec3 ref(c * vd.x - s * vd.y, s * vd.x + c * vd.y, vd.z);
        worstRot = std::max(worstRot, glm::length(toD(r) - ref) / (4 * kU * len));
    }
    std::printf("[measured] rotateZ: max |len error| / 4u|v| = %.3f, max |r - exact| / 4u|v| = %.3f\n", worstLen, worstRot);
    EXPECT_LE(worstLen, 1.0);
    EXPECT_LE(worstRot, 1.0);
}

// ---------------------------------------------------------------------------------------
// sg.glsl: kernel and integral

// sgKernel against exp(-lambda (1 - cos)) in double with the angle of the float inputs.
// Bound on the log: 8u * (1 + lambda (1 - cos)) (few-u relative error of 1 - cos, times
// the exponent; plus exp's own error).
TEST(Sg, KernelMatchesDouble) {
    std::mt19937_64 rng(7);
    std::uniform_real_distribution<double> ph(0, 2 * kPiD);
    double worst = 0.0;
    int n = 0;
    for (vec3 axis : testAxes()) {
        DFrame fr = dframe(toD(axis));
        for (int i = 0; i < 20000; ++i) {
            float lambda = float(logUniform(rng, 1e-3, 1e4));
            double s = std::min(2.0, -std::log(1.0 - u24(rng)) / lambda);
            vec3 w = glm::normalize(toF(dirAt(fr, s, ph(rng))));
            double e = -double(lambda) * omdD(glm::normalize(toD(w)), fr.n);
            double got = srbf::sgKernel(axis, lambda, w);
            if (e < -87.0) {
                EXPECT_LE(got, 2e-38);
                continue;
            }
            worst = std::max(worst, std::fabs(std::log(got) - e) / (8 * kU * (1.0 + std::fabs(e))));
            ++n;
        }
    }
    std::printf("[measured] sgKernel: %d points, max |log error| / 8u(1 + |exponent|) = %.3f\n", n, worst);
    EXPECT_LE(worst, 1.0);
}

// sgIntegral and sgLogIntegral against quadrature of exp(-lambda s) in double (the
// quadrature itself is first checked against the closed form to 1e-12). Bound 8u: the
// closed form is 4 roundings (2pi, expm1, division, product) of well-conditioned values.
TEST(Sg, IntegralMatchesQuadrature) {
    std::vector<float> lambdas{0.0f, 1e-8f, 9.9e-8f, 1e-7f, 1.01e-7f};
    for (double l = 1e-3; l <= 1e4 * 1.0001; l *= std::pow(10.0, 0.125)) lambdas.push_back(float(l));
    double worst = 0.0, worstLog = 0.0, worstQuad = 0.0;
    DFrame fr = dframe(dvec3(0, 0, 1));
    for (float lambda : lambdas) {
        double ld = lambda;
        double quad = sphereQuad(fr, ld, 1, [&](double s, dvec3) { return std::exp(-ld * s); });
        double closed = ld > 0 ? 2 * kPiD * (-std::expm1(-2 * ld)) / ld : 4 * kPiD;
        worstQuad = std::max(worstQuad, std::fabs(quad / closed - 1.0));
        ASSERT_LE(std::fabs(quad / closed - 1.0), 1e-12) << "quadrature itself, lambda = " << lambda;
        double got = srbf::sgIntegral(lambda);
        worst = std::max(worst, std::fabs(got / quad - 1.0) / (8 * kU));
        SgLog g{vec3(0, 0, 1), lambda, 0.0f};
        for (float la : {-80.0f, 0.0f, 3.0f}) {
            g.logAmp = la;
            double e = std::fabs(srbf::sgLogIntegral(g) - (la + std::log(quad)));
            worstLog = std::max(worstLog, e / (8 * kU * (1.0 + std::fabs(la + std::log(quad)))));
        }
    }
    std::printf("[measured] sgIntegral: %zu sharpness values in [0, 1e4], quadrature vs closed form %.2e, "
                "max rel error / 8u = %.3f; sgLogIntegral max / 8u(1+|value|) = %.3f\n",
                lambdas.size(), worstQuad, worst, worstLog);
    EXPECT_LE(worst, 1.0);
    EXPECT_LE(worstLog, 1.0);
}

// The float kernel integrated over the sphere (about each test axis, in a frame that is not
// makeFrame's) equals sgIntegral, and sgPdf integrates to 1. Bound 16u: the kernel's
// pointwise error is ~8u(1 + lambda s), whose lobe-weighted mean is ~16u, plus 8u for the
// closed form; the quadrature error is < 1e-12.
TEST(Sg, KernelAndPdfIntegrals) {
    double worstK = 0.0, worstP = 0.0, maxDev = 0.0;
    int n = 0;
    for (vec3 axis : testAxes()) {
        DFrame fr = dframe(toD(axis));
        for (float lambda : {0.0f, 1e-3f, 0.1f, 1.0f, 4.0f, 30.0f, 300.0f, 3000.0f, 1e4f}) {
            double k = sphereQuad(fr, lambda, 32, [&](double, dvec3 w) { return double(srbf::sgKernel(axis, lambda, toF(w))); });
            double p = sphereQuad(fr, lambda, 32, [&](double, dvec3 w) { return double(srbf::sgPdf(axis, lambda, toF(w))); });
            worstK = std::max(worstK, std::fabs(k / srbf::sgIntegral(lambda) - 1.0) / (24 * kU));
            worstP = std::max(worstP, std::fabs(p - 1.0) / (24 * kU));
            maxDev = std::max(maxDev, std::fabs(p - 1.0));
            ++n;
        }
    }
    std::printf("[measured] %d (axis, lambda) pairs: |int kernel / sgIntegral - 1| / 24u max %.3f; "
                "|int pdf - 1| max %.3g (/24u = %.3f)\n", n, worstK, maxDev, worstP);
    EXPECT_LE(worstK, 1.0);
    EXPECT_LE(worstP, 1.0);
}

// ---------------------------------------------------------------------------------------
// sg.glsl: product (eq. 10)

// Checks the product lobe p = sgProduct(g1, g2) against ln G1(w) + ln G2(w) in double at
// direction w. The product lobe is evaluated as the kernel sees it (its axis normalised;
// the kernel is insensitive to |axis| - 1 as shown above). The bound is 8u times the
// condition of the exponent: the log-amplitudes, each lobe's exponent, and the rounding of
// v = l1 x1 + l2 x2 (|dv| ~ u (l1 + l2)), which moves the product's exponent at w by about
// |dv| (|w - xp| + (1 - w.xp)). Where the product falls back to the uniform lobe
// (|v| < kSgUniformSharpness) it drops a term of size <= 2|v|, which is allowed for.
struct ProductStats {
    double worst = 0.0;
    int points = 0, pairs = 0, uniform = 0;
    std::string worstCase;
};

void checkProduct(const SgLog& g1, const SgLog& g2, std::mt19937_64& rng, ProductStats& st, const char* what) {
    SgLog p = srbf::sgProduct(g1, g2);
    ++st.pairs;
    ASSERT_TRUE(std::isfinite(p.logAmp) && std::isfinite(p.sharpness) && finite3(p.axis)) << what;
    ASSERT_GE(p.sharpness, 0.0f);
    dvec3 x1 = glm::normalize(toD(g1.axis)), x2 = glm::normalize(toD(g2.axis));
    double l1 = g1.sharpness, l2 = g2.sharpness;
    dvec3 v = l1 * x1 + l2 * x2;
    double lpTrue = glm::length(v);
    dvec3 xp = glm::normalize(toD(p.axis));
    double lp = p.sharpness;
    double fallback = 0.0;
    if (p.sharpness == 0.0f) {
        ++st.uniform;
        fallback = 2.0 * lpTrue;
        EXPECT_LT(lpTrue, 1.01 * double(srbf::kSgUniformSharpness) + 4 * kU * (l1 + l2)) << what;
    }
    std::vector<dvec3> ws{xp, x1, x2, -xp};
    std::uniform_real_distribution<double> ph(0, 2 * kPiD);
    for (int i = 0; i < 24; ++i) ws.push_back(randomUnit(rng));
    auto around = [&](dvec3 c, double l, int k) {
        DFrame fr = dframe(c);
        for (int i = 0; i < k; ++i) {
            double s = std::min(2.0, -std::log(1.0 - u24(rng)) / std::max(l, 1e-3));
            ws.push_back(dirAt(fr, s, ph(rng)));
        }
    };
    if (lpTrue > 0) around(v / lpTrue, lpTrue, 24);
    around(x1, l1, 8);
    around(x2, l2, 8);
    for (dvec3 w : ws) {
        double ref = double(g1.logAmp) + double(g2.logAmp) - l1 * omdD(w, x1) - l2 * omdD(w, x2);
        double got = double(p.logAmp) - lp * omdD(w, xp);
        double cond = std::fabs(g1.logAmp) + std::fabs(g2.logAmp) + l1 * omdD(w, x1) + l2 * omdD(w, x2) +
                      (l1 + l2) * (glm::length(w - xp) + omdD(w, xp)) + 1.0;
        double tol = 8 * kU * cond + fallback;
        double r = std::fabs(got - ref) / tol;
        ++st.points;
        if (!(r <= st.worst)) {
            st.worst = r;
            char buf[256];
            std::snprintf(buf, sizeof buf, "%s: l1=%g l2=%g x1=%s x2=%s err=%.3g tol=%.3g", what, l1, l2,
                          str(g1.axis).c_str(), str(g2.axis).c_str(), std::fabs(got - ref), tol);
            st.worstCase = buf;
        }
    }
}

TEST(Sg, ProductEqualsPointwiseProduct) {
    std::mt19937_64 rng(8);
    std::uniform_real_distribution<double> la(-30.0, 30.0);
    ProductStats st;
    auto lobe = [&](vec3 axis, float l) { return SgLog{axis, l, float(la(rng))}; };
    auto perturbed = [&](vec3 a, double delta) {  // a rotated by about delta radians
        DFrame fr = dframe(toD(a));
        return glm::normalize(toF(glm::normalize(fr.n + delta * fr.t)));
    };
    // Random pairs, sharpness log-uniform in [1e-3, 1e4].
    for (int i = 0; i < 3000; ++i)
        checkProduct(lobe(randomUnitF(rng), float(logUniform(rng, 1e-3, 1e4))),
                     lobe(randomUnitF(rng), float(logUniform(rng, 1e-3, 1e4))), rng, st, "random");
    const std::vector<float> ls{1e-3f, 0.1f, 1.0f, 10.0f, 100.0f, 1e3f, 1e4f};
    for (vec3 a : testAxes()) {
        for (float l : ls) {
            // Equal, exactly opposed: the uniform degenerate case, value exp(la1 + la2 - 2l).
            SgLog g1 = lobe(a, l), g2 = lobe(-a, l);
            SgLog p = srbf::sgProduct(g1, g2);
            EXPECT_EQ(p.sharpness, 0.0f) << "l = " << l << " axis " << str(a);
            double ref = double(g1.logAmp) + g2.logAmp - 2.0 * l;
            EXPECT_NEAR(p.logAmp, ref, 8 * kU * (std::fabs(g1.logAmp) + std::fabs(g2.logAmp) + 2.0 * l));
            checkProduct(g1, g2, rng, st, "equal opposed");
            // Nearly opposed, equal and slightly unequal sharpness.
            for (double d : {1e-1, 1e-3, 1e-5, 1e-7}) {
                checkProduct(lobe(a, l), lobe(-perturbed(a, d), l), rng, st, "nearly opposed");
                checkProduct(lobe(a, l), lobe(-perturbed(a, d), l * 1.001f), rng, st, "nearly opposed, unequal");
            }
            // Nearly aligned: with l = 1e4 the naive lp - l1 - l2 would lose 1e-3 absolute.
            for (double d : {0.0, 1e-6, 1e-4, 1e-2, 0.5}) {
                checkProduct(lobe(a, l), lobe(perturbed(a, d), l), rng, st, "nearly aligned");
                checkProduct(lobe(a, l), lobe(perturbed(a, d), 0.3f * l), rng, st, "nearly aligned, unequal");
            }
            // Very different sharpness.
            for (float l2 : {1e-3f, 1e4f})
                for (int k = 0; k < 4; ++k) checkProduct(lobe(a, l), lobe(randomUnitF(rng), l2), rng, st, "different sharpness");
        }
        // A zero-sharpness lobe leaves the other unchanged.
        SgLog g = lobe(a, 50.0f), c = lobe(randomUnitF(rng), 0.0f);
        SgLog p = srbf::sgProduct(g, c);
        EXPECT_NEAR(p.sharpness, 50.0f, 50.0 * 4 * kU);
        EXPECT_LE(glm::length(toD(p.axis) - toD(a)), 4 * kU);
        checkProduct(g, c, rng, st, "times constant");
    }
    // Large sharpness where a*exp(l(dot-1)) products in the naive exp(lp - l1 - l2) form
    // would overflow/underflow fp32: the log-space product stays finite and correct.
    for (int i = 0; i < 200; ++i) {
        vec3 a = randomUnitF(rng);
        checkProduct(lobe(a, 1e4f), lobe(perturbed(a, logUniform(rng, 1e-6, 3.0)), float(logUniform(rng, 100, 1e4))), rng, st, "large");
    }
    std::printf("[measured] sgProduct: %d pairs (%d took the uniform fallback), %d points, max error / bound = %.3f\n"
                "           worst: %s\n", st.pairs, st.uniform, st.points, st.worst, st.worstCase.c_str());
    EXPECT_LE(st.worst, 1.0) << st.worstCase;
}

TEST(Sg, LogIntegralBoundsHold) {
    // The bounds buildProductsCulled skips products with: above the exact log-integral (double,
    // from the float inputs) without their rounding allowance (up to 8 u of the terms), and
    // above the computed float value with it; logLowerBound below ln.
    std::mt19937_64 rng(21);
    std::uniform_real_distribution<double> la(-30.0, 30.0);
    double worstSlack = 1e30, sumSlack = 0.0;
    int n = 0;
    auto check = [&](SgLog g1, SgLog g2) {
        const double l1 = g1.sharpness, l2 = g2.sharpness;
        const dvec3 v = l1 * toD(g1.axis) + l2 * toD(g2.axis);
        const double lp = glm::length(v);
        const double u = 0.5 * glm::dot(toD(g1.axis) - toD(g2.axis), toD(g1.axis) - toD(g2.axis));  // as oneMinusDot
        const double lnA = double(g1.logAmp) + g2.logAmp - 2.0 * l1 * l2 * u / std::max(l1 + l2 + lp, 1e-300);
        const double lnI = lnA + (lp < 1e-12 ? std::log(4.0 * M_PI) : std::log(2.0 * M_PI * -std::expm1(-2.0 * lp) / lp));
        const float computed = srbf::sgLogIntegral(srbf::sgProduct(g1, g2));
        const float bound = srbf::sgProductLogIntegralBound(g1, g2, computed);
        const float allowance = srbf::sgRoundingAllowance(g1.logAmp, g2.logAmp, computed);
        EXPECT_GE(double(bound) - allowance, lnI - 8 * kU * (std::fabs(lnA) + 2.0 * u * std::min(l1, l2) + 4.0) - 1e-6 * std::min(l1, l2))
            << "l1 " << l1 << " l2 " << l2 << " u " << u;
        EXPECT_GT(bound, computed) << "l1 " << l1 << " l2 " << l2 << " u " << u;
        for (const SgLog& g : {g1, g2}) {
            const float one = srbf::sgLogIntegral(g);
            EXPECT_GT(srbf::sgLogIntegralBound(g.logAmp, g.sharpness) + srbf::sgRoundingAllowance(g.logAmp, 0.0f, one), one);
        }
        const double slack = double(bound) - allowance - lnI;
        worstSlack = std::min(worstSlack, slack);
        sumSlack += slack;
        ++n;
    };
    auto lobe = [&](vec3 axis, float l) { return SgLog{axis, l, float(la(rng))}; };
    for (int i = 0; i < 20000; ++i)
        check(lobe(randomUnitF(rng), float(logUniform(rng, 1e-3, 1e4))), lobe(randomUnitF(rng), float(logUniform(rng, 1e-3, 1e4))));
    const std::vector<float> ls{0.0f, 1e-3f, 0.1f, 1.0f, 10.0f, 100.0f, 1e3f, 1e4f};
    for (vec3 a : testAxes())
        for (float l : ls)
            for (float l2 : ls) {
                check(lobe(a, l), lobe(a, l2));   // aligned
                check(lobe(a, l), lobe(-a, l2));  // opposed (equal: the uniform fallback)
                check(lobe(a, l), lobe(randomUnitF(rng), l2));
            }
    for (int i = 0; i < 10000; ++i) {
        const float x = float(logUniform(rng, 1e-30, 1e30));
        EXPECT_LE(double(srbf::logLowerBound(x)), std::log(double(x)) + 1e-5) << x;
        EXPECT_GE(double(srbf::logLowerBound(x)), std::log(double(x)) - 0.07) << x;
    }
    std::printf("[measured] sgProductLogIntegralBound: %d pairs, slack over the exact value min %.3g, mean %.3g\n", n,
                worstSlack, sumSlack / n);
}

// ---------------------------------------------------------------------------------------
// sg.glsl: the sampler triad (sgSample, sgPdf, sgInvert)

// Chi-square goodness of fit of sgSample against sgPdf, as Mitsuba's chi2.py.
// Cells: 40 in q = expm1(-l s) / expm1(-2 l) (s = 1 - cos about the axis; q is uniform for
// an exact sampler, so the cells stay useful at any sharpness) times 20 in phi, phi measured
// in a double frame of this test's own. q and phi are computed in double from the sampled
// direction. Expected counts: N times the integral of the float sgPdf over each cell, by
// 8x8 Gauss-Legendre in (q, phi) with the Jacobian ds/dq in double: the pdf enters only
// through that integral. N = 4e5 samples per (sharpness, axis), 24-bit uniforms.
struct Chi2Setup {
    int nq = 40, nphi = 20;
    int n = 400000;
};

double qOfS(double l, double s) { return l > 0 ? std::expm1(-l * s) / std::expm1(-2 * l) : 0.5 * s; }
double sOfQ(double l, double q) { return l > 0 ? std::min(2.0, -std::log1p(q * std::expm1(-2 * l)) / l) : 2 * q; }
double dsdq(double l, double q) { return l > 0 ? -std::expm1(-2 * l) / (l * (1.0 + q * std::expm1(-2 * l))) : 2.0; }

Chi2 chi2Sampler(vec3 axis, float lambda, vec3 pdfAxis, float pdfLambda, uint64_t seed, const Chi2Setup& cs) {
    static const Gl gl = gaussLegendre(8);
    DFrame fr = dframe(toD(axis));
    double l = lambda;
    std::vector<double> obs(cs.nq * cs.nphi, 0.0), expd(cs.nq * cs.nphi, 0.0);
    std::mt19937_64 rng(seed);
    for (int i = 0; i < cs.n; ++i) {
        vec2 u(u24(rng), u24(rng));
        dvec3 w = glm::normalize(toD(srbf::sgSample(axis, lambda, u)));
        double q = qOfS(l, omdD(w, fr.n));
        double phi = std::atan2(glm::dot(w, fr.b), glm::dot(w, fr.t));
        if (phi < 0) phi += 2 * kPiD;
        int iq = std::clamp(int(q * cs.nq), 0, cs.nq - 1);
        int ip = std::clamp(int(phi / (2 * kPiD) * cs.nphi), 0, cs.nphi - 1);
        obs[iq * cs.nphi + ip] += 1.0;
    }
    double dq = 1.0 / cs.nq, dp = 2 * kPiD / cs.nphi;
    for (int iq = 0; iq < cs.nq; ++iq)
        for (int ip = 0; ip < cs.nphi; ++ip) {
            double sum = 0.0;
            for (size_t a = 0; a < gl.x.size(); ++a) {
                double q = (iq + 0.5 + 0.5 * gl.x[a]) * dq;
                double s = sOfQ(l, q), jac = dsdq(l, q);
                for (size_t b = 0; b < gl.x.size(); ++b) {
                    double phi = (ip + 0.5 + 0.5 * gl.x[b]) * dp;
                    sum += gl.w[a] * gl.w[b] * jac * srbf::sgPdf(pdfAxis, pdfLambda, toF(dirAt(fr, s, phi)));
                }
            }
            expd[iq * cs.nphi + ip] = cs.n * sum * 0.25 * dq * dp;
        }
    return chi2Test(obs, expd);
}

const std::vector<float> kChi2Lambdas{0.0f, 5e-8f, 2e-7f, 1e-3f, 0.1f, 1.0f, 3.0f, 9.0f, 30.0f, 100.0f, 1e3f, 1e4f};

TEST(SgSampler, Chi2SampleMatchesPdf) {
    Chi2Setup cs;
    std::vector<vec3> axes = testAxes();
    int nTests = int(kChi2Lambdas.size() * axes.size());
    double alpha = sidak(kAlpha, nTests), minP = 1.0;
    uint64_t seed = 100;
    std::printf("[measured] chi2 sgSample vs sgPdf: %d tests x %d samples, %dx%d cells, per-test alpha %.3g\n",
                nTests, cs.n, cs.nq, cs.nphi, alpha);
    for (float lambda : kChi2Lambdas) {
        std::printf("           lambda %-8g p:", lambda);
        for (vec3 axis : axes) {
            Chi2 r = chi2Sampler(axis, lambda, axis, lambda, seed++, cs);
            std::printf(" %.3f", r.p);
            minP = std::min(minP, r.p);
            EXPECT_GT(r.p, alpha) << "lambda " << lambda << " axis " << str(axis) << " chi2 " << r.stat << " dof " << r.dof;
        }
        std::printf("\n");
    }
    std::printf("           min p = %.4f\n", minP);
}

// The chi-square test has the power to see small errors: the same samples are tested
// against the pdf of a slightly wrong lobe (sharpness scaled by f, or axis tilted by a
// fraction g of the lobe's angular width 1/sqrt(lambda)), and must be rejected with
// p < 1e-6: f = 1.1 and g = 0.1 for lambda >= 1, f = 1.03 and g = 0.03 for lambda >= 10.
// (At lambda = 0.1 the lobe is nearly uniform and the same errors change the pdf by < 1%;
// those p-values are printed only.)
TEST(SgSampler, Chi2Power) {
    Chi2Setup cs;
    vec3 axis = glm::normalize(vec3(0.3f, -0.5f, 0.8f));
    DFrame fr = dframe(toD(axis));
    for (float lambda : {0.1f, 1.0f, 10.0f, 1e4f}) {
        std::printf("[measured] chi2 power, lambda %g:", lambda);
        for (float f : {1.03f, 1.1f, 1.3f}) {
            Chi2 r = chi2Sampler(axis, lambda, axis, f * lambda, 7, cs);
            std::printf(" f=%g p=%.2g", f, r.p);
            if ((lambda >= 1.0f && f >= 1.1f) || (lambda >= 10.0f && f >= 1.03f)) {
                EXPECT_LT(r.p, 1e-6) << lambda << " " << f;
            }
        }
        for (double g : {0.03, 0.1}) {
            double ang = g / std::sqrt(double(lambda));
            vec3 tilted = glm::normalize(toF(fr.n * std::cos(ang) + fr.t * std::sin(ang)));
            Chi2 r = chi2Sampler(axis, lambda, tilted, lambda, 7, cs);
            std::printf(" g=%g p=%.2g", g, r.p);
            if ((lambda >= 1.0f && g >= 0.1) || (lambda >= 10.0f && g >= 0.03)) {
                EXPECT_LT(r.p, 1e-6) << lambda << " " << g;
            }
        }
        std::printf("\n");
    }
}

// The sampled direction sits where the exact inverse CDF (in double) puts it, measured from
// the axis (s = 1 - cos) on the near side and from the antipode (r = 1 + cos) on the far
// side, so that wide lobes are accurate near the antipode too. Bound: 8u (d + sqrt(2 d)) +
// 32u^2, d = min(s, r): a few-u relative error in d, plus a displacement delta <= 8u of the
// direction, which moves d by at most delta sqrt(2d) + delta^2 / 2.
TEST(SgSampler, SampleMatchesInverseCdf) {
    std::mt19937_64 rng(12);
    double worst = 0.0;
    std::string worstCase;
    std::vector<float> lambdas{0.0f, 5e-8f, 1e-7f, 1e-3f, 0.1f, 1.0f, 5.0f, 19.0f, 21.0f, 100.0f, 1e4f};
    for (vec3 axis : testAxes()) {
        dvec3 a = glm::normalize(toD(axis));
        for (float lambda : lambdas) {
            std::vector<float> ux{0.0f, 0x1p-24f, 1e-6f, 0.5f, 1.0f - 1e-6f};
            for (int k = 1; k <= 64; ++k) ux.push_back(1.0f - float(k) * 0x1p-24f);
            for (int i = 0; i < 2000; ++i) ux.push_back(u24(rng));
            double l = lambda;
            for (float u : ux) {
                dvec3 w = glm::normalize(toD(srbf::sgSample(axis, lambda, vec2(u, u24(rng)))));
                double sRef, rRef;
                if (lambda < 1e-7f) {
                    sRef = 2.0 * u;
                    rRef = 2.0 * (1.0 - u);
                } else {
                    sRef = -std::log1p(u * std::expm1(-2 * l)) / l;
                    rRef = std::log1p((1.0 - u) * std::expm1(2 * l)) / l;
                }
                bool near = sRef <= rRef;
                double d = near ? sRef : rRef;
                double got = near ? omdD(w, a) : omdD(w, -a);
                double e = std::fabs(got - d) / (8 * kU * (d + std::sqrt(2 * d)) + 32 * kU * kU);
                if (!(e <= worst)) {
                    worst = e;
                    char buf[160];
                    std::snprintf(buf, sizeof buf, "lambda %g u %.9g axis %s %s got %.9g ref %.9g", lambda, u,
                                  str(axis).c_str(), near ? "s" : "r", got, d);
                    worstCase = buf;
                }
            }
        }
    }
    std::printf("[measured] sgSample vs exact inverse CDF: max error / bound = %.3f (%s)\n", worst,
                worstCase.c_str());
    EXPECT_LE(worst, 1.0) << worstCase;
}

// sgInvert(sgSample(u)) == u. The bound on u.x follows the conditioning: u.x = F(s) with
// F' = l exp(-l s) / (1 - exp(-2 l)), and s of a float direction is known to about
// 8u (s + sqrt(2s)) (relative rounding plus a few-u displacement of the direction), so
// |du.x| <= 8u + F'(s) 8u (s + sqrt(2 s)). For phi the arc length sin(theta) |dphi| is
// bounded by 16u (a few-u displacement of w, phi = 2 pi u.y rounding).
TEST(SgSampler, InvertInvertsSample) {
    std::mt19937_64 rng(9);
    double worstX = 0.0, worstY = 0.0, maxDux = 0.0;
    std::vector<float> lambdas{0.0f, 1e-8f, 1e-7f, 2e-7f, 1e-3f, 0.1f, 1.0f, 9.0f, 100.0f, 1e3f, 1e4f};
    const std::vector<float> edges{0.0f, 0x1p-24f, 1e-3f, 0.25f, 0.5f, 0.999f, kUMax};
    int n = 0;
    for (vec3 axis : testAxes())
        for (float lambda : lambdas) {
            std::vector<vec2> us;
            for (float a : edges)
                for (float b : edges) us.emplace_back(a, b);
            for (int i = 0; i < 2000; ++i) us.emplace_back(u24(rng), u24(rng));
            double l = lambda;
            for (vec2 u : us) {
                vec3 w = srbf::sgSample(axis, lambda, u);
                vec2 r = srbf::sgInvert(axis, lambda, w);
                ASSERT_TRUE(std::isfinite(r.x) && std::isfinite(r.y));
                double s = sOfQ(l, u.x);
                double fp = l > 0 ? l * std::exp(-l * s) / (-std::expm1(-2 * l)) : 0.5;
                double tolX = 8 * kU + fp * 8 * kU * (s + std::sqrt(2 * s));
                double dux = std::fabs(double(r.x) - u.x);
                worstX = std::max(worstX, dux / tolX);
                maxDux = std::max(maxDux, dux);
                double dphi = 2 * kPiD * (double(r.y) - u.y);
                dphi -= 2 * kPiD * std::round(dphi / (2 * kPiD));
                double sinT = std::sqrt(std::max(0.0, s * (2 - s)));
                worstY = std::max(worstY, sinT * std::fabs(dphi) / (16 * kU));
                ++n;
            }
        }
    std::printf("[measured] sgInvert(sgSample(u)): %d points, max |du.x| = %.3g, max |du.x| / bound = %.3f, "
                "max arc(dphi) / 16u = %.3f\n", n, maxDux, worstX, worstY);
    EXPECT_LE(worstX, 1.0);
    EXPECT_LE(worstY, 1.0);
}

// Sampled directions are unit to 3u: glm::normalize is v * inversesqrt(dot(v, v)); the dot
// product costs ~1.25u in |v|, 1/sqrt ~1u (two roundings), the product 0.5u.
TEST(SgSampler, SamplesAreUnit) {
    std::mt19937_64 rng(10);
    double worst = 0.0;
    for (vec3 axis : testAxes())
        for (float lambda : {0.0f, 1e-3f, 1.0f, 30.0f, 1e4f})
            for (int i = 0; i < 20000; ++i) {
                vec3 w = srbf::sgSample(axis, lambda, vec2(u24(rng), u24(rng)));
                worst = std::max(worst, std::fabs(glm::length(toD(w)) - 1.0) / (3 * kU));
            }
    std::printf("[measured] sgSample: max ||w| - 1| / 3u = %.3f\n", worst);
    EXPECT_LE(worst, 1.0);
}

// Nothing is NaN or Inf, for sharpness 0 and 1e-8 .. 1e4 (around every internal threshold),
// axes at and near the poles, u at the edges 0, 2^-24, 1 - 2^-24 and random.
TEST(SgSampler, FiniteEverywhere) {
    std::vector<float> lambdas{0.0f, 1e-8f, 9.99e-8f, 1e-7f, 1.001e-7f, 1e-6f, 1e-3f, 0.5f, 1.0f, 8.6f, 8.7f,
                               10.0f, 44.0f, 88.0f, 89.0f, 100.0f, 1e3f, 1e4f};
    std::vector<vec3> axes = testAxes();
    const std::vector<float> edges{0.0f, 0x1p-24f, 0.5f, kUMax};
    std::mt19937_64 rng(11);
    int checks = 0;
    for (vec3 axis : axes)
        for (float lambda : lambdas) {
            std::vector<vec2> us;
            for (float a : edges)
                for (float b : edges) us.emplace_back(a, b);
            for (int i = 0; i < 64; ++i) us.emplace_back(u24(rng), u24(rng));
            float integ = srbf::sgIntegral(lambda);
            ASSERT_TRUE(std::isfinite(integ) && integ > 0.0f) << lambda;
            ASSERT_TRUE(std::isfinite(srbf::sgLogIntegral(SgLog{axis, lambda, 0.0f})));
            for (vec2 u : us) {
                vec3 w = srbf::sgSample(axis, lambda, u);
                ASSERT_TRUE(finite3(w)) << lambda << " " << u.x << " " << u.y << " " << str(axis);
                ASSERT_NEAR(glm::length(w), 1.0f, 1e-6f);
                float k = srbf::sgKernel(axis, lambda, w), p = srbf::sgPdf(axis, lambda, w);
                ASSERT_TRUE(std::isfinite(k) && k >= 0.0f && k <= 1.0f);
                ASSERT_TRUE(std::isfinite(p) && p > 0.0f) << "pdf of a sampled direction must be > 0: lambda "
                                                           << lambda << " u " << u.x << " " << u.y;
                vec2 r = srbf::sgInvert(axis, lambda, w);
                ASSERT_TRUE(std::isfinite(r.x) && std::isfinite(r.y) && r.x >= 0 && r.x <= 1 && r.y >= 0 && r.y <= 1);
                // kernel / pdf at the antipode and at random directions too
                vec3 o = randomUnitF(rng);
                ASSERT_TRUE(std::isfinite(srbf::sgPdf(axis, lambda, -axis)) && std::isfinite(srbf::sgPdf(axis, lambda, o)));
                vec2 ro = srbf::sgInvert(axis, lambda, o);
                ASSERT_TRUE(std::isfinite(ro.x) && std::isfinite(ro.y));
                checks += 8;
            }
            for (vec3 other : axes)
                for (float l2 : lambdas)
                    for (vec3 ax2 : {other, -other, axis, -axis}) {
                        SgLog p = srbf::sgProduct(SgLog{axis, lambda, 1.0f}, SgLog{ax2, l2, -2.0f});
                        ASSERT_TRUE(std::isfinite(p.logAmp) && std::isfinite(p.sharpness) && finite3(p.axis))
                            << lambda << " " << l2 << " " << str(axis) << " " << str(ax2);
                        ASSERT_NEAR(glm::length(p.axis), 1.0f, 1e-6f);
                        ASSERT_TRUE(std::isfinite(srbf::sgLogIntegral(p)));
                        ++checks;
                    }
        }
    std::printf("[measured] finiteness: %d checks passed\n", checks);
}

// ---------------------------------------------------------------------------------------
// rng.glsl

TEST(Rng, UintToUnitFloatInRange) {
    // Every one of the 2^24 values (and both ends of each value's low 8 bits) is exactly
    // k 2^-24, so in [0, 1 - 2^-24].
    for (uint32_t k = 0; k < (1u << 24); ++k) {
        float lo = srbf::uintToUnitFloat(k << 8), hi = srbf::uintToUnitFloat((k << 8) | 0xFFu);
        float ref = float(k) * 0x1p-24f;
        if (lo != ref || hi != ref) FAIL() << "k = " << k;
    }
    EXPECT_EQ(srbf::uintToUnitFloat(0u), 0.0f);
    EXPECT_EQ(srbf::uintToUnitFloat(0xFFFFFFFFu), kUMax);
    EXPECT_LT(srbf::uintToUnitFloat(0xFFFFFFFFu), 1.0f);
}

// rand4 uniformity and independence of consecutive counters. For each of the four
// arguments as the running counter k (others fixed, nonzero), N = 2^20 draws:
//  - each output component: chi-square in 1024 equal cells (1023 dof);
//  - the pair (x, y) and (z, w) of one draw: 32x32 cells (joint uniformity across lanes);
//  - serial pairs (c(k), c(k+1)) of each component: 32x32 cells (1023 dof), and Pearson
//    correlation r with z = r sqrt(N) ~ N(0, 1), two-sided.
// 4 counters x (4 + 2 + 4 + 4) = 56 tests, Sidak-corrected to 0.01 overall.
TEST(Rng, Rand4UniformAndUncorrelated) {
    const int n = 1 << 20;
    const int nTests = 4 * 14;
    double alpha = sidak(kAlpha, nTests), minP = 1.0;
    std::string worst;
    auto record = [&](double p, const std::string& what) {
        if (p < minP) {
            minP = p;
            worst = what;
        }
        EXPECT_GT(p, alpha) << what;
    };
    const char* names[4] = {"index", "sampleIndex", "dimension", "seed"};
    for (int arg = 0; arg < 4; ++arg) {
        std::vector<vec4> out(n + 1);
        for (int k = 0; k <= n; ++k) {
            uint32_t a[4] = {12345u, 7u, 3u, 0xC0FFEEu};
            a[arg] = uint32_t(k);
            out[k] = srbf::rand4(a[0], a[1], a[2], a[3]);
        }
        for (int c = 0; c < 4; ++c) {
            std::vector<double> obs(1024, 0.0), expd(1024, double(n) / 1024);
            for (int k = 0; k < n; ++k) {
                float x = out[k][c];
                ASSERT_TRUE(x >= 0.0f && x < 1.0f);
                obs[std::min(1023, int(x * 1024))] += 1;
            }
            record(chi2Test(obs, expd).p, std::string("uniform ") + names[arg] + " c" + std::to_string(c));
        }
        auto joint = [&](auto fa, auto fb, const std::string& what) {
            std::vector<double> obs(1024, 0.0), expd(1024, double(n) / 1024);
            for (int k = 0; k < n; ++k) obs[int(fa(k) * 32) * 32 + int(fb(k) * 32)] += 1;
            record(chi2Test(obs, expd).p, what);
        };
        joint([&](int k) { return out[k].x; }, [&](int k) { return out[k].y; }, std::string("joint xy ") + names[arg]);
        joint([&](int k) { return out[k].z; }, [&](int k) { return out[k].w; }, std::string("joint zw ") + names[arg]);
        for (int c = 0; c < 4; ++c) {
            joint([&](int k) { return out[k][c]; }, [&](int k) { return out[k + 1][c]; },
                  std::string("serial ") + names[arg] + " c" + std::to_string(c));
            double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
            for (int k = 0; k < n; ++k) {
                double x = out[k][c], y = out[k + 1][c];
                sx += x;
                sy += y;
                sxx += x * x;
                syy += y * y;
                sxy += x * y;
            }
            double cov = sxy / n - sx / n * sy / n;
            double r = cov / std::sqrt((sxx / n - sx * sx / n / n) * (syy / n - sy * sy / n / n));
            double z = r * std::sqrt(double(n));
            record(std::erfc(std::fabs(z) / std::sqrt(2.0)), std::string("correlation ") + names[arg] + " c" + std::to_string(c));
        }
    }
    std::printf("[measured] rand4: %d tests of 2^20 draws, per-test alpha %.3g, min p = %.4f (%s)\n", nTests, alpha,
                minP, worst.c_str());
}

TEST(Sobol, MatchesItsGeneratorMatrices) {
    // Dimension 0: van der Corput; dimension 1: direction numbers v_1 = 2^31, v_k+1 = v_k ^ (v_k >> 1)
    // (Pascal's triangle mod 2), x(i) = xor of v_k over the set bits k of i.
    auto byDirections = [](uint32_t i) {
        uint32_t x = 0, v = 1u << 31;
        for (; i != 0; i >>= 1, v ^= v >> 1)
            if (i & 1u) x ^= v;
        return x;
    };
    for (uint32_t i : {0u, 1u, 2u, 3u, 0x80000000u, 0xffffffffu, 0x12345678u}) {
        EXPECT_EQ(srbf::sobol1(i), byDirections(i)) << i;
        uint32_t r = 0;
        for (int b = 0; b < 32; ++b) r |= ((i >> b) & 1u) << (31 - b);
        EXPECT_EQ(srbf::sobol0(i), r) << i;
    }
    for (uint32_t i = 0; i < (1u << 16); ++i) ASSERT_EQ(srbf::sobol1(i * 40503u), byDirections(i * 40503u)) << i;
}

// Whether the 2^m points (coordinates dims of each) are a (t, m, s)-net: each elementary
// interval of volume 2^(t-m) holds 2^t of them.
bool isNet(const std::vector<vec4>& pts, std::vector<int> dims, int t, int m) {
    const int k = m - t, s = int(dims.size());
    std::vector<int> parts(s, 0);
    std::function<bool(int, int)> each = [&](int d, int left) {
        if (d == s - 1) {
            parts[d] = left;
            std::vector<int> count(std::size_t(1) << k, 0);
            for (const vec4& p : pts) {
                uint32_t key = 0;
                for (int e = 0; e < s; ++e) key = (key << parts[e]) | uint32_t(double(p[dims[e]]) * double(1u << parts[e]));
                if (++count[key] > (1 << t)) return false;
            }
            return true;
        }
        for (int q = 0; q <= left; ++q) {
            parts[d] = q;
            if (!each(d + 1, left - q)) return false;
        }
        return true;
    };
    return each(0, k);
}

// Whether the 2^m points pts are a (0, m, 2)-net: one point in every elementary interval
// [a 2^-j, (a + 1) 2^-j) x [b 2^-(m-j), (b + 1) 2^-(m-j)), for every j.
bool isZeroNet(const std::vector<vec2>& pts, int m) {
    std::vector<vec4> p4;
    for (const vec2& p : pts) p4.push_back(vec4(p.x, p.y, 0.0f, 0.0f));
    return isNet(p4, {0, 1}, 0, m);
}

TEST(Sobol, PairsAreZeroTwoSequencesAtEveryScramble) {
    // The raw pair: every aligned block of 2^m points is a (0, m, 2)-net. The sampler's
    // dimensions (scrambled and shuffled per pixel, dimension and seed): the first 2^m samples
    // of a pixel are one, and their 1D parts are stratified in 2^m intervals.
    for (int m = 0; m <= 12; ++m)
        for (uint32_t block : {0u, 1u, 7u, 1000u}) {
            std::vector<vec2> pts;
            for (uint32_t i = 0; i < (1u << m); ++i) {
                const uint32_t k = (block << m) + i;
                pts.push_back(vec2(srbf::uintToUnitFloat(srbf::sobol0(k)), srbf::uintToUnitFloat(srbf::sobol1(k))));
            }
            EXPECT_TRUE(isZeroNet(pts, m)) << "raw, m = " << m << ", block " << block;
        }
    int nets = 0;
    for (uint32_t pixel : {0u, 1u, 4095u, 123456u})
        for (uint32_t dim : {0u, 1u, 5u, 40u})
            for (uint32_t seed : {0u, 7u}) {
                for (int m = 1; m <= 10; ++m) {
                    std::vector<vec2> pts;
                    std::vector<int> strata(std::size_t(1) << m, 0);
                    for (uint32_t i = 0; i < (1u << m); ++i) {
                        const vec3 u = srbf::sample3D(srbf::sampleStream(pixel, i, seed, srbf::kSamplerSobol), dim);
                        pts.push_back(vec2(u.y, u.z));
                        strata[std::size_t(double(u.x) * double(1u << m))]++;
                    }
                    EXPECT_TRUE(isZeroNet(pts, m)) << "pixel " << pixel << " dim " << dim << " seed " << seed << " m " << m;
                    EXPECT_EQ(*std::max_element(strata.begin(), strata.end()), 1) << "1D, pixel " << pixel << " m " << m;
                    ++nets;
                }
            }
    std::printf("[measured] %d scrambled point sets checked as (0, m, 2)-nets, m = 1..10\n", nets);
}

TEST(Sobol, ChoicesMadeWithThePointLeaveEachOutcomeANet) {
    // A technique that chooses an outcome owning [lo, hi) of the 2D point's first coordinate
    // and warps reuseAfterChoice of the point: for dyadic intervals (width 2^-k), the outcome's
    // share of the first 2^m samples is a (0, m - k, 2)-net. Choosing with the separate 1D
    // uniform instead hands the outcome a subset that is not (counted, to show the test can
    // tell them apart).
    const float bounds[][2] = {{0.0f, 0.5f}, {0.5f, 0.75f}, {0.75f, 1.0f}};
    const int widthLog2[] = {1, 2, 2};
    int nets = 0, separateNets = 0, separateChecked = 0;
    for (uint32_t pixel : {0u, 4095u, 123456u})
        for (uint32_t dim : {1u, 2u})
            for (int m = 3; m <= 10; ++m)
                for (int o = 0; o < 3; ++o) {
                    std::vector<vec2> reused, separate;
                    for (uint32_t i = 0; i < (1u << m); ++i) {
                        const vec3 u = srbf::sample3D(srbf::sampleStream(pixel, i, 7u, srbf::kSamplerSobol), dim);
                        if (u.y >= bounds[o][0] && u.y < bounds[o][1])
                            reused.push_back(srbf::reuseAfterChoice(vec2(u.y, u.z), bounds[o][0], bounds[o][1]));
                        if (u.x >= bounds[o][0] && u.x < bounds[o][1]) separate.push_back(vec2(u.y, u.z));
                    }
                    const int mo = m - widthLog2[o];
                    ASSERT_EQ(reused.size(), std::size_t(1) << mo);
                    EXPECT_TRUE(isZeroNet(reused, mo)) << "pixel " << pixel << " dim " << dim << " m " << m << " outcome " << o;
                    ++nets;
                    if (separate.size() == reused.size()) {
                        ++separateChecked;
                        separateNets += isZeroNet(separate, mo);
                    }
                }
    std::printf("[measured] %d outcome point sets are nets; with a separate uniform %d of %d\n", nets, separateNets,
                separateChecked);
    EXPECT_LT(separateNets, separateChecked / 2);
}

TEST(Sobol, Dimensions2And3MatchJoeKuo) {
    // The direction numbers built from Joe and Kuo's table (new-joe-kuo-6.21201, its dimensions
    // 3 and 4: s = 2, a = 1, m = 1 3 and s = 3, a = 1, m = 1 3 1) by the textbook recurrence on the
    // integers m_k, independent of sobol23's recurrence on the 32-bit fractions.
    auto directions = [](int s, uint32_t a, std::vector<uint32_t> m) {
        for (int k = s; k < 32; ++k) {
            uint32_t mk = m[k - s] ^ (m[k - s] << s);
            for (int i = 1; i < s; ++i)
                if ((a >> (s - 1 - i)) & 1u) mk ^= m[k - i] << i;
            m.push_back(mk);
        }
        std::vector<uint32_t> v(32);
        for (int k = 0; k < 32; ++k) v[k] = m[k] << (31 - k);
        return v;
    };
    const std::vector<uint32_t> v2 = directions(2, 1u, {1u, 3u}), v3 = directions(3, 1u, {1u, 3u, 1u});
    auto byDirections = [](const std::vector<uint32_t>& v, uint32_t i) {
        uint32_t x = 0;
        for (int k = 0; k < 32; ++k)
            if ((i >> k) & 1u) x ^= v[k];
        return x;
    };
    for (uint32_t i = 0; i < (1u << 16); ++i) {
        const uint32_t k = i * 40503u ^ (i << 16);
        const srbf::uvec2 x = srbf::sobol23(k);
        ASSERT_EQ(x.x, byDirections(v2, k)) << k;
        ASSERT_EQ(x.y, byDirections(v3, k)) << k;
    }
    // Points n = 5, 100, 1023 of SciPy 1.10's unscrambled Sobol' (Gray-code order, so index
    // n ^ (n >> 1) here), dimensions 2 and 3, times 2^32.
    const uint32_t scipy[][3] = {{5u, 536870912u, 1610612736u}, {100u, 3321888768u, 3120562176u},
                                 {1023u, 2629828608u, 624951296u}};
    for (const auto& p : scipy) {
        const srbf::uvec2 x = srbf::sobol23(p[0] ^ (p[0] >> 1));
        EXPECT_EQ(x.x, p[1]) << p[0];
        EXPECT_EQ(x.y, p[2]) << p[0];
    }
}

TEST(Sobol, JointDimensionsStratifyCameraWithEachTechnique) {
    // kSamplerSobolJoint: for the first 2^m samples of a pixel, (camera, env) and (camera, BRDF)
    // are (3, m, 4)-nets (t = 3 is the 4D Sobol' sequence's), the env's and the BRDF's points
    // (0, m, 2)-nets and the camera's a (1, m, 2)-net (Sobol' dimensions 2-3; (2, 3, 2) at
    // m = 3), at every scramble. The padded sampler pairs them at random: counted over the same
    // sets, to show the test can tell.
    int nets = 0, padded = 0;
    for (uint32_t pixel : {0u, 4095u, 123456u})
        for (uint32_t seed : {0u, 7u})
            for (int m = 3; m <= 10; ++m) {
                std::vector<vec4> env, brdf, envPadded;
                for (uint32_t i = 0; i < (1u << m); ++i) {
                    const srbf::SampleStream s = srbf::sampleStream(pixel, i, seed, srbf::kSamplerSobolJoint);
                    const vec3 c = srbf::sample3D(s, 0u), e = srbf::sample3D(s, 1u), b = srbf::sample3D(s, 2u);
                    env.push_back(vec4(c.y, c.z, e.y, e.z));
                    brdf.push_back(vec4(c.y, c.z, b.y, b.z));
                    const srbf::SampleStream p = srbf::sampleStream(pixel, i, seed, srbf::kSamplerSobol);
                    const vec3 cp = srbf::sample3D(p, 0u), ep = srbf::sample3D(p, 1u);
                    envPadded.push_back(vec4(cp.y, cp.z, ep.y, ep.z));
                }
                const std::string where = "pixel " + std::to_string(pixel) + " seed " + std::to_string(seed) + " m " + std::to_string(m);
                EXPECT_TRUE(isNet(env, {0, 1, 2, 3}, 3, m)) << "camera x env, " << where;
                EXPECT_TRUE(isNet(brdf, {0, 1, 2, 3}, 3, m)) << "camera x BRDF, " << where;
                EXPECT_TRUE(isNet(env, {0, 1}, m == 3 ? 2 : 1, m)) << "camera, " << where;
                EXPECT_TRUE(isNet(env, {2, 3}, 0, m)) << "env, " << where;
                EXPECT_TRUE(isNet(brdf, {2, 3}, 0, m)) << "BRDF, " << where;
                nets += 5;
                padded += isNet(envPadded, {0, 1, 2, 3}, 3, m);
            }
    std::printf("[measured] %d joint point sets are nets; padded (camera, env) is a (3, m, 4)-net in %d of 48\n", nets, padded);
    EXPECT_LT(padded, 24);
}

// Across pixels (fixed sample index), each Sobol' dimension is uniform and the dimensions of
// one sample are uncorrelated: chi-square of each component in 1024 cells and of (y, z) in
// 32 x 32; Pearson correlation of components of different dimensions (camera jitter against
// env direction, env against BRDF), z = r sqrt(N). 2^18 pixels; 2 sample indices x
// (3 + 1 + 3) tests, Sidak-corrected to 0.01.
TEST(Sobol, ScramblesAreUniformAndUncorrelatedAcrossPixels) {
    const int n = 1 << 18;
    const int nTests = 2 * 2 * (3 + 1 + 13);
    const double alpha = sidak(kAlpha, nTests);
    double minP = 1.0;
    for (uint32_t kind : {srbf::kSamplerSobol, srbf::kSamplerSobolJoint})
    for (uint32_t index : {0u, 37u}) {
        std::vector<vec3> camera(n), env(n), brdf(n);
        for (int p = 0; p < n; ++p) {
            const srbf::SampleStream s = srbf::sampleStream(uint32_t(p), index, 3u, kind);
            camera[p] = srbf::sample3D(s, 0u);
            env[p] = srbf::sample3D(s, 1u);
            brdf[p] = srbf::sample3D(s, 2u);
        }
        auto record = [&](double p, const std::string& what) {
            minP = std::min(minP, p);
            EXPECT_GT(p, alpha) << what << ", sample " << index << ", sampler " << kind;
        };
        for (int c = 0; c < 3; ++c) {
            std::vector<double> obs(1024, 0.0), expd(1024, double(n) / 1024);
            for (int p = 0; p < n; ++p) obs[std::min(1023, int(env[p][c] * 1024))] += 1;
            record(chi2Test(obs, expd).p, "uniform c" + std::to_string(c));
        }
        std::vector<double> obs(1024, 0.0), expd(1024, double(n) / 1024);
        for (int p = 0; p < n; ++p) obs[int(env[p].y * 32) * 32 + int(env[p].z * 32)] += 1;
        record(chi2Test(obs, expd).p, "joint yz");
        auto correlation = [&](const std::vector<vec3>& a, int ca, const std::vector<vec3>& b, int cb, const std::string& what) {
            double sx = 0, sy = 0, sxx = 0, syy = 0, sxy = 0;
            for (int p = 0; p < n; ++p) {
                const double x = a[p][ca], y = b[p][cb];
                sx += x, sy += y, sxx += x * x, syy += y * y, sxy += x * y;
            }
            const double r = (sxy / n - sx / n * sy / n) / std::sqrt((sxx / n - sx * sx / n / n) * (syy / n - sy * sy / n / n));
            record(std::erfc(std::fabs(r * std::sqrt(double(n))) / std::sqrt(2.0)), what);
        };
        const std::vector<vec3>* dims[] = {&camera, &env, &brdf};
        const char* dimNames[] = {"camera", "env", "brdf"};
        for (int a = 0; a < 3; ++a)
            for (int b = a + 1; b < 3; ++b)
                for (int ca = 1; ca < 3; ++ca)
                    for (int cb = 1; cb < 3; ++cb)
                        correlation(*dims[a], ca, *dims[b], cb,
                                    std::string(dimNames[a]) + " yz"[ca] + " / " + dimNames[b] + " yz"[cb]);
        correlation(env, 2, brdf, 0, "env z / brdf x");
    }
    std::printf("[measured] Sobol' across 2^18 pixels: %d tests, per-test alpha %.3g, min p = %.4f\n", nTests, alpha, minP);
}

}  // namespace

// The streaming choice of ris.glsl with the two picks' uniforms of risPickUniforms, over a
// grid of 2^16 first uniforms: each pick on its own takes each candidate in proportion to its
// weight (exactly, up to the grid), and for 200 random cases of 4 candidates (weights, and
// contributions with random occlusion) the mean of the two picks' estimates has less variance,
// on average over the cases, than two independent picks (0.8x in this set; 2x if both picks
// used the same uniform).
TEST(Resampling, ShiftedPicksKeepTheMarginalsAndLowerTheVariance) {
    const int n = 1 << 16;
    auto choose = [](const std::vector<double>& w, float u) {
        float weightSum = 0.0f;
        int k = -1;
        for (std::size_t c = 0; c < w.size(); ++c) {
            weightSum += float(w[c]);
            if (srbf::risKeep(float(w[c]) / weightSum, u)) k = int(c);
        }
        return k;
    };
    std::mt19937 rng(11);
    std::uniform_real_distribution<double> uni(0.0, 1.0);
    double ratioSum = 0.0;
    const int cases = 200;
    for (int t = 0; t < cases; ++t) {
        std::vector<double> w(4), x(4);
        double sum = 0.0;
        for (double& v : w) sum += (v = std::pow(-std::log(1.0 - uni(rng)), 2.0) + 1e-3);
        double mean = 0.0, second = 0.0;
        for (std::size_t c = 0; c < 4; ++c) {
            x[c] = uni(rng) < 0.6 ? (0.5 + uni(rng)) * sum : 0.0;  // the pick's estimate h W / w
            mean += w[c] / sum * x[c];
            second += w[c] / sum * x[c] * x[c];
        }
        std::vector<int> first(4, 0), other(4, 0);
        double pairVariance = 0.0;
        for (int i = 0; i < n; ++i) {
            const vec2 u = srbf::risPickUniforms((float(i) + 0.5f) / float(n));
            const int k1 = choose(w, u.x), k2 = choose(w, u.y);
            ASSERT_GE(k1, 0);
            ASSERT_GE(k2, 0);
            ++first[std::size_t(k1)];
            ++other[std::size_t(k2)];
            const double e = 0.5 * (x[std::size_t(k1)] + x[std::size_t(k2)]) - mean;
            pairVariance += e * e / n;
        }
        for (std::size_t c = 0; c < 4; ++c) {
            ASSERT_NEAR(double(first[c]) / n, w[c] / sum, 1e-4) << "case " << t << ", first pick, candidate " << c;
            ASSERT_NEAR(double(other[c]) / n, w[c] / sum, 1e-4) << "case " << t << ", second pick, candidate " << c;
        }
        const double independent = 0.5 * (second - mean * mean);
        ratioSum += independent > 0.0 ? pairVariance / independent : 1.0;
    }
    std::printf("[measured] variance of two shifted picks / two independent picks: %.3f (mean of %d cases)\n",
                ratioSum / cases, cases);
    EXPECT_LT(ratioSum / cases, 0.9);
}
