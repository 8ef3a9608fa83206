#include "preview/display.h"

#include <stdexcept>

#include "spv/preview_display.spv.h"

namespace srbf::preview {

static_assert(sizeof(DisplayPush) == 64 && offsetof(DisplayPush, viewport) == 32 && offsetof(DisplayPush, scale) == 48);

DisplayPush makeDisplayPush(std::uint32_t sourceW, std::uint32_t sourceH, std::uint32_t targetW,
                            std::uint32_t targetH, std::uint32_t order, float scale) {
    if (sourceW == 0 || sourceH == 0 || targetW == 0 || targetH == 0)
        throw std::invalid_argument("makeDisplayPush: zero-sized image");
    DisplayPush pc{};
    pc.source = glm::uvec4(sourceW, sourceH, 0u, 0u);
    pc.target = glm::uvec4(targetW, targetH, order, 0u);
    pc.viewport = letterbox(glm::uvec2(sourceW, sourceH), glm::uvec2(targetW, targetH));
    pc.scale = glm::vec4(scale, 0.0f, 0.0f, 0.0f);
    return pc;
}

bool displayOrder(VkFormat format, std::uint32_t* order) {
    switch (format) {
        case VK_FORMAT_B8G8R8A8_UNORM:
        case VK_FORMAT_B8G8R8A8_SRGB: *order = kDisplayOrderBgra; return true;
        case VK_FORMAT_R8G8B8A8_UNORM:
        case VK_FORMAT_R8G8B8A8_SRGB:
        case VK_FORMAT_A8B8G8R8_UNORM_PACK32:
        case VK_FORMAT_A8B8G8R8_SRGB_PACK32: *order = kDisplayOrderRgba; return true;
        default: return false;
    }
}

Display::Display(gpu::Context& context)
    : kernel_(context, "preview_display",
              {kSpv_preview_display, sizeof(kSpv_preview_display) / sizeof(std::uint32_t)}, sizeof(DisplayPush)) {}

void Display::record(VkCommandBuffer cmd, const gpu::Buffer& accum, const gpu::Buffer& pixels,
                     const DisplayPush& push) {
    const VkDeviceSize sourceBytes = VkDeviceSize(push.source.x) * push.source.y * 16;
    const VkDeviceSize targetBytes = VkDeviceSize(push.target.x) * push.target.y * 4;
    if (accum.size() < sourceBytes || pixels.size() < targetBytes)
        throw std::invalid_argument("Display::record: buffers smaller than the push constants' images");
    const gpu::Buffer* buffers[] = {&accum, &pixels};
    // Kernel::record ends with a barrier from compute writes to transfer (and compute) reads.
    kernel_.record(cmd, buffers, gpu::groupsFor(push.target.x, kDisplayGroupSize),
                   gpu::groupsFor(push.target.y, kDisplayGroupSize), 1, &push, sizeof(push));
}

}  // namespace srbf::preview
