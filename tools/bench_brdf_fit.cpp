// bench_brdf_fit: the figures of the measured-BRDF fitting issue (Tsai et al. 2008, Table 1):
//   bench_brdf_fit [--scenes DIR] [--restarts 100] [--table-brdf garnet_red] [--max-n 8]
//                  [--bins 32] [--skip-lafortune] [--skip-table]
// Prints (1) the machine, (2) Table 1 on the measurements themselves: relative RMS error of
// rho * cos of the 3-lobe Lafortune fit and of the SRBF fit (N = 5) for the four Cornell
// materials, beside the paper's numbers, at two sharpness caps, with the error of the
// renderer's interpolated table at the same points, (3) the same Table 1 on the interpolated
// table's 32-bin layout, with each fit's time, and (4) the error against N = 1..max-n for one
// material. Measured figures, not a timed test.
#include <chrono>
#include <ctime>
#include <cstdio>
#include <exception>
#include <fstream>
#include <string>
#include <thread>
#include <vector>

#include <CLI/CLI.hpp>

#include "fit/brdf_fit.h"
#include "fit/lafortune.h"

namespace {

std::string cpuModel() {
    std::ifstream in("/proc/cpuinfo");
    std::string line;
    while (std::getline(in, line))
        if (line.rfind("model name", 0) == 0) {
            const auto c = line.find(':');
            return c == std::string::npos ? line : line.substr(c + 2);
        }
    return "unknown CPU";
}

double since(std::chrono::steady_clock::time_point t0) {
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

// The same data with the bins above maxDeg given zero weight: the same metric over fewer bins.
srbf::fit::BrdfFitData below(const srbf::fit::BrdfFitData& d, double maxDeg) {
    srbf::fit::BrdfFitData c = d;
    for (std::size_t b = 0; b < c.binWeight.size(); ++b)
        if (c.thetaO[b] * 180.0 / 3.14159265358979323846 > maxDeg) c.binWeight[b] = 0;
    return c;
}

struct Material {
    const char* file;
    const char* name;
    double paperLafortune;  // Table 1, percent
    double paperSrbf;
};

}  // namespace

int main(int argc, char** argv) {
    CLI::App app{"Benchmark of the measured-BRDF SRBF fit and Table 1 of Tsai et al. 2008"};
    std::string scenes = std::string(SRBF_SOURCE_DIR) + "/scenes/brdf";
    int restarts = 100;
    int maxN = 8;
    std::string tableBrdf = "garnet_red";
    bool skipLafortune = false, skipTable = false;
    srbf::fit::BrdfBinLayout layout;
    srbf::fit::BrdfFitOptions base;
    app.add_option("--scenes", scenes, "folder with the Cornell .brdf files");
    app.add_option("--restarts", restarts, "random restarts of the Lafortune fit");
    app.add_option("--max-n", maxN, "largest N of the error-against-N table");
    app.add_option("--table-brdf", tableBrdf, "material of the error-against-N table");
    app.add_option("--bins", layout.bins, "theta_o bins");
    layout.maxThetaDeg = 80.0;
    app.add_option("--max-theta", layout.maxThetaDeg,
                   "domain of the metric and the fits in degrees (the Cornell measurements end at 80)");
    app.add_option("--threads", base.threads, "threads");
    app.add_flag("--skip-lafortune", skipLafortune, "no Lafortune fits");
    app.add_flag("--skip-table", skipTable, "no error-against-N table");
    try {
        app.parse(argc, argv);
    } catch (const CLI::ParseError& e) {
        return app.exit(e);
    }
    try {
        std::printf("machine: %s, %u hardware threads; fits use %d threads\n", cpuModel().c_str(),
                    std::thread::hardware_concurrency(), base.threads);
        std::printf("layout: %d theta_o bins uniform in [0, 90) deg, incident grid %d x %d (theta_i x phi_i in "
                    "[0, 90] x [0, 180], mirror-folded), solid-angle weights; domain theta_i, theta_o <= %g deg\n\n",
                    layout.bins, layout.gridTheta, layout.gridPhi, layout.maxThetaDeg);
        const Material mats[] = {{"acryl_blue", "Paint blue (acryl_blue)", 32, 14},
                                 {"garnet_red", "Garnet red", 7.6, 4},
                                 {"krylon_blue", "Krylon blue", 10, 5.9},
                                 {"cayman", "Cayman", 19, 5.9}};
        struct Row {
            std::string name;
            double laf = -1, srbf = -1, paperL, paperS, seconds = 0, lafSeconds = 0, laf60 = -1, srbf60 = -1;
            int rounds = 0;
        };
        // Table 1 on the measurements themselves: both models fitted to, and measured on, the
        // 1,439 measured configurations of each file (no interpolation). Both are capped at the
        // sharpness the data resolves (lambda and the Lafortune exponent n <= 4 / delta^2); the
        // metric depends strongly on that cap, so it is printed at the mean ring spacing (the
        // default) and at half of it (about the azimuthal spacing).
        std::printf("Table 1 on the measurements (makeMeasuredBrdfFitData): relative RMS error of rho*cos(theta_i)\n"
                    "over the measured configurations, each weighted by its cell's solid angle, RGB; N = 5;\n"
                    "lambda and Lafortune n capped at 4 / delta^2\n");
        std::printf("%-26s %6s %7s %6s %12s %12s   %12s %12s   %8s %8s   %s\n", "material", "delta", "cap", "points",
                    "Lafortune", "SRBF N=5", "paper Laf.", "paper SRBF", "SRBF s", "Laf. s",
                    "(bins theta_o <= 60 deg: Lafortune, SRBF; the interpolated table, all bins)");
        // Per material, read once: the measurements, and how far io::loadCornell's interpolated
        // table (what the renderer uses) is from them, in the same metric.
        struct Measured {
            srbf::fit::BrdfFitData data;
            double tableError;
        };
        std::vector<Measured> measured;
        for (const auto& m : mats) {
            const std::string path = scenes + "/" + m.file + ".brdf";
            auto data = srbf::fit::makeMeasuredBrdfFitData(srbf::io::readCornellSamples(path), path);
            const srbf::io::BrdfTable table = srbf::io::loadCornell(path);
            const double tableError = srbf::fit::brdfRelativeError(data, [&](int b, std::size_t i) {
                const glm::vec3 wi = data.grid.dir[i];
                return glm::dvec3(table.eval(wi, data.wo[std::size_t(b)])) * double(wi.z);
            });
            measured.push_back({std::move(data), tableError});
        }
        for (const double shrink : {1.0, 0.5})
            for (std::size_t k = 0; k < std::size(mats); ++k) {
                const Material& m = mats[k];
                auto data = measured[k].data;
                data.grid.delta *= shrink;
                std::size_t points = 0;
                for (double w : data.pointWeight) points += w > 0;
                srbf::fit::BrdfFitOptions o = base;
                o.lobes = 5;
                const auto r = srbf::fit::fitBrdf(data, o);
                const auto data60 = below(data, 60.0);
                char laf[32] = "-", laf60[32] = "-";
                double lafSeconds = 0;
                if (!skipLafortune) {
                    srbf::fit::LafortuneFitOptions lo;
                    lo.restarts = restarts;
                    lo.threads = base.threads;
                    const auto lr = srbf::fit::fitLafortune(data, data, lo);
                    std::snprintf(laf, sizeof laf, "%.1f%%", 100 * lr.relativeError);
                    std::snprintf(laf60, sizeof laf60, "%.1f%%",
                                  100 * srbf::fit::lafortuneRelativeError(data60, lr.model));
                    lafSeconds = lr.seconds;
                }
                std::printf("%-26s %5.1f° %7.0f %6zu %12s %11.1f%%   %11.1f%% %11.1f%%   %7.2fs %7.1fs   (%s, %.1f%%; %.1f%%)\n",
                            m.name, data.grid.delta * 180 / 3.14159265358979323846, r.lambdaMax, points, laf,
                            100 * r.relativeError, m.paperLafortune, m.paperSrbf, r.seconds, lafSeconds, laf60,
                            100 * srbf::fit::brdfLobesRelativeError(data60, r.bins), 100 * measured[k].tableError);
                std::fflush(stdout);
            }
        std::printf("\nThe same on the interpolated table (io::loadCornell, then the %d-bin layout):\n", layout.bins);
        std::vector<Row> rows;
        for (const auto& m : mats) {
            const std::string path = scenes + "/" + m.file + ".brdf";
            auto t0 = std::chrono::steady_clock::now();
            const srbf::io::BrdfTable table = srbf::fit::loadBrdfInput(path);
            const double loadS = since(t0);
            t0 = std::chrono::steady_clock::now();
            const auto data = srbf::fit::makeBrdfFitData(table, layout, base.threads);
            const double dataS = since(t0);
            srbf::fit::BrdfFitOptions o = base;
            o.lobes = 5;
            t0 = std::chrono::steady_clock::now();
            const std::clock_t c0 = std::clock();
            const auto r = srbf::fit::fitBrdf(data, o);
            const double cpu = double(std::clock() - c0) / CLOCKS_PER_SEC;
            Row row{m.name, -1, r.relativeError, m.paperLafortune, m.paperSrbf, since(t0), 0, -1, -1, r.rounds};
            const auto data60 = below(data, 60.0);
            row.srbf60 = srbf::fit::brdfLobesRelativeError(data60, r.bins);
            std::printf("%-24s load %.2f s, targets %.2f s, SRBF fit N=5, %d bins: %.2f s wall, %.2f s CPU "
                        "(%d rounds), relative error %.4f\n",
                        m.file, loadS, dataS, layout.bins, row.seconds, cpu, r.rounds, r.relativeError);
            std::fflush(stdout);
            if (!skipLafortune) {
                srbf::fit::LafortuneFitOptions lo;
                lo.restarts = restarts;
                lo.threads = base.threads;
                t0 = std::chrono::steady_clock::now();
                const auto lr = srbf::fit::fitLafortune(table, data, lo);
                row.laf = lr.relativeError;
                row.laf60 = srbf::fit::lafortuneRelativeError(data60, lr.model);
                row.lafSeconds = since(t0);
                std::printf("%-24s Lafortune 3 lobes, %d restarts: %.1f s, relative error %.4f;", m.file,
                            lr.restarts, row.lafSeconds, lr.relativeError);
                for (const auto& l : lr.model.lobes)
                    std::printf(" [C=(%.3f,%.3f,%.3f) n=%.2f rgb=(%.3g %.3g %.3g)]", l.cx, l.cx, l.cz, l.n, l.rgb.x,
                                l.rgb.y, l.rgb.z);
                std::printf("\n");
                std::fflush(stdout);
            }
            rows.push_back(row);
        }
        std::printf("\nTable 1: relative RMS error of rho*cos(theta_i), "
                    "sqrt(sum dw_o dw_i |D - D~|^2 / sum dw_o dw_i |D|^2) over all bins, RGB\n");
        std::printf("%-26s %12s %12s   %12s %12s   %8s   %s\n", "material", "Lafortune", "SRBF N=5", "paper Laf.",
                    "paper SRBF", "fit N=5", "(same metric, bins theta_o <= 60 deg only: Lafortune, SRBF)");
        for (const auto& r : rows) {
            char laf[32];
            if (r.laf >= 0) std::snprintf(laf, sizeof laf, "%.1f%%", 100 * r.laf);
            else std::snprintf(laf, sizeof laf, "-");
            char laf60[32];
            if (r.laf60 >= 0) std::snprintf(laf60, sizeof laf60, "%.1f%%", 100 * r.laf60);
            else std::snprintf(laf60, sizeof laf60, "-");
            std::printf("%-26s %12s %11.1f%%   %11.1f%% %11.1f%%   %7.2fs   (%s, %.1f%%)\n", r.name.c_str(), laf,
                        100 * r.srbf, r.paperL, r.paperS, r.seconds, laf60, 100 * r.srbf60);
        }
        if (!skipTable) {
            const std::string path = scenes + "/" + tableBrdf + ".brdf";
            const auto table = srbf::fit::loadBrdfInput(path);
            const auto data = srbf::fit::makeBrdfFitData(table, layout, base.threads);
            std::printf("\nError against N (%s, %d bins):\n%4s %12s %10s %10s %8s\n", tableBrdf.c_str(), layout.bins,
                        "N", "rel. error", "wall", "CPU", "rounds");
            for (int n = 1; n <= maxN; ++n) {
                srbf::fit::BrdfFitOptions o = base;
                o.lobes = n;
                const auto t0 = std::chrono::steady_clock::now();
                const std::clock_t c0 = std::clock();
                const auto r = srbf::fit::fitBrdf(data, o);
                std::printf("%4d %11.2f%% %9.2fs %9.2fs %8d\n", n, 100 * r.relativeError, since(t0),
                            double(std::clock() - c0) / CLOCKS_PER_SEC, r.rounds);
                std::fflush(stdout);
            }
        }
    } catch (const std::exception& e) {
        std::fprintf(stderr, "bench_brdf_fit: %s\n", e.what());
        return 1;
    }
    return 0;
}
