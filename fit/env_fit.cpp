// Environment-map SRBF fitting (Tsai et al. 2008, section 4). See fit/README.md.
#include "fit/env_fit.h"
#include "fit/hash.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/Cholesky>
#include <Eigen/Core>
#include <LBFGSB.h>

#include "fit/lbfgsb_stage.h"
#include "fit/objective.h"
#include "fit/parallel.h"
#include "lib/latlong.glsl"
#include "lib/sg.glsl"

namespace srbf::fit {
namespace {

using Clock = std::chrono::steady_clock;
using Vec = Eigen::VectorXd;

// A lobe whose exponent lambda * (1 - dot) exceeds this contributes exp(-40) ~ 4e-18 of its
// peak: below fp32 resolution of any sum it joins, so it is skipped (value and derivatives).
constexpr float kCutoff = 40.0f;
constexpr int kMaxLobes = 4096;

// SRBF_FIT_TRACE=1 in the environment prints each stage's evaluations and time to stderr.
bool traceOn() {
    static const bool on = [] {
        const char* v = std::getenv("SRBF_FIT_TRACE");
        return v && *v && *v != '0';
    }();
    return on;
}

struct StageTrace {
    const char* name;
    Clock::time_point t0 = Clock::now();
    int evals = 0;
    explicit StageTrace(const char* n) : name(n) {}
    ~StageTrace() {
        if (traceOn())
            std::fprintf(stderr, "  %-12s %4d evaluations %8.3f s\n", name, evals,
                         std::chrono::duration<double>(Clock::now() - t0).count());
    }
};

double seconds(Clock::time_point since) {
    return std::chrono::duration<double>(Clock::now() - since).count();
}

// A lat-long map prepared for fitting: texel directions, per-row solid angles, values.
struct Grid {
    int width = 0;
    int height = 0;
    std::vector<glm::vec3> dir;
    std::vector<glm::vec3> value;
    std::vector<double> rowWeight;  // solid angle of each texel of the row
    std::vector<float> rowTheta;
    double norm2 = 0;  // sum dOmega |D|^2
    // The full-resolution map (the grid the error is judged on): lobes centred on a texel may
    // be as sharp as that texel is narrow (see Bounds).
    bool texelCaps = false;
};

Grid makeGrid(const io::Image& map) {
    Grid g;
    g.width = map.width;
    g.height = map.height;
    const std::size_t n = std::size_t(map.width) * std::size_t(map.height);
    g.dir.resize(n);
    g.value.resize(n);
    g.rowWeight.resize(std::size_t(map.height));
    g.rowTheta.resize(std::size_t(map.height));
    for (int y = 0; y < map.height; ++y) {
        g.rowWeight[std::size_t(y)] = latlongTexelSolidAngle(y, map.width, map.height);
        g.rowTheta[std::size_t(y)] = kPi * (float(y) + 0.5f) / float(map.height);
        double rowSum = 0;
        for (int x = 0; x < map.width; ++x) {
            const std::size_t i = std::size_t(y) * std::size_t(map.width) + std::size_t(x);
            g.dir[i] = latlongTexelDirection(x, y, map.width, map.height);
            const float* t = map.texel(x, y);
            g.value[i] = glm::vec3(t[0], t[1], t[2]);
            rowSum += double(t[0]) * t[0] + double(t[1]) * t[1] + double(t[2]) * t[2];
        }
        g.norm2 += rowSum * g.rowWeight[std::size_t(y)];
    }
    return g;
}

// For each row, the lobes that can reach it (|theta_row - theta_axis| within the cutoff radius).
std::vector<std::vector<int>> activeRows(const Grid& g, const std::vector<SrbfLobe>& lobes) {
    std::vector<std::vector<int>> rows(std::size_t(g.height));
    for (int j = 0; j < int(lobes.size()); ++j) {
        const SrbfLobe& l = lobes[std::size_t(j)];
        const float sMax = kCutoff / std::max(l.sharpness, 1e-30f);
        if (sMax >= 2.0f) {
            for (auto& r : rows) r.push_back(j);
            continue;
        }
        const float radius = 2.0f * std::asin(std::sqrt(0.5f * sMax)) + 1e-4f;
        const glm::vec3 a = l.axis;
        const float thetaAxis = std::atan2(std::sqrt(a.x * a.x + a.z * a.z), a.y);
        for (int y = 0; y < g.height; ++y)
            if (std::abs(g.rowTheta[std::size_t(y)] - thetaAxis) <= radius) rows[std::size_t(y)].push_back(j);
    }
    return rows;
}

// The texels of a row a lobe can reach: x0, x0 + 1, ... (count of them, wrapping at the
// seam). A conservative superset (one texel of margin each side) of where
// lambda * oneMinusDot <= kCutoff, so that which texels count is decided by that test alone.
struct Span {
    int lobe;
    int x0;
    int count;
};

std::vector<std::vector<Span>> rowSpans(const Grid& g, const std::vector<SrbfLobe>& lobes) {
    std::vector<std::vector<Span>> rows(std::size_t(g.height));
    const double toX = double(g.width) / (2.0 * double(kPi));
    for (int j = 0; j < int(lobes.size()); ++j) {
        const SrbfLobe& l = lobes[std::size_t(j)];
        const double sMax = double(kCutoff) / std::max(double(l.sharpness), 1e-30);
        if (sMax >= 2.0) {
            for (auto& r : rows) r.push_back({j, 0, g.width});
            continue;
        }
        const double radius = 2.0 * std::asin(std::sqrt(0.5 * sMax)) + 1e-4;
        const glm::dvec3 a(l.axis);
        const double sinA = std::sqrt(a.x * a.x + a.z * a.z), cosA = a.y;
        const double thetaA = std::atan2(sinA, cosA);
        const double phiA = std::atan2(-a.z, a.x);
        for (int y = 0; y < g.height; ++y) {
            const double thetaY = double(g.rowTheta[std::size_t(y)]);
            if (std::abs(thetaY - thetaA) > radius) continue;
            const double den = std::sin(thetaY) * sinA;
            const double c = den > 1e-9 ? (1.0 - sMax - std::cos(thetaY) * cosA) / den : -2.0;
            if (c <= -1.0) {
                rows[std::size_t(y)].push_back({j, 0, g.width});
                continue;
            }
            const double delta = std::acos(std::min(c, 1.0));
            const long long x0 = (long long)std::floor((phiA - delta) * toX - 0.5) - 1;
            const long long x1 = (long long)std::ceil((phiA + delta) * toX - 0.5) + 1;
            const long long count = x1 - x0 + 1;
            if (count >= g.width) {
                rows[std::size_t(y)].push_back({j, 0, g.width});
                continue;
            }
            const long long start = ((x0 % g.width) + g.width) % g.width;
            rows[std::size_t(y)].push_back({j, int(start), int(count)});
        }
    }
    return rows;
}

// E = sum dOmega |model - D|^2 and, on request, its analytic derivatives. The lobe values
// are sgKernel's; with s = oneMinusDot(w, xi) = |w - xi|^2 / 2 and k = exp(-lambda s):
//   dk/dxi = lambda k (w - xi),   dk/dlambda = -s k.
void evaluate(const Grid& g, const std::vector<SrbfLobe>& lobes, unsigned flags, int threads, EvalOut& out) {
    const std::size_t m = lobes.size();
    const auto spans = rowSpans(g, lobes);
    std::vector<EvalOut> part(static_cast<std::size_t>(threads));
    parallelFor(threads, [&](int t) {
        EvalOut& o = part[std::size_t(t)];
        o.reset(flags ? m : 0);
        std::vector<glm::vec3> model(std::size_t(g.width));
        std::vector<glm::dvec3> res(std::size_t(g.width));
        std::vector<float> kb, sb;
        for (int y = t; y < g.height; y += threads) {
            const auto& row = spans[std::size_t(y)];
            const std::size_t base = std::size_t(y) * std::size_t(g.width);
            const double w = g.rowWeight[std::size_t(y)];
            std::fill(model.begin(), model.end(), glm::vec3(0.0f));
            std::size_t total = 0;
            for (const Span& sp : row) total += std::size_t(sp.count);
            if (flags && kb.size() < total) {
                kb.resize(total);
                sb.resize(total);
            }
            // Pass 1, lobe by lobe over the texels each can reach: the model.
            std::size_t off = 0;
            for (const Span& sp : row) {
                const SrbfLobe& l = lobes[std::size_t(sp.lobe)];
                int x = sp.x0;
                for (int i = 0; i < sp.count; ++i, ++x) {
                    if (x == g.width) x = 0;
                    const glm::vec3 d = g.dir[base + std::size_t(x)];
                    const float sv = oneMinusDot(d, l.axis);
                    const float k = l.sharpness * sv > kCutoff ? 0.0f : sgKernel(l.axis, l.sharpness, d);
                    model[std::size_t(x)] += l.rgb * k;
                    if (flags) {
                        kb[off + std::size_t(i)] = k;
                        sb[off + std::size_t(i)] = sv;
                    }
                }
                off += std::size_t(sp.count);
            }
            // Pass 2: residuals and the error.
            double rowError = 0;
            for (int x = 0; x < g.width; ++x) {
                const glm::dvec3 r = glm::dvec3(model[std::size_t(x)]) - glm::dvec3(g.value[base + std::size_t(x)]);
                res[std::size_t(x)] = r;
                rowError += glm::dot(r, r);
            }
            o.error += rowError * w;
            if (!flags) continue;
            // Pass 3: the derivatives, lobe by lobe again.
            off = 0;
            for (const Span& sp : row) {
                const std::size_t j = std::size_t(sp.lobe);
                const SrbfLobe& l = lobes[j];
                const glm::dvec3 rgb(l.rgb);
                const double lam = l.sharpness;
                const double c2 = glm::dot(rgb, rgb);
                glm::dvec3 gA(0.0), gC(0.0);
                double gL = 0, dA = 0, dL = 0, dC = 0;
                int x = sp.x0;
                for (int i = 0; i < sp.count; ++i, ++x) {
                    if (x == g.width) x = 0;
                    const double k = kb[off + std::size_t(i)];
                    if (k == 0.0) continue;
                    const double sv = sb[off + std::size_t(i)];
                    const glm::dvec3& r = res[std::size_t(x)];
                    const double q = 2.0 * glm::dot(r, rgb) * k;
                    if (flags & kGradAxis) gA += (q * lam) * glm::dvec3(g.dir[base + std::size_t(x)] - l.axis);
                    if (flags & kGradSharpness) gL -= q * sv;
                    if (flags & kGradCoef) gC += (2.0 * k) * r;
                    if (flags & kDiag) {
                        const double lk2 = lam * lam * k * k;
                        dA += c2 * lk2 * sv;  // |w - xi|^2 = 2 s, over 2 tangent directions
                        dL += c2 * lk2 * sv * sv;
                        dC += k * k;
                    }
                }
                off += std::size_t(sp.count);
                if (flags & kGradAxis) o.gradAxis[j] += w * gA;
                if (flags & kGradSharpness) o.gradSharpness[j] += w * gL;
                if (flags & kGradCoef) o.gradCoef[j] += w * gC;
                if (flags & kDiag) {
                    o.diagAxis[j] += w * dA;
                    o.diagLogSharpness[j] += w * dL;
                    o.diagCoef[j] += w * dC;
                }
            }
        }
    });
    out.reset(flags ? m : 0);
    for (const auto& p : part) out.add(p);
}

double evaluateError(const Grid& g, const std::vector<SrbfLobe>& lobes, int threads) {
    EvalOut out;
    evaluate(g, lobes, 0u, threads, out);
    return out.error;
}

constexpr double kStageDelta = 1e-9;  // stageParam's stopping decrease

// The sharpness bounds on a grid. lo = lambda_min; hi = min(lambda_max, 8 / delta^2), the
// isotropic cap of gridLambdaCap (delta = pi / H, the row spacing), which every lobe may
// reach wherever its axis is. Near the poles the texels are much narrower than delta
// (delta_phi = (2 pi / W) sin(theta) wide), and a lamp one texel wide there cannot be modelled
// by lobes at the isotropic cap, nor by any sum of them with rgb >= 0: measured on
// scenes/envmaps/grace.hdr (lamps on rows 7-8 of 128, sin(theta) ~ 0.2), relative error 0.55
// whatever M, even with one lobe on each of the 200 brightest texels. So on the full-resolution
// map (texelCaps, the grid the error is judged on), a lobe may be sharper, by its row:
//  - by default up to 8 / (delta delta_phi): its integral at the cap is then 0.785 of its
//    texel's solid angle on every row (what the isotropic cap gives at the equator), so a lamp
//    keeps its energy (what the sampler uses; tested by SunOverSky). One lobe per brightest
//    texel at this cap: 0.244 on grace.hdr; the fit reaches 0.09.
//  - with narrowTexelLobes, up to 8 / min(delta, delta_phi)^2: a lobe on a texel centre has its
//    nearest neighbours at e^-4 both ways, so it models that one texel (one lobe per brightest
//    texel: 0.012 at M = 100), but its integral is only ~0.785 sin(theta) of the texel's energy.
// Either way a lobe must stay seen by the grid: it may be only as sharp as keeps it at e^-2
// or more at its nearest texel centre (2 / s_nearest), so that a lobe between texel centres
// cannot hide there with an inflated coefficient. Coarser grids keep the isotropic cap: their
// lobes must stay visible on the finer grids, whose texel centres are not theirs.
struct Bounds {
    float lo = 0.05f;
    float hi = 1e6f;      // the isotropic cap, min(lambda_max, 8 / delta^2)
    float userHi = 1e6f;  // lambda_max
    bool texel = false;
    bool narrow = false;  // EnvFitOptions::narrowTexelLobes

