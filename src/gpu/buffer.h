#pragma once
// Device buffers with upload and readback. Memory is device-local; where that memory is
// also host-visible (lavapipe, integrated GPUs, ReBAR) it is mapped directly, otherwise
// transfers go through a temporary staging buffer. A buffer created with a texel format
// also gets a VkBufferView, for binding as a (uniform or storage) texel buffer.
#include <vulkan/vulkan.h>

#include <cstddef>
#include <span>
#include <vector>

namespace srbf::gpu {

class Context;

// How the host reaches a buffer: Auto maps it where its memory is host-visible and stages
// otherwise; Staged always goes through a staging copy (to test that path on any device).
enum class HostAccess { Auto, Staged };

class Buffer {
public:
    Buffer() = default;
    // usage: VK_BUFFER_USAGE_STORAGE_BUFFER_BIT etc.; transfer usage is added.
    // texelFormat != VK_FORMAT_UNDEFINED creates a view over the whole buffer, and adds the
    // uniform and storage texel buffer usages that the device supports for the format, so that
    // the view binds as either kind.
    Buffer(Context& context, VkDeviceSize bytes, VkBufferUsageFlags usage,
           VkFormat texelFormat = VK_FORMAT_UNDEFINED, HostAccess access = HostAccess::Auto);
    ~Buffer();
    Buffer(Buffer&& other) noexcept;
    Buffer& operator=(Buffer&& other) noexcept;
    Buffer(const Buffer&) = delete;
    Buffer& operator=(const Buffer&) = delete;

    void upload(const void* data, VkDeviceSize bytes, VkDeviceSize offset = 0);
    void download(void* data, VkDeviceSize bytes, VkDeviceSize offset = 0) const;

    template <class T>
    void upload(std::span<const T> items) {
        upload(items.data(), items.size_bytes());
    }
    template <class T>
    std::vector<T> download(std::size_t count) const {
        std::vector<T> out(count);
        download(out.data(), count * sizeof(T));
        return out;
    }

    VkBuffer handle() const { return buffer_; }
    VkBufferView view() const { return view_; }
    VkDeviceSize size() const { return size_; }
    bool hostVisible() const { return mapped_ != nullptr; }

    // A storage buffer initialised with `items` (convenience for tests and small tables).
    template <class T>
    static Buffer storage(Context& context, std::span<const T> items) {
        Buffer b(context, items.size_bytes(), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
        b.upload(items);
        return b;
    }

private:
    void release();
    void copyStaged(const void* src, void* dst, VkDeviceSize bytes, VkDeviceSize offset, bool toDevice) const;

    Context* context_ = nullptr;
    VkBuffer buffer_ = VK_NULL_HANDLE;
    VkDeviceMemory memory_ = VK_NULL_HANDLE;
    VkBufferView view_ = VK_NULL_HANDLE;
    VkDeviceSize size_ = 0;
    void* mapped_ = nullptr;
};

}  // namespace srbf::gpu
