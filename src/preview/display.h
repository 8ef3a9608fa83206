#pragma once
// The preview's display step without any window: accumulated sums to 8-bit sRGB pixels of a
// target size and byte order (shaders/preview_display.comp), recorded into a command buffer so
// that the window code can follow it with the copy into a swapchain image. It needs no
// display, so the tests run it anywhere.
#include <vulkan/vulkan.h>

#include <cstdint>

#include "gpu/buffer.h"
#include "gpu/kernel.h"
#include "lib/display.glsl"

namespace srbf::preview {

// Push constants for showing a sourceW x sourceH image, letterboxed, in a targetW x targetH
// target of byte order kDisplayOrder*, each accumulated sum multiplied by `scale`.
DisplayPush makeDisplayPush(std::uint32_t sourceW, std::uint32_t sourceH, std::uint32_t targetW,
                            std::uint32_t targetH, std::uint32_t order, float scale);

// The byte order of an 8-bit UNORM/SRGB swapchain format, or false for a format the preview
// cannot fill (it copies bytes in: no conversion, so the bytes are always sRGB-encoded).
bool displayOrder(VkFormat format, std::uint32_t* order);

class Display {
public:
    explicit Display(gpu::Context& context);

    // Records the kernel: `accum` (push.source's size, vec4 sums) -> `pixels` (push.target's
    // size, one uint each), followed by a barrier that makes the pixels visible to transfers.
    void record(VkCommandBuffer cmd, const gpu::Buffer& accum, const gpu::Buffer& pixels, const DisplayPush& push);

private:
    gpu::Kernel kernel_;
};

}  // namespace srbf::preview