    float cap(const Grid& g, glm::vec3 axis) const {
        if (!texel || !(userHi > hi)) return hi;
        const glm::vec2 uv = directionToLatlong(axis);
        const int cx = std::clamp(int(uv.x * float(g.width)), 0, g.width - 1);
        const int cy = std::clamp(int(uv.y * float(g.height)), 0, g.height - 1);
        float sNear = std::numeric_limits<float>::infinity();
        for (int dy = -1; dy <= 1; ++dy) {
            const int y = cy + dy;
            if (y < 0 || y >= g.height) continue;
            for (int dx = -1; dx <= 1; ++dx) {
                const int x = ((cx + dx) % g.width + g.width) % g.width;
                sNear = std::min(sNear, oneMinusDot(axis, g.dir[std::size_t(y) * std::size_t(g.width) + std::size_t(x)]));
            }
        }
        const double delta = double(kPi) / double(g.height);
        const double dPhi = 2.0 * double(kPi) / double(g.width) * std::sin(double(g.rowTheta[std::size_t(cy)]));
        const double spacing = narrow ? std::min(delta, dPhi) : std::sqrt(delta * dPhi);
        double c = spacing > 0 ? 8.0 / (spacing * spacing) : double(userHi);
        if (sNear > 0) c = std::min(c, 2.0 / double(sNear));
        return float(std::clamp(c, double(hi), double(userHi)));
    }
};

// Stage 1 of a round: the centres, with bandwidths and coefficients held. Variables are the
// unnormalised axes v (xi = v / |v|), scaled by the square root of the Gauss-Newton diagonal
// so that a bright sun lobe and a dim sky lobe are equally well conditioned.
void optimizeCenters(const Grid& g, std::vector<SrbfLobe>& lobes, int iterations, int threads) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    EvalOut out;
    evaluate(g, lobes, kDiag, threads, out);
    const double e0 = out.error;
    if (!(e0 > 0)) return;
    const auto s = preconditioner(out.diagAxis, e0);
    Vec x(3 * Eigen::Index(m));
    for (std::size_t j = 0; j < m; ++j)
        for (int c = 0; c < 3; ++c) x[Eigen::Index(3 * j) + c] = s[j] * double(lobes[j].axis[c]);
    std::vector<SrbfLobe> trial = lobes;
    auto setAxes = [&](const Vec& v, std::vector<glm::dvec3>* unit, std::vector<double>* len) {
        for (std::size_t j = 0; j < m; ++j) {
            glm::dvec3 a(v[Eigen::Index(3 * j)], v[Eigen::Index(3 * j) + 1], v[Eigen::Index(3 * j) + 2]);
            a /= s[j];
            double n = glm::length(a);
            if (!(n > 1e-12)) {
                a = glm::dvec3(lobes[j].axis);
                n = 1.0;
            }
            const glm::dvec3 u = a / n;
            trial[j].axis = glm::vec3(u);
            if (unit) (*unit)[j] = u;
            if (len) (*len)[j] = n;
        }
    };
    std::vector<glm::dvec3> unit(m);
    std::vector<double> len(m);
    EvalOut ev;
    StageTrace trace("centres");
    auto f = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        setAxes(v, &unit, &len);
        evaluate(g, trial, kGradAxis, threads, ev);
        for (std::size_t j = 0; j < m; ++j) {
            const glm::dvec3 gx = ev.gradAxis[j];
            const glm::dvec3 gv = (gx - unit[j] * glm::dot(unit[j], gx)) / len[j];
            for (int c = 0; c < 3; ++c) grad[Eigen::Index(3 * j) + c] = gv[c] / (s[j] * e0);
        }
        return ev.error / e0;
    };
    const double inf = std::numeric_limits<double>::infinity();
    Vec lb = Vec::Constant(x.size(), -inf), ub = Vec::Constant(x.size(), inf);
    const double best = minimizeKeepBest(f, x, lb, ub, stageParam(iterations, kStageDelta));
    if (best < 1.0) {
        setAxes(x, nullptr, nullptr);
        lobes = trial;
    }
}

