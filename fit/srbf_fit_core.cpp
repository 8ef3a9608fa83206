// The shared stages of the SRBF fits. See fit/srbf_fit_core.h.
#include "fit/srbf_fit_core.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <limits>
#include <stdexcept>
#include <string>

#include <Eigen/Cholesky>

#include "fit/lbfgsb_stage.h"
#include "fit/nnls.h"
#include "lib/sg.glsl"

namespace srbf::fit {
namespace {

using Vec = Eigen::VectorXd;

// The axis variables of one lobe: its components 0, 1, 2, or 0 and 2 (x, z) in the plane y = 0.
struct AxisVars {
    int count;
    int comp[3];
    explicit AxisVars(bool plane) : count(plane ? 2 : 3), comp{0, plane ? 2 : 1, 2} {}
    void write(glm::vec3 axis, double scale, Vec& x, Eigen::Index at) const {
        for (int d = 0; d < count; ++d) x[at + d] = scale * double(axis[comp[d]]);
    }
    // The unnormalised axis the variables at `at` stand for, unscaled.
    glm::dvec3 read(const Vec& v, double scale, Eigen::Index at) const {
        glm::dvec3 a(0.0);
        for (int d = 0; d < count; ++d) a[comp[d]] = v[at + d];
        a /= scale;
        return a;
    }
    void gradient(const glm::dvec3& g, double scale, Vec& grad, Eigen::Index at) const {
        for (int d = 0; d < count; ++d) grad[at + d] = g[comp[d]] / scale;
    }
};

// The unit axis of the unnormalised `a` and its length (the lobe's old axis where `a` vanishes).
void normalizeAxis(glm::dvec3 a, glm::vec3 old, glm::dvec3& unit, double& len) {
    double n = glm::length(a);
    if (!(n > 1e-12)) {
        a = glm::dvec3(old);
        n = 1.0;
    }
    unit = a / n;
    len = n;
}

// dE/dv of v = |v| xi from dE/dxi: the tangential part over |v|.
glm::dvec3 axisGradient(const glm::dvec3& gx, const glm::dvec3& unit, double len) {
    return (gx - unit * glm::dot(unit, gx)) / len;
}

// The start of a stage with bounded sharpness: the lobes clamped into their caps (a lobe the
// centres stage moved off what the samples resolve is brought back within it).
struct SharpnessStart {
    std::vector<float> cap;     // each lobe's sharpness cap
    EvalOut out;                // E and its Gauss-Newton diagonals
    double e0 = 0.0;            // E
    std::vector<double> s, sc;  // preconditioners of ln lambda and of the coefficients
    double lo = 0.0;            // ln lambda_min
};

// False: nothing to improve (no lobes, E = 0).
bool startSharpnessStage(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                         SharpnessStart& g) {
    if (lobes.empty()) return false;
    g.cap = clampSharpnessToCaps(lobes, space);
    f.evaluate(lobes, kDiag, g.out);
    if (!(g.out.error > 0)) return false;
    g.e0 = g.out.error;
    g.s = preconditioner(g.out.diagLogSharpness, g.e0);
    g.sc = preconditioner(g.out.diagCoef, g.e0);
    g.lo = std::log(double(space.lambdaMin));
    return true;
}

// Lobe l's variables from `at`: ln lambda in [lo, hi] (scale s), then rgb >= 0 (scale sc).
void writeSharpnessRgb(const SrbfLobe& l, double s, double sc, double lo, double hi, Vec& x, Vec& lb, Vec& ub,
                       Eigen::Index at) {
    x[at] = s * std::clamp(std::log(double(l.sharpness)), lo, hi);
    lb[at] = s * lo;
    ub[at] = s * hi;
    for (int c = 0; c < 3; ++c) {
        x[at + 1 + c] = sc * double(l.rgb[c]);
        lb[at + 1 + c] = 0.0;
        ub[at + 1 + c] = std::numeric_limits<double>::infinity();
    }
}

// Lawson-Hanson per channel on the unit-diagonal system; kept only if E does not rise.
void solveActiveSet(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const Eigen::MatrixXd& Gs,
                    const Eigen::MatrixXd& B, const Vec& dg) {
    const Eigen::Index M = Gs.rows();
    std::vector<SrbfLobe> trial = lobes;
    for (int c = 0; c < 3; ++c) {
        Vec bc(M);
        for (Eigen::Index j = 0; j < M; ++j) bc[j] = dg[j] > 0 ? B(j, c) / dg[j] : 0.0;
        const Vec u = nnlsNormal(Gs, bc);
        for (Eigen::Index j = 0; j < M; ++j)
            trial[std::size_t(j)].rgb[c] = dg[j] > 0 ? float(std::max(0.0, u[j] / dg[j])) : 0.0f;
    }
    if (f.error(trial) <= f.error(lobes)) lobes = std::move(trial);
}

// L-BFGS-B with u >= 0 per channel on q(u) = u.Gs u - 2 b.u, then a projected-Newton polish.
void solveIterative(std::vector<SrbfLobe>& lobes, const Eigen::MatrixXd& Gs, const Eigen::MatrixXd& B, const Vec& dg,
                    const StageSettings& st, StageTrace& trace) {
    const Eigen::Index M = Gs.rows();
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
            if (dg[j] == 0) ub[j] = 0;  // a lobe that misses every sample
        u = u.cwiseMax(lb).cwiseMin(ub);
        const double q0 = qValue(u);
        auto param = stageParam(500, st.delta);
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

}  // namespace

double SrbfObjective::error(const std::vector<SrbfLobe>& lobes) const {
    EvalOut out;
    evaluate(lobes, 0u, out);
    return out.error;
}

bool fitTraceOn() {
    static const bool on = [] {
        const char* v = std::getenv("SRBF_FIT_TRACE");
        return v && *v && *v != '0';
    }();
    return on;
}

StageTrace::~StageTrace() {
    if (on) std::fprintf(stderr, "  %-12s %4d evaluations %8.3f s\n", name, evals, secondsSince(t0));
}

double secondsSince(std::chrono::steady_clock::time_point since) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

void optimizeCenters(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                     const StageSettings& st) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    EvalOut out;
    f.evaluate(lobes, kDiag, out);
    const double e0 = out.error;
    if (!(e0 > 0)) return;
    const auto s = preconditioner(out.diagAxis, e0);
    const AxisVars av(space.planeAxes);
    const Eigen::Index k = av.count;
    Vec x(k * Eigen::Index(m));
    for (std::size_t j = 0; j < m; ++j) av.write(lobes[j].axis, s[j], x, k * Eigen::Index(j));
    std::vector<SrbfLobe> trial = lobes;
    std::vector<glm::dvec3> unit(m);
    std::vector<double> len(m);
    auto setAxes = [&](const Vec& v) {
        for (std::size_t j = 0; j < m; ++j) {
            normalizeAxis(av.read(v, s[j], k * Eigen::Index(j)), lobes[j].axis, unit[j], len[j]);
            trial[j].axis = glm::vec3(unit[j]);
        }
    };
    EvalOut ev;
    StageTrace trace("centres", st.trace);
    auto obj = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        setAxes(v);
        f.evaluate(trial, kGradAxis, ev);
        for (std::size_t j = 0; j < m; ++j)
            av.gradient(axisGradient(ev.gradAxis[j], unit[j], len[j]), s[j] * e0, grad, k * Eigen::Index(j));
        return ev.error / e0;
    };
    const double inf = std::numeric_limits<double>::infinity();
    const Vec lb = Vec::Constant(x.size(), -inf), ub = Vec::Constant(x.size(), inf);
    const double best = minimizeKeepBest(obj, x, lb, ub, stageParam(st.iterations, st.delta));
    if (best < 1.0) {
        setAxes(x);
        lobes = trial;
    }
}

