#include "gpu/buffer.h"

#include <cstring>
#include <stdexcept>
#include <string>
#include <utility>

#include "gpu/check.h"
#include "gpu/context.h"

namespace srbf::gpu {

namespace {

struct Allocation {
    VkBuffer buffer = VK_NULL_HANDLE;
    VkDeviceMemory memory = VK_NULL_HANDLE;
    void* mapped = nullptr;
};

constexpr VkMemoryPropertyFlags kMappable = VK_MEMORY_PROPERTY_HOST_VISIBLE_BIT | VK_MEMORY_PROPERTY_HOST_COHERENT_BIT;

// Creates a buffer and binds memory with the first type having `preferred`, else `fallback`.
// Maps it if the chosen type is host-visible and coherent.
Allocation allocate(Context& ctx, VkDeviceSize bytes, VkBufferUsageFlags usage, VkMemoryPropertyFlags preferred,
                    VkMemoryPropertyFlags fallback, bool map = true) {
    Allocation a;
    VkBufferCreateInfo bi{VK_STRUCTURE_TYPE_BUFFER_CREATE_INFO};
    bi.size = bytes;
    bi.usage = usage;
    bi.sharingMode = VK_SHARING_MODE_EXCLUSIVE;
    SRBF_VK_CHECK(vkCreateBuffer(ctx.device(), &bi, nullptr, &a.buffer));
    try {
        VkMemoryRequirements req;
        vkGetBufferMemoryRequirements(ctx.device(), a.buffer, &req);
        std::uint32_t type = ctx.findMemoryType(req.memoryTypeBits, preferred);
        if (type == UINT32_MAX) type = ctx.findMemoryType(req.memoryTypeBits, fallback);
        if (type == UINT32_MAX) throw VulkanError("no Vulkan memory type for a buffer of " + std::to_string(bytes) + " bytes");
        VkMemoryAllocateInfo ai{VK_STRUCTURE_TYPE_MEMORY_ALLOCATE_INFO};
        ai.allocationSize = req.size;
        ai.memoryTypeIndex = type;
        SRBF_VK_CHECK(vkAllocateMemory(ctx.device(), &ai, nullptr, &a.memory));
        SRBF_VK_CHECK(vkBindBufferMemory(ctx.device(), a.buffer, a.memory, 0));
        if (map && ctx.findMemoryType(1u << type, kMappable) == type)
            SRBF_VK_CHECK(vkMapMemory(ctx.device(), a.memory, 0, VK_WHOLE_SIZE, 0, &a.mapped));
    } catch (...) {
        if (a.memory) vkFreeMemory(ctx.device(), a.memory, nullptr);
        vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
        throw;
    }
    return a;
}

void free(Context& ctx, Allocation& a) {
    if (a.mapped) vkUnmapMemory(ctx.device(), a.memory);
    if (a.buffer) vkDestroyBuffer(ctx.device(), a.buffer, nullptr);
    if (a.memory) vkFreeMemory(ctx.device(), a.memory, nullptr);
    a = {};
}

}  // namespace

Buffer::Buffer(Context& context, VkDeviceSize bytes, VkBufferUsageFlags usage, VkFormat texelFormat,
               HostAccess access)
    : context_(&context), size_(bytes) {
    // Vulkan forbids empty buffers; an empty table still gets a valid (tiny) binding.
    const VkDeviceSize allocated = bytes > 0 ? bytes : 16;
    usage |= VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT;
    if (texelFormat != VK_FORMAT_UNDEFINED) {
        VkFormatProperties props{};
        vkGetPhysicalDeviceFormatProperties(context.physicalDevice(), texelFormat, &props);
        if (props.bufferFeatures & VK_FORMAT_FEATURE_UNIFORM_TEXEL_BUFFER_BIT)
            usage |= VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT;
        if (props.bufferFeatures & VK_FORMAT_FEATURE_STORAGE_TEXEL_BUFFER_BIT)
            usage |= VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT;
        if (!(usage & (VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT | VK_BUFFER_USAGE_STORAGE_TEXEL_BUFFER_BIT)))
            throw std::runtime_error("the Vulkan device cannot read texel buffers of format " +
                                     std::to_string(int(texelFormat)));
    }
    Allocation a = allocate(context, allocated, usage, VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT | kMappable,
                            VK_MEMORY_PROPERTY_DEVICE_LOCAL_BIT, access == HostAccess::Auto);
    buffer_ = a.buffer;
    memory_ = a.memory;
    mapped_ = a.mapped;
    if (texelFormat != VK_FORMAT_UNDEFINED) {
        VkBufferViewCreateInfo vi{VK_STRUCTURE_TYPE_BUFFER_VIEW_CREATE_INFO};
        vi.buffer = buffer_;
        vi.format = texelFormat;
        vi.offset = 0;
        vi.range = VK_WHOLE_SIZE;
        VkResult r = vkCreateBufferView(context.device(), &vi, nullptr, &view_);
        if (r < 0) {
            release();
            checkVk(r, "vkCreateBufferView", __FILE__, __LINE__);
        }
    }
}

Buffer::~Buffer() { release(); }

Buffer::Buffer(Buffer&& other) noexcept { *this = std::move(other); }

Buffer& Buffer::operator=(Buffer&& other) noexcept {
    if (this != &other) {
        release();
        context_ = std::exchange(other.context_, nullptr);
        buffer_ = std::exchange(other.buffer_, VK_NULL_HANDLE);
        memory_ = std::exchange(other.memory_, VK_NULL_HANDLE);
        view_ = std::exchange(other.view_, VK_NULL_HANDLE);
        size_ = std::exchange(other.size_, 0);
        mapped_ = std::exchange(other.mapped_, nullptr);
    }
    return *this;
}

void Buffer::release() {
    if (!context_) return;
    if (view_) vkDestroyBufferView(context_->device(), view_, nullptr);
    Allocation a{buffer_, memory_, mapped_};
    free(*context_, a);
    view_ = VK_NULL_HANDLE;
    buffer_ = VK_NULL_HANDLE;
    memory_ = VK_NULL_HANDLE;
    mapped_ = nullptr;
    context_ = nullptr;
}

void Buffer::upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset) {
    if (bytes == 0) return;
    if (offset + bytes > size_)
        throw VulkanError("Buffer::upload of " + std::to_string(bytes) + " bytes at offset " + std::to_string(offset) +
                          " overruns a buffer of " + std::to_string(size_));
    if (mapped_) {
        std::memcpy(static_cast<char*>(mapped_) + offset, data, bytes);
        return;
    }
    copyStaged(data, nullptr, bytes, offset, true);
}

