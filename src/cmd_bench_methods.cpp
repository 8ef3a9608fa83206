// `srbf bench methods SCENE`: speed against error of every estimator in one run. Renders a
// converged reference (mis, many spp; or reads --reference), then each method at equal spp,
// and prints GPU time, relMSE against the reference and their product (lower is better: the
// work each method needs for a given error).
#include <cstdio>
#include <fstream>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench/machine.h"
#include "commands.h"
#include "gpu/context.h"
#include "io/image.h"
#include "io/image_compare.h"
#include "render/prepared_scene.h"
#include "render/renderer.h"
#include "render/srbf_lobes.h"
#include "scene/scene.h"

namespace srbf::cli {


void addBenchMethods(CLI::App& app) {
    CLI::App& bench = benchGroup(app);
    struct Args {
        std::string scene, reference, saveReference, methods = "cosine,env,brdf,mis,srbf", device, cache;
        int size = 128;
        std::uint32_t spp = 16, referenceSpp = 1024, keep = 8, sppPerPass = 4;
        render::SrbfFitSettings fit;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = bench.add_subcommand("methods", "Speed against error of every estimator, in one run");
    cmd->add_option("scene", args->scene, "Scene file")->required();
    cmd->add_option("--size", args->size, "Image width and height")->capture_default_str()->check(CLI::Range(8, 4096));
    cmd->add_option("--spp", args->spp, "Samples per pixel of each method")->capture_default_str()->check(CLI::Range(1u, 65536u));
    cmd->add_option("--reference-spp", args->referenceSpp, "Samples per pixel of the mis reference")
        ->capture_default_str()
        ->check(CLI::Range(1u, 1u << 20));
    cmd->add_option("--reference", args->reference, "Read the reference EXR instead of rendering it");
    cmd->add_option("--save-reference", args->saveReference, "Write the rendered reference to this EXR");
    cmd->add_option("--methods", args->methods, "Comma-separated methods")->capture_default_str();
    cmd->add_option("--spp-per-pass", args->sppPerPass,
                    "Samples per GPU dispatch, every method (srbf builds its product set once per pixel per pass)")
        ->capture_default_str()
        ->check(CLI::Range(1u, 4096u));
    cmd->add_option("--keep", args->keep, "srbf: product lobes kept (n)")->capture_default_str()->check(CLI::Range(1u, kMaxKeptProducts));
    cmd->add_option("--env-lobes", args->fit.envLobes, "srbf: env lobes per map (M)")->capture_default_str();
    cmd->add_option("--brdf-lobes", args->fit.brdfLobes, "srbf: BRDF lobes per theta_o bin (N)")->capture_default_str();
    cmd->add_option("--cache", args->cache, "srbf: fit cache folder");
    cmd->add_option("--device", args->device, "Vulkan device: index or name substring");
    cmd->callback([args] {
        std::vector<std::uint32_t> methods;
        std::vector<std::string> names;
        std::stringstream list(args->methods);
        for (std::string m; std::getline(list, m, ',');) {
            methods.push_back(render::methodFromName(m));
            names.push_back(m);
        }
        scene::Scene scene = scene::loadScene(args->scene);
        scene.camera.width = scene.camera.height = args->size;
        render::PreparedScene prepared = render::prepareScene(scene);
        bool srbf = false;
        for (std::uint32_t m : methods) srbf |= m == kMethodSrbf;
        if (srbf) {
            args->fit.cacheDir = args->cache;
            render::prepareSrbfLobes(scene, prepared, args->fit);
        }
        gpu::Context context(gpu::ContextOptions{.validation = false, .device = args->device});
        render::Renderer renderer(context, prepared);
        std::printf("machine: %s, %u hardware threads, load average %s; Vulkan device %s (%s)\n",
                    bench::cpuModel().c_str(), std::thread::hardware_concurrency(), bench::loadAverage().c_str(),
                    context.info().name.c_str(), context.info().driver.c_str());
        // Warm-up: the first dispatch of a kernel compiles it (lavapipe: LLVM).
        renderer.render({.method = kMethodMis, .spp = 1});
        for (std::uint32_t m : methods) renderer.render({.method = m, .spp = 1, .keepProducts = args->keep});

        io::Image reference;
        if (!args->reference.empty()) {
            reference = io::readImage(args->reference, io::TexelPolicy::Raw);
            if (reference.width != args->size || reference.height != args->size)
                throw std::runtime_error(args->reference + ": the reference is not " + std::to_string(args->size) + "x" +
                                         std::to_string(args->size));
            std::printf("reference: %s\n", args->reference.c_str());
        } else {
            render::RenderStats st;
            reference = renderer.render({.method = kMethodMis, .spp = args->referenceSpp, .sppPerPass = 16}, &st);
            std::printf("reference: mis, %u spp, GPU %.1f s\n", args->referenceSpp, st.gpuMs / 1000.0);
            if (!args->saveReference.empty()) io::writeExr(args->saveReference, reference);
        }
        std::printf("%s, %dx%d, %u spp per method, %u per pass:\n", args->scene.c_str(), args->size, args->size, args->spp,
                    args->sppPerPass);
        std::printf("  %-8s %12s %12s %12s %16s\n", "method", "GPU ms", "ms/spp", "relMSE", "relMSE x ms");
        for (std::size_t i = 0; i < methods.size(); ++i) {
            render::RenderStats st;
            const io::Image img =
                renderer.render({.method = methods[i], .spp = args->spp, .sppPerPass = args->sppPerPass, .seed = 1,
                                 .keepProducts = args->keep},
                                &st);
            const io::CompareResult c = io::compareImages(img, reference);
            std::printf("  %-8s %12.1f %12.2f %12.5f %16.2f\n", names[i].c_str(), st.gpuMs, st.gpuMs / args->spp,
                        c.relMse, c.relMse * st.gpuMs);
        }
    });
}

}  // namespace srbf::cli
