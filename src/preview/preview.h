#pragma once
// `srbf preview`: a GLFW window (no client API) with a Vulkan swapchain, filled progressively
// by the same Renderer passes `srbf render` runs, one pass per frame, through the display
// kernel (preview/display.h) and a buffer-to-image copy. Built only where CMake found GLFW
// (SRBF_HAVE_GLFW); without it, or without a display, `srbf preview` fails with one line.
#include <cstdint>
#include <string>

#include "render/prepared_scene.h"

namespace srbf::preview {

struct PreviewOptions {
    render::RenderOptions render;  // method, AOV, heuristic, keep, seed (spp: unused)
    std::uint32_t sppPerFrame = 1;  // samples per pixel added each frame (one dispatch)
    std::uint32_t maxSpp = 0;       // stop accumulating there (0: never); the window stays
    std::uint32_t frames = 0;       // exit after this many presented frames (0: when closed)
    float exposure = 0.0f;          // display scale 2^exposure
    bool validate = false;
    std::string device;
    std::string title;  // shown first in the window title (the scene file)
};

// GLFW for the lifetime of the preview: checks that a display is there (DISPLAY or
// WAYLAND_DISPLAY, glfwInit, Vulkan presentation support) and throws std::runtime_error with
// a one-line reason if not. Create it before the (slow) scene preparation so that a missing
// display fails at once.
class Glfw {
public:
    Glfw();
    ~Glfw();
    Glfw(const Glfw&) = delete;
    Glfw& operator=(const Glfw&) = delete;
};

// Opens the window and renders until it is closed (Esc or the close button) or
// options.frames frames were presented. Left-drag orbits the camera around its target and
// the scroll wheel dollies (both restart the accumulation; they move scene.camera). Prints a
// summary line on exit; with options.validate, throws if the validation layer reported anything.
void run(const Glfw& glfw, render::PreparedScene& scene, const PreviewOptions& options);

}  // namespace srbf::preview
