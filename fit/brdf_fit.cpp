// Measured-BRDF SRBF fitting (Tsai et al. 2008, section 4, eq. 9). See fit/brdf_fit.h.
#include "fit/brdf_fit.h"
#include "fit/hash.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <stdexcept>

#include <Eigen/Core>

#include "fit/parallel.h"
#include "fit/srbf_fit_core.h"
#include "lib/sg.glsl"

namespace srbf::fit {
namespace {

using Clock = std::chrono::steady_clock;
constexpr double kPiD = 3.14159265358979323846;

// Splits [0, n) into `threads` contiguous chunks.
std::pair<std::size_t, std::size_t> chunk(std::size_t n, int threads, int t) {
    const std::size_t b = n * std::size_t(t) / std::size_t(threads);
    const std::size_t e = n * std::size_t(t + 1) / std::size_t(threads);
    return {b, e};
}

// One target on the (mirror-folded) hemisphere grid: the SrbfObjective of one bin, the grid
// split into contiguous chunks over `threads`. With s = oneMinusDot(w, xi) = |w - xi|^2 / 2 and
// k = sgKernel = exp(-lambda s): dk/dxi = lambda k (w - xi), dk/dlambda = -s k, d model / d rgb = k.
class HemisphereObjective final : public SrbfObjective {
public:
    HemisphereObjective(const HemisphereGrid& g, std::span<const glm::vec3> v, int threads)
        : grid(g), value(v), threads_(threads) {}
    void evaluate(const std::vector<SrbfLobe>& lobes, unsigned flags, EvalOut& out) const override;
    void normalEquations(const std::vector<SrbfLobe>& lobes, Eigen::MatrixXd& gram, Eigen::MatrixXd& rhs) const override;
    const HemisphereGrid& grid;
    std::span<const glm::vec3> value;

private:
    int threads_;
};

void HemisphereObjective::evaluate(const std::vector<SrbfLobe>& lobes, unsigned flags, EvalOut& out) const {
    const std::size_t m = lobes.size();
    const std::size_t n = grid.size();
    std::vector<EvalOut> part(static_cast<std::size_t>(threads_));
    parallelFor(threads_, [&](int th) {
        EvalOut& o = part[std::size_t(th)];
        o.reset(flags ? m : 0);
        const auto [b, e] = chunk(n, threads_, th);
        std::vector<float> k(m), s(m);
        for (std::size_t i = b; i < e; ++i) {
            const glm::vec3 w = grid.dir[i];
            glm::vec3 model(0.0f);
            for (std::size_t j = 0; j < m; ++j) {
                const SrbfLobe& l = lobes[j];
                s[j] = oneMinusDot(w, l.axis);
                k[j] = l.sharpness * s[j] > kLobeCutoff ? 0.0f : sgKernel(l.axis, l.sharpness, w);
                model += l.rgb * k[j];
            }
            const double dw = grid.weight[i];
            const glm::dvec3 r = glm::dvec3(model) - glm::dvec3(value[i]);
            o.error += dw * glm::dot(r, r);
            if (!flags) continue;
            for (std::size_t j = 0; j < m; ++j) {
                if (k[j] == 0.0f) continue;
                const SrbfLobe& l = lobes[j];
                const double kj = k[j];
                const double q = 2.0 * dw * glm::dot(r, glm::dvec3(l.rgb)) * kj;
                if (flags & kGradAxis) o.gradAxis[j] += (q * double(l.sharpness)) * glm::dvec3(w - l.axis);
                if (flags & kGradSharpness) o.gradSharpness[j] -= q * double(s[j]);
                if (flags & kGradCoef) o.gradCoef[j] += (2.0 * dw * kj) * r;
                if (flags & kDiag) {
                    const glm::dvec3 rgb(l.rgb);
                    const double c2 = glm::dot(rgb, rgb);
                    const double lk2 = double(l.sharpness) * double(l.sharpness) * kj * kj;
                    o.diagAxis[j] += dw * c2 * lk2 * double(s[j]);
                    o.diagLogSharpness[j] += dw * c2 * lk2 * double(s[j]) * double(s[j]);
                    o.diagCoef[j] += dw * kj * kj;
                }
            }
        }
    });
    out.reset(flags ? m : 0);
    for (const auto& p : part) out.add(p);
}

void HemisphereObjective::normalEquations(const std::vector<SrbfLobe>& lobes, Eigen::MatrixXd& G,
                                          Eigen::MatrixXd& B) const {
    const std::size_t m = lobes.size();
    const Eigen::Index M = Eigen::Index(m);
    const std::size_t n = grid.size();
    std::vector<Eigen::MatrixXd> gram(std::size_t(threads_), Eigen::MatrixXd::Zero(M, M));
    std::vector<Eigen::MatrixXd> rhs(std::size_t(threads_), Eigen::MatrixXd::Zero(M, 3));
    parallelFor(threads_, [&](int th) {
        const auto [b, e] = chunk(n, threads_, th);
        Eigen::VectorXd k(M);
        auto& Gp = gram[std::size_t(th)];
        auto& Bp = rhs[std::size_t(th)];
        for (std::size_t i = b; i < e; ++i) {
            const glm::vec3 w = grid.dir[i];
            for (std::size_t j = 0; j < m; ++j) {
                const SrbfLobe& l = lobes[j];
                k[Eigen::Index(j)] =
                    l.sharpness * oneMinusDot(w, l.axis) > kLobeCutoff ? 0.0 : double(sgKernel(l.axis, l.sharpness, w));
            }
            const double dw = grid.weight[i];
            Gp.selfadjointView<Eigen::Lower>().rankUpdate(k, dw);
            for (int c = 0; c < 3; ++c) Bp.col(c) += (dw * double(value[i][c])) * k;
        }
    });
    G = Eigen::MatrixXd::Zero(M, M);
    B = Eigen::MatrixXd::Zero(M, 3);
    for (int th = 0; th < threads_; ++th) {
        G += gram[std::size_t(th)];
        B += rhs[std::size_t(th)];
    }
}

// The stages' settings and lobe space of a bin's fit: axes in the plane of incidence (y = 0, see
// brdf_fit.h on the mirror symmetry), one sharpness range for every axis, the exact active-set
// coefficients.
StageSettings stageSettings(const BrdfFitOptions& o) {
    StageSettings st;
    st.iterations = o.stageIterations;
    st.delta = 1e-10;
    st.coefficients = CoefficientSolve::ActiveSet;
    return st;
}

LobeSpace lobeSpace(float lambdaMin, float lambdaMax) {
    LobeSpace s;
    s.planeAxes = true;
    s.lambdaMin = lambdaMin;
    s.lambdaCap = [lambdaMax](glm::vec3) { return lambdaMax; };
    return s;
}

// The direction in the plane of incidence (y = 0) nearest to w.
glm::vec3 inPlane(glm::vec3 w) {
    const glm::vec3 p(w.x, 0.0f, w.z);
    const float n = glm::length(p);
    return n > 1e-6f ? p / n : glm::vec3(0.0f, 0.0f, 1.0f);
}

// Greedy pursuit (the initial guess): each new lobe goes where the remaining residual peaks
// (or, for the first lobe of a cold start, at the mirror direction if that removes more),
// with the sharpness from a log-spaced set and rgb >= 0 by projection, as the pair that
// removes the most squared error; subtract it and repeat. A lobe that removes nothing (no
// positive residual left) is added with rgb = 0 so the count is always `target`.
void greedyAdd(const HemisphereObjective& t, std::vector<SrbfLobe>& lobes, int target, float lambdaMin,
               float lambdaMax, const glm::vec3* mirror) {
    const std::size_t n = t.grid.size();
    std::vector<glm::vec3> residual(n);
    for (std::size_t i = 0; i < n; ++i) residual[i] = t.value[i] - evalLobes(lobes, t.grid.dir[i]);
    const std::vector<float> cand = sharpnessCandidates(lambdaMin, lambdaMax);
    auto bestFor = [&](glm::vec3 axis, double& gain, SrbfLobe& lobe) {
        gain = 0;
        for (float lam : cand) {
            glm::dvec3 kr(0.0);
            double kk = 0;
            for (std::size_t i = 0; i < n; ++i) {
                const float sv = oneMinusDot(t.grid.dir[i], axis);
                if (lam * sv > kLobeCutoff) continue;
                const double k = sgKernel(axis, lam, t.grid.dir[i]);
                kr += t.grid.weight[i] * k * glm::dvec3(residual[i]);
                kk += t.grid.weight[i] * k * k;
            }
            glm::dvec3 rgb(0.0);
            const double g = projectionGain(kr, kk, rgb);
            if (g > gain) {
                gain = g;
                lobe.axis = axis;
                lobe.sharpness = lam;
                lobe.rgb = glm::vec3(rgb);
            }
        }
    };
    while (int(lobes.size()) < target) {
        std::size_t peak = 0;
        float peakValue = 0.0f;
        for (std::size_t i = 0; i < n; ++i) {
            const float v = residual[i].x + residual[i].y + residual[i].z;
            if (v > peakValue && t.grid.weight[i] > 0) {
                peakValue = v;
                peak = i;
            }
        }
        SrbfLobe l;
        l.axis = mirror ? *mirror : glm::vec3(0.0f, 0.0f, 1.0f);
        l.sharpness = std::clamp(1.0f, lambdaMin, lambdaMax);
        l.rgb = glm::vec3(0.0f);
        double gain = 0;
        if (peakValue > 0.0f) bestFor(inPlane(t.grid.dir[peak]), gain, l);
        if (mirror && lobes.empty()) {
            double g2 = 0;
            SrbfLobe l2 = l;
            bestFor(*mirror, g2, l2);
            if (g2 > gain) {
                gain = g2;
                l = l2;
            }
        }
        lobes.push_back(l);
        if (gain > 0)
            for (std::size_t i = 0; i < n; ++i)
                if (l.sharpness * oneMinusDot(t.grid.dir[i], l.axis) <= kLobeCutoff)
                    residual[i] -= l.rgb * sgKernel(l.axis, l.sharpness, t.grid.dir[i]);
    }
}

}  // namespace

double brdfBinThetaO(int bin, int bins) { return (double(bin) + 0.5) / double(bins) * 0.5 * kPiD; }

int brdfBinIndex(double thetaO, int bins) {
    const int b = int(std::floor(thetaO / (0.5 * kPiD) * double(bins)));
    return std::clamp(b, 0, bins - 1);
}

HemisphereGrid makeHemisphereGrid(int nTheta, int nPhi) {
    HemisphereGrid g;
    g.nTheta = nTheta;
    g.nPhi = nPhi;
    const double dTheta = 0.5 * kPiD / nTheta, dPhi = kPiD / nPhi;
    g.delta = dTheta;
    g.dir.reserve(std::size_t(nTheta) * std::size_t(nPhi));
    g.weight.reserve(std::size_t(nTheta) * std::size_t(nPhi));
    for (int y = 0; y < nTheta; ++y) {
        const double tc = (y + 0.5) * dTheta;
        // cos t0 - cos t1 = 2 sin((t0 + t1) / 2) sin((t1 - t0) / 2), without cancellation
        // x 2: the cell and its mirror image phi -> -phi (see brdf_fit.h)
        const double w = 2.0 * 2.0 * std::sin(tc) * std::sin(0.5 * dTheta) * dPhi;
        for (int x = 0; x < nPhi; ++x) {
            const double p = (x + 0.5) * dPhi;
            g.dir.push_back(glm::vec3(glm::dvec3(std::sin(tc) * std::cos(p), std::sin(tc) * std::sin(p), std::cos(tc))));
            g.weight.push_back(w);
        }
    }
    return g;
}

float hemisphereLambdaCap(const HemisphereGrid& grid) {
    const double delta = grid.delta;
    return float(std::min(4.0 / (delta * delta), 1e7));
}

void validateLayout(const BrdfBinLayout& l) {
    if (l.bins < 1 || l.bins > 1024)
        throw std::runtime_error("--bins " + std::to_string(l.bins) + ": must be between 1 and 1024");
    if (l.gridTheta < 2 || l.gridTheta > 1024)
        throw std::runtime_error("--grid-theta " + std::to_string(l.gridTheta) + ": must be between 2 and 1024");
    if (!(l.maxThetaDeg >= 10.0 && l.maxThetaDeg <= 90.0))
        throw std::runtime_error("--max-theta " + std::to_string(l.maxThetaDeg) + ": must be between 10 and 90 degrees");
    if (l.gridPhi < 2 || l.gridPhi > 4096)
        throw std::runtime_error("--grid-phi " + std::to_string(l.gridPhi) + ": must be between 2 and 4096");
}

BrdfFitData makeBrdfFitData(const io::BrdfFunction& f, const BrdfBinLayout& layout, int threads) {
    validateLayout(layout);
    threads = std::max(1, threads);
    BrdfFitData d;
    d.layout = layout;
    d.grid = makeHemisphereGrid(layout.gridTheta, layout.gridPhi);
    const double maxTheta = layout.maxThetaDeg * kPiD / 180.0;
    for (std::size_t i = 0; i < d.grid.size(); ++i)
        if (std::acos(std::clamp(double(d.grid.dir[i].z), -1.0, 1.0)) > maxTheta + 1e-9) d.grid.weight[i] = 0;
    const std::size_t n = d.grid.size();
    d.target.resize(std::size_t(layout.bins) * n);
    const double dTheta = 0.5 * kPiD / layout.bins;
    for (int b = 0; b < layout.bins; ++b) {
        const double to = brdfBinThetaO(b, layout.bins);
        d.thetaO.push_back(to);
        d.wo.push_back(glm::vec3(float(std::sin(to)), 0.0f, float(std::cos(to))));
        d.binWeight.push_back(to > maxTheta + 1e-9 ? 0.0 : 2.0 * kPiD * 2.0 * std::sin(to) * std::sin(0.5 * dTheta));
    }
    parallelFor(threads, [&](int th) {
        for (int b = th; b < layout.bins; b += threads) {
            const glm::dvec3 wo(d.wo[std::size_t(b)]);
            for (std::size_t i = 0; i < n; ++i) {
                const glm::dvec3 wi(d.grid.dir[i]);
                const glm::dvec3 v = f(wi, wo) * wi.z;
                d.target[std::size_t(b) * n + i] = glm::vec3(v);
            }
        }
    });
    for (const auto& v : d.target)
        if (!std::isfinite(v.x + v.y + v.z) || v.x < 0 || v.y < 0 || v.z < 0)
            throw std::runtime_error("BRDF gives a negative or non-finite value on the fitting grid");
    d.pointWeight.reserve(d.target.size());
    for (int b = 0; b < layout.bins; ++b) d.pointWeight.insert(d.pointWeight.end(), d.grid.weight.begin(), d.grid.weight.end());
    return d;
}

BrdfFitData makeBrdfFitData(const io::BrdfTable& table, const BrdfBinLayout& layout, int threads) {
    const io::BrdfFunction f = [&table](const glm::dvec3& wi, const glm::dvec3& wo) {
        return glm::dvec3(table.eval(glm::vec3(wi), glm::vec3(wo)));
    };
    BrdfFitData d = makeBrdfFitData(f, layout, threads);
    d.source = table.source;
    d.inputHash = hashBrdfTable(table);
    return d;
}

HemisphereGrid BrdfFitData::binGrid(int bin) const {
    HemisphereGrid g = grid;
    for (std::size_t i = 0; i < g.size(); ++i) g.weight[i] = weight(bin, i);
    return g;
}

namespace {

// The distinct values of an angle in a measurement file (the files print 6 digits, so values
// equal to 1e-4 rad are one level): sorted keys, each level's mean value, and the cell
// boundaries halfway between levels, the first and last as wide outwards as inwards (clamped
// to [0, hi]).
struct Levels {
    std::vector<long long> keys;
    std::vector<double> value, bound;
    static long long key(double a) { return std::llround(a * 1e4); }
    Levels(const std::vector<double>& all, double hi) {
        for (double a : all) keys.push_back(key(a));
        std::sort(keys.begin(), keys.end());
        keys.erase(std::unique(keys.begin(), keys.end()), keys.end());
        value.assign(keys.size(), 0.0);
        std::vector<int> count(keys.size(), 0);
        for (double a : all) {
            value[index(a)] += a;
            ++count[index(a)];
        }
        for (std::size_t k = 0; k < keys.size(); ++k) value[k] /= count[k];
        const std::size_t n = keys.size();
        bound.push_back(n < 2 ? 0.0 : std::max(0.0, value[0] - 0.5 * (value[1] - value[0])));
        for (std::size_t k = 0; k + 1 < n; ++k) bound.push_back(0.5 * (value[k] + value[k + 1]));
        bound.push_back(n < 2 ? hi : std::min(hi, value[n - 1] + 0.5 * (value[n - 1] - value[n - 2])));
    }
    std::size_t index(double a) const {
        return std::size_t(std::lower_bound(keys.begin(), keys.end(), key(a)) - keys.begin());
    }
    std::size_t size() const { return keys.size(); }
};

// cos t0 - cos t1 without cancellation.
double band(double t0, double t1) { return 2.0 * std::sin(0.5 * (t0 + t1)) * std::sin(0.5 * (t1 - t0)); }

}  // namespace

BrdfFitData makeMeasuredBrdfFitData(const std::vector<io::CornellSample>& samples, const std::string& source) {
    auto bad = [&](const std::string& what) { throw std::runtime_error(source + ": " + what); };
    if (samples.empty()) bad("no measurements");
    // |phi_s| folded into [0, pi]: the configuration and its mirror image are one point.
    auto folded = [](double phi) {
        const double a = std::fmod(std::abs(phi), 2.0 * kPiD);
        return a > kPiD ? 2.0 * kPiD - a : a;
    };
    std::vector<double> fixedAll, ringAll;
    for (const auto& s : samples) {
        if (Levels::key(s.phiI) != 0) bad("a measurement with phi_i = " + std::to_string(s.phiI) + ", expected 0");
        fixedAll.push_back(s.thetaI);
        ringAll.push_back(s.thetaS);
    }
    const Levels fixed(fixedAll, 0.5 * kPiD), rings(ringAll, 0.5 * kPiD);
    if (rings.size() < 2) bad("the scattered directions lie on fewer than 2 rings");
    std::vector<std::vector<double>> phiAll(rings.size());
    for (const auto& s : samples) phiAll[rings.index(s.thetaS)].push_back(folded(s.phiS));

    // The grid: every scattered direction, ring by ring, by |phi|; cells bounded halfway to the
    // neighbours in both directions, x 2 for the mirror image (a ring of one direction, the
    // pole, is the whole cap).
    BrdfFitData d;
    d.source = source;
    d.grid.nTheta = int(rings.size());
    d.grid.delta = (rings.value.back() - rings.value.front()) / double(rings.size() - 1);
    std::vector<Levels> phis;
    std::vector<std::size_t> ringStart;
    for (std::size_t r = 0; r < rings.size(); ++r) {
        phis.emplace_back(phiAll[r], kPiD);
        const Levels& ph = phis.back();
        ringStart.push_back(d.grid.size());
        d.grid.nPhi = std::max(d.grid.nPhi, int(ph.size()));
        const double t = rings.value[r];
        for (std::size_t k = 0; k < ph.size(); ++k) {
            const double p = ph.value[k];
            const double p0 = k == 0 ? 0.0 : ph.bound[k], p1 = k + 1 == ph.size() ? kPiD : ph.bound[k + 1];
            d.grid.dir.push_back(glm::vec3(glm::dvec3(std::sin(t) * std::cos(p), std::sin(t) * std::sin(p), std::cos(t))));
            d.grid.weight.push_back(2.0 * band(rings.bound[r], rings.bound[r + 1]) * (p1 - p0));
        }
    }
    const std::size_t n = d.grid.size();
    d.layout.bins = int(fixed.size());
    d.layout.gridTheta = std::max(2, d.grid.nTheta);
    d.layout.gridPhi = std::max(2, d.grid.nPhi);
    d.layout.maxThetaDeg = 90.0;
    for (std::size_t b = 0; b < fixed.size(); ++b) {
        const double to = fixed.value[b];
        d.thetaO.push_back(to);
        d.wo.push_back(glm::vec3(float(std::sin(to)), 0.0f, float(std::cos(to))));
        d.binWeight.push_back(2.0 * kPiD * band(fixed.bound[b], fixed.bound[b + 1]));
    }
    // A configuration measured more than once (or with its mirror image) gets the mean.
    std::vector<glm::dvec3> sum(fixed.size() * n, glm::dvec3(0.0));
    std::vector<int> count(fixed.size() * n, 0);
    for (const auto& s : samples) {
        const std::size_t r = rings.index(s.thetaS);
        const std::size_t k = fixed.index(s.thetaI) * n + ringStart[r] + phis[r].index(folded(s.phiS));
        sum[k] += s.rgb * std::cos(s.thetaS);
        ++count[k];
    }
    d.target.assign(fixed.size() * n, glm::vec3(0.0f));
    d.pointWeight.assign(fixed.size() * n, 0.0);
    for (std::size_t k = 0; k < sum.size(); ++k)
        if (count[k] > 0) {
            d.target[k] = glm::vec3(sum[k] / double(count[k]));
            d.pointWeight[k] = d.grid.weight[k % n];
        }
    return d;
}

double brdfRelativeError(const BrdfFitData& data, const BrdfModelFn& model, int threads) {
    threads = std::max(1, threads);
    const std::size_t n = data.grid.size();
    std::vector<double> err(std::size_t(threads), 0.0), norm(std::size_t(threads), 0.0);
    parallelFor(threads, [&](int th) {
        for (int b = th; b < data.layout.bins; b += threads) {
            double e = 0, q = 0;
            for (std::size_t i = 0; i < n; ++i) {
                const glm::dvec3 d(data.target[std::size_t(b) * n + i]);
                const glm::dvec3 r = model(b, i) - d;
                e += data.weight(b, i) * glm::dot(r, r);
                q += data.weight(b, i) * glm::dot(d, d);
            }
            err[std::size_t(th)] += data.binWeight[std::size_t(b)] * e;
            norm[std::size_t(th)] += data.binWeight[std::size_t(b)] * q;
        }
    });
    double e = 0, q = 0;
    for (int th = 0; th < threads; ++th) {
        e += err[std::size_t(th)];
        q += norm[std::size_t(th)];
    }
    return relative(e, q);
}

void validateOptions(const BrdfFitOptions& o) {
    auto bad = [](const std::string& what) { throw std::runtime_error(what); };
    if (o.lobes < 1 || o.lobes > kMaxBrdfLobes)
        bad("--lobes " + std::to_string(o.lobes) + ": must be between 1 and " + std::to_string(kMaxBrdfLobes));
    if (!(std::isfinite(o.lambdaMin) && o.lambdaMin > 0))
        bad("--lambda-min " + std::to_string(o.lambdaMin) + ": must be a positive number");
    if (!(std::isfinite(o.lambdaMax) && o.lambdaMax <= 1e7f && o.lambdaMax > o.lambdaMin))
        bad("--lambda-max " + std::to_string(o.lambdaMax) + ": must be above --lambda-min and at most 1e7");
    validateStageOptions(o.maxRounds, o.threshold, o.stageIterations, o.threads);
}

LobeFitResult fitHemisphereLobes(const HemisphereGrid& grid, std::span<const glm::vec3> target,
                                 const BrdfFitOptions& options, const std::vector<SrbfLobe>* warm, glm::vec3 mirror) {
    validateOptions(options);
    if (target.size() != grid.size()) throw std::runtime_error("fitHemisphereLobes: target does not match the grid");
    BrdfFitOptions o = options;
    o.lambdaMax = std::max(o.lambdaMin * 1.0001f, std::min(o.lambdaMax, hemisphereLambdaCap(grid)));
    const HemisphereObjective t(grid, target, o.threads);
    double norm2 = 0;
    for (std::size_t i = 0; i < grid.size(); ++i)
        norm2 += grid.weight[i] * glm::dot(glm::dvec3(target[i]), glm::dvec3(target[i]));
    const StageSettings st = stageSettings(o);
    const LobeSpace space = lobeSpace(o.lambdaMin, o.lambdaMax);

    mirror = inPlane(mirror);
    LobeFitResult res;
    std::vector<SrbfLobe>& lobes = res.lobes;
    if (warm) {
        lobes = *warm;
        if (int(lobes.size()) > o.lobes) lobes.resize(std::size_t(o.lobes));
        for (auto& l : lobes) {
            l.sharpness = std::clamp(l.sharpness, o.lambdaMin, o.lambdaMax);
            l.axis = inPlane(l.axis);
        }
        optimizeCoefficients(t, lobes, st);
        // Re-seed lobes that died (rgb = 0) on the residual of the living ones.
        std::vector<SrbfLobe> alive;
        for (const auto& l : lobes)
            if (l.rgb.x + l.rgb.y + l.rgb.z > 0) alive.push_back(l);
        if (alive.size() < std::size_t(o.lobes)) {
            const double before = t.error(lobes);
            std::vector<SrbfLobe> seeded = alive;
            greedyAdd(t, seeded, o.lobes, o.lambdaMin, o.lambdaMax, alive.empty() ? &mirror : nullptr);
            optimizeCoefficients(t, seeded, st);
            if (t.error(seeded) <= before) lobes = std::move(seeded);
        }
    } else {
        greedyAdd(t, lobes, o.lobes, o.lambdaMin, o.lambdaMax, &mirror);
        optimizeCoefficients(t, lobes, st);
    }
    double e = t.error(lobes);
    res.initRelativeError = relative(e, norm2);
    e = runRounds(t, lobes, e, space, st, o.maxRounds, o.threshold, false, res.rounds);
    res.relativeError = relative(e, norm2);
    return res;
}

BrdfFitResult fitBrdf(const BrdfFitData& data, const BrdfFitOptions& options) {
    validateOptions(options);
    validateLayout(data.layout);
    const auto start = Clock::now();
    BrdfFitResult res;
    res.lambdaMax = std::max(options.lambdaMin * 1.0001f, std::min(options.lambdaMax, hemisphereLambdaCap(data.grid)));
    const std::vector<SrbfLobe>* warm = nullptr;
    for (int b = 0; b < data.layout.bins; ++b) {
        const glm::vec3 wo = data.wo[std::size_t(b)];
        const glm::vec3 mirror(-wo.x, -wo.y, wo.z);
        LobeFitResult r = fitHemisphereLobes(data.binGrid(b), data.binTarget(b), options, warm, mirror);
        BrdfBinFit bf;
        bf.thetaO = data.thetaO[std::size_t(b)];
        bf.lobes = std::move(r.lobes);
        bf.relativeError = r.relativeError;
        bf.rounds = r.rounds;
        res.rounds += r.rounds;
        res.bins.push_back(std::move(bf));
        warm = &res.bins.back().lobes;
        if (options.progress)
            options.progress({b, data.layout.bins, r.rounds, r.relativeError, secondsSince(start)});
    }
    res.relativeError = brdfLobesRelativeError(data, res.bins, options.threads);
    res.seconds = secondsSince(start);
    return res;
}

double brdfLobesRelativeError(const BrdfFitData& data, const std::vector<BrdfBinFit>& fit, int threads) {
    if (int(fit.size()) != data.layout.bins)
        throw std::runtime_error("lobe fit has " + std::to_string(fit.size()) + " bins, the data " +
                                 std::to_string(data.layout.bins));
    return brdfRelativeError(
        data,
        [&](int b, std::size_t i) { return glm::dvec3(evalLobes(fit[std::size_t(b)].lobes, data.grid.dir[i])); },
        threads);
}

io::BrdfTable loadBrdfInput(const std::string& spec) {
    if (spec.rfind("lambert:", 0) == 0) {
        const std::string rest = spec.substr(8);
        std::vector<float> v;
        std::size_t pos = 0;
        while (pos <= rest.size()) {
            const std::size_t comma = rest.find(',', pos);
            const std::string tok = rest.substr(pos, comma == std::string::npos ? std::string::npos : comma - pos);
            char* end = nullptr;
            const float x = std::strtof(tok.c_str(), &end);
            if (tok.empty() || end != tok.c_str() + tok.size() || !std::isfinite(x) || x < 0 || x > 1)
                throw std::runtime_error(spec + ": Lambert albedo '" + tok +
                                         "' is not a number in [0, 1] (use lambert:R,G,B or lambert:A)");
            v.push_back(x);
            if (comma == std::string::npos) break;
            pos = comma + 1;
        }
        if (v.size() == 1) v = {v[0], v[0], v[0]};
        if (v.size() != 3) throw std::runtime_error(spec + ": expected lambert:R,G,B or lambert:A");
        return io::makeLambert(glm::vec3(v[0], v[1], v[2]));
    }
    return io::loadMeasured(spec);
}

std::uint64_t hashBrdfTable(const io::BrdfTable& table) {
    Fnv1a h;
    h.u32(table.nThetaH);
    h.u32(table.nThetaD);
    h.u32(table.nPhiD);
    h.floatBits(table.rgb);
    return h.value;
}

double detail::hemisphereSquaredError(const HemisphereGrid& grid, std::span<const glm::vec3> target,
                                      const std::vector<SrbfLobe>& lobes, std::vector<glm::dvec3>* gradAxis,
                                      std::vector<double>* gradSharpness, std::vector<glm::dvec3>* gradRgb,
                                      int threads) {
    EvalOut out;
    HemisphereObjective(grid, target, std::max(1, threads)).evaluate(lobes, kGradAxis | kGradSharpness | kGradCoef, out);
    if (gradAxis) *gradAxis = out.gradAxis;
    if (gradSharpness) *gradSharpness = out.gradSharpness;
    if (gradRgb) *gradRgb = out.gradCoef;
    return out.error;
}

}  // namespace srbf::fit