std::vector<float> clampSharpnessToCaps(std::vector<SrbfLobe>& lobes, const LobeSpace& space) {
    std::vector<float> cap(lobes.size());
    for (std::size_t j = 0; j < lobes.size(); ++j) {
        cap[j] = space.lambdaCap(lobes[j].axis);
        lobes[j].sharpness = std::clamp(lobes[j].sharpness, space.lambdaMin, cap[j]);
    }
    return cap;
}

void optimizeSharpnessAndCoefficients(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                                      const StageSettings& st) {
    const std::size_t m = lobes.size();
    const float lambdaMin = space.lambdaMin;
    SharpnessStart g;
    if (!startSharpnessStage(f, lobes, space, g)) return;
    const Eigen::Index n = Eigen::Index(4 * m);
    Vec x(n), lb(n), ub(n);
    for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Index i = Eigen::Index(4 * j);
        writeSharpnessRgb(lobes[j], g.s[j], g.sc[j], g.lo, std::log(double(g.cap[j])), x, lb, ub, i);
    }
    std::vector<SrbfLobe> trial = lobes;
    auto set = [&](const Vec& v) {
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(4 * j);
            trial[j].sharpness = std::clamp(float(std::exp(v[i] / g.s[j])), lambdaMin, g.cap[j]);
            for (int c = 0; c < 3; ++c) trial[j].rgb[c] = float(std::max(0.0, v[i + 1 + c] / g.sc[j]));
        }
    };
    EvalOut ev;
    StageTrace trace("sharp+coef", st.trace);
    auto obj = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        set(v);
        f.evaluate(trial, kGradSharpness | kGradCoef, ev);
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = Eigen::Index(4 * j);
            grad[i] = ev.gradSharpness[j] * double(trial[j].sharpness) / (g.s[j] * g.e0);
            for (int c = 0; c < 3; ++c) grad[i + 1 + c] = ev.gradCoef[j][c] / (g.sc[j] * g.e0);
        }
        return ev.error / g.e0;
    };
    const double best = minimizeKeepBest(obj, x, lb, ub, stageParam(st.iterations, st.delta));
    if (best < 1.0) {
        set(x);
        lobes = trial;
    }
}

