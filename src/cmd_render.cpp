// `srbf render SCENE.json --out OUT.exr`: renders a scene on the GPU to an EXR and a PNG preview.
#include <cstdio>
#include <filesystem>
#include <string>

#include "commands.h"
#include "gpu/context.h"
#include "io/atomic_file.h"
#include "io/files.h"
#include "io/image.h"
#include "render/renderer.h"
#include "render_args.h"

namespace srbf::cli {

void addRender(CLI::App& app) {
    struct Args {
        RenderArgs common;
        std::string out, png;
        std::uint32_t spp = 64, sppPerPass = 4;
        bool noPng = false;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand("render", "Render a scene on the GPU to an EXR (and a PNG preview)");
    addRenderArgs(cmd, args->common);
    cmd->add_option("--out,-o", args->out, "Output EXR (float RGB)")->required();
    cmd->add_option("--png", args->png, "PNG preview path (default: OUT with .png)");
    cmd->add_flag("--no-png", args->noPng, "Do not write the PNG preview");
    cmd->add_option("--spp", args->spp, "Samples per pixel")->capture_default_str()->check(CLI::Range(1u, 1u << 20));
    cmd->add_option("--spp-per-pass", args->sppPerPass, "Samples per GPU dispatch")
        ->capture_default_str()
        ->check(CLI::Range(1u, 4096u));
    cmd->callback([args] {
        const RenderArgs& common = args->common;
        render::RenderOptions options = renderOptions(common);
        options.spp = args->spp;
        options.sppPerPass = args->sppPerPass;
        const std::filesystem::path out = args->out;
        std::filesystem::path png = args->png.empty() ? std::filesystem::path(out).replace_extension(".png")
                                                      : std::filesystem::path(args->png);
        if (out.extension() != ".exr") throw std::runtime_error("--out " + out.string() + ": the output must be an .exr");

        // No output may overwrite an input or the other output (checked before any fit).
        const render::PreparedScene prepared = loadPreparedScene(common, options, [&](const scene::Scene& scene) {
            std::vector<std::pair<std::string, std::filesystem::path>> outputs = {{"--out", out}};
            if (!args->noPng) outputs.emplace_back("--png", png);
            io::checkOutputs(outputs, scene.inputs);
        });
        gpu::Context context(gpu::ContextOptions{.validation = common.validate, .device = common.device});
        render::Renderer renderer(context, prepared);
        render::RenderStats stats;
        const io::Image image = renderer.render(options, &stats);
        std::printf("rendered %dx%d, %s, %u spp on %s: GPU %.1f ms, wall %.1f ms\n", image.width, image.height,
                    common.aov == "none" ? common.method.c_str() : ("aov " + common.aov).c_str(),
                    options.aov ? 1u : options.spp, context.info().name.c_str(), stats.gpuMs, stats.wallMs);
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
        if (!args->noPng) files.emplace_back(png, [&](const std::filesystem::path& tmp) { io::writePngPreview(tmp, image); });
        io::writeFilesTogether(files);
        for (const auto& f : files) std::printf("wrote %s\n", f.first.string().c_str());
    });
}

}  // namespace srbf::cli
