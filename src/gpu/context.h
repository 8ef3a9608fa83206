#pragma once
// The Vulkan context: instance (+ validation), the chosen physical device, a logical device
// with one compute queue, a command pool and a timestamp query pool. It owns every other
// Vulkan object indirectly: Buffers and Kernels hold a reference to it and must not outlive it.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <functional>
#include <string>
#include <vector>

namespace srbf::gpu {

// What `srbf info` prints and what kernels need to size themselves.
struct DeviceInfo {
    std::uint32_t index = 0;
    std::string name;
    VkPhysicalDeviceType type = VK_PHYSICAL_DEVICE_TYPE_OTHER;
    std::uint32_t apiVersion = 0;
    std::string driver;  // driver name and info (e.g. "llvmpipe Mesa 22.3.6 (LLVM 15.0.6)")
    std::uint32_t maxWorkgroupInvocations = 0;
    std::uint32_t maxWorkgroupSize[3] = {0, 0, 0};
    std::uint32_t maxWorkgroupCount[3] = {0, 0, 0};
    std::uint32_t maxStorageBufferRange = 0;
    std::uint32_t maxTexelBufferElements = 0;
    std::uint32_t maxPushConstantsSize = 0;
    std::uint32_t maxBoundDescriptorSets = 0;
    std::uint32_t subgroupSize = 0;
    float timestampPeriodNs = 0.0f;
    bool hasComputeQueue = false;
    bool timestamps = false;
    std::uint32_t timestampValidBits = 0;
    std::uint64_t deviceLocalBytes = 0;
};

const char* deviceTypeName(VkPhysicalDeviceType type);

// Whether queue family `family` of `device` can present to the window system: the interactive
// preview passes glfwGetPhysicalDevicePresentationSupport, so that this file needs no GLFW.
using PresentSupport = std::function<bool(VkInstance instance, VkPhysicalDevice device, std::uint32_t family)>;

struct ContextOptions {
    bool validation = false;  // enable VK_LAYER_KHRONOS_validation; an error if it is missing
    std::string device;       // "" = best (discrete, integrated, virtual, CPU); else index or name substring
    // Presentation, for the preview only (render and the tests leave both empty): extra instance
    // extensions (the window system's surface extensions), and if presentSupport is set, the
    // device must have a queue family with compute that can present, and gets VK_KHR_swapchain.
    std::vector<std::string> instanceExtensions;
    PresentSupport presentSupport;
};

class Context {
public:
    explicit Context(const ContextOptions& options = {});
    ~Context();
    Context(const Context&) = delete;
    Context& operator=(const Context&) = delete;
    Context(Context&&) = delete;
    Context& operator=(Context&&) = delete;

    // All devices of a temporary instance, in Vulkan's enumeration order.
    static std::vector<DeviceInfo> listDevices();

    VkInstance instance() const { return instance_; }
    VkDevice device() const { return device_; }
    VkPhysicalDevice physicalDevice() const { return physical_; }
    // The one queue (compute; with ContextOptions::presentSupport also present) and its family.
    VkQueue queue() const { return queue_; }
    std::uint32_t queueFamily() const { return queueFamily_; }
    const DeviceInfo& info() const { return info_; }

    // Records into a fresh primary command buffer, submits it and waits. Returns the GPU time
    // between the start and end of the recorded work in milliseconds (0 where the queue
    // cannot write timestamps).
    double submit(const std::function<void(VkCommandBuffer)>& record);

    // Memory type with all of `required` among `typeBits`, or UINT32_MAX.
    std::uint32_t findMemoryType(std::uint32_t typeBits, VkMemoryPropertyFlags required) const;

    // Messages of severity warning or error reported by the validation layer so far
    // (each is also printed to stderr).
    std::uint32_t validationMessages() const { return validationMessages_; }

private:
    void destroy();
    static VKAPI_ATTR VkBool32 VKAPI_CALL onDebugMessage(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                         VkDebugUtilsMessageTypeFlagsEXT types,
                                                         const VkDebugUtilsMessengerCallbackDataEXT* data,
                                                         void* user);

    VkInstance instance_ = VK_NULL_HANDLE;
    VkDebugUtilsMessengerEXT messenger_ = VK_NULL_HANDLE;
    VkPhysicalDevice physical_ = VK_NULL_HANDLE;
    VkDevice device_ = VK_NULL_HANDLE;
    VkQueue queue_ = VK_NULL_HANDLE;
    std::uint32_t queueFamily_ = 0;
    VkCommandPool commandPool_ = VK_NULL_HANDLE;
    VkQueryPool queryPool_ = VK_NULL_HANDLE;
    VkPhysicalDeviceMemoryProperties memory_{};
    DeviceInfo info_;
    std::uint32_t validationMessages_ = 0;
};

}  // namespace srbf::gpu