void optimizeJoint(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const LobeSpace& space,
                   const StageSettings& st) {
    const std::size_t m = lobes.size();
    const float lambdaMin = space.lambdaMin;
    SharpnessStart g;
    if (!startSharpnessStage(f, lobes, space, g)) return;
    const auto sa = preconditioner(g.out.diagAxis, g.e0);
    // Per lobe: the axis variables, ln lambda, rgb.
    const AxisVars av(space.planeAxes);
    const Eigen::Index k = av.count, per = k + 4;
    const Eigen::Index n = per * Eigen::Index(m);
    const double inf = std::numeric_limits<double>::infinity();
    Vec x(n), lb(n), ub(n);
    for (std::size_t j = 0; j < m; ++j) {
        const Eigen::Index i = per * Eigen::Index(j);
        av.write(lobes[j].axis, sa[j], x, i);
        for (Eigen::Index d = 0; d < k; ++d) {
            lb[i + d] = -inf;
            ub[i + d] = inf;
        }
        writeSharpnessRgb(lobes[j], g.s[j], g.sc[j], g.lo, std::log(double(g.cap[j])), x, lb, ub, i + k);
    }
    std::vector<SrbfLobe> trial = lobes;
    std::vector<glm::dvec3> unit(m);
    std::vector<double> len(m);
    auto set = [&](const Vec& v) {
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = per * Eigen::Index(j);
            normalizeAxis(av.read(v, sa[j], i), lobes[j].axis, unit[j], len[j]);
            trial[j].axis = glm::vec3(unit[j]);
            // The cap of where the axis is now: a lobe sliding between samples must not keep a
            // sharpness they cannot see there while its coefficient grows.
            const float capNow = std::min(g.cap[j], space.lambdaCap(trial[j].axis));
            trial[j].sharpness = std::clamp(float(std::exp(v[i + k] / g.s[j])), lambdaMin, std::max(lambdaMin, capNow));
            for (int c = 0; c < 3; ++c) trial[j].rgb[c] = float(std::max(0.0, v[i + k + 1 + c] / g.sc[j]));
        }
    };
    EvalOut ev;
    StageTrace trace("joint", st.trace);
    auto obj = [&](const Vec& v, Vec& grad) {
        ++trace.evals;
        set(v);
        f.evaluate(trial, kGradAxis | kGradSharpness | kGradCoef, ev);
        for (std::size_t j = 0; j < m; ++j) {
            const Eigen::Index i = per * Eigen::Index(j);
            av.gradient(axisGradient(ev.gradAxis[j], unit[j], len[j]), sa[j] * g.e0, grad, i);
            grad[i + k] = ev.gradSharpness[j] * double(trial[j].sharpness) / (g.s[j] * g.e0);
            for (int c = 0; c < 3; ++c) grad[i + k + 1 + c] = ev.gradCoef[j][c] / (g.sc[j] * g.e0);
        }
        return ev.error / g.e0;
    };
    const double best = minimizeKeepBest(obj, x, lb, ub, stageParam(st.iterations, st.delta));
    if (best < 1.0) {
        set(x);
        lobes = trial;
    }
}

