// The env fit's driver (Tsai et al. 2008, section 4; fit/README.md): validates the options,
// builds the pyramid of the map, runs the initial guess and the rounds on the coarse grid
// (fitCore), refines on the finer levels (refineLevel), trades and drops negligible lobes, and
// searches the lobe count for --max-error. The sample set and its objective are
// fit/env_grid.h's, the lobe insertion fit/env_pursuit.h's, the stages fit/srbf_fit_core.h's.
#include "fit/env_fit.h"

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <stdexcept>
#include <string>

#include "fit/env_grid.h"
#include "fit/env_pursuit.h"
#include "fit/srbf_fit_core.h"
#include "lib/sg.glsl"

namespace srbf::fit {
namespace {

using namespace envfit;
using Clock = std::chrono::steady_clock;

constexpr int kMaxLobes = 4096;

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
    validateStageOptions(o.maxRounds, o.threshold, o.stageIterations, o.threads);
    if (!(std::isfinite(o.dropEnergy) && o.dropEnergy >= 0 && o.dropEnergy < 1))
        bad("drop energy " + std::to_string(o.dropEnergy) + ": must be in [0, 1)");
}

// The stages' settings of options `o` (fit/srbf_fit_core.h).
StageSettings stageSettings(const EnvFitOptions& o) {
    StageSettings st;
    st.iterations = o.stageIterations;
    st.delta = 1e-9;
    st.coefficients = CoefficientSolve::Iterative;
    st.trace = fitTraceOn();
    return st;
}

// Stage 3 alone (the exact coefficients) on g.
void solveCoefficients(const Grid& g, std::vector<SrbfLobe>& lobes, int threads) {
    StageSettings st;
    st.coefficients = CoefficientSolve::Iterative;
    st.trace = fitTraceOn();
    optimizeCoefficients(EnvObjective(g, threads), lobes, st);
}

// The paper's alternation on grid g from error e (fit/srbf_fit_core.h's runRounds), with `joint`
// (the last grid fitted) its stage 2b; progress and the trace after each round.
double envRounds(const Grid& g, std::vector<SrbfLobe>& lobes, double e, const EnvFitOptions& o, int maxRounds,
                 bool joint, int& rounds, Clock::time_point start) {
    const Bounds b = boundsFor(g, o);
    return runRounds(EnvObjective(g, o.threads), lobes, e, lobeSpace(g, b), stageSettings(o), maxRounds, o.threshold,
                     joint, rounds, [&](const std::vector<SrbfLobe>& l, double en) {
                         if (fitTraceOn())
                             std::fprintf(stderr, "round %d (%dx%d): relative error %.5f, %.2f s\n", rounds, g.width,
                                          g.height, relative(en, g.norm2), secondsSince(start));
                         if (o.progress)
                             o.progress({int(l.size()), rounds, relative(en, g.norm2), secondsSince(start), g.width});
                     });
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
    solveCoefficients(g, core.lobes, o.threads);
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
    if (o.progress) o.progress({int(core.lobes.size()), 0, relative(e, g.norm2), secondsSince(start), g.width});
    core.error = envRounds(g, core.lobes, e, o, o.maxRounds, lastGrid, core.rounds, start);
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
    if (droppedEnergy) solveCoefficients(g, lobes, threads);
}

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
        solveCoefficients(g, trial, o.threads);
        const double et = evaluateError(g, trial, o.threads);
        if (fitTraceOn())
            std::fprintf(stderr, "reseed: %d weak or negligible lobes traded, relative error %.5f -> %.5f\n", count - int(kept),
                         relative(e, g.norm2), relative(et, g.norm2));
        if (!(et < e)) break;
        lobes = std::move(trial);
        e = et;
    }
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
    solveCoefficients(r, active, o.threads);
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
    if (fitTraceOn())
        std::fprintf(stderr, "level %dx%d: %zu active, %zu frozen lobes, relative error %.5f -> %.5f\n", g.width,
                     g.height, active.size(), frozen.size(), relative(e, g.norm2), relative(ea, g.norm2));
    r.norm2 = g.norm2;  // progress reports stay relative to the map
    ea = envRounds(r, active, ea, o, finalLevel ? std::max(o.refineRounds, o.maxRounds / 2) : o.refineRounds, finalLevel,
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
    res.seconds = secondsSince(start);
    return res;
}

}  // namespace

const char* toString(EnvInit init) { return init == EnvInit::Naive ? "naive" : "greedy"; }

EnvInit parseEnvInit(const std::string& name) {
    if (name == "greedy") return EnvInit::Greedy;
    if (name == "naive") return EnvInit::Naive;
    throw std::runtime_error("--init " + name + ": unknown initial guess (greedy or naive)");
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
