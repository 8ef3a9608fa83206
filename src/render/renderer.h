#pragma once
// The GPU renderer: uploads a prepared scene once, then renders progressive passes.
#include <cstdint>
#include <functional>
#include <memory>
#include <string>
#include <vector>

#include "gpu/buffer.h"
#include "gpu/context.h"
#include "gpu/kernel.h"
#include "io/image.h"
#include "render/prepared_scene.h"

namespace srbf::render {

struct RenderStats {
    double gpuMs = 0.0;   // sum of the passes' GPU time
    double lastPassGpuMs = 0.0;  // the last pass's (a GPU budget stops after the pass that reaches it)
    double wallMs = 0.0;  // including submission and waits
    std::uint64_t droppedSamples = 0;  // non-finite samples replaced by 0
    std::uint32_t spp = 0;             // samples per pixel in the image (with a GPU budget: as many as fit)
    std::uint32_t lastSample = 0;      // the sample index after the last rendered
    std::uint32_t resumedDispatches = 0;  // extra dispatches for passes the driver's loop limit cut short
};

// Names for the command line: methods as methodHelp lists them; AOVs "normal", "depth",
// "primitive"; heuristics "balance", "power"; samplers "independent", "sobol", "sobol-joint". Throw on others.
std::uint32_t methodFromName(const std::string& name);
std::string methodHelp();  // "cosine (hemisphere), env (...), ...": every method and what it is
std::uint32_t samplerFromName(const std::string& name);
std::uint32_t aovFromName(const std::string& name);
std::uint32_t heuristicFromName(const std::string& name);

// What the PNG of an AOV image shows: normals as 0.5 n + 0.5, depth scaled to its largest
// finite value (misses black), primitives as a colour per index (misses black).
io::Image aovPreview(const io::Image& aov, std::uint32_t kind);

// Whether rendering with these options needs the fitted SRBF lobes (setSrbfLobes).
bool needsSrbfLobes(const RenderOptions& options);

// Whether a pass with these options and push constants (makeRenderPush's) splits its pixels
// (RenderOptions::srbfSplit): those srbfBroadPixels marks render with `pc` but method
// kMethodMis, the others with `pc`.
bool srbfSplits(const RenderOptions& options, const RenderPush& pc);
// The split's classes, per pixel of `region` (x, y, width, height in the image; row-major): 1
// where a pixel renders in mis's kernel, that is where its centre and its neighbours' centres
// (in the image, also outside the region) are all broad (srbfPixelIsBroad, on the CPU; pc gives
// the camera and the settings).
std::vector<std::uint8_t> srbfBroadPixels(const PreparedScene& scene, const RenderPush& pc, glm::uvec4 region);
// The background pass's pixels (RenderOptions::backgroundPass), per pixel of `region`, likewise:
// 1 where the camera rays through its centre and its neighbours' centres all miss the scene.
std::vector<std::uint8_t> skyPixels(const PreparedScene& scene, const RenderPush& pc, glm::uvec4 region);

class Renderer {
public:
    Renderer(gpu::Context& context, const PreparedScene& scene);

    // Renders the sample indices firstSample .. options.spp - 1 of every pixel of the region
    // (options.crop; the image returned is the region, with its place in the whole) in passes on the
    // grid of multiples of options.sppPerPass (or passes until options.gpuBudgetMs): where
    // firstSample is on that grid, the passes are those of a render from 0, and the exact
    // accumulation (render/accumulation.h) of the ranges adds up to the bits of one render.
    // afterPass, if given, is called after every pass with the next sample index and the wall
    // time; returning false stops there, and the image holds the samples rendered.
    // `resume`, if given, is an image this renderer wrote with the same options and stopped
    // early: its accumulation (io::Image::sums) of `resumeSamples` samples is added to, from
    // firstSample on, so that the result is bit-identical to an uninterrupted render. The
    // image returned carries its accumulation (not for AOVs).
    using PassCallback = std::function<bool(std::uint32_t nextSample, double wallMs)>;
    io::Image render(const RenderOptions& options, RenderStats* stats = nullptr, const PassCallback& afterPass = {},
                     const io::Image* resume = nullptr, std::uint32_t firstSample = 0, std::uint32_t resumeSamples = 0);

    // Progressive rendering for callers that show the passes as they come (the preview);
    // render() is these two and a readback. createAccumulation: a zeroed buffer of one vec4 per
    // pixel of the camera (rgb sum, w: dropped non-finite samples), for options with no crop. renderPass: adds samples
    // firstSample .. firstSample + samples - 1 into it (an AOV pass overwrites it with the AOV),
    // in one dispatch (more where the driver's loop limit cuts it short), and waits; returns
    // its GPU time in ms. The scene's camera is read at every pass, so a caller that owns the
    // PreparedScene may move it between passes (then clear the accumulation); its width and
    // height must stay those of the buffer.
    gpu::Buffer createAccumulation() const;
    double renderPass(gpu::Buffer& accum, const RenderOptions& options, std::uint32_t firstSample,
                      std::uint32_t samples);

private:
    gpu::Context& context_;
    const PreparedScene& scene_;
    gpu::Buffer bvh_, attrs_, materials_, envTexels_, envmaps_, dist_, brdfTexels_, lobes_, rgl_;
    gpu::Buffer progress_;    // render_body.glsl's Progress, sized to the camera at each pass
    gpu::Buffer noPixels_;    // kBindPixels of a dispatch without a pixel list
    // The pixel lists of a pass (renderPass; kBindPixels, the length first) per region rendered,
    // from the classes of the region's pixels for the camera and settings of `listKey_`: the sky
    // (skyPixels) when there is a background pass, srbf's broad pixels (srbfBroadPixels) less
    // the sky when srbf splits, and the rest, which render with the pass's own kernel.
    struct PixelLists {
        glm::uvec4 region;
        gpu::Buffer main, mis, sky;
        std::uint32_t mainCount = 0, misCount = 0, skyCount = 0;
    };
    std::vector<float> listKey_;
    std::vector<PixelLists> pixelLists_;
    const PixelLists& pixelLists(const RenderPush& pc, glm::uvec4 region, bool split, bool sky);
    std::uint32_t resumedDispatches_ = 0;  // since construction (RenderStats)
    // The render kernels (renderer.cpp's kernelFor slots), each created when a pass first needs it.
    std::vector<std::unique_ptr<gpu::Kernel>> kernels_;
    gpu::Kernel& kernel(std::size_t slot);
};

}  // namespace srbf::render