void Buffer::download(void* data, VkDeviceSize bytes, VkDeviceSize offset) const {
    if (bytes == 0) return;
    if (offset + bytes > size_)
        throw VulkanError("Buffer::download of " + std::to_string(bytes) + " bytes at offset " + std::to_string(offset) +
                          " overruns a buffer of " + std::to_string(size_));
    if (mapped_) {
        std::memcpy(data, static_cast<const char*>(mapped_) + offset, bytes);
        return;
    }
    copyStaged(nullptr, data, bytes, offset, false);
}

void Buffer::copyStaged(const void* src, void* dst, VkDeviceSize bytes, VkDeviceSize offset, bool toDevice) const {
    Allocation staging = allocate(*context_, bytes, VK_BUFFER_USAGE_TRANSFER_SRC_BIT | VK_BUFFER_USAGE_TRANSFER_DST_BIT,
                                  kMappable, kMappable);
    try {
        if (!staging.mapped) throw VulkanError("staging memory is not host-visible");
        if (toDevice) std::memcpy(staging.mapped, src, bytes);
        context_->submit([&](VkCommandBuffer cmd) {
            VkBufferCopy region{};
            region.size = bytes;
            if (toDevice) {
                region.dstOffset = offset;
                vkCmdCopyBuffer(cmd, staging.buffer, buffer_, 1, &region);
            } else {
                region.srcOffset = offset;
                vkCmdCopyBuffer(cmd, buffer_, staging.buffer, 1, &region);
            }
        });
        if (!toDevice) std::memcpy(dst, staging.mapped, bytes);
    } catch (...) {
        free(*context_, staging);
        throw;
    }
    free(*context_, staging);
}

}  // namespace srbf::gpu