void optimizeCoefficients(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, const StageSettings& st) {
    const std::size_t m = lobes.size();
    if (m == 0) return;
    StageTrace trace("coefficients", st.trace);
    const Eigen::Index M = Eigen::Index(m);
    Eigen::MatrixXd G, B;
    f.normalEquations(lobes, G, B);
    G = Eigen::MatrixXd(G.selfadjointView<Eigen::Lower>());
    // Diagonal scaling: u = sqrt(G_jj) c gives a unit-diagonal Gram matrix (a lobe that misses
    // every sample keeps a unit diagonal and a zero coefficient).
    Vec dg(M);
    for (Eigen::Index j = 0; j < M; ++j) dg[j] = G(j, j) > 0 ? std::sqrt(G(j, j)) : 0.0;
    Eigen::MatrixXd Gs(M, M);
    for (Eigen::Index i = 0; i < M; ++i)
        for (Eigen::Index j = 0; j < M; ++j)
            Gs(i, j) = (dg[i] > 0 && dg[j] > 0) ? G(i, j) / (dg[i] * dg[j]) : (i == j ? 1.0 : 0.0);
    if (st.coefficients == CoefficientSolve::ActiveSet) solveActiveSet(f, lobes, Gs, B, dg);
    else solveIterative(lobes, Gs, B, dg, st, trace);
}

double runRounds(const SrbfObjective& f, std::vector<SrbfLobe>& lobes, double e, const LobeSpace& space,
                 const StageSettings& st, int maxRounds, double threshold, bool joint, int& rounds,
                 const std::function<void(const std::vector<SrbfLobe>&, double)>& afterRound) {
    for (int round = 1; round <= maxRounds && e > 0 && !lobes.empty(); ++round) {
        optimizeCenters(f, lobes, space, st);
        optimizeSharpnessAndCoefficients(f, lobes, space, st);
        if (joint) optimizeJoint(f, lobes, space, st);
        std::vector<SrbfLobe> before = lobes;
        optimizeCoefficients(f, lobes, st);
        double en = f.error(lobes);
        if (!(en <= e)) {
            // Each stage keeps its best point, so this is round-off in the coefficients; undo it.
            const double eb = f.error(before);
            if (eb < en) {
                lobes = std::move(before);
                en = eb;
            }
        }
        ++rounds;
        if (afterRound) afterRound(lobes, en);
        const bool converged = !(e - en > threshold * e);
        e = std::min(e, en);
        if (converged) break;
    }
    return e;
}

void validateStageOptions(int maxRounds, double threshold, int stageIterations, int threads) {
    auto bad = [](const std::string& what) { throw std::runtime_error(what); };
    if (maxRounds < 1 || maxRounds > 10000)
        bad("--max-rounds " + std::to_string(maxRounds) + ": must be between 1 and 10000");
    if (!(std::isfinite(threshold) && threshold >= 0))
        bad("--threshold " + std::to_string(threshold) + ": must be a non-negative number");
    if (stageIterations < 1 || stageIterations > 10000)
        bad("stage iterations " + std::to_string(stageIterations) + ": must be between 1 and 10000");
    if (threads < 1 || threads > 256)
        bad("--threads " + std::to_string(threads) + ": must be between 1 and 256");
}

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

double projectionGain(const glm::dvec3& kr, double kk, glm::dvec3& rgb) {
    if (!(kk > 0)) return 0.0;
    rgb = glm::max(kr / kk, glm::dvec3(0.0));
    return 2.0 * glm::dot(rgb, kr) - glm::dot(rgb, rgb) * kk;
}

glm::vec3 evalLobes(const std::vector<SrbfLobe>& lobes, glm::vec3 w) {
    glm::vec3 sum(0.0f);
    for (const auto& l : lobes) sum += l.rgb * sgKernel(l.axis, l.sharpness, w);
    return sum;
}

}  // namespace srbf::fit
