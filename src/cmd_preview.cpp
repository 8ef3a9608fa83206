// `srbf preview SCENE.json`: an interactive window that renders the scene progressively with
// the renderer of `srbf render` (src/preview/). Needs GLFW at build time and a display.
#include <cstdio>
#include <stdexcept>
#include <string>

#include "commands.h"
#include "render_args.h"
#if SRBF_HAVE_GLFW
#include "preview/preview.h"
#endif

namespace srbf::cli {

void addPreview(CLI::App& app) {
    struct Args {
        RenderArgs common;
        std::uint32_t sppPerFrame = 1, maxSpp = 0, frames = 0;
        float exposure = 0.0f;
    };
    auto args = std::make_shared<Args>();
    CLI::App* cmd = app.add_subcommand(
        "preview", "Open a window that renders a scene progressively (Esc closes; drag orbits, wheel zooms)");
    addRenderArgs(cmd, args->common);
    cmd->add_option("--spp-per-frame", args->sppPerFrame, "Samples per pixel added each frame (one GPU dispatch)")
        ->capture_default_str()
        ->check(CLI::Range(1u, 4096u));
    cmd->add_option("--spp", args->maxSpp, "Stop accumulating at this many samples per pixel (0: never)")
        ->capture_default_str();
    cmd->add_option("--frames", args->frames, "Exit after presenting this many frames (0: when the window closes)")
        ->capture_default_str();
    cmd->add_option("--exposure", args->exposure, "Display scale in stops (2^EV)")->capture_default_str();
    cmd->callback([args] {
#if SRBF_HAVE_GLFW
        const RenderArgs& common = args->common;
        preview::PreviewOptions options;
        options.render = renderOptions(common);
        options.sppPerFrame = args->sppPerFrame;
        options.maxSpp = args->maxSpp;
        options.frames = args->frames;
        options.exposure = args->exposure;
        options.validate = common.validate;
        options.device = common.device;
        options.title = common.scene + " | " + (common.aov == "none" ? common.method : "aov " + common.aov);
        const preview::Glfw glfw;  // fails at once, in one line, where there is no display
        render::PreparedScene prepared = loadPreparedScene(common, options.render);
        preview::run(glfw, prepared, options);
#else
        throw std::runtime_error("srbf preview: this srbf was built without GLFW (install libglfw3-dev, "
                                 "tools/setup.sh does, and rebuild)");
#endif
    });
}

}  // namespace srbf::cli
