// bench_fit: times `srbf fit env` on real maps and prints the figures of the fitting issue:
//   bench_fit MAP... [--lobes 100] [--table 10,20,50,100,200] [--compare-init] [--fit-width 256]
//                    [--narrow-texel-lobes] [--max-rounds N] [--stage-iterations N] [--threshold T]
// Each map: the fit at --lobes (time, relative error on the full map and on the fitting grid),
// the error against the lobe count (--table; wall and process CPU time), and the greedy
// initial guess against the naive start (--compare-init).
#include <chrono>
#include <cstdio>
#include <ctime>
#include <exception>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>

#include "fit/env_fit.h"

namespace {

struct Run {
    srbf::fit::EnvFitResult result;
    double seconds;
    double cpuSeconds;  // process CPU time (all threads): less sensitive to other jobs on the machine
};

Run fit(const srbf::io::Image& map, srbf::fit::EnvFitOptions o) {
    const auto t0 = std::chrono::steady_clock::now();
    const std::clock_t c0 = std::clock();
    Run r{srbf::fit::fitEnv(map, o), 0, 0};
    r.seconds = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    r.cpuSeconds = double(std::clock() - c0) / CLOCKS_PER_SEC;
    return r;
}

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Benchmark of the environment-map SRBF fit"};
    std::vector<std::string> maps;
    int lobes = 100;
    std::vector<int> table;
    bool compareInit = false;
    srbf::fit::EnvFitOptions base;
    app.add_option("maps", maps, "lat-long .exr / .hdr maps")->required();
    app.add_option("--lobes", lobes, "lobe count of the timed fit");
    app.add_option("--table", table, "lobe counts for the error-against-count table")->delimiter(',');
    app.add_flag("--compare-init", compareInit, "also fit from the naive start at --lobes");
    app.add_option("--fit-width", base.fitWidth, "fitting grid width (0: full map)");
    app.add_option("--refine-width", base.refineWidth, "refine up to this width (0: full map)");
    app.add_option("--refine-rounds", base.refineRounds, "rounds per finer level");
    app.add_option("--threads", base.threads, "threads");
    app.add_option("--max-rounds", base.maxRounds, "rounds of the alternation at most");
    app.add_option("--stage-iterations", base.stageIterations, "L-BFGS-B iterations per stage and round");
    app.add_option("--threshold", base.threshold, "stop when a round lowers the squared error by less than this");
    app.add_flag("--narrow-texel-lobes", base.narrowTexelLobes,
                 "on the full map, lobes as sharp as their texel is narrow (EnvFitOptions::narrowTexelLobes)");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        for (const auto& path : maps) {
            const auto t0 = std::chrono::steady_clock::now();
            const srbf::io::Image map = srbf::io::readImage(path);
            const double load = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
            std::printf("== %s (%dx%d, read in %.2f s), %d threads, fit width %d\n", path.c_str(), map.width,
                        map.height, load, base.threads, base.fitWidth);
            auto o = base;
            o.lobes = lobes;
            const Run g = fit(map, o);
            std::printf("fit M=%d (greedy start): %.2f s, %d rounds, %zu lobes kept, relative error %.4f "
                        "(full map), %.4f (finest fit grid %dx%d), %.4f after the initial guess (grid width %d)\n",
                        lobes, g.seconds, g.result.rounds, g.result.lobes.size(), g.result.relativeError,
                        g.result.fitRelativeError, g.result.fitWidth, g.result.fitHeight,
                        g.result.initRelativeError, g.result.coarseWidth);
            if (compareInit) {
                o.init = srbf::fit::EnvInit::Naive;
                const Run n = fit(map, o);
                std::printf("fit M=%d (naive start):  %.2f s, %d rounds, %zu lobes kept, relative error %.4f "
                            "(full map), %.4f (fit grid), %.4f after the initial guess\n",
                            lobes, n.seconds, n.result.rounds, n.result.lobes.size(), n.result.relativeError,
                            n.result.fitRelativeError, n.result.initRelativeError);
            }
            if (!table.empty()) {
                std::printf("%6s %8s %10s %10s %10s %10s %7s\n", "M", "kept", "rel.err", "fit-grid", "time[s]", "cpu[s]",
                            "rounds");
                for (int m : table) {
                    auto t = base;
                    t.lobes = m;
                    const Run r = fit(map, t);
                    std::printf("%6d %8zu %10.5f %10.5f %10.2f %10.2f %7d\n", m, r.result.lobes.size(),
                                r.result.relativeError, r.result.fitRelativeError, r.seconds, r.cpuSeconds,
                                r.result.rounds);
                    std::fflush(stdout);
                }
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_fit: error: %s\n", e.what());
        return 1;
    }
    return 0;
}
