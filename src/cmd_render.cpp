// `srbf render SCENE.json --out OUT.exr`: renders a scene on the GPU to an EXR and a PNG preview.
#include <algorithm>
#include <cmath>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <filesystem>
#include <sstream>
#include <string>
#include <vector>

#include <unistd.h>

#include "commands.h"
#include "fit/hash.h"
#include "gpu/context.h"
#include "io/atomic_file.h"
#include "io/files.h"
#include "io/image.h"
#include "render/renderer.h"
#include "render_args.h"

namespace srbf::cli {

namespace {

// SIGINT/SIGTERM during the passes: the first asks for the image so far (at the end of the
// pass; the run then exits with 128 + the signal), a second ends the process at once (no
// output).
volatile std::sig_atomic_t stopRequested = 0;
extern "C" void requestStop(int sig) {
    if (stopRequested) {
        std::signal(sig, SIG_DFL);
        std::raise(sig);
    }
    stopRequested = sig;
}

// Progress on stderr: a live line on a terminal, otherwise a line every 10 s.
class Progress {
public:
    explicit Progress(bool quiet) : quiet_(quiet), tty_(::isatty(2) != 0) {}
    void update(std::uint32_t spp, std::uint32_t target, double wallMs, bool timeBudget, double budgetMs) {
        if (quiet_ || wallMs - lastMs_ < (tty_ ? 250.0 : 10000.0)) return;
        lastMs_ = wallMs;
        const double done = timeBudget ? wallMs / budgetMs : double(spp) / double(target);
        const double eta = done > 0.0 ? wallMs * (1.0 - done) / done / 1000.0 : 0.0;
        std::fprintf(stderr, "%ssrbf: %u%s spp, %.1f s, ETA %.0f s%s", tty_ ? "\r" : "", spp,
                     timeBudget ? "" : (" / " + std::to_string(target)).c_str(), wallMs / 1000.0, std::max(0.0, eta),
                     tty_ ? "   " : "\n");
        printed_ = true;
    }
    ~Progress() {
        if (tty_ && printed_) std::fprintf(stderr, "\n");
    }

private:
    bool quiet_, tty_, printed_ = false;
    double lastMs_ = 0.0;
};

// Everything a render's samples depend on, as recorded in its EXR (srbf:settings): a resumed
// render must match it exactly to continue the same sample sequence.
std::string settingsKey(const RenderArgs& a, const render::RenderOptions& o, const render::PreparedScene& scene,
                        std::uint64_t inputsHash) {
    // The fitted lobes as sampled (srbf, brdf-srbf): fits are deterministic, but a shard that
    // fitted with other code or settings samples other directions.
    fit::Fnv1a lobes;
    lobes.bytes(scene.lobes.data(), scene.lobes.size() * sizeof(scene.lobes[0]));
    const scene::Camera& cam = scene.camera;
    std::ostringstream s;
    s.precision(9);
    s << "scene=" << a.scene << " inputs=" << std::hex << inputsHash << " lobes=" << lobes.value << std::dec << " size=" << cam.width << "x" << cam.height << " method=" << a.method
      << " sampler=" << a.sampler << " seed=" << o.seed << " spp_per_pass=" << o.sppPerPass << " heuristic=" << a.heuristic
      << " mis_compensation=" << o.misCompensation << " keep=" << o.keepProducts << " srbf_technique=" << a.srbfTechnique
      << " brdf_cosine_share=" << a.brdfCosineShare << " env_texels=" << a.envTexels << " brdf_lookup=" << a.brdfLookup
      << " env_sampling_cells=" << a.envSamplingCells << " srbf_env_share=" << o.srbfEnvShare
      << " srbf_min_sharpness=" << o.srbfMinBrdfSharpness
      << " candidates=" << o.risCandidates << " ris_target=" << a.risTarget << " ris_picks=" << o.risPicks
      << " srbf_picks=" << o.srbfPicks << " srbf_target=" << a.srbfTarget << " srbf_proposal=" << a.srbfProposal
      << " srbf_compensation=" << o.srbfCompensation << " srbf_broad=" << a.srbfBroad << " srbf_split=" << o.srbfSplit
      << " background_pass=" << o.backgroundPass
      << " oracle_candidates=" << o.oracleCandidates << " env_lobes=" << a.fit.envLobes
      << " env_max_error=" << a.fit.envMaxError << " env_fit_width=" << a.fit.envFitWidth << " brdf_lobes=" << a.fit.brdfLobes << " brdf_bins=" << a.fit.brdfBins
      << " crop=" << o.crop.x << "," << o.crop.y << "," << o.crop.z << "," << o.crop.w;
    return s.str();
}

}  // namespace

void addRender(CLI::App& app) {
    struct Args {
        RenderArgs common;
        std::string out, png, resume, samples;
        std::uint32_t spp = 64, sppPerPass = render::RenderOptions{}.sppPerPass;
        std::vector<std::uint32_t> crop;
        std::vector<std::string> aovs;
        double timeSeconds = 0.0;
        float exposure = 0.0f;
        bool noPng = false, quiet = false;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("render", "Render a scene on the GPU to an EXR (and a PNG preview)");
    addRenderArgs(cmd, args->common);
    cmd->add_option("--out,-o", args->out, "Output EXR (float RGB)")->required();
    cmd->add_option("--png", args->png, "PNG preview path (default: OUT with .png)");
    cmd->add_flag("--no-png", args->noPng, "Do not write the PNG preview");
    cmd->add_option("--exposure", args->exposure, "PNG preview: scale in stops (2^EV); the EXR is not scaled")
        ->capture_default_str()
        ->check(CLI::Range(-64.0f, 64.0f));
    cmd->add_option("--spp", args->spp, "Samples per pixel")->capture_default_str()->check(CLI::Range(1u, 1u << 20));
    cmd->add_option("--spp-per-pass", args->sppPerPass, "Samples per GPU dispatch")
        ->capture_default_str()
        ->check(CLI::Range(1u, 4096u));
    cmd->add_option("--time", args->timeSeconds,
                    "Stop at the first pass boundary after this many seconds of rendering (at most --spp); the spp "
                    "reached is printed and stored in the EXR")
        ->check(CLI::Range(1e-3, 1e7));
    cmd->add_flag("--quiet,-q", args->quiet, "No progress on stderr");
    cmd->add_option("--aovs", args->aovs,
                    "normal,depth,primitive (any of them): AOVs beside the radiance, as channels normal.X/Y/Z, depth.Z "
                    "and primitive.id of the same EXR (each from one pixel-centre ray, as --aov)")
        ->delimiter(',');
    cmd->add_option("--crop", args->crop,
                    "X0 Y0 X1 Y1: render only pixels X0 <= x < X1, Y0 <= y < Y1 (row 0 at the top), each with the "
                    "samples it gets in the whole image; the EXR holds them as its data window within the whole "
                    "image's display window, the PNG shows the crop alone")
        ->expected(4);
    cmd->add_option("--samples", args->samples,
                    "A:B: render only the sample indices A to B-1 of every pixel (a shard; --spp is then B - A and "
                    "ignored); `srbf merge` adds shards of one render back up, bit-identical to one render where A and B "
                    "are multiples of --spp-per-pass (or B the end)");
    cmd->add_option("--resume", args->resume,
                    "Continue an EXR this command wrote (stopped early, or with fewer samples) to --spp, with the same "
                    "settings: bit-identical to an uninterrupted render on the same device; --out may be the same file");
    cmd->callback([args] {
        const RenderArgs& common = args->common;
        render::RenderOptions options = renderOptions(common);
        options.spp = args->spp;
        options.sppPerPass = args->sppPerPass;
        std::vector<std::uint32_t> aovKinds;  // checked before any fit
        for (const std::string& name : args->aovs) {
            if (options.aov != kAovNone) throw std::runtime_error("--aovs go beside the radiance: not with --aov");
            try {
                if (name == "none") throw std::invalid_argument("none is not an AOV");
                aovKinds.push_back(render::aovFromName(name));
            } catch (const std::exception&) {
                throw std::runtime_error("--aovs " + name + ": unknown AOV (known: normal, depth, primitive)");
            }
        }
        if (!args->crop.empty()) options.crop = glm::uvec4(args->crop[0], args->crop[1], args->crop[2], args->crop[3]);
        std::uint32_t first = 0;  // the sample range [first, options.spp)
        if (!args->samples.empty()) {
            const auto range = parseSampleRange(args->samples);
            if (!range) throw std::runtime_error("--samples " + args->samples + ": expected A:B with 0 <= A < B <= 1048576");
            first = range->first;
            options.spp = range->second;
            if (first % options.sppPerPass != 0)
                throw std::runtime_error("--samples " + args->samples + ": A must be a multiple of --spp-per-pass (" +
                                         std::to_string(options.sppPerPass) + "), so that the passes are those of one render");
            if (options.aov != kAovNone) throw std::runtime_error("--samples: an AOV has no samples to split");
        }
        const std::filesystem::path out = args->out;
        std::filesystem::path png = args->png.empty() ? std::filesystem::path(out).replace_extension(".png")
                                                      : std::filesystem::path(args->png);
        if (out.extension() != ".exr") throw std::runtime_error("--out " + out.string() + ": the output must be an .exr");

        // The device first, so that a bad --device fails at once, not after the fits.
        gpu::Context context(gpu::ContextOptions{.validation = common.validate, .device = common.device});
        // No output may overwrite an input or the other output (checked before any fit).
        std::uint64_t inputsHash = 0;
        const render::PreparedScene prepared = loadPreparedScene(common, options, [&](const scene::Scene& scene) {
            std::vector<std::pair<std::string, std::filesystem::path>> outputs = {{"--out", out}};
            if (!args->noPng) outputs.emplace_back("--png", png);
            io::checkOutputs(outputs, scene.inputs);  // the image to resume may be replaced: it is read first
            inputsHash = fit::hashFiles(scene.inputs);  // any changed input refuses a resume or merge
            try {
                (void)render::renderRegion(scene.camera, options);  // before any fit
            } catch (const std::invalid_argument& e) {
                throw std::runtime_error(std::string("--") + e.what());
            }
        });
        render::Renderer renderer(context, prepared);
        const std::string settings = settingsKey(common, options, prepared, inputsHash);
        io::Image resumeFrom;
        std::uint32_t resumeSpp = 0;
        if (!args->resume.empty()) {
            if (options.aov != kAovNone) throw std::runtime_error("--resume: an AOV has nothing to resume");
            resumeFrom = io::readImage(args->resume, io::TexelPolicy::Raw);
            const std::string recorded = resumeFrom.metadataValue("srbf:settings");
            if (resumeFrom.sums.empty() || recorded.empty())
                throw std::runtime_error("--resume " + args->resume + ": not an image srbf render wrote (no accumulation)");
            if (recorded != settings)
                throw std::runtime_error("--resume " + args->resume + ": rendered with other settings: " +
                                         settingsDifference(recorded, settings));
            const auto held = parseSampleRange(resumeFrom.metadataValue("srbf:samples"));
            if (!held) throw std::runtime_error("--resume " + args->resume + ": no valid srbf:samples range recorded");
            if (!args->samples.empty() && held->first != first)
                throw std::runtime_error("--resume " + args->resume + ": holds samples " + resumeFrom.metadataValue("srbf:samples") +
                                         ", which do not start at --samples' " + std::to_string(first));
            first = held->first;
            resumeSpp = held->second - held->first;
            if (held->second >= options.spp)
                throw std::runtime_error("--resume " + args->resume + ": already holds samples " +
                                         resumeFrom.metadataValue("srbf:samples") + "; ask for more with --spp");
        }
        const std::uint32_t start = first + resumeSpp;
        render::RenderStats stats;
        Progress progress(args->quiet);
        const double budgetMs = args->timeSeconds * 1000.0;
        stopRequested = 0;
        auto oldInt = std::signal(SIGINT, requestStop), oldTerm = std::signal(SIGTERM, requestStop);
        io::Image image = renderer.render(options, &stats, [&](std::uint32_t next, double wallMs) {
            progress.update(next - first, options.spp - first, wallMs, budgetMs > 0.0, budgetMs);
            return !stopRequested && !(budgetMs > 0.0 && wallMs >= budgetMs);
        }, args->resume.empty() ? nullptr : &resumeFrom, start, resumeSpp);
        std::signal(SIGINT, oldInt);
        std::signal(SIGTERM, oldTerm);
        for (std::size_t k = 0; k < aovKinds.size(); ++k) {
            render::RenderOptions o = options;
            o.aov = aovKinds[k];
            const io::Image aov = renderer.render(o);
            static const char* const kNormal[] = {"normal.X", "normal.Y", "normal.Z"};
            const int channels = o.aov == kAovNormal ? 3 : 1;
            for (int c = 0; c < channels; ++c) {
                std::vector<float> values(aov.rgb.size() / 3);
                for (std::size_t i = 0; i < values.size(); ++i) values[i] = aov.rgb[3 * i + std::size_t(c)];
                image.layers.emplace_back(o.aov == kAovNormal ? kNormal[c] : o.aov == kAovDepth ? "depth.Z" : "primitive.id",
                                          std::move(values));
            }
        }
        const std::uint32_t requested = options.aov ? 1u : options.spp - first;
        const bool partial = stats.spp < requested;
        const std::string what = common.aov == "none" ? common.method : "aov " + common.aov;
        std::printf("rendered %dx%d, %s, %u spp%s on %s: GPU %.1f ms, wall %.1f ms\n", image.width, image.height,
                    what.c_str(), stats.spp, partial ? (" of " + std::to_string(requested)).c_str() : "",
                    context.info().name.c_str(), stats.gpuMs, stats.wallMs);
        if (stopRequested) std::fprintf(stderr, "srbf: interrupted: writing the %u spp rendered so far\n", stats.spp);
        image.metadata = {{"srbf:version", SRBF_VERSION},
                          {"srbf:scene", common.scene},
                          {"srbf:method", what},
                          {"srbf:sampler", common.sampler},
                          {"srbf:seed", std::to_string(options.seed)},
                          {"srbf:spp", std::to_string(stats.spp)},
                          {"srbf:spp_requested", std::to_string(requested)},
                          {"srbf:samples", std::to_string(first) + ":" + std::to_string(options.aov ? 1u : stats.lastSample)},
                          {"srbf:partial", partial ? "yes" : "no"},
                          {"srbf:settings", settings},
                          {"srbf:device", context.info().name},
                          {"srbf:gpu_ms", std::to_string(stats.gpuMs)},
                          {"srbf:wall_ms", std::to_string(stats.wallMs)}};
        if (stats.droppedSamples > 0)
            std::fprintf(stderr, "srbf: warning: %llu non-finite samples were replaced by 0\n",
                         static_cast<unsigned long long>(stats.droppedSamples));
        if (common.validate && context.validationMessages() > 0)
            throw std::runtime_error(std::to_string(context.validationMessages()) + " Vulkan validation messages");
        for (const auto& dir : {out.parent_path(), png.parent_path()})
            if (!dir.empty()) std::filesystem::create_directories(dir);
        // The EXR and its PNG as one unit: both or neither.
        std::vector<std::pair<std::filesystem::path, io::Writer>> files = {
            {out, [&](const std::filesystem::path& tmp) { io::writeExr(tmp, image); }}};
        if (!args->noPng)
            files.emplace_back(png, [&](const std::filesystem::path& tmp) {
                if (options.aov == kAovNone) io::writePngPreview(tmp, image, args->exposure);
                else io::writePngPreview(tmp, render::aovPreview(image, options.aov));
            });
        io::writeFilesTogether(files);
        for (const auto& f : files) std::printf("wrote %s\n", f.first.string().c_str());
        if (stopRequested) throw ExitStatus{128 + int(stopRequested)};
    });
}

}  // namespace srbf::cli