// Each lobe's sharpness cap where its axis is now (Bounds::cap), with the sharpness clamped
// into [bounds.lo, cap].
std::vector<float> clampSharpnessToCaps(const Grid& g, std::vector<SrbfLobe>& lobes, const Bounds& bounds) {
    std::vector<float> cap(lobes.size());
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        cap[j] = bounds.cap(g, lobes[j].axis);
        lobes[j].sharpness = std::clamp(lobes[j].sharpness, bounds.lo, cap[j]);
    }
    return cap;
}

// Stage 2: the bandwidths and the coefficients together, as ln lambda in [ln lambda_min,
// ln lambda_max] and rgb >= 0 (a sharper lobe needs a larger coefficient to keep its energy,
// so the two move together), with the same Gauss-Newton scaling.
void optimizeSharpnessAndCoefficients(const Grid& g, std::vector<SrbfLobe>& lobes, const Bounds& bounds,
                                      int iterations, int threads) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    // Each lobe's upper bound follows its (now fixed) axis; a lobe the centres stage moved off
    // its texel is first brought back within what the grid sees there.
    const float lambdaMin = bounds.lo;
    const std::vector<float> cap = clampSharpnessToCaps(g, lobes, bounds);
    EvalOut out;
    evaluate(g, lobes, kDiag, threads, out);
    const double e0 = out.error;
    if (!(e0 > 0)) return;
    const auto s = preconditioner(out.diagLogSharpness, e0);
    const auto sc = preconditioner(out.diagCoef, e0);
    const double lo = std::log(double(lambdaMin));
    const Eigen::Index n = Eigen::Index(4 * m);
    Vec x(n), lb(n), ub(n);
    for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Index i = Eigen::Index(4 * j);
        const double hi = std::log(double(cap[j]));
        x[i] = s[j] * std::clamp(std::log(double(lobes[j].sharpness)), lo, hi);
        lb[i] = s[j] * lo;
        ub[i] = s[j] * hi;
        for (int c = 0; c < 3; ++c) {
            x[i + 1 + c] = sc[j] * double(lobes[j].rgb[c]);
            lb[i + 1 + c] = 0.0;
            ub[i + 1 + c] = std::numeric_limits<double>::infinity();
        }
    }
    std::vector<SrbfLobe> trial = lobes;
    auto set = [&](const Vec& v) {
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(4 * j);
            trial[j].sharpness = std::clamp(float(std::exp(v[i] / s[j])), lambdaMin, cap[j]);
            for (int c = 0; c < 3; ++c) trial[j].rgb[c] = float(std::max(0.0, v[i + 1 + c] / sc[j]));
        }
    };
    EvalOut ev;
    StageTrace trace("sharp+coef");
    auto f = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        set(v);
        evaluate(g, trial, kGradSharpness | kGradCoef, threads, ev);
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(4 * j);
            grad[i] = ev.gradSharpness[j] * double(trial[j].sharpness) / (s[j] * e0);
            for (int c = 0; c < 3; ++c) grad[i + 1 + c] = ev.gradCoef[j][c] / (sc[j] * e0);
        }
        return ev.error / e0;
    };
    const double best = minimizeKeepBest(f, x, lb, ub, stageParam(iterations, kStageDelta));
    if (best < 1.0) {
        set(x);
        lobes = trial;
    }
}

// Stage 2b, on the last grid fitted only: the centres, bandwidths and coefficients together
// (unnormalised axes, ln lambda, rgb >= 0, each with the Gauss-Newton scaling of its own stage).
// The lobes that model a sun of a few texels on the full map overlap and must move together:
// a centre step changes what sharpness and coefficient fit, so the alternation of stages 1
// and 2 crawls there (pedestrian_overpass: the last level's rounds ended far from converged,
// at whatever point the round cap cut them, and M = 20 ended worse than M = 10). Each lobe's
// sharpness is capped by its starting axis (the bound) and by where its axis is at each
// evaluation (Bounds::cap), so that it cannot hide between texel centres.
void optimizeJoint(const Grid& g, std::vector<SrbfLobe>& lobes, const Bounds& bounds, int iterations, int threads) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    const float lambdaMin = bounds.lo;
    const std::vector<float> cap = clampSharpnessToCaps(g, lobes, bounds);
    EvalOut out;
    evaluate(g, lobes, kDiag, threads, out);
    const double e0 = out.error;
    if (!(e0 > 0)) return;
    const auto sa = preconditioner(out.diagAxis, e0);
    const auto s = preconditioner(out.diagLogSharpness, e0);
    const auto sc = preconditioner(out.diagCoef, e0);
    const double lo = std::log(double(lambdaMin));
    const Eigen::Index n = Eigen::Index(7 * m);
    const double inf = std::numeric_limits<double>::infinity();
    Vec x(n), lb(n), ub(n);
    for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Index i = Eigen::Index(7 * j);
        for (int c = 0; c < 3; ++c) {
            x[i + c] = sa[j] * double(lobes[j].axis[c]);
            lb[i + c] = -inf;
            ub[i + c] = inf;
        }
        const double hi = std::log(double(cap[j]));
        x[i + 3] = s[j] * std::clamp(std::log(double(lobes[j].sharpness)), lo, hi);
        lb[i + 3] = s[j] * lo;
        ub[i + 3] = s[j] * hi;
        for (int c = 0; c < 3; ++c) {
            x[i + 4 + c] = sc[j] * double(lobes[j].rgb[c]);
            lb[i + 4 + c] = 0.0;
            ub[i + 4 + c] = inf;
        }
    }
    std::vector<SrbfLobe> trial = lobes;
    std::vector<glm::dvec3> unit(m);
    std::vector<double> len(m);
    auto set = [&](const Vec& v) {
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(7 * j);
            glm::dvec3 a(v[i], v[i + 1], v[i + 2]);
            a /= sa[j];
            double nn = glm::length(a);
            if (!(nn > 1e-12)) {
                a = glm::dvec3(lobes[j].axis);
                nn = 1.0;
            }
            unit[j] = a / nn;
            len[j] = nn;
            trial[j].axis = glm::vec3(unit[j]);
            // The cap of where the axis is now: a lobe sliding between texel centres must not
            // keep a sharpness the grid cannot see there while its coefficient grows.
            const float capNow = std::min(cap[j], bounds.cap(g, trial[j].axis));
            trial[j].sharpness = std::clamp(float(std::exp(v[i + 3] / s[j])), lambdaMin, std::max(lambdaMin, capNow));
            for (int c = 0; c < 3; ++c) trial[j].rgb[c] = float(std::max(0.0, v[i + 4 + c] / sc[j]));
        }
    };
    EvalOut ev;
    StageTrace trace("joint");
    auto f = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        set(v);
        evaluate(g, trial, kGradAxis | kGradSharpness | kGradCoef, threads, ev);
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(7 * j);
            const glm::dvec3 gx = ev.gradAxis[j];
            const glm::dvec3 gv = (gx - unit[j] * glm::dot(unit[j], gx)) / len[j];
            for (int c = 0; c < 3; ++c) grad[i + c] = gv[c] / (sa[j] * e0);
            grad[i + 3] = ev.gradSharpness[j] * double(trial[j].sharpness) / (s[j] * e0);
            for (int c = 0; c < 3; ++c) grad[i + 4 + c] = ev.gradCoef[j][c] / (sc[j] * e0);
        }
        return ev.error / e0;
    };
    const double best = minimizeKeepBest(f, x, lb, ub, stageParam(iterations, kStageDelta));
    if (best < 1.0) {
        set(x);
        lobes = trial;
    }
}

