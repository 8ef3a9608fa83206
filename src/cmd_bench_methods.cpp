// `srbf bench methods SCENE`: speed against error of every estimator, in one run. Renders a
// reference as two independent halves (so that its own noise is estimated, stated and
// subtracted), then every method at each spp level and at equal GPU time, over several
// seeds, interleaved (seed, then level, then method), and prints per method: GPU ms, relMSE
// (mean and spread over seeds, the reference's noise subtracted), and its efficiency
// 1 / (relMSE x GPU ms) relative to the best baseline (mis: power or balance heuristic, with or
// without compensation).
// --csv writes every run, --json the tables and every run, --images the images of the first
// seed with their error maps (tools/plot_study.py draws figures from these).
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <map>
#include <optional>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include <nlohmann/json.hpp>

#include "bench/machine.h"
#include "commands.h"
#include "gpu/context.h"
#include "io/image.h"
#include "io/image_compare.h"
#include "lib/display.glsl"
#include "render/prepared_scene.h"
#include "render/renderer.h"
#include "render_args.h"

namespace srbf::cli {

namespace {

// A method as the benchmark names it: a --method name or one of the variants below, then
// optionally "+pick2" (ris, srbf: two candidates kept per sample), then "+comp" or "+nocomp"
// (MIS compensation for all env samples or none; srbf's default is a share,
// --srbf-compensation), "+nobg" (no background pass, --background-pass false), ":K" (the
// candidates of ris, srbf and oracle) and "@SAMPLER" (its --sampler).
struct Variant {
    std::string name;
    render::RenderOptions options;
    bool baseline = false;
};

Variant makeVariant(const std::string& spec, const render::RenderOptions& base) {
    Variant v{spec, base};
    std::string name = spec;
    if (const auto at = name.find('@'); at != std::string::npos) {
        v.options.sampler = render::samplerFromName(name.substr(at + 1));
        name.resize(at);
    }
    int candidates = 0;
    if (const auto colon = name.find(':'); colon != std::string::npos) {
        candidates = std::stoi(name.substr(colon + 1));
        name.resize(colon);
    }
    if (name.size() > 5 && name.ends_with("+nobg")) {
        v.options.backgroundPass = false;
        name.resize(name.size() - 5);
    }
    std::optional<bool> compensated;
    for (const auto& [suffix, on] : {std::pair<std::string, bool>{"+comp", true}, {"+nocomp", false}})
        if (name.size() > suffix.size() && name.ends_with(suffix)) {
            compensated = on;
            name.resize(name.size() - suffix.size());
        }
    bool twoPicks = false;
    if (name.size() > 6 && name.ends_with("+pick2")) {
        twoPicks = true;
        name.resize(name.size() - 6);
    }
    if (name == "mis-balance") {
        v.options.method = kMethodMis;
        v.options.heuristic = kHeuristicBalance;
    } else if (name == "srbf-products") {  // the paper's product lobes with this project's env share
        v.options.method = kMethodSrbf;
        v.options.srbfTechnique = kSrbfProducts;
    } else if (name == "srbf-paper") {  // as the paper: no env share, products everywhere, n as large as built
        v.options.method = kMethodSrbf;
        v.options.srbfTechnique = kSrbfProducts;
        v.options.srbfEnvShare = 0.0f;
        v.options.srbfMinBrdfSharpness = 0.0f;
        v.options.keepProducts = kMaxKeptProducts;
    } else if (name == "srbf" || name == "srbf-unsplit") {  // unsplit: every pixel in srbf's kernel
        v.options.method = kMethodSrbf;
        v.options.srbfTechnique = kSrbfRis;
        v.options.srbfSplit = name == "srbf";
    } else {
        v.options.method = render::methodFromName(name);
        v.options.heuristic = kHeuristicPower;
    }
    if (candidates > 0) {
        if (candidates % 2 != 0 || candidates > int(kMaxRisCandidates))
            throw std::invalid_argument("--methods " + spec + ": candidates must be even, at most " +
                                        std::to_string(kMaxRisCandidates));
        (v.options.method == kMethodOracle ? v.options.oracleCandidates : v.options.risCandidates) = std::uint32_t(candidates);
    }
    if (compensated) {
        v.options.misCompensation = *compensated;
        v.options.srbfCompensation = *compensated ? 1.0f : 0.0f;
    }
    if (twoPicks) v.options.risPicks = v.options.srbfPicks = 2;
    v.baseline = name == "mis" || name == "mis-balance";
    return v;
}

// Per-pixel error against a reference made of two independent halves a and b: relMSE is
// mean over channels of (x - r)^2 / (r^2 + eps) with r = (a + b) / 2, and the reference's own
// contribution to it is estimated by (a - b)^2 / 4 in the same units.
struct Reference {
    io::Image mean, halfA, halfB;
    double noiseRelMse = 0.0;
};

struct Errors {
    double relMse = 0.0, rmse = 0.0, maxAbs = 0.0, worstShare = 0.0;  // worstShare: of relMSE in the worst 0.1% pixels
    double shadowRelMse = 0.0;  // relMSE over the deep-shadow pixels
    std::size_t nonFinite = 0;
};

// `shadow` marks the deep-shadow pixels (see the callback).
Errors measure(const io::Image& x, const io::Image& ref, const std::vector<bool>& shadow) {
    Errors e;
    std::vector<double> perPixel;
    perPixel.reserve(std::size_t(x.width) * x.height);
    double sumSq = 0.0;
    for (std::size_t i = 0; i < std::size_t(x.width) * x.height; ++i) {
        double rel = 0.0;
        bool finite = true;
        for (int c = 0; c < 3; ++c) {
            const double a = x.rgb[3 * i + c], r = ref.rgb[3 * i + c];
            if (!std::isfinite(a)) {
                finite = false;
                continue;
            }
            rel += (a - r) * (a - r) / (r * r + io::kRelMseEpsilon);
            sumSq += (a - r) * (a - r);
            e.maxAbs = std::max(e.maxAbs, std::abs(a - r));
        }
        e.nonFinite += !finite;
        perPixel.push_back(rel / 3.0);
    }
    const double n = double(perPixel.size());
    double total = 0.0, shadowSum = 0.0;
    std::size_t shadowCount = 0;
    for (std::size_t i = 0; i < perPixel.size(); ++i) {
        total += perPixel[i];
        if (shadow[i]) {
            shadowSum += perPixel[i];
            ++shadowCount;
        }
    }
    e.shadowRelMse = shadowCount > 0 ? shadowSum / double(shadowCount) : 0.0;
    e.relMse = total / n;
    e.rmse = std::sqrt(sumSq / (3.0 * n));
    const std::size_t worst = std::max<std::size_t>(1, perPixel.size() / 1000);
    std::nth_element(perPixel.begin(), perPixel.begin() + worst, perPixel.end(), std::greater<>());
    double top = 0.0;
    for (std::size_t i = 0; i < worst; ++i) top += perPixel[i];
    e.worstShare = total > 0.0 ? top / total : 0.0;
    return e;
}

struct Run {
    std::string method, mode;  // mode: "spp" or "time"
    std::uint32_t seed = 0, spp = 0;
    double gpuMs = 0.0, wallMs = 0.0, lastPassMs = 0.0;
    Errors err;
};

// The work one sample of a method does at a shading point, by construction of its code (at
// most: samples below the horizon or of zero value skip their shadow ray). `kernelMethod` is
// the method the kernel runs (makeRenderPush's method): srbf's ris technique runs as mis
// where every point of the scene is broad.
std::string workPerSample(const render::RenderOptions& o, std::uint32_t kernelMethod, int brdfLobes) {
    char text[256];
    const std::uint32_t k = o.method == kMethodOracle ? o.oracleCandidates : o.risCandidates;
    const bool srbfRis = o.method == kMethodSrbf && o.srbfTechnique == kSrbfRis && kernelMethod == kMethodRis;
    if (o.method == kMethodRis || o.method == kMethodOracle || srbfRis) {
        const bool lobes = srbfRis && o.srbfProposal == kRisProposalSrbf;
        std::snprintf(text, sizeof text,
                      "%u shadow ray(s); %u candidates (%u env, %u BRDF %s samples), each: env radiance + pdf, BRDF pdf%s%s; "
                      "1 BRDF evaluation%s",
                      srbfRis ? o.srbfPicks : o.method == kMethodRis ? o.risPicks : 1u, k, k / 2, k / 2, lobes ? "lobe" : "table", lobes ? " (" : "",
                      lobes ? (std::to_string(brdfLobes) + " lobe evaluations)").c_str() : "",
                      (srbfRis ? o.srbfTarget : o.method == kMethodOracle ? kRisTargetTrue : o.risTarget) == kRisTargetTrue
                          ? " per candidate (the target) and none after"
                          : " per kept one");
    } else if (o.method == kMethodMis || (o.method == kMethodSrbf && kernelMethod == kMethodMis)) {
        std::snprintf(text, sizeof text, "2 shadow rays, 2 BRDF evaluations, 2 env radiance lookups, 2 env and 2 BRDF pdfs%s",
                      o.method == kMethodSrbf ? " (srbf as compensated mis: every point of the scene is broad)" : "");
    } else if (o.method == kMethodBrdfSrbf) {
        std::snprintf(text, sizeof text,
                      "2 shadow rays, 2 BRDF evaluations, 2 env radiance lookups, 2 env pdfs, 2 x %d lobe evaluations "
                      "(the lobe pdf)",
                      brdfLobes);
    } else if (o.method == kMethodSrbf) {
        std::snprintf(text, sizeof text,
                      "2 shadow rays, 2 BRDF evaluations, 2 env radiance lookups, 2 env and 2 BRDF pdfs, 2 x %u product "
                      "lobe evaluations; per pass and pixel: the product set (up to M x %d products, bounds-culled)",
                      o.keepProducts, brdfLobes);
    } else {
        std::snprintf(text, sizeof text, "1 shadow ray, 1 BRDF evaluation, 1 env radiance lookup, 1 pdf");
    }
    return text;
}

std::vector<std::string> splitList(const std::string& s) {
    std::vector<std::string> out;
    std::stringstream list(s);
    for (std::string item; std::getline(list, item, ',');)
        if (!item.empty()) out.push_back(item);
    return out;
}

double median(std::vector<double> v) {
    std::sort(v.begin(), v.end());
    return v.empty() ? 0.0 : v.size() % 2 ? v[v.size() / 2] : 0.5 * (v[v.size() / 2 - 1] + v[v.size() / 2]);
}

struct Summary {
    double relMse = 0.0, spread = 0.0, gpuMs = 0.0, spp = 0.0, worstShare = 0.0, shadowRelMse = 0.0;
    std::size_t nonFinite = 0;
};

Summary summarize(const std::vector<const Run*>& runs, double noise) {
    Summary s;
    std::vector<double> ms;
    for (const Run* r : runs) {
        s.relMse += r->err.relMse - noise;
        s.spp += r->spp;
        s.worstShare += r->err.worstShare;
        s.shadowRelMse += r->err.shadowRelMse;
        s.nonFinite += r->err.nonFinite;
        ms.push_back(r->gpuMs);
    }
    const double n = double(runs.size());
    s.relMse /= n;
    s.spp /= n;
    s.worstShare /= n;
    s.shadowRelMse /= n;
    for (const Run* r : runs) s.spread += (r->err.relMse - noise - s.relMse) * (r->err.relMse - noise - s.relMse);
    s.spread = runs.size() > 1 ? std::sqrt(s.spread / (n - 1.0)) : 0.0;
    s.gpuMs = median(ms);
    return s;
}

}  // namespace

void addBenchMethods(CLI::App& app) {
    CLI::App& bench = benchGroup(app);
    struct Args {
        RenderArgs common;
        std::string methods = "oracle,srbf,srbf-products,srbf-paper,brdf-srbf,ris,mis,mis-balance,mis+comp,env,brdf";
        std::string spp = "16,64";
        std::string reference, saveReference, csv, json, images;
        double scale = 0.5, timeMs = 0.0;
        std::uint32_t seeds = 3, referenceSpp = 2048, sppPerPass = render::RenderOptions{}.sppPerPass;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = bench.add_subcommand("methods", "Speed against error of every estimator: spp levels, equal time, seeds");
    addRenderArgs(cmd, args->common, false);
    cmd->add_option("--methods", args->methods,
                    "Comma-separated: any --method, mis-balance, srbf-products (the paper's product lobes with an env "
                    "share), srbf-paper (no env share, products everywhere, n = 16), srbf-unsplit (srbf without --srbf-split); NAME+comp / NAME+nocomp turn MIS "
                    "compensation on / off (after an optional +pick2: two picks per sample), then an optional +nobg: no background pass "
                    "(--background-pass false), NAME:K sets ris/srbf/oracle candidates, NAME@SAMPLER its --sampler; the mis variants are the baselines")
        ->capture_default_str();
    cmd->add_option("--scale", args->scale, "Scale of the scene's image size (aspect kept)")
        ->capture_default_str()
        ->check(CLI::Range(0.01, 4.0));
    cmd->add_option("--spp", args->spp, "Comma-separated spp levels (equal-spp runs)")->capture_default_str();
    cmd->add_option("--time-ms", args->timeMs,
                    "Equal-time runs: GPU ms per render (0: the median time of the first baseline at the largest spp "
                    "level; negative: no equal-time runs)")
        ->capture_default_str();
    cmd->add_option("--seeds", args->seeds, "Seeds per method and level")->capture_default_str()->check(CLI::Range(1u, 1000u));
    cmd->add_option("--reference-spp", args->referenceSpp, "Samples per pixel of the mis reference (two halves)")
        ->capture_default_str()
        ->check(CLI::Range(2u, 1u << 22));
    cmd->add_option("--reference", args->reference, "Read the reference's halves A.exr,B.exr instead of rendering them");
    cmd->add_option("--save-reference", args->saveReference, "Write the rendered halves to PREFIX_a.exr, PREFIX_b.exr");
    cmd->add_option("--spp-per-pass", args->sppPerPass, "Samples per GPU dispatch, every method")
        ->capture_default_str()
        ->check(CLI::Range(1u, 4096u));
    cmd->add_option("--csv", args->csv, "Write every run (method, mode, seed, spp, times, errors) to this CSV file");
    cmd->add_option("--json", args->json, "Write the machine, the reference, the tables and every run to this JSON file");
    cmd->add_option("--images", args->images,
                    "Write to this folder the reference and, per method, the first seed's image at equal time (else at "
                    "the largest spp level) as EXR and PNG, and its relMSE per pixel as a PNG (log scale, 1e-4 black "
                    "to 1 white)");
    cmd->callback([args] {
        const RenderArgs& common = args->common;
        render::RenderOptions base = renderOptions(common);
        base.sppPerPass = args->sppPerPass;
        std::vector<Variant> variants;
        bool lobes = false;
        for (const std::string& m : splitList(args->methods)) {
            variants.push_back(makeVariant(m, base));
            lobes |= render::needsSrbfLobes(variants.back().options);
        }
        std::vector<std::uint32_t> levels;
        for (const std::string& s : splitList(args->spp)) levels.push_back(std::uint32_t(std::stoul(s)));
        if (variants.empty() || levels.empty()) throw std::invalid_argument("--methods and --spp must not be empty");

        gpu::Context context(gpu::ContextOptions{.validation = false, .device = common.device});  // before the fits
        render::PreparedScene prepared = loadPreparedScene(common, lobes);
        scene::Camera& cam = prepared.camera;
        cam.width = std::max(8, int(std::lround(cam.width * args->scale)));
        cam.height = std::max(8, int(std::lround(cam.height * args->scale)));
        render::Renderer renderer(context, prepared);
        auto kernelMethod = [&](const render::RenderOptions& o) { return render::makeRenderPush(prepared, o, 0, 1).method; };
        std::printf("machine: %s, %u hardware threads, load average %s; Vulkan device %s (%s)\n",
                    bench::cpuModel().c_str(), std::thread::hardware_concurrency(), bench::loadAverage().c_str(),
                    context.info().name.c_str(), context.info().driver.c_str());
        // Warm-up: the first dispatch of a kernel compiles it (lavapipe: LLVM).
        for (const Variant& v : variants) {
            render::RenderOptions o = v.options;
            o.spp = 1;
            renderer.render(o);
        }

        Reference ref;
        if (!args->reference.empty()) {
            const std::vector<std::string> halves = splitList(args->reference);
            if (halves.size() != 2) throw std::invalid_argument("--reference takes two EXRs, A.exr,B.exr");
            ref.halfA = io::readImage(halves[0], io::TexelPolicy::Raw);
            ref.halfB = io::readImage(halves[1], io::TexelPolicy::Raw);
            for (const io::Image* h : {&ref.halfA, &ref.halfB})
                if (h->width != cam.width || h->height != cam.height)
                    throw std::runtime_error(args->reference + ": the reference is not " + std::to_string(cam.width) +
                                             "x" + std::to_string(cam.height));
            std::printf("reference: %s\n", args->reference.c_str());
        } else {
            render::RenderOptions o = base;
            o.method = kMethodMis;
            o.heuristic = kHeuristicPower;
            o.spp = args->referenceSpp / 2;
            o.sppPerPass = 16;
            render::RenderStats a, b;
            o.seed = 1000001;
            ref.halfA = renderer.render(o, &a);
            o.seed = 1000002;
            ref.halfB = renderer.render(o, &b);
            std::printf("reference: mis (power), two halves of %u spp (seeds 1000001, 1000002), GPU %.1f s\n", o.spp,
                        (a.gpuMs + b.gpuMs) / 1000.0);
            if (!args->saveReference.empty()) {
                io::writeExr(args->saveReference + "_a.exr", ref.halfA);
                io::writeExr(args->saveReference + "_b.exr", ref.halfB);
            }
        }
        ref.mean = ref.halfA;
        double noise = 0.0;
        for (std::size_t i = 0; i < ref.mean.rgb.size(); ++i) {
            const double a = ref.halfA.rgb[i], b = ref.halfB.rgb[i], r = 0.5 * (a + b);
            ref.mean.rgb[i] = float(r);
            noise += 0.25 * (a - b) * (a - b) / (r * r + io::kRelMseEpsilon);
        }
        ref.noiseRelMse = noise / double(ref.mean.rgb.size());
        std::printf("reference noise (relMSE of the mean of the halves, estimated from their difference): %.3g, "
                    "subtracted below\n",
                    ref.noiseRelMse);
        // Deep shadow: pixels whose reference is below a quarter of the same render without shadow
        // rays (most of the unshadowed product the samplers aim at is occluded there).
        std::vector<bool> shadow(std::size_t(cam.width) * cam.height, false);
        std::size_t shadowPixels = 0;
        {
            render::RenderOptions o = base;
            o.method = kMethodMis;
            o.heuristic = kHeuristicPower;
            o.noShadows = true;
            o.spp = std::max(1u, args->referenceSpp / 8);
            o.sppPerPass = 16;
            o.seed = 1000003;
            const io::Image open = renderer.render(o);
            for (std::size_t i = 0; i < shadow.size(); ++i) {
                const float* r = &ref.mean.rgb[3 * i];
                const float* u = &open.rgb[3 * i];
                shadow[i] = luminance(vec3(r[0], r[1], r[2])) < 0.25f * luminance(vec3(u[0], u[1], u[2]));
                shadowPixels += shadow[i];
            }
        }
        std::printf("%s at %dx%d, %u seeds, %u spp per pass; relMSE = mean over pixels and channels of "
                    "(x - ref)^2 / (ref^2 + 0.01); deep shadow: %zu pixels (%.1f%%) below 1/4 of their unshadowed "
                    "value\n",
                    common.scene.c_str(), cam.width, cam.height, args->seeds, args->sppPerPass, shadowPixels,
                    100.0 * double(shadowPixels) / double(shadow.size()));

        for (const Variant& v : variants)
            std::printf("  %-16s per sample: %s\n", v.name.c_str(), workPerSample(v.options, kernelMethod(v.options), common.fit.brdfLobes).c_str());

        std::vector<Run> runs;
        std::map<std::string, io::Image> firstSeedImages;  // per method: equal time if run, else the largest level
        // One render of a variant: `spp` samples, or (budgetMs > 0) as many as fit in that GPU time.
        auto measureRun = [&](const Variant& v, const char* mode, std::uint32_t seed, std::uint32_t spp, double budgetMs) {
            render::RenderOptions o = v.options;
            o.seed = seed;
            o.spp = spp;
            o.gpuBudgetMs = budgetMs;
            render::RenderStats st;
            const io::Image image = renderer.render(o, &st);
            runs.push_back(Run{v.name, mode, seed, st.spp, st.gpuMs, st.wallMs, st.lastPassGpuMs, measure(image, ref.mean, shadow)});
            if (!args->images.empty() && seed == 1 && (budgetMs > 0.0 || spp == levels.back())) firstSeedImages[v.name] = image;
        };
        for (std::uint32_t seed = 1; seed <= args->seeds; ++seed)
            for (std::uint32_t spp : levels)
                for (const Variant& v : variants) measureRun(v, "spp", seed, spp, 0.0);
        auto select = [&](const std::string& method, const std::string& mode, std::uint32_t spp) {
            std::vector<const Run*> out;
            for (const Run& r : runs)
                if (r.method == method && r.mode == mode && (mode == "time" || r.spp == spp)) out.push_back(&r);
            return out;
        };
        double budget = args->timeMs;
        if (budget == 0.0)
            for (const Variant& v : variants)
                if (v.baseline) {
                    budget = summarize(select(v.name, "spp", levels.back()), 0.0).gpuMs;
                    break;
                }
        if (budget > 0.0)
            for (std::uint32_t seed = 1; seed <= args->seeds; ++seed)
                for (const Variant& v : variants) measureRun(v, "time", seed, 1, budget);

        nlohmann::json tables = nlohmann::json::array();
        auto table = [&](const std::string& mode, std::uint32_t spp) {
            std::map<std::string, Summary> sums;
            double best = 0.0;  // the best baseline's relMSE x ms
            std::string bestName;
            for (const Variant& v : variants) {
                sums[v.name] = summarize(select(v.name, mode, spp), ref.noiseRelMse);
                const double cost = sums[v.name].relMse * sums[v.name].gpuMs;
                if (v.baseline && (bestName.empty() || cost < best)) {
                    best = cost;
                    bestName = v.name;
                }
            }
            if (mode == "spp")
                std::printf("\nequal spp: %u spp (efficiency = 1 / (relMSE x GPU ms), relative to %s)\n", spp,
                            bestName.empty() ? "none" : bestName.c_str());
            else
                std::printf("\nequal time: %.1f GPU ms per render (relMSE relative to %s)\n", budget,
                            bestName.empty() ? "none" : bestName.c_str());
            std::printf("  %-16s %8s %10s %11s %10s %9s %10s %9s %9s\n", "method", "spp", "GPU ms", "relMSE", "+-sd",
                        "relMSE/b", "efficiency", "shadow/b", "worst.1%");
            const Summary* b = bestName.empty() ? nullptr : &sums[bestName];
            nlohmann::json rows = nlohmann::json::array();
            for (const Variant& v : variants) {
                const Summary& s = sums[v.name];
                const double ratio = b ? s.relMse / b->relMse : 0.0;
                const double eff = b ? (b->relMse * b->gpuMs) / (s.relMse * s.gpuMs) : 0.0;
                const double shadowRatio = b && b->shadowRelMse > 0.0 ? s.shadowRelMse / b->shadowRelMse : 0.0;
                std::printf("  %-16s %8.1f %10.1f %11.4g %10.2g %9.3f %10.3f %9.3f %9.3f%s\n", v.name.c_str(), s.spp,
                            s.gpuMs, s.relMse, s.spread, ratio, eff, shadowRatio, s.worstShare,
                            s.nonFinite ? ("  " + std::to_string(s.nonFinite) + " non-finite pixels").c_str() : "");
                rows.push_back({{"method", v.name}, {"spp", s.spp}, {"gpu_ms", s.gpuMs}, {"relmse", s.relMse},
                                {"relmse_sd", s.spread}, {"relmse_over_baseline", ratio}, {"efficiency", eff},
                                {"shadow_relmse_over_baseline", shadowRatio}, {"worst_0.1pct_share", s.worstShare},
                                {"nonfinite_pixels", s.nonFinite}});
            }
            tables.push_back({{"mode", mode}, {"spp", mode == "spp" ? nlohmann::json(spp) : nlohmann::json()},
                              {"gpu_ms_budget", mode == "time" ? nlohmann::json(budget) : nlohmann::json()},
                              {"baseline", bestName}, {"rows", rows}});
        };
        for (std::uint32_t spp : levels) table("spp", spp);
        if (budget > 0.0) table("time", 0);

        if (!args->csv.empty()) {
            std::ofstream csv(args->csv);
            csv << "scene,width,height,method,mode,seed,spp,gpu_ms,wall_ms,relmse,relmse_minus_ref_noise,ref_noise,rmse,"
                   "max_abs,worst_0.1pct_share,shadow_relmse,nonfinite_pixels\n";
            for (const Run& r : runs)
                csv << common.scene << ',' << cam.width << ',' << cam.height << ',' << r.method << ',' << r.mode << ','
                    << r.seed << ',' << r.spp << ',' << r.gpuMs << ',' << r.wallMs << ',' << r.err.relMse << ','
                    << r.err.relMse - ref.noiseRelMse << ',' << ref.noiseRelMse << ',' << r.err.rmse << ','
                    << r.err.maxAbs << ',' << r.err.worstShare << ',' << r.err.shadowRelMse << ',' << r.err.nonFinite << '\n';
            if (!csv) throw std::runtime_error(args->csv + ": could not write");
            std::printf("wrote %s\n", args->csv.c_str());
        }
        if (!args->json.empty()) {
            nlohmann::json runList = nlohmann::json::array();
            for (const Run& r : runs)
                runList.push_back({{"method", r.method}, {"mode", r.mode}, {"seed", r.seed}, {"spp", r.spp},
                                   {"gpu_ms", r.gpuMs}, {"last_pass_gpu_ms", r.lastPassMs}, {"wall_ms", r.wallMs},
                                   {"relmse", r.err.relMse},
                                   {"relmse_minus_ref_noise", r.err.relMse - ref.noiseRelMse}, {"rmse", r.err.rmse},
                                   {"max_abs", r.err.maxAbs}, {"worst_0.1pct_share", r.err.worstShare},
                                   {"shadow_relmse", r.err.shadowRelMse}, {"nonfinite_pixels", r.err.nonFinite}});
            nlohmann::json methods = nlohmann::json::array();
            for (const Variant& v : variants)
                methods.push_back({{"name", v.name}, {"baseline", v.baseline},
                                   {"work_per_sample", workPerSample(v.options, kernelMethod(v.options), common.fit.brdfLobes)}});
            const nlohmann::json j = {
                {"machine", {{"cpu", bench::cpuModel()}, {"hardware_threads", std::thread::hardware_concurrency()},
                             {"device", context.info().name}, {"driver", context.info().driver}}},
                {"scene", common.scene}, {"width", cam.width}, {"height", cam.height}, {"seeds", args->seeds},
                {"spp_per_pass", args->sppPerPass},
                {"reference", {{"files", args->reference}, {"spp", args->reference.empty() ? args->referenceSpp : 0u},
                               {"noise_relmse", ref.noiseRelMse}}},
                {"deep_shadow_pixels", shadowPixels}, {"methods", methods}, {"tables", tables}, {"runs", runList}};
            std::ofstream out(args->json);
            out << j.dump(1) << '\n';
            if (!out) throw std::runtime_error(args->json + ": could not write");
            std::printf("wrote %s\n", args->json.c_str());
        }
        if (!args->images.empty()) {
            const std::filesystem::path dir = args->images;
            std::filesystem::create_directories(dir);
            auto save = [&](const std::string& name, const io::Image& image) {
                io::writeExr(dir / (name + ".exr"), image);
                io::writePngPreview(dir / (name + ".png"), image);
            };
            save("reference", ref.mean);
            for (const auto& [name, image] : firstSeedImages) {
                save(name, image);
                io::Image error = io::relMseMap(image, ref.mean);
                // log10 relMSE from -4 (black) to 0 (white) as the PNG's grey level: decoded here, since
                // writePngPreview encodes sRGB, so that the grey steps are even in log relMSE.
                for (float& e : error.rgb)
                    e = srgbDecode(std::isfinite(e) ? (std::log10(std::max(e, 1e-30f)) + 4.0f) / 4.0f : 1.0f);
                io::writePngPreview(dir / (name + "_error.png"), error);
            }
            std::printf("wrote the images to %s\n", dir.c_str());
        }
    });
}

}  // namespace srbf::cli
