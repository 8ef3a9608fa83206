// The env fit's sample set: grids of a lat-long map, their objective and sharpness bounds
// (fit/env_grid.h), and the public functions that measure lobes on a map or build its pyramid
// (fit/env_fit.h).
#include "fit/env_grid.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <sstream>
#include <stdexcept>

#include <Eigen/Core>

#include "fit/hash.h"
#include "fit/parallel.h"
#include "lib/latlong.glsl"
#include "lib/sg.glsl"

namespace srbf::fit {
namespace envfit {
namespace {

// The texels of a row a lobe can reach: x0, x0 + 1, ... (count of them, wrapping at the
// seam). A conservative superset (one texel of margin each side) of where
// lambda * oneMinusDot <= kLobeCutoff, so that which texels count is decided by that test alone.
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
        const double sMax = double(kLobeCutoff) / std::max(double(l.sharpness), 1e-30);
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

}  // namespace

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
        const float sMax = kLobeCutoff / std::max(l.sharpness, 1e-30f);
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

void EnvObjective::evaluate(const std::vector<SrbfLobe>& lobes, unsigned flags, EvalOut& out) const {
    const Grid& g = g_;
    const int threads = threads_;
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
                    const float k = l.sharpness * sv > kLobeCutoff ? 0.0f : sgKernel(l.axis, l.sharpness, d);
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

void EnvObjective::normalEquations(const std::vector<SrbfLobe>& lobes, Eigen::MatrixXd& G, Eigen::MatrixXd& B) const {
    const Grid& g = g_;
    const int threads = threads_;
    const std::size_t m = lobes.size();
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
                    if (l.sharpness * oneMinusDot(dir, l.axis) > kLobeCutoff) continue;
                    a(filled, j) = sw * double(sgKernel(l.axis, l.sharpness, dir));
                }
                for (int c = 0; c < 3; ++c) d(filled, c) = sw * double(g.value[i][c]);
                if (++filled == kBlock) flush();
            }
        }
        flush();
    });
    G = Eigen::MatrixXd::Zero(M, M);
    B = Eigen::MatrixXd::Zero(M, 3);
    for (int t = 0; t < threads; ++t) {
        G += gram[std::size_t(t)];
        B += rhs[std::size_t(t)];
    }
}

double evaluateError(const Grid& g, const std::vector<SrbfLobe>& lobes, int threads) {
    return EnvObjective(g, threads).error(lobes);
}

float Bounds::cap(const Grid& g, glm::vec3 axis) const {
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

float gridLambdaCap(const Grid& g) {
    const double delta = double(kPi) / double(g.height);
    return float(std::min(8.0 / (delta * delta), 1e7));
}

Bounds boundsFor(const Grid& g, const EnvFitOptions& o) {
    Bounds b;
    b.lo = o.lambdaMin;
    b.hi = std::max(o.lambdaMin, std::min(o.lambdaMax, gridLambdaCap(g)));
    b.userHi = o.lambdaMax;
    b.texel = g.texelCaps;
    b.narrow = o.narrowTexelLobes;
    return b;
}

LobeSpace lobeSpace(const Grid& g, const Bounds& b) {
    LobeSpace s;
    s.lambdaMin = b.lo;
    s.lambdaCap = [&g, &b](glm::vec3 axis) { return b.cap(g, axis); };
    return s;
}

}  // namespace envfit

using namespace envfit;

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

double envRelativeError(const io::Image& map, const std::vector<SrbfLobe>& lobes, int threads) {
    validateEnvMap(map, "map");
    const Grid g = makeGrid(map);
    return relative(evaluateError(g, lobes, std::max(1, threads)), g.norm2);
}

io::Image renderEnvLobes(const std::vector<SrbfLobe>& lobes, int width, int height) {
    io::Image img(width, height);
    for (int y = 0; y < height; ++y)
        for (int x = 0; x < width; ++x) {
            const glm::vec3 v = evalLobes(lobes, latlongTexelDirection(x, y, width, height));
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
    EnvObjective(g, std::max(1, threads)).evaluate(lobes, kGradAxis | kGradSharpness, out);
    if (gradAxis) *gradAxis = out.gradAxis;
    if (gradSharpness) *gradSharpness = out.gradSharpness;
    return out.error;
}

}  // namespace srbf::fit
