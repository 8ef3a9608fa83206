#include "render_args.h"

#include <algorithm>
#include <charconv>
#include <cstdio>
#include <iterator>
#include <sstream>
#include <vector>

#include "render/renderer.h"
#include "scene/scene.h"

namespace srbf::cli {

void addRenderArgs(CLI::App* cmd, RenderArgs& args, bool withMethod) {
    cmd->add_option("scene", args.scene, "Scene file (JSON, see docs/scene_format.md)")->required();
    if (withMethod) {
        cmd->add_option("--method", args.method, "Estimator: " + render::methodHelp())
            ->capture_default_str();
        cmd->add_option("--aov", args.aov, "Render an AOV instead: normal, depth (distance), primitive (index, -1 = miss); none: radiance")
            ->capture_default_str();
    }
    cmd->add_option("--heuristic", args.heuristic, "MIS heuristic: balance or power")->capture_default_str();
    cmd->add_flag("--mis-compensation", args.misCompensation,
                  "mis, brdf-srbf, ris: draw env samples from max(0, L - mean L) (Karlik et al. 2019, as pbrt-v4), "
                  "leaving dim light to BRDF sampling");
    cmd->add_option("--sampler", args.sampler,
                    "Where each sample's uniforms come from: sobol-joint (Owen-scrambled Sobol', the pixel position "
                    "stratified jointly with the env and BRDF directions, the rest padded per dimension), sobol (padded "
                    "per dimension) or independent (hashed, uncorrelated)")
        ->capture_default_str();
    cmd->add_option("--seed", args.seed, "Random seed")->capture_default_str();
    cmd->add_option("--candidates", args.candidates, "ris, srbf (ris technique): candidates per sample (K, even)")
        ->capture_default_str()
        ->check(CLI::Range(2u, kMaxRisCandidates));
    cmd->add_option("--ris-picks", args.risPicks, "ris: candidates kept per sample, each with its shadow ray (1 or 2)")
        ->capture_default_str()
        ->check(CLI::Range(1u, 2u));
    cmd->add_option("--srbf-picks", args.srbfPicks, "srbf (ris technique): the same")
        ->capture_default_str()
        ->check(CLI::Range(1u, 2u));
    cmd->add_option("--oracle-candidates", args.oracleCandidates, "oracle: candidates per sample (even)")
        ->capture_default_str()
        ->check(CLI::Range(2u, kMaxRisCandidates));
    cmd->add_option("--srbf-technique", args.srbfTechnique,
                    "srbf: ris (candidates resampled by the fitted BRDF lobes x radiance, one shadow ray) or products "
                    "(the paper's: sample the kept product lobes, MIS with BRDF sampling)")
        ->capture_default_str()
        ->check(CLI::IsMember({"ris", "products"}));
    cmd->add_option("--ris-target", args.risTarget,
                    "ris: what candidates are resampled by: table (radiance x tabulated rho cos), srbf (radiance x "
                    "fitted lobes) or true (the unshadowed integrand)")
        ->capture_default_str()
        ->check(CLI::IsMember({"table", "srbf", "true"}));
    cmd->add_option("--srbf-target", args.srbfTarget, "srbf (ris technique): the target, as --ris-target")
        ->capture_default_str()
        ->check(CLI::IsMember({"table", "srbf", "true"}));
    cmd->add_option("--srbf-proposal", args.srbfProposal,
                    "srbf (ris technique): the BRDF half of the candidates from the fitted lobes (srbf) or the table")
        ->capture_default_str()
        ->check(CLI::IsMember({"table", "srbf"}));
    cmd->add_option("--srbf-compensation", args.srbfCompensation,
                    "srbf (ris technique): share of the env candidates drawn from the MIS-compensated distributions "
                    "(the rest from the full ones); > 0 also compensates mis at broad points")
        ->capture_default_str()
        ->check(CLI::Range(0.0f, 1.0f));
    cmd->add_option("--srbf-broad", args.srbfBroad,
                    "srbf (ris technique): at Lambert points and where the bin's lobes are all broader than "
                    "--srbf-min-sharpness, use mis (with --srbf-compensation) or resample as elsewhere (ris)")
        ->capture_default_str()
        ->check(CLI::IsMember({"mis", "ris"}));
    cmd->add_option("--srbf-split", args.srbfSplit,
                    "srbf (ris technique, --srbf-broad mis): pixels whose centre and neighbours' centres see the sky or "
                    "a broad point render with mis's kernel, the others with srbf's (lavapipe runs every branch of a "
                    "kernel under a mask, so one kernel for both makes every pixel pay for the resampling)")
        ->capture_default_str();
    cmd->add_option("--background-pass", args.backgroundPass,
                    "Each pass renders first the pixels whose centre and neighbours' centre rays miss the scene, with a "
                    "kernel of the camera ray and the env lookup alone, up to a sample that hits; the method's kernel "
                    "takes the rest (lavapipe runs a kernel's code for every lane that any lane of its group needs)")
        ->capture_default_str();
    cmd->add_option("--keep", args.keep, "srbf (products): product lobes kept per shading point (n)")
        ->capture_default_str()
        ->check(CLI::Range(1u, kMaxKeptProducts));
    cmd->add_option("--brdf-cosine-share", args.brdfCosineShare,
                    "BRDF sampling of measured materials (table or fitted lobes, every method that uses it): share of "
                    "cosine sampling mixed in, so that no direction where the BRDF is non-zero has zero density")
        ->capture_default_str()
        ->check(CLI::Range(0.001f, 1.0f));
    cmd->add_option("--srbf-env-share", args.srbfEnvShare, "srbf (products): share of env-texel sampling in technique A")
        ->capture_default_str()
        ->check(CLI::Range(0.0f, 1.0f));
    cmd->add_option("--srbf-min-sharpness", args.srbfMinSharpness,
                    "srbf: no products (products technique) or no resampling (ris technique, --srbf-broad mis) where "
                    "every BRDF lobe of the bin is broader than this")
        ->capture_default_str()
        ->check(CLI::Range(0.0f, 1.0e6f));
    cmd->add_option("--env-lobes", args.fit.envLobes, "srbf: env lobes per map (M)")
        ->capture_default_str()
        ->check(CLI::Range(1, 4096));
    cmd->add_option("--env-max-error", args.fit.envMaxError,
                    "srbf: if > 0, the fewest env lobes (up to --env-lobes) reaching this relative error")
        ->check(CLI::Range(0.0, 1.0));
    cmd->add_option("--env-fit-width", args.fit.envFitWidth,
                    "srbf: a map wider than this is fitted on its pyramid up to this width (the error is reported on the "
                    "full map)")
        ->capture_default_str()
        ->check(CLI::Range(16, 1 << 20));
    cmd->add_option("--brdf-lobes", args.fit.brdfLobes, "srbf: BRDF lobes per theta_o bin (N)")
        ->capture_default_str()
        ->check(CLI::Range(1, 64));
    cmd->add_option("--brdf-bins", args.fit.brdfBins, "srbf: theta_o bins of the BRDF fit")
        ->capture_default_str()
        ->check(CLI::Range(1, 1024));
    cmd->add_option("--cache", args.cache, "srbf: fit cache folder (default $SRBF_CACHE, $XDG_CACHE_HOME/srbf or ~/.cache/srbf)");
    cmd->add_flag("--no-cache", args.noCache, "srbf: always fit, never read or write the cache");
    cmd->add_option("--brdf-lookup", args.brdfLookup,
                    "measured BRDF tables: linear (trilinear between cell centres) or nearest (the cell's value, as "
                    "MERL's reader)")
        ->capture_default_str()
        ->check(CLI::IsMember({"linear", "nearest"}));
    cmd->add_option("--env-texels", args.envTexels,
                    "env map radiance on the device: float (32-bit), half (16-bit, scaled per map by a power of two), "
                    "or auto (half once the maps hold more than 8192 x 4096 texels)")
        ->capture_default_str()
        ->check(CLI::IsMember({"auto", "float", "half"}));
    cmd->add_option("--env-sampling-cells", args.envSamplingCells,
                    "most cells of a map's sampling distributions: a larger map's are built on a grid halved until it "
                    "fits (exact pdf)")
        ->capture_default_str()
        ->check(CLI::Range(std::uint64_t(1), std::uint64_t(1) << 27));
    cmd->add_option("--device", args.device, "Vulkan device: index or name substring (see `srbf info`)");
    cmd->add_flag("--validate", args.validate, "Enable the Vulkan validation layer");
}

render::RenderOptions renderOptions(const RenderArgs& args) {
    render::RenderOptions options;
    options.method = render::methodFromName(args.method);
    options.aov = render::aovFromName(args.aov);
    options.heuristic = render::heuristicFromName(args.heuristic);
    options.sampler = render::samplerFromName(args.sampler);
    options.keepProducts = args.keep;
    options.misCompensation = args.misCompensation;
    options.srbfTechnique = args.srbfTechnique == "products" ? kSrbfProducts : kSrbfRis;
    options.srbfEnvShare = args.srbfEnvShare;
    options.srbfMinBrdfSharpness = args.srbfMinSharpness;
    options.risCandidates = args.candidates;
    options.risPicks = args.risPicks;
    options.srbfPicks = args.srbfPicks;
    auto target = [](const std::string& t) { return t == "true" ? kRisTargetTrue : t == "srbf" ? kRisTargetSrbf : kRisTargetTable; };
    options.risTarget = target(args.risTarget);
    options.srbfTarget = target(args.srbfTarget);
    options.srbfProposal = args.srbfProposal == "table" ? kRisProposalTable : kRisProposalSrbf;
    options.srbfCompensation = args.srbfCompensation;
    options.srbfBroadToMis = args.srbfBroad == "mis";
    options.srbfSplit = args.srbfSplit;
    options.backgroundPass = args.backgroundPass;
    options.oracleCandidates = args.oracleCandidates;
    if (args.candidates % 2 != 0 || args.oracleCandidates % 2 != 0)
        throw std::invalid_argument("--candidates and --oracle-candidates must be even");
    options.seed = args.seed;
    return options;
}

render::PreparedScene loadPreparedScene(const RenderArgs& args, const render::RenderOptions& options,
                                        const std::function<void(const scene::Scene&)>& checkScene) {
    return loadPreparedScene(args, render::needsSrbfLobes(options), checkScene);
}

render::PreparedScene loadPreparedScene(const RenderArgs& args, bool fitLobes,
                                        const std::function<void(const scene::Scene&)>& checkScene) {
    const scene::Scene scene = scene::loadScene(args.scene);
    if (checkScene) checkScene(scene);
    std::vector<io::Image> envImages;  // decoded once, for the fits too
    render::PrepareOptions prepare;
    prepare.envTexels = args.envTexels == "half"    ? render::EnvTexels::Half
                        : args.envTexels == "float" ? render::EnvTexels::Float
                                                    : render::EnvTexels::Auto;
    prepare.maxEnvSamplingCells = args.envSamplingCells;
    prepare.brdfLookup = args.brdfLookup == "nearest" ? kBrdfLookupNearest : kBrdfLookupLinear;
    render::PreparedScene prepared = render::prepareScene(scene, fitLobes ? &envImages : nullptr, prepare);
    for (MaterialGpu& m : prepared.materials) m.cosineShare = args.brdfCosineShare;
    std::printf("scene %s: %zu triangles (%zu degenerate dropped), %zu env map(s); BVH %u nodes (4-wide), "
                "depth %u, built in %.1f ms\n",
                args.scene.c_str(), scene.mesh.triangles.size(), scene.degenerateTriangles, scene.envmaps.size(),
                prepared.bvh.stats.nodes, prepared.bvh.stats.maxDepth, prepared.bvh.stats.buildMs);
    // What the device will hold (Renderer's buffers), so that a scene near its limits says where.
    const auto mib = [](std::size_t bytes) { return double(bytes) / (1024.0 * 1024.0); };
    std::printf("device memory: BVH %.1f MiB, triangle attributes %.1f MiB, env maps %.1f MiB, sampling distributions "
                "%.1f MiB, measured BRDF tables %.1f MiB, RGL warps %.1f MiB\n",
                mib(prepared.bvh.units.size() * sizeof(glm::uvec4)),
                mib(prepared.attrs.size() * sizeof(prepared.attrs[0])), mib(prepared.envTexels.size() * (prepared.envTexelsHalf ? 8 : 16)),
                mib(prepared.dist.size() * sizeof(float)), mib(prepared.brdfTexels.size() / 3 * sizeof(glm::vec4)),
                mib(prepared.rgl.size() * sizeof(float)));
    if (fitLobes) {
        render::SrbfFitSettings fit = args.fit;
        fit.cacheDir = args.cache;
        fit.useCache = !args.noCache;
        render::prepareSrbfLobes(scene, prepared, fit, &envImages);
    }
    return prepared;
}

std::string settingsDifference(const std::string& was, const std::string& now) {
    std::istringstream x(was), y(now);
    const std::vector<std::string> a{std::istream_iterator<std::string>(x), {}}, b{std::istream_iterator<std::string>(y), {}};
    std::string diff;
    for (std::size_t i = 0; i < std::max(a.size(), b.size()); ++i)
        if (i >= a.size() || i >= b.size() || a[i] != b[i])
            diff += (diff.empty() ? "" : ", ") + (i < a.size() ? a[i] : "-") + " (now " + (i < b.size() ? b[i] : "-") + ")";
    return diff;
}

std::optional<std::pair<std::uint32_t, std::uint32_t>> parseSampleRange(const std::string& text) {
    const std::size_t colon = text.find(':');
    if (colon == std::string::npos) return std::nullopt;
    std::uint32_t a = 0, b = 0;
    const char* s = text.data();
    const auto ra = std::from_chars(s, s + colon, a);
    const auto rb = std::from_chars(s + colon + 1, s + text.size(), b);
    if (ra.ec != std::errc() || ra.ptr != s + colon || rb.ec != std::errc() || rb.ptr != s + text.size() || colon == 0 ||
        !(a < b) || b > (1u << 20))
        return std::nullopt;
    return std::make_pair(a, b);
}

}  // namespace srbf::cli