// Stage 3: the coefficients alone, exactly. E is quadratic in them, E = |D|^2 - 2 b.c + c.G c with the
// Gram matrix G_ij = sum dOmega k_i k_j and b_i = sum dOmega k_i D (both over the same culled
// kernels as evaluate), so one texel pass builds G and b, and L-BFGS-B with c >= 0 runs on
// the M x M problem per channel, followed by an exact solve on the free set (a
// projected-Newton polish) when that keeps every coefficient positive.
void optimizeCoefficients(const Grid& g, std::vector<SrbfLobe>& lobes, int threads) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    StageTrace trace("coefficients");
    const auto rows = activeRows(g, lobes);
    const Eigen::Index M = Eigen::Index(m);
    std::vector<Eigen::MatrixXd> gram(std::size_t(threads), Eigen::MatrixXd::Zero(M, M));
    std::vector<Eigen::MatrixXd> rhs(std::size_t(threads), Eigen::MatrixXd::Zero(M, 3));
    parallelFor(threads, [&](int t) {
        // Rows of sqrt(dOmega) k in blocks, then a rank update of the Gram matrix.
        constexpr Eigen::Index kBlock = 256;
        Eigen::MatrixXd a(kBlock, M), d(kBlock, 3);
        Eigen::Index filled = 0;
        auto flush = [&] {
            if (!filled) return;
            gram[std::size_t(t)].selfadjointView<Eigen::Lower>().rankUpdate(a.topRows(filled).transpose());
            rhs[std::size_t(t)].noalias() += a.topRows(filled).transpose() * d.topRows(filled);
            filled = 0;
        };
        for (int y = t; y < g.height; y += threads) {
            const auto& act = rows[std::size_t(y)];
            const double sw = std::sqrt(g.rowWeight[std::size_t(y)]);
            for (int x = 0; x < g.width; ++x) {
                const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                const glm::vec3 dir = g.dir[i];
                a.row(filled).setZero();
                for (int j : act) {
                    const SrbfLobe& l = lobes[std::size_t(j)];
                    if (l.sharpness * oneMinusDot(dir, l.axis) > kCutoff) continue;
                    a(filled, j) = sw * double(sgKernel(l.axis, l.sharpness, dir));
                }
                for (int c = 0; c < 3; ++c) d(filled, c) = sw * double(g.value[i][c]);
                if (++filled == kBlock) flush();
            }
        }
        flush();
    });
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(M, M), B = Eigen::MatrixXd::Zero(M, 3);
    for (int t = 0; t < threads; ++t) {
        G += gram[std::size_t(t)];
        B += rhs[std::size_t(t)];
    }
    G = G.selfadjointView<Eigen::Lower>();

    // Diagonal scaling: u = sqrt(G_jj) c gives a unit-diagonal Gram matrix.
    Vec dg(M);
    for (Eigen::Index j = 0; j < M; ++j) dg[j] = G(j, j) > 0 ? std::sqrt(G(j, j)) : 0.0;
    Eigen::MatrixXd Gs = G;
    for (Eigen::Index i = 0; i < M; ++i)
        for (Eigen::Index j = 0; j < M; ++j) Gs(i, j) = (dg[i] > 0 && dg[j] > 0) ? G(i, j) / (dg[i] * dg[j]) : 0.0;

    for (int c = 0; c < 3; ++c) {
        Vec b(M), u(M);
        double scale = 0;
        for (Eigen::Index j = 0; j < M; ++j) {
            b[j] = dg[j] > 0 ? B(j, c) / dg[j] : 0.0;
            u[j] = dg[j] > 0 ? dg[j] * double(lobes[std::size_t(j)].rgb[c]) : 0.0;
            scale = std::max(scale, std::abs(b[j]));
        }
        if (!(scale > 0)) {
            for (auto& l : lobes) l.rgb[c] = 0.0f;
            continue;
        }
        // q(u) = (u.Gs u - 2 b.u) / scale^2 (the squared error of this channel up to a constant).
        const double inv = 1.0 / (scale * scale);
        auto q = [&](const Vec& v, Vec& grad) {
            ++trace.evals;
            const Vec gv = Gs * v;
            grad = 2.0 * (gv - b) * inv;
            return (v.dot(gv) - 2.0 * b.dot(v)) * inv;
        };
        auto qValue = [&](const Vec& v) { return (v.dot(Gs * v) - 2.0 * b.dot(v)) * inv; };
        Vec lb = Vec::Zero(M), ub = Vec::Constant(M, std::numeric_limits<double>::infinity());
        for (Eigen::Index j = 0; j < M; ++j)
            if (dg[j] == 0) ub[j] = 0;  // a lobe that misses every texel centre
        u = u.cwiseMax(lb).cwiseMin(ub);
        const double q0 = qValue(u);
        auto param = stageParam(500, kStageDelta);
        param.delta = 1e-15;
        param.epsilon = 1e-12;
        param.epsilon_rel = 1e-12;
        Vec x = u;
        double best = minimizeKeepBest(q, x, lb, ub, param);
        // Projected-Newton polish on the free set.
        for (int it = 0; it < 3; ++it) {
            std::vector<Eigen::Index> free;
            for (Eigen::Index j = 0; j < M; ++j)
                if (x[j] > 0) free.push_back(j);
            if (free.empty()) break;
            const Eigen::Index F = Eigen::Index(free.size());
            Eigen::MatrixXd A(F, F);
            Vec r(F);
            for (Eigen::Index i = 0; i < F; ++i) {
                r[i] = b[free[std::size_t(i)]];
                for (Eigen::Index j = 0; j < F; ++j) A(i, j) = Gs(free[std::size_t(i)], free[std::size_t(j)]);
            }
            Eigen::LDLT<Eigen::MatrixXd> ldlt(A);
            if (ldlt.info() != Eigen::Success) break;
            const Vec sol = ldlt.solve(r);
            if (!sol.allFinite() || sol.minCoeff() < 0) break;
            Vec cand = Vec::Zero(M);
            for (Eigen::Index i = 0; i < F; ++i) cand[free[std::size_t(i)]] = sol[i];
            const double qc = qValue(cand);
            if (!(qc < best)) break;
            best = qc;
            x = cand;
        }
        if (!(best <= q0)) x = u;
        for (Eigen::Index j = 0; j < M; ++j)
            lobes[std::size_t(j)].rgb[c] = dg[j] > 0 ? float(std::max(0.0, x[j] / dg[j])) : 0.0f;
    }
}

