// `srbf fit brdf FILE --lobes N --out OUT`: scattered Gaussian SRBF lobes of rho * cos for
// each theta_o bin of a measured BRDF (Tsai et al. 2008, section 4, eq. 9), written as a BRDF
// lobe file (fit/brdf_lobe_file.h). FILE: Cornell .brdf, MERL .binary, RGL .bsdf, or lambert:R,G,B.
#include <chrono>
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "fit/brdf_fit.h"
#include "fit/brdf_lobe_file.h"

namespace srbf::cli {

namespace {

struct FitBrdfArgs {
    std::string input;
    std::string out;
    bool quiet = false;
    fit::BrdfBinLayout layout;
    fit::BrdfFitOptions options;
};

void runFitBrdf(const FitBrdfArgs& args) {
    const FitBrdfArgs& a = args;
    fit::BrdfFitOptions o = a.options;
    // Check everything before the (slow) load, so that a bad option fails at once.
    fit::validateOptions(o);
    fit::validateLayout(a.layout);
    const auto start = std::chrono::steady_clock::now();
    const io::BrdfTable table = fit::loadBrdfInput(a.input);
    const fit::BrdfFitData data = fit::makeBrdfFitData(table, a.layout, o.threads);
    // Progress only for fits that take more than a second.
    if (!a.quiet)
        o.progress = [start](const fit::BrdfFitProgress& p) {
            const double s = std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
            if (s < 1.0) return;
            std::fprintf(stderr, "fit brdf: bin %3d/%d (theta_o %5.1f deg), %2d rounds, relative error %.4f, %6.1f s\n",
                         p.bin + 1, p.bins, (p.bin + 0.5) * 90.0 / p.bins, p.rounds, p.relativeError, s);
        };
    const fit::BrdfFitResult r = fit::fitBrdf(data, o);
    fit::writeBrdfLobeFile(a.out, fit::makeBrdfLobeFile(data, o, r));
    std::printf("%s: %d bins x %d lobes, relative error of rho*cos %.4f, %d rounds, %.1f s\n", a.out.c_str(),
                a.layout.bins, o.lobes, r.relativeError, r.rounds, r.seconds);
}

}  // namespace

void addFitBrdf(CLI::App& fitGroup) {
    auto a = std::make_shared<FitBrdfArgs>();
    fit::BrdfFitOptions& o = a->options;
    CLI::App* cmd = fitGroup.add_subcommand(
        "brdf", "Fit a measured isotropic BRDF: N lobes of rho*cos per theta_o bin (fit/brdf_fit.h)");
    cmd->add_option("FILE", a->input, "Cornell .brdf, MERL .binary, RGL .bsdf, or lambert:R,G,B (albedo in [0, 1])")->required();
    cmd->add_option("--out,-o", a->out, "BRDF lobe file to write")->required();
    cmd->add_option("--lobes,-n", o.lobes, "lobes per theta_o bin (1.." + std::to_string(fit::kMaxBrdfLobes) + ")")
        ->capture_default_str();
    cmd->add_option("--bins", a->layout.bins, "theta_o bins, uniform in [0, 90) degrees")->capture_default_str();
    cmd->add_option("--grid-theta", a->layout.gridTheta, "incident grid rows over theta_i in [0, 90] degrees")
        ->capture_default_str();
    cmd->add_option("--grid-phi", a->layout.gridPhi, "incident grid columns over phi_i in [0, 180] degrees (mirror-folded)")
        ->capture_default_str();
    cmd->add_option("--max-theta", a->layout.maxThetaDeg,
                    "domain of the data in degrees: theta_i above it is ignored, theta_o above it is left out of "
                    "the reported error (the default, for every format, is the domain of the render's fits; "
                    "Cornell measurements end at 80)")
        ->capture_default_str();
    cmd->add_option("--lambda-min", o.lambdaMin, "lower bound of the sharpness")->capture_default_str();
    cmd->add_option("--lambda-max", o.lambdaMax, "upper bound of the sharpness (also capped by the grid)")
        ->capture_default_str();
    cmd->add_option("--max-rounds", o.maxRounds, "rounds of the alternation per bin at most")->capture_default_str();
    cmd->add_option("--threshold", o.threshold, "stop a bin when a round improves its squared error by less")
        ->capture_default_str();
    cmd->add_option("--threads", o.threads, "worker threads")->capture_default_str();
    cmd->add_flag("--quiet,-q", a->quiet, "no progress");
    cmd->callback([a] { runFitBrdf(*a); });
}

}  // namespace srbf::cli
