#include "render_args.h"

#include <cstdio>

#include "render/renderer.h"
#include "scene/scene.h"

namespace srbf::cli {

void addRenderArgs(CLI::App* cmd, RenderArgs& args) {
    cmd->add_option("scene", args.scene, "Scene file (JSON, see docs/scene_format.md)")->required();
    cmd->add_option("--method", args.method,
                    "Estimator: cosine (hemisphere), env (env-map importance sampling), brdf (BRDF sampling), "
                    "mis (env + brdf with multiple importance sampling), srbf (the paper's SRBF product sampling + "
                    "brdf, MIS; fits the lobes or reuses cached fits)")
        ->capture_default_str();
    cmd->add_option("--heuristic", args.heuristic, "MIS heuristic: balance or power")->capture_default_str();
    cmd->add_option("--aov", args.aov, "Render an AOV instead: normal, depth (distance), primitive (index, -1 = miss)");
    cmd->add_option("--seed", args.seed, "Random seed")->capture_default_str();
    cmd->add_option("--keep", args.keep, "srbf: product lobes kept per shading point (n)")
        ->capture_default_str()
        ->check(CLI::Range(1u, kMaxKeptProducts));
    cmd->add_option("--env-lobes", args.fit.envLobes, "srbf: env lobes per map (M)")
        ->capture_default_str()
        ->check(CLI::Range(1, 4096));
    cmd->add_option("--env-max-error", args.fit.envMaxError,
                    "srbf: if > 0, the fewest env lobes (up to --env-lobes) reaching this relative error")
        ->check(CLI::Range(0.0, 1.0));
    cmd->add_option("--brdf-lobes", args.fit.brdfLobes, "srbf: BRDF lobes per theta_o bin (N)")
        ->capture_default_str()
        ->check(CLI::Range(1, 64));
    cmd->add_option("--brdf-bins", args.fit.brdfBins, "srbf: theta_o bins of the BRDF fit")
        ->capture_default_str()
        ->check(CLI::Range(1, 1024));
    cmd->add_option("--cache", args.cache, "srbf: fit cache folder (default $SRBF_CACHE, $XDG_CACHE_HOME/srbf or ~/.cache/srbf)");
    cmd->add_flag("--no-cache", args.noCache, "srbf: always fit, never read or write the cache");
    cmd->add_option("--device", args.device, "Vulkan device: index or name substring (see `srbf info`)");
    cmd->add_flag("--validate", args.validate, "Enable the Vulkan validation layer");
}

render::RenderOptions renderOptions(const RenderArgs& args) {
    render::RenderOptions options;
    options.method = render::methodFromName(args.method);
    options.aov = render::aovFromName(args.aov);
    options.heuristic = render::heuristicFromName(args.heuristic);
    options.keepProducts = args.keep;
    options.seed = args.seed;
    return options;
}

render::PreparedScene loadPreparedScene(const RenderArgs& args, const render::RenderOptions& options) {
    const scene::Scene scene = scene::loadScene(args.scene);
    render::PreparedScene prepared = render::prepareScene(scene);
    std::printf("scene %s: %zu triangles (%zu degenerate dropped), %zu env map(s); BVH %u nodes, depth %u, "
                "built in %.1f ms\n",
                args.scene.c_str(), scene.mesh.triangles.size(), scene.degenerateTriangles, scene.envmaps.size(),
                prepared.bvh.stats.nodes, prepared.bvh.stats.maxDepth, prepared.bvh.stats.buildMs);
    if (options.method == kMethodSrbf && options.aov == kAovNone) {
        render::SrbfFitSettings fit = args.fit;
        fit.cacheDir = args.cache;
        fit.useCache = !args.noCache;
        render::prepareSrbfLobes(scene, prepared, fit);
    }
    return prepared;
}

}  // namespace srbf::cli