// The sharpness candidates of the greedy pursuit: log-spaced over [lambda_min, lambda_max]
// (lambda_max already capped to what the grid resolves, gridLambdaCap).
std::vector<float> sharpnessCandidates(float lambdaMin, float lambdaMax) {
    const double top = std::max(double(lambdaMin), double(lambdaMax));
    constexpr int kCount = 24;
    std::vector<float> c;
    for (int i = 0; i < kCount; ++i) {
        const double t = double(i) / (kCount - 1);
        c.push_back(float(std::exp(std::log(double(lambdaMin)) * (1 - t) + std::log(top) * t)));
    }
    return c;
}

// The initial guess (our version of the pursuit of reference [28], see README): put each
// new lobe on the brightest texel of the remaining (positive) residual, pick its sharpness
// from a log-spaced set and its rgb >= 0 by projection, as the pair that removes the most
// squared error; subtract it and repeat. Stops early when nothing positive remains.
void greedyAdd(const Grid& g, std::vector<SrbfLobe>& lobes, int target, const Bounds& bounds, int threads) {
    std::vector<glm::vec3> residual(g.value.size());
    {
        // residual = D - model(lobes)
        const auto rows = activeRows(g, lobes);
        parallelFor(threads, [&](int t) {
            for (int y = t; y < g.height; y += threads)
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    glm::vec3 model(0.0f);
                    for (int j : rows[std::size_t(y)]) {
                        const SrbfLobe& l = lobes[std::size_t(j)];
                        if (l.sharpness * oneMinusDot(g.dir[i], l.axis) > kCutoff) continue;
                        model += l.rgb * sgKernel(l.axis, l.sharpness, g.dir[i]);
                    }
                    residual[i] = g.value[i] - model;
                }
        });
    }
    StageTrace trace("pursuit");
    const std::size_t nc = sharpnessCandidates(bounds.lo, bounds.hi).size();
    // Skip texels already tried and found useless, so the loop always advances.
    std::vector<char> tried(g.value.size(), 0);
    while (int(lobes.size()) < target) {
        std::size_t peak = 0;
        float peakValue = 0.0f;
        for (std::size_t i = 0; i < residual.size(); ++i) {
            const float v = residual[i].x + residual[i].y + residual[i].z;
            if (!tried[i] && v > peakValue) {
                peakValue = v;
                peak = i;
            }
        }
        if (!(peakValue > 0.0f)) break;
        const glm::vec3 axis = g.dir[peak];
        // Up to what this texel resolves (the isotropic cap except on the full map).
        const auto candidates = sharpnessCandidates(bounds.lo, bounds.cap(g, axis));
        const float thetaAxis = g.rowTheta[peak / std::size_t(g.width)];
        // Per candidate: sum dOmega k R (rgb) and sum dOmega k^2.
        std::vector<std::vector<glm::dvec4>> part(std::size_t(threads), std::vector<glm::dvec4>(nc, glm::dvec4(0.0)));
        parallelFor(threads, [&](int t) {
            auto& acc = part[std::size_t(t)];
            for (int y = t; y < g.height; y += threads) {
                const double w = g.rowWeight[std::size_t(y)];
                const float dTheta = std::abs(g.rowTheta[std::size_t(y)] - thetaAxis);
                const float rowS = 1.0f - std::cos(dTheta);  // smallest 1 - dot in this row
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    const float s = oneMinusDot(g.dir[i], axis);
                    for (std::size_t c = 0; c < nc; ++c) {
                        const float lam = candidates[c];
                        if (lam * rowS > kCutoff + 1.0f) break;  // candidates ascend
                        if (lam * s > kCutoff) continue;
                        const double k = sgKernel(axis, lam, g.dir[i]);
                        const glm::dvec3 r(residual[i]);
                        acc[c] += w * glm::dvec4(k * r, k * k);
                    }
                }
            }
        });
        double bestGain = 0;
        int bestC = -1;
        glm::vec3 bestRgb(0.0f);
        for (std::size_t c = 0; c < nc; ++c) {
            glm::dvec4 a(0.0);
            for (const auto& p : part) a += p[c];
            if (!(a.w > 0)) continue;
            glm::dvec3 rgb = glm::max(glm::dvec3(a) / a.w, glm::dvec3(0.0));
            const double gain = glm::dot(rgb, glm::dvec3(a)) * 2.0 - glm::dot(rgb, rgb) * a.w;
            if (gain > bestGain) {
                bestGain = gain;
                bestC = int(c);
                bestRgb = glm::vec3(rgb);
            }
        }
        if (bestC < 0) {
            tried[peak] = 1;
            continue;
        }
        SrbfLobe l;
        l.axis = axis;
        l.sharpness = candidates[std::size_t(bestC)];
        l.rgb = bestRgb;
        lobes.push_back(l);
        // One lobe per texel and pursuit: when a lobe cannot take a texel's whole peak (a lamp
        // narrower than the sharpest lobe allowed), more lobes on the same axis only duplicate
        // it, and the NNLS zeroes them (grace.hdr, M = 200: 191 of 200 lobes).
        tried[peak] = 1;
        const std::vector<SrbfLobe> one{l};
        const auto rows = activeRows(g, one);
        parallelFor(threads, [&](int t) {
            for (int y = t; y < g.height; y += threads) {
                if (rows[std::size_t(y)].empty()) continue;
                for (int x = 0; x < g.width; ++x) {
                    const std::size_t i = std::size_t(y) * std::size_t(g.width) + std::size_t(x);
                    if (l.sharpness * oneMinusDot(g.dir[i], l.axis) > kCutoff) continue;
                    residual[i] -= l.rgb * sgKernel(l.axis, l.sharpness, g.dir[i]);
                }
            }
        });
    }
}

// The naive start the initial guess is measured against: a Fibonacci lattice of centres
// with one sharpness (lobes overlap at half height between neighbours: lambda ~ 0.44 M).
std::vector<SrbfLobe> naiveStart(int count, float lambdaMin, float lambdaMax) {
    std::vector<SrbfLobe> lobes(static_cast<std::size_t>(count));
    const double golden = kPi * (3.0 - std::sqrt(5.0));
    const float lam = std::clamp(0.44f * float(count), lambdaMin, lambdaMax);
    for (int i = 0; i < count; ++i) {
        const double y = 1.0 - 2.0 * (i + 0.5) / count;
        const double r = std::sqrt(std::max(0.0, 1.0 - y * y));
        const double phi = golden * i;
        lobes[std::size_t(i)].axis = glm::normalize(glm::vec3(float(r * std::cos(phi)), float(y), float(-r * std::sin(phi))));
        lobes[std::size_t(i)].sharpness = lam;
        lobes[std::size_t(i)].rgb = glm::vec3(0.0f);
    }
    return lobes;
}

