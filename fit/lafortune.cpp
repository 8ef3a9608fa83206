// The Lafortune model and its fit (Table 1's yardstick). See fit/lafortune.h.
#include "fit/lafortune.h"

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cmath>
#include <limits>
#include <mutex>
#include <random>
#include <stdexcept>

#include <Eigen/Core>
#include <LBFGSB.h>

#include "fit/lbfgsb_stage.h"
#include "fit/nnls.h"
#include "fit/parallel.h"

namespace srbf::fit {
namespace {

using Clock = std::chrono::steady_clock;
using Vec = Eigen::VectorXd;
constexpr double kPiD = 3.14159265358979323846;
constexpr int kParams = 5;  // alpha, ln(1 + n), r, g, b

// The data as the model sees it: per (bin, point) P = ux vx + uy vy, Q = uz vz, cos theta_i,
// the weight dOmega_o dOmega_i and the target rho * cos.
struct Points {
    std::vector<double> P, Q, c, W;
    std::vector<glm::dvec3> D;
    double norm2 = 0;
    double rhoScale = 1;  // typical rho, the scale of the rgb variables
    std::size_t size() const { return P.size(); }
};

Points makePoints(const BrdfFitData& d) {
    Points p;
    const std::size_t n = d.grid.size();
    double rhoMax = 0;
    for (int b = 0; b < d.layout.bins; ++b) {
        const glm::dvec3 wo(d.wo[std::size_t(b)]);
        for (std::size_t i = 0; i < n; ++i) {
            const glm::dvec3 wi(d.grid.dir[i]);
            const glm::dvec3 D(d.target[std::size_t(b) * n + i]);
            p.P.push_back(wi.x * wo.x + wi.y * wo.y);
            p.Q.push_back(wi.z * wo.z);
            p.c.push_back(wi.z);
            const double W = d.binWeight[std::size_t(b)] * d.weight(b, i);
            p.W.push_back(W);
            p.D.push_back(D);
            p.norm2 += W * glm::dot(D, D);
            if (wi.z > 0.1) rhoMax = std::max(rhoMax, std::max({D.x, D.y, D.z}) / wi.z);
        }
    }
    p.rhoScale = rhoMax > 0 ? rhoMax : 1.0;
    return p;
}

// (Cx, Cz) from alpha, normalised to max(|Cx|, |Cz|) = 1, and their derivatives.
struct Shape {
    double cx, cz, dcx, dcz;
};
Shape shapeOf(double alpha) {
    const double c = std::cos(alpha), s = std::sin(alpha);
    Shape sh{};
    if (std::abs(c) >= std::abs(s)) {
        const double sg = c >= 0 ? 1.0 : -1.0;
        sh.cx = sg;
        sh.cz = s / std::abs(c);
        sh.dcx = 0;
        sh.dcz = sg / (c * c);
    } else {
        const double sg = s >= 0 ? 1.0 : -1.0;
        sh.cz = sg;
        sh.cx = c / std::abs(s);
        sh.dcz = 0;
        sh.dcx = -sg / (s * s);
    }
    return sh;
}

LafortuneModel modelOf(const Vec& x, double rhoScale) {
    LafortuneModel m;
    for (Eigen::Index j = 0; j < x.size() / kParams; ++j) {
        const Eigen::Index i = kParams * j;
        const Shape sh = shapeOf(x[i]);
        LafortuneLobe l;
        l.cx = sh.cx;
        l.cz = sh.cz;
        l.n = std::expm1(x[i + 1]);
        l.rgb = glm::dvec3(x[i + 2], x[i + 3], x[i + 4]) * rhoScale;
        m.lobes.push_back(l);
    }
    return m;
}

// E / norm2 and its gradient in the variables x.
double objective(const Points& p, const Vec& x, Vec* grad, int threads) {
    const int L = int(x.size() / kParams);
    std::vector<Shape> sh(static_cast<std::size_t>(L));
    std::vector<double> n(static_cast<std::size_t>(L));
    std::vector<glm::dvec3> rgb(static_cast<std::size_t>(L));
    for (int j = 0; j < L; ++j) {
        sh[std::size_t(j)] = shapeOf(x[kParams * j]);
        n[std::size_t(j)] = std::expm1(x[kParams * j + 1]);
        rgb[std::size_t(j)] = glm::dvec3(x[kParams * j + 2], x[kParams * j + 3], x[kParams * j + 4]) * p.rhoScale;
    }
    std::vector<double> err(std::size_t(threads), 0.0);
    std::vector<Vec> g(std::size_t(threads), Vec::Zero(x.size()));
    parallelFor(threads, [&](int th) {
        const std::size_t N = p.size();
        const std::size_t b0 = N * std::size_t(th) / std::size_t(threads), b1 = N * std::size_t(th + 1) / std::size_t(threads);
        double e = 0;
        Vec& gt = g[std::size_t(th)];
        double pv[8], lb[8], bv[8];
        for (std::size_t i = b0; i < b1; ++i) {
            glm::dvec3 model(0.0);
            for (int j = 0; j < L; ++j) {
                const double b = sh[std::size_t(j)].cx * p.P[i] + sh[std::size_t(j)].cz * p.Q[i];
                bv[j] = b;
                if (b > 0) {
                    lb[j] = std::log(b);
                    pv[j] = std::exp(n[std::size_t(j)] * lb[j]);
                } else {
                    lb[j] = 0;
                    pv[j] = 0;
                }
                model += rgb[std::size_t(j)] * (pv[j] * p.c[i]);
            }
            const glm::dvec3 r = model - p.D[i];
            e += p.W[i] * glm::dot(r, r);
            if (!grad) continue;
            const double w2 = 2.0 * p.W[i] / p.norm2;
            for (int j = 0; j < L; ++j) {
                if (pv[j] == 0) continue;
                const double rc = glm::dot(r, rgb[std::size_t(j)]) * p.c[i] * w2;
                const Eigen::Index k = kParams * j;
                gt[k] += rc * n[std::size_t(j)] * pv[j] / bv[j] *
                         (sh[std::size_t(j)].dcx * p.P[i] + sh[std::size_t(j)].dcz * p.Q[i]);
                gt[k + 1] += rc * pv[j] * lb[j] * (n[std::size_t(j)] + 1.0);
                const double q = w2 * pv[j] * p.c[i] * p.rhoScale;
                gt[k + 2] += q * r.x;
                gt[k + 3] += q * r.y;
                gt[k + 4] += q * r.z;
            }
        }
        err[std::size_t(th)] = e;
    });
    double e = 0;
    for (double v : err) e += v;
    if (grad) {
        grad->setZero(x.size());
        for (const auto& gt : g) *grad += gt;
    }
    return e / p.norm2;
}

// rgb >= 0 for fixed shapes, exactly (the model is linear in them).
void solveRgb(const Points& p, Vec& x) {
    const int L = int(x.size() / kParams);
    Eigen::MatrixXd G = Eigen::MatrixXd::Zero(L, L), B = Eigen::MatrixXd::Zero(L, 3);
    std::vector<Shape> sh(static_cast<std::size_t>(L));
    for (int j = 0; j < L; ++j) sh[std::size_t(j)] = shapeOf(x[kParams * j]);
    Vec f(L);
    for (std::size_t i = 0; i < p.size(); ++i) {
        for (int j = 0; j < L; ++j) {
            const double b = sh[std::size_t(j)].cx * p.P[i] + sh[std::size_t(j)].cz * p.Q[i];
            f[j] = b > 0 ? std::exp(std::expm1(x[kParams * j + 1]) * std::log(b)) * p.c[i] * p.rhoScale : 0.0;
        }
        G.noalias() += p.W[i] * f * f.transpose();
        for (int c = 0; c < 3; ++c) B.col(c) += (p.W[i] * p.D[i][c]) * f;
    }
    for (int c = 0; c < 3; ++c) {
        const Vec sol = nnlsNormal(G, B.col(c));
        for (int j = 0; j < L; ++j) x[kParams * j + 2 + c] = sol[j];
    }
}

double minimize(const Points& p, Vec& x, const Vec& lb, const Vec& ub, int iterations, int threads) {
    LBFGSpp::LBFGSBParam<double> param;
    param.m = 8;
    param.max_iterations = iterations;
    param.epsilon = 1e-9;
    param.epsilon_rel = 1e-9;
    param.past = 3;
    param.delta = 1e-9;
    param.max_linesearch = 40;
    return minimizeKeepBest([&](const Vec& v, Vec& grad) { return objective(p, v, &grad, threads); }, x, lb, ub,
                            param);
}

}  // namespace

glm::dvec3 LafortuneModel::eval(const glm::dvec3& wi, const glm::dvec3& wo) const {
    if (wi.z <= 0 || wo.z <= 0) return glm::dvec3(0.0);
    glm::dvec3 sum(0.0);
    for (const auto& l : lobes) {
        const double b = l.cx * (wi.x * wo.x + wi.y * wo.y) + l.cz * wi.z * wo.z;
        if (b > 0) sum += l.rgb * std::pow(b, l.n);
    }
    return sum;
}

double lafortuneRelativeError(const BrdfFitData& data, const LafortuneModel& model, int threads) {
    return brdfRelativeError(
        data,
        [&](int b, std::size_t i) {
            const glm::dvec3 wi(data.grid.dir[i]);
            return model.eval(wi, glm::dvec3(data.wo[std::size_t(b)])) * wi.z;
        },
        threads);
}

LafortuneFitResult fitLafortune(const io::BrdfFunction& brdf, const BrdfFitData& data,
                                const LafortuneFitOptions& o) {
    BrdfBinLayout coarseLayout = o.coarse;
    coarseLayout.maxThetaDeg = data.layout.maxThetaDeg;  // the same domain as the full data
    return fitLafortune(makeBrdfFitData(brdf, coarseLayout, std::max(1, o.threads)), data, o);
}

LafortuneFitResult fitLafortune(const BrdfFitData& coarseData, const BrdfFitData& data,
                                const LafortuneFitOptions& o) {
    if (o.lobes < 1 || o.lobes > 8) throw std::runtime_error("Lafortune lobes must be between 1 and 8");
    if (o.restarts < 1) throw std::runtime_error("Lafortune restarts must be at least 1");
    if (o.iterations < 1 || o.polishIterations < 0 || o.polish < 1)
        throw std::runtime_error("Lafortune iterations and polish count must be positive");
    if (o.threads < 1) throw std::runtime_error("threads must be at least 1");
    const auto start = Clock::now();
    const int threads = o.threads;
    const Points coarse = makePoints(coarseData);
    const Points fine = makePoints(data);
    if (!(fine.norm2 > 0)) throw std::runtime_error("Lafortune fit: the BRDF is zero on the grid");
    const double nMax = o.nMax > 0 ? o.nMax : double(hemisphereLambdaCap(data.grid));
    const double etaMax = std::log1p(nMax);
    const Eigen::Index nx = kParams * o.lobes;
    Vec lb(nx), ub(nx);
    for (int j = 0; j < o.lobes; ++j) {
        lb[kParams * j] = -kPiD;
        ub[kParams * j] = kPiD;
        lb[kParams * j + 1] = 0.0;
        ub[kParams * j + 1] = etaMax;
        for (int c = 0; c < 3; ++c) {
            lb[kParams * j + 2 + c] = 0.0;
            ub[kParams * j + 2 + c] = std::numeric_limits<double>::infinity();
        }
    }
    // Each restart has its own generator (seed, index), so the result does not depend on
    // the thread count.
    std::vector<Vec> xs(static_cast<std::size_t>(o.restarts));
    std::vector<double> es(std::size_t(o.restarts), std::numeric_limits<double>::infinity());
    std::atomic<int> next{0}, done{0};
    std::mutex mu;
    double bestSoFar = std::numeric_limits<double>::infinity();
    parallelFor(threads, [&](int) {
        for (int k; (k = next.fetch_add(1)) < o.restarts;) {
            std::mt19937_64 rng(o.seed * 0x9E3779B97F4A7C15ull + std::uint64_t(k) * 0xBF58476D1CE4E5B9ull + 1);
            std::uniform_real_distribution<double> u(0.0, 1.0);
            Vec x(nx);
            for (int j = 0; j < o.lobes; ++j) {
                x[kParams * j] = kPiD * u(rng);
                x[kParams * j + 1] = etaMax * u(rng);
                for (int c = 0; c < 3; ++c) x[kParams * j + 2 + c] = 0.0;
            }
            solveRgb(coarse, x);
            const double e = minimize(coarse, x, lb, ub, o.iterations, 1);
            xs[std::size_t(k)] = x;
            es[std::size_t(k)] = e;
            const int d = done.fetch_add(1) + 1;
            std::lock_guard<std::mutex> lock(mu);
            bestSoFar = std::min(bestSoFar, e);
            if (o.progress)
                o.progress({d, o.restarts, std::sqrt(std::max(0.0, bestSoFar)),
                            std::chrono::duration<double>(Clock::now() - start).count()});
        }
    });
    std::vector<int> order(static_cast<std::size_t>(o.restarts));
    for (int k = 0; k < o.restarts; ++k) order[std::size_t(k)] = k;
    std::sort(order.begin(), order.end(), [&](int a, int b) { return es[std::size_t(a)] < es[std::size_t(b)]; });
    LafortuneFitResult res;
    res.restarts = o.restarts;
    double best = std::numeric_limits<double>::infinity();
    for (int q = 0; q < std::min(o.polish, o.restarts); ++q) {
        const int k = order[std::size_t(q)];
        Vec x = xs[std::size_t(k)];
        // Same shapes, rgb re-solved on the full data, then the polish.
        solveRgb(fine, x);
        double e = objective(fine, x, nullptr, threads);
        if (o.polishIterations > 0) e = std::min(e, minimize(fine, x, lb, ub, o.polishIterations, threads));
        if (e < best) {
            best = e;
            res.model = modelOf(x, fine.rhoScale);
            res.coarseRelativeError = std::sqrt(std::max(0.0, es[std::size_t(k)]));
        }
    }
    res.relativeError = lafortuneRelativeError(data, res.model, threads);
    res.seconds = std::chrono::duration<double>(Clock::now() - start).count();
    return res;
}

double detail::lafortuneObjective(const BrdfFitData& data, const std::vector<double>& x, std::vector<double>* grad,
                                  double* rhoScale) {
    const Points p = makePoints(data);
    if (rhoScale) *rhoScale = p.rhoScale;
    const Vec v = Eigen::Map<const Vec>(x.data(), Eigen::Index(x.size()));
    Vec g;
    const double e = objective(p, v, grad ? &g : nullptr, 2);
    if (grad) grad->assign(g.data(), g.data() + g.size());
    return e;
}

LafortuneModel detail::lafortuneModelOf(const std::vector<double>& x, double rhoScale) {
    return modelOf(Eigen::Map<const Vec>(x.data(), Eigen::Index(x.size())), rhoScale);
}

LafortuneFitResult fitLafortune(const io::BrdfTable& table, const BrdfFitData& data, const LafortuneFitOptions& o) {
    const io::BrdfFunction f = [&table](const glm::dvec3& wi, const glm::dvec3& wo) {
        return glm::dvec3(table.eval(glm::vec3(wi), glm::vec3(wo)));
    };
    return fitLafortune(f, data, o);
}

}  // namespace srbf::fit