void validateOptions(const EnvFitOptions& o) {
    auto bad = [](const std::string& what) { throw std::runtime_error(what); };
    if (o.lobes < 1 || o.lobes > kMaxLobes)
        bad("--lobes " + std::to_string(o.lobes) + ": must be between 1 and " + std::to_string(kMaxLobes));
    if (!(std::isfinite(o.maxError) && o.maxError >= 0 && o.maxError < 1))
        bad("--max-error " + std::to_string(o.maxError) + ": must be in (0, 1) (0 = off)");
    if (!(std::isfinite(o.lambdaMin) && o.lambdaMin > 0))
        bad("--lambda-min " + std::to_string(o.lambdaMin) + ": must be a positive number");
    if (!(std::isfinite(o.lambdaMax) && o.lambdaMax <= 1e7f))
        bad("--lambda-max " + std::to_string(o.lambdaMax) + ": must be a number at most 1e7");
    if (!(o.lambdaMax > o.lambdaMin))
        bad("--lambda-min " + std::to_string(o.lambdaMin) + " / --lambda-max " + std::to_string(o.lambdaMax) +
            ": the lower sharpness bound must be below the upper one");
    if (o.fitWidth < 0 || o.fitWidth > 1 << 16)
        bad("--fit-width " + std::to_string(o.fitWidth) + ": must be between 0 (full map) and 65536");
    if (o.refineWidth < 0 || o.refineWidth > 1 << 16)
        bad("--refine-width " + std::to_string(o.refineWidth) + ": must be between 0 (full map) and 65536");
    if (o.refineRounds < 0 || o.refineRounds > 10000)
        bad("--refine-rounds " + std::to_string(o.refineRounds) + ": must be between 0 and 10000");
    if (o.maxRounds < 1 || o.maxRounds > 10000)
        bad("--max-rounds " + std::to_string(o.maxRounds) + ": must be between 1 and 10000");
    if (!(std::isfinite(o.threshold) && o.threshold >= 0))
        bad("--threshold " + std::to_string(o.threshold) + ": must be a non-negative number");
    if (o.stageIterations < 1 || o.stageIterations > 10000)
        bad("stage iterations " + std::to_string(o.stageIterations) + ": must be between 1 and 10000");
    if (o.threads < 1 || o.threads > 256)
        bad("--threads " + std::to_string(o.threads) + ": must be between 1 and 256");
    if (!(std::isfinite(o.dropEnergy) && o.dropEnergy >= 0 && o.dropEnergy < 1))
        bad("drop energy " + std::to_string(o.dropEnergy) + ": must be in [0, 1)");
}

// The sharpest lobe a grid can support: one whose value one texel (delta = pi / H) away is
// still e^-4 of its peak (lambda = 8 / delta^2, i.e. a standard deviation of 0.35 texel).
// Sharper lobes fall between texel centres, where the squared error on the grid cannot see
// them, and their integral (what the sampler uses) no longer matches the energy of the texels
// they model: without this cap a fit on a coarse grid goes on to put a sun "between" the
// texels of the finer ones (measured: relative error 1.0 on pedestrian_overpass). At the
// cap, a lobe centred on a texel has an integral within ~25% of its texel sum.
float gridLambdaCap(const Grid& g) {
    const double delta = double(kPi) / double(g.height);
    return float(std::min(8.0 / (delta * delta), 1e7));
}

// The sharpness bounds on g of options `o` (uncapped: o.lambdaMax is the user's bound).
Bounds boundsFor(const Grid& g, const EnvFitOptions& o) {
    Bounds b;
    b.lo = o.lambdaMin;
    b.hi = std::max(o.lambdaMin, std::min(o.lambdaMax, gridLambdaCap(g)));
    b.userHi = o.lambdaMax;
    b.texel = g.texelCaps;
    b.narrow = o.narrowTexelLobes;
    return b;
}

// The paper's alternation on grid g from error e: (1) centres, (2) bandwidths with
// coefficients, with `joint` (the last grid fitted) (2b) all three together, then the exact
// coefficients; stops when a round lowers the squared error by
// less than o.threshold of it, or after maxRounds. Returns the final error; `rounds` counts on.
double runRounds(const Grid& g, std::vector<SrbfLobe>& lobes, double e, const EnvFitOptions& o, int maxRounds,
                 bool joint, int& rounds, Clock::time_point start) {
    for (int round = 1; round <= maxRounds && e > 0 && !lobes.empty(); ++round) {
        optimizeCenters(g, lobes, o.stageIterations, o.threads);
        optimizeSharpnessAndCoefficients(g, lobes, boundsFor(g, o), o.stageIterations, o.threads);
        if (joint) optimizeJoint(g, lobes, boundsFor(g, o), o.stageIterations, o.threads);
        std::vector<SrbfLobe> before = lobes;
        optimizeCoefficients(g, lobes, o.threads);
        double en = evaluateError(g, lobes, o.threads);
        if (!(en <= e)) {
            // Each stage keeps its best point, so this is round-off in the NNLS; undo it.
            const double eb = evaluateError(g, before, o.threads);
            if (eb < en) {
                lobes = std::move(before);
                en = eb;
            }
        }
        ++rounds;
        if (traceOn())
            std::fprintf(stderr, "round %d (%dx%d): relative error %.5f, %.2f s\n", rounds, g.width, g.height,
                         relative(en, g.norm2), seconds(start));
        if (o.progress) o.progress({int(lobes.size()), rounds, relative(en, g.norm2), seconds(start), g.width});
        const bool converged = !(e - en > o.threshold * e);
        e = std::min(e, en);
        if (converged) break;
    }
    return e;
}

struct Core {
    std::vector<SrbfLobe> lobes;
    double initError = 0;
    double error = 0;
    int rounds = 0;
};

// Initial guess (or warm start), then the paper's alternation until the squared error
// improves by less than the threshold or maxRounds is reached.
Core fitCore(const Grid& g, const EnvFitOptions& options, const std::vector<SrbfLobe>* warm, int target,
             bool lastGrid, Clock::time_point start) {
    const EnvFitOptions& o = options;
    const Bounds b = boundsFor(g, o);
    Core core;
    if (warm) {
        core.lobes = *warm;
        greedyAdd(g, core.lobes, target, b, o.threads);
    } else if (o.init == EnvInit::Naive) {
        core.lobes = naiveStart(target, b.lo, b.hi);
    } else {
        greedyAdd(g, core.lobes, target, b, o.threads);
    }
    for (auto& l : core.lobes) l.sharpness = std::clamp(l.sharpness, b.lo, b.cap(g, l.axis));
    optimizeCoefficients(g, core.lobes, o.threads);
    double e = evaluateError(g, core.lobes, o.threads);
    if (warm) {
        // The pursuit's lobes plus a fresh NNLS can only lower the warm start's error; guard
        // against round-off anyway.
        const double ew = evaluateError(g, *warm, o.threads);
        if (ew < e) {
            core.lobes = *warm;
            e = ew;
        }
    }
    core.initError = e;
    if (o.progress) o.progress({int(core.lobes.size()), 0, relative(e, g.norm2), seconds(start), g.width});
    core.error = runRounds(g, core.lobes, e, o, o.maxRounds, lastGrid, core.rounds, start);
    return core;
}

void dropNegligible(const Grid& g, std::vector<SrbfLobe>& lobes, double fraction, int threads) {
    double total = 0;
    std::vector<double> energy(lobes.size());
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        energy[j] = double(lobes[j].rgb.x + lobes[j].rgb.y + lobes[j].rgb.z) * sgIntegral(lobes[j].sharpness);
        total += energy[j];
    }
    std::vector<SrbfLobe> kept;
    bool droppedEnergy = false;  // a dropped lobe that contributed something
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        if (energy[j] > fraction * total && energy[j] > 0) kept.push_back(lobes[j]);
        else if (energy[j] > 0) droppedEnergy = true;
    }
    if (kept.size() == lobes.size()) return;
    lobes = std::move(kept);
    if (droppedEnergy) optimizeCoefficients(g, lobes, threads);
}

// Lobes the end would drop (energy at most `fraction` of the total), by index.
std::vector<char> negligibleLobes(const std::vector<SrbfLobe>& lobes, double fraction) {
    double total = 0;
    std::vector<double> energy(lobes.size());
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        energy[j] = double(lobes[j].rgb.x + lobes[j].rgb.y + lobes[j].rgb.z) * sgIntegral(lobes[j].sharpness);
        total += energy[j];
    }
    std::vector<char> out(lobes.size(), 0);
    for (std::size_t j = 0; j < lobes.size(); ++j) out[j] = !(energy[j] > fraction * total && energy[j] > 0);
    return out;
}

std::vector<SrbfLobe> withoutWeakest(const std::vector<SrbfLobe>& lobes, std::size_t k);

// Before the end drops them: the lobes the fit left negligible (the NNLS zeroes lobes that
// duplicate others) and the weakest 10 % (at least 1) are traded for pursuit lobes on the
// residual of the finest grid, with the coefficients solved again, up to 4 times while that
// lowers the error. Without this, scenes/envmaps/grace.hdr kept 28 of 50 lobes.
void reseedNegligible(const Grid& g, std::vector<SrbfLobe>& lobes, const EnvFitOptions& o) {
    const Bounds b = boundsFor(g, o);
    const int count = int(lobes.size());
    double e = evaluateError(g, lobes, o.threads);
    for (int pass = 0; pass < 4 && e > 0; ++pass) {
        int negligible = 0;
        for (char n : negligibleLobes(lobes, o.dropEnergy)) negligible += n;
        std::vector<SrbfLobe> trial =
            withoutWeakest(lobes, std::size_t(std::min(count, std::max({1, count / 10, negligible}))));
        const std::size_t kept = trial.size();
        greedyAdd(g, trial, count, b, o.threads);
        if (trial.size() == kept) break;
        optimizeCoefficients(g, trial, o.threads);
        const double et = evaluateError(g, trial, o.threads);
        if (traceOn())
            std::fprintf(stderr, "reseed: %d weak or negligible lobes traded, relative error %.5f -> %.5f\n", count - int(kept),
                         relative(e, g.norm2), relative(et, g.norm2));
        if (!(et < e)) break;
        lobes = std::move(trial);
        e = et;
    }
}

std::vector<SrbfLobe> withoutWeakest(const std::vector<SrbfLobe>& lobes, std::size_t k) {
    std::vector<std::pair<double, std::size_t>> e;
    for (std::size_t j = 0; j < lobes.size(); ++j)
        e.push_back({double(lobes[j].rgb.x + lobes[j].rgb.y + lobes[j].rgb.z) * sgIntegral(lobes[j].sharpness), j});
    std::sort(e.begin(), e.end());
    std::vector<char> drop(lobes.size(), 0);
    for (std::size_t i = 0; i < std::min(k, e.size()); ++i) drop[e[i].second] = 1;
    std::vector<SrbfLobe> out;
    for (std::size_t j = 0; j < lobes.size(); ++j)
        if (!drop[j]) out.push_back(lobes[j]);
    return out;
}

// One finer level of the coarse-to-fine refinement. Lobes much broader than the previous
// grid's texels were already fitted there: they are frozen and their sum is subtracted from
// the map once, so that the rounds on this (large) grid only visit the few texels the sharp
// lobes reach. Before the rounds, the weakest lobes are traded for new ones placed by the
// greedy pursuit on this level's residual (a sun that the coarse grid smeared out gets its
// own sharp lobes); the trade is kept only if it lowers the error. The final level runs up to
// max(refineRounds, maxRounds / 2) rounds (still stopping at the threshold): measured, the
// sun of pedestrian_overpass was still converging there. Returns the error on g.
double refineLevel(const Grid& g, std::vector<SrbfLobe>& lobes, const EnvFitOptions& options, float previousCap,
                   bool finalLevel, int& rounds, Clock::time_point start) {
    const EnvFitOptions& o = options;
    const Bounds b = boundsFor(g, o);
    const int count = int(lobes.size());
    double e = evaluateError(g, lobes, o.threads);
    // Trade the weakest 10% (at least 2), and every lobe the end would drop as negligible
    // (the NNLS zeroes lobes that duplicate others: a lamp the coarse grid could not resolve
    // collects several), for pursuit lobes on this level's residual.
    int negligible = 0;
    for (char n : negligibleLobes(lobes, o.dropEnergy)) negligible += n;
    const std::size_t k = std::size_t(std::min(count, std::max({2, count / 10, negligible})));
    std::vector<SrbfLobe> traded = withoutWeakest(lobes, k);
    const std::size_t kept = traded.size();
    greedyAdd(g, traded, count, b, o.threads);
    std::vector<char> isNew(traded.size(), 0);
    for (std::size_t j = kept; j < traded.size(); ++j) isNew[j] = 1;
    // Partition: active = sharp (relative to the previous grid) or new.
    const float sharpFrom = 0.05f * previousCap;
    std::vector<SrbfLobe> active, frozen;
    for (std::size_t j = 0; j < traded.size(); ++j)
        (isNew[j] || traded[j].sharpness >= sharpFrom ? active : frozen).push_back(traded[j]);
    if (active.empty()) return e;
    Grid r = g;  // the map minus the frozen lobes
    {
        const io::Image frozenImg = renderEnvLobes(frozen, g.width, g.height);
        for (std::size_t i = 0; i < r.value.size(); ++i) {
            const float* t = &frozenImg.rgb[3 * i];
            r.value[i] -= glm::vec3(t[0], t[1], t[2]);
        }
    }
    optimizeCoefficients(r, active, o.threads);
    double ea = evaluateError(r, active, o.threads);
    if (!(ea < e)) {
        // The trade did not pay: refine the original lobes instead.
        active.clear();
        frozen.clear();
        for (const auto& l : lobes) (l.sharpness >= sharpFrom ? active : frozen).push_back(l);
        if (active.empty()) return e;
        const io::Image frozenImg = renderEnvLobes(frozen, g.width, g.height);
        for (std::size_t i = 0; i < r.value.size(); ++i) {
            const float* t = &frozenImg.rgb[3 * i];
            r.value[i] = g.value[i] - glm::vec3(t[0], t[1], t[2]);
        }
        ea = evaluateError(r, active, o.threads);
    }
    if (traceOn())
        std::fprintf(stderr, "level %dx%d: %zu active, %zu frozen lobes, relative error %.5f -> %.5f\n", g.width,
                     g.height, active.size(), frozen.size(), relative(e, g.norm2), relative(ea, g.norm2));
    r.norm2 = g.norm2;  // progress reports stay relative to the map
    ea = runRounds(r, active, ea, o, finalLevel ? std::max(o.refineRounds, o.maxRounds / 2) : o.refineRounds, finalLevel,
                   rounds, start);
    std::vector<SrbfLobe> merged = frozen;
    merged.insert(merged.end(), active.begin(), active.end());
    const double em = evaluateError(g, merged, o.threads);
    if (em <= e) {
        lobes = std::move(merged);
        e = em;
    }
    return e;
}

EnvFitResult runFit(const io::Image& map, const EnvFitOptions& o, const std::vector<SrbfLobe>* warm) {
    validateOptions(o);
    validateEnvMap(map, "map");
    const auto start = Clock::now();
    // The pyramid of halvings: [0] the full map ... back() the coarse fitting grid.
    std::vector<io::Image> pyramid{map};
    while (o.fitWidth > 0 && pyramid.back().width > o.fitWidth && pyramid.back().width % 2 == 0 &&
           pyramid.back().height % 2 == 0)
        pyramid.push_back(downsampleEnvMap(pyramid.back(), pyramid.back().width - 1));
    Grid coarse = makeGrid(pyramid.back());
    coarse.texelCaps = pyramid.size() == 1;
    const Grid& g = coarse;
    // No finer level follows the coarse fit: its rounds are the last grid's (with the joint stage).
    const bool coarseIsLast = pyramid.size() == 1 || o.refineRounds == 0 ||
                              (o.refineWidth > 0 && pyramid[pyramid.size() - 2].width > o.refineWidth);

    // Coarse to fine from a coarse fit: a few more rounds on each finer level up to
    // refineWidth, so that lobes sharper than the coarse texels (suns, lamps) find their true
    // width and height; then the negligible lobes go and the errors are measured.
    auto finish = [&](const Core& core) {
        EnvFitResult res;
        res.coarseWidth = g.width;
        res.initRelativeError = relative(core.initError, g.norm2);
        std::vector<SrbfLobe> lobes = core.lobes;
        int rounds = core.rounds;
        const Grid* finest = &g;
        Grid fine;
        float previousCap = gridLambdaCap(g);
        for (std::size_t level = pyramid.size() - 1; level-- > 0;) {
            const io::Image& img = pyramid[level];
            if (o.refineRounds == 0 || (o.refineWidth > 0 && img.width > o.refineWidth) || lobes.empty()) break;
            fine = makeGrid(img);
            fine.texelCaps = level == 0;
            finest = &fine;
            const bool finalLevel = level == 0 || (o.refineWidth > 0 && pyramid[level - 1].width > o.refineWidth);
            refineLevel(fine, lobes, o, previousCap, finalLevel, rounds, start);
            previousCap = gridLambdaCap(fine);
        }
        reseedNegligible(*finest, lobes, o);
        dropNegligible(*finest, lobes, o.dropEnergy, o.threads);
        res.lobes = std::move(lobes);
        res.rounds = rounds;
        res.fitWidth = finest->width;
        res.fitHeight = finest->height;
        res.fitRelativeError = relative(evaluateError(*finest, res.lobes, o.threads), finest->norm2);
        res.relativeError = (finest->width == map.width && finest->height == map.height)
                                ? res.fitRelativeError
                                : envRelativeError(map, res.lobes, o.threads);
        return res;
    };

    EnvFitResult res;
    if (o.maxError > 0 && !warm) {
        // Grow the count (doubling, each coarse fit warm-started from the last, so that the
        // coarse error cannot grow with the count), then bisect between the last count that
        // missed and the first that reached the target. Each count is judged by its finished
        // fit's error on the full map.
        Core lo;  // the coarse fit of the largest count known to miss
        int loCount = 0;
        int count = 1;
        EnvFitResult hi;
        int hiCount = 0;
        bool found = false;
        for (;;) {
            Core c = fitCore(g, o, loCount ? &lo.lobes : nullptr, count, coarseIsLast, start);
            EnvFitResult r = finish(c);
            const bool exhausted = int(c.lobes.size()) < count;  // the pursuit found nothing more to model
            if (r.relativeError <= o.maxError || exhausted || count >= o.lobes) {
                found = r.relativeError <= o.maxError;
                hi = std::move(r);
                hiCount = count;
                break;
            }
            lo = std::move(c);
            loCount = count;
            count = std::min(o.lobes, count * 2);
        }
        while (found && hiCount - loCount > 1) {
            const int mid = loCount + (hiCount - loCount) / 2;
            Core c = fitCore(g, o, loCount ? &lo.lobes : nullptr, mid, coarseIsLast, start);
            EnvFitResult r = finish(c);
            if (r.relativeError <= o.maxError) {
                hi = std::move(r);
                hiCount = mid;
            } else {
                lo = std::move(c);
                loCount = mid;
            }
        }
        res = std::move(hi);
        res.reachedMaxError = found;
    } else {
        res = finish(fitCore(g, o, warm, o.lobes, coarseIsLast, start));
    }
    res.seconds = seconds(start);
    return res;
}

}  // namespace

io::Image downsampleEnvMap(const io::Image& map, int maxWidth) {
    io::Image cur = map;
    while (maxWidth > 0 && cur.width > maxWidth && cur.width % 2 == 0 && cur.height % 2 == 0) {
        io::Image half(cur.width / 2, cur.height / 2);
        for (int y = 0; y < half.height; ++y) {
            const double w0 = latlongTexelSolidAngle(2 * y, cur.width, cur.height);
            const double w1 = latlongTexelSolidAngle(2 * y + 1, cur.width, cur.height);
            for (int x = 0; x < half.width; ++x)
                for (int c = 0; c < 3; ++c) {
                    const double top = double(cur.texel(2 * x, 2 * y)[c]) + cur.texel(2 * x + 1, 2 * y)[c];
                    const double bot = double(cur.texel(2 * x, 2 * y + 1)[c]) + cur.texel(2 * x + 1, 2 * y + 1)[c];
                    half.texel(x, y)[c] = float((w0 * top + w1 * bot) / (2.0 * (w0 + w1)));
                }
        }
        cur = std::move(half);
    }
    return cur;
}

const char* toString(EnvInit init) { return init == EnvInit::Naive ? "naive" : "greedy"; }

EnvInit parseEnvInit(const std::string& name) {
    if (name == "greedy") return EnvInit::Greedy;
    if (name == "naive") return EnvInit::Naive;
    throw std::runtime_error("--init " + name + ": unknown initial guess (greedy or naive)");
}

void validateEnvMap(const io::Image& map, const std::string& what) {
    if (map.width < 1 || map.height < 1)
        throw std::runtime_error(what + ": empty environment map (" + std::to_string(map.width) + "x" +
                                 std::to_string(map.height) + ")");
    if (map.rgb.size() != std::size_t(map.width) * std::size_t(map.height) * 3)
        throw std::runtime_error(what + ": texel buffer does not match its size");
    std::size_t nan = 0, inf = 0, neg = 0, first = map.rgb.size();
    for (std::size_t i = 0; i < map.rgb.size(); ++i) {
        const float v = map.rgb[i];
        const bool badValue = std::isnan(v) || std::isinf(v) || v < 0.0f;
        if (std::isnan(v)) ++nan;
        else if (std::isinf(v)) ++inf;
        else if (v < 0.0f) ++neg;
        if (badValue && first == map.rgb.size()) first = i;
    }
    if (nan || inf || neg) {
        const std::size_t t = first / 3;
        std::ostringstream s;
        s << what << ": environment map has " << nan << " NaN, " << inf << " infinite and " << neg
          << " negative texel values (first at texel x=" << t % std::size_t(map.width)
          << ", y=" << t / std::size_t(map.width) << "); radiance must be finite and non-negative";
        throw std::runtime_error(s.str());
    }
}

std::uint64_t hashImage(const io::Image& map) {
    Fnv1a h;
    h.u32(std::uint32_t(map.width));
    h.u32(std::uint32_t(map.height));
    h.floatBits(map.rgb);
    return h.value;
}

glm::vec3 evalEnvLobes(const std::vector<SrbfLobe>& lobes, glm::vec3 w) {
    glm::vec3 sum(0.0f);
    for (const auto& l : lobes) sum += l.rgb * sgKernel(l.axis, l.sharpness, w);
    return sum;
}

double envRelativeError(const io::Image& map, const std::vector<SrbfLobe>& lobes, int threads) {
    validateEnvMap(map, "map");
    const Grid g = makeGrid(map);
    return relative(evaluateError(g, lobes, std::max(1, threads)), g.norm2);
}

io::Image renderEnvLobes(const std::vector<SrbfLobe>& lobes, int width, int height) {
    io::Image img(width, height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const glm::vec3 v = evalEnvLobes(lobes, latlongTexelDirection(x, y, width, height));
            float* t = img.texel(x, y);
            t[0] = v.x;
            t[1] = v.y;
            t[2] = v.z;
        }
    return img;
}

double detail::envSquaredError(const io::Image& map, const std::vector<SrbfLobe>& lobes,
                               std::vector<glm::dvec3>* gradAxis, std::vector<double>* gradSharpness, int threads) {
    validateEnvMap(map, "map");
    const Grid g = makeGrid(map);
    EvalOut out;
    evaluate(g, lobes, kGradAxis | kGradSharpness, std::max(1, threads), out);
    if (gradAxis) *gradAxis = out.gradAxis;
    if (gradSharpness) *gradSharpness = out.gradSharpness;
    return out.error;
}

EnvFitResult fitEnv(const io::Image& map, const EnvFitOptions& options) { return runFit(map, options, nullptr); }

EnvFitResult fitEnvFrom(const io::Image& map, const EnvFitOptions& options, const std::vector<SrbfLobe>& initial) {
    for (std::size_t j = 0; j < initial.size(); ++j) {
        const auto& l = initial[j];
        if (!(std::isfinite(l.sharpness) && l.sharpness > 0) || !(l.rgb.x >= 0 && l.rgb.y >= 0 && l.rgb.z >= 0) ||
            !(std::abs(glm::length(l.axis) - 1.0f) < 1e-3f))
            throw std::runtime_error("warm start: lobe " + std::to_string(j) + " is not a valid lobe");
    }
    return runFit(map, options, &initial);
}

}  // namespace srbf::fit
