#include "gpu/context.h"

#include <algorithm>
#include <cctype>
#include <cstdio>
#include <cstring>
#include <stdexcept>

#include "gpu/check.h"

namespace srbf::gpu {

namespace {

constexpr const char* kValidationLayer = "VK_LAYER_KHRONOS_validation";

bool hasLayer(const char* name) {
    std::uint32_t count = 0;
    SRBF_VK_CHECK(vkEnumerateInstanceLayerProperties(&count, nullptr));
    std::vector<VkLayerProperties> layers(count);
    SRBF_VK_CHECK(vkEnumerateInstanceLayerProperties(&count, layers.data()));
    return std::any_of(layers.begin(), layers.end(),
                       [&](const VkLayerProperties& l) { return std::strcmp(l.layerName, name) == 0; });
}

bool hasInstanceExtension(const char* name) {
    std::uint32_t count = 0;
    SRBF_VK_CHECK(vkEnumerateInstanceExtensionProperties(nullptr, &count, nullptr));
    std::vector<VkExtensionProperties> exts(count);
    SRBF_VK_CHECK(vkEnumerateInstanceExtensionProperties(nullptr, &count, exts.data()));
    return std::any_of(exts.begin(), exts.end(),
                       [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

VkInstance createInstance(bool validation, bool debugUtils, const std::vector<std::string>& extra = {}) {
    VkApplicationInfo app{VK_STRUCTURE_TYPE_APPLICATION_INFO};
    app.pApplicationName = "srbf";
    app.apiVersion = VK_API_VERSION_1_2;
    std::vector<const char*> layers;
    std::vector<const char*> extensions;
    if (validation) layers.push_back(kValidationLayer);
    if (debugUtils) extensions.push_back(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    for (const std::string& e : extra) extensions.push_back(e.c_str());
    VkInstanceCreateInfo ci{VK_STRUCTURE_TYPE_INSTANCE_CREATE_INFO};
    ci.pApplicationInfo = &app;
    ci.enabledLayerCount = std::uint32_t(layers.size());
    ci.ppEnabledLayerNames = layers.data();
    ci.enabledExtensionCount = std::uint32_t(extensions.size());
    ci.ppEnabledExtensionNames = extensions.data();
    VkInstance instance = VK_NULL_HANDLE;
    VkResult r = vkCreateInstance(&ci, nullptr, &instance);
    if (r == VK_ERROR_INCOMPATIBLE_DRIVER)
        throw VulkanError("no Vulkan driver found (install mesa-vulkan-drivers for lavapipe): vkCreateInstance "
                          "returned VK_ERROR_INCOMPATIBLE_DRIVER");
    SRBF_VK_CHECK(r);
    return instance;
}

std::vector<VkPhysicalDevice> physicalDevices(VkInstance instance) {
    std::uint32_t count = 0;
    SRBF_VK_CHECK(vkEnumeratePhysicalDevices(instance, &count, nullptr));
    std::vector<VkPhysicalDevice> devices(count);
    SRBF_VK_CHECK(vkEnumeratePhysicalDevices(instance, &count, devices.data()));
    return devices;
}

bool hasDeviceExtension(VkPhysicalDevice device, const char* name) {
    std::uint32_t count = 0;
    SRBF_VK_CHECK(vkEnumerateDeviceExtensionProperties(device, nullptr, &count, nullptr));
    std::vector<VkExtensionProperties> exts(count);
    SRBF_VK_CHECK(vkEnumerateDeviceExtensionProperties(device, nullptr, &count, exts.data()));
    return std::any_of(exts.begin(), exts.end(),
                       [&](const VkExtensionProperties& e) { return std::strcmp(e.extensionName, name) == 0; });
}

// The first queue family with compute (and, where `canPresent` is given, presentation);
// preferring a compute-only (async) one is not worth it here: every submission waits.
int computeQueueFamily(VkPhysicalDevice device, std::uint32_t* timestampBits,
                       const std::function<bool(std::uint32_t)>& canPresent = {}) {
    std::uint32_t count = 0;
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, nullptr);
    std::vector<VkQueueFamilyProperties> families(count);
    vkGetPhysicalDeviceQueueFamilyProperties(device, &count, families.data());
    for (std::uint32_t i = 0; i < count; ++i) {
        if ((families[i].queueFlags & VK_QUEUE_COMPUTE_BIT) && (!canPresent || canPresent(i))) {
            if (timestampBits) *timestampBits = families[i].timestampValidBits;
            return int(i);
        }
    }
    return -1;
}

DeviceInfo describe(VkPhysicalDevice device, std::uint32_t index) {
    VkPhysicalDeviceSubgroupProperties subgroup{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_SUBGROUP_PROPERTIES};
    VkPhysicalDeviceDriverProperties driver{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_DRIVER_PROPERTIES};
    subgroup.pNext = &driver;
    VkPhysicalDeviceProperties2 props{VK_STRUCTURE_TYPE_PHYSICAL_DEVICE_PROPERTIES_2};
    props.pNext = &subgroup;
    vkGetPhysicalDeviceProperties2(device, &props);
    const VkPhysicalDeviceLimits& limits = props.properties.limits;

    DeviceInfo info;
    info.index = index;
    info.name = props.properties.deviceName;
    info.type = props.properties.deviceType;
    info.apiVersion = props.properties.apiVersion;
    info.driver = std::string(driver.driverName) + " " + driver.driverInfo;
    info.maxWorkgroupInvocations = limits.maxComputeWorkGroupInvocations;
    for (int i = 0; i < 3; ++i) {
        info.maxWorkgroupSize[i] = limits.maxComputeWorkGroupSize[i];
        info.maxWorkgroupCount[i] = limits.maxComputeWorkGroupCount[i];
    }
    info.maxStorageBufferRange = limits.maxStorageBufferRange;
    info.maxTexelBufferElements = limits.maxTexelBufferElements;
    info.maxPushConstantsSize = limits.maxPushConstantsSize;
    info.maxBoundDescriptorSets = limits.maxBoundDescriptorSets;
    info.subgroupSize = subgroup.subgroupSize;
    info.timestampPeriodNs = limits.timestampPeriod;

    std::uint32_t timestampBits = 0;
    info.hasComputeQueue = computeQueueFamily(device, &timestampBits) >= 0;
    info.timestamps = timestampBits > 0 && limits.timestampPeriod > 0.0f;
    info.timestampValidBits = timestampBits;

    VkPhysicalDeviceMemoryProperties memory;
    vkGetPhysicalDeviceMemoryProperties(device, &memory);
    for (std::uint32_t i = 0; i < memory.memoryHeapCount; ++i)
        if (memory.memoryHeaps[i].flags & VK_MEMORY_HEAP_DEVICE_LOCAL_BIT)
            info.deviceLocalBytes += memory.memoryHeaps[i].size;
    return info;
}

int typeRank(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return 0;
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return 1;
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return 2;
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return 3;
        default: return 4;
    }
}

std::string lower(std::string s) {
    std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return char(std::tolower(c)); });
    return s;
}

// On the same line as the error: the CLI's errors are one line each.
std::string listing(const std::vector<DeviceInfo>& infos) {
    std::string s;
    for (const DeviceInfo& d : infos)
        s += std::string(s.empty() ? " " : ", ") + std::to_string(d.index) + ": " + d.name + " (" +
             deviceTypeName(d.type) + ")";
    return s;
}

// `request`: "" (best by type), a decimal index, or a case-insensitive name substring, among
// the devices with usable[i] set; `need` says what usable means ("a compute queue", ...).
std::uint32_t chooseDevice(const std::vector<DeviceInfo>& infos, const std::vector<bool>& usable,
                           const std::string& need, const std::string& request) {
    if (infos.empty()) throw VulkanError("no Vulkan physical device found (install mesa-vulkan-drivers for lavapipe)");
    if (request.empty()) {
        int best = -1;
        for (const DeviceInfo& d : infos)
            if (usable[d.index] && (best < 0 || typeRank(d.type) < typeRank(infos[best].type))) best = int(d.index);
        if (best < 0) throw VulkanError("no Vulkan device has " + need + ":" + listing(infos));
        return std::uint32_t(best);
    }
    bool numeric = std::all_of(request.begin(), request.end(), [](unsigned char c) { return std::isdigit(c); });
    if (numeric) {
        unsigned long index = std::stoul(request);
        if (index >= infos.size())
            throw VulkanError("--device " + request + ": no such device index; devices are:" + listing(infos));
        if (!usable[index]) throw VulkanError("--device " + request + ": the device lacks " + need);
        return std::uint32_t(index);
    }
    for (const DeviceInfo& d : infos)
        if (lower(d.name).find(lower(request)) != std::string::npos && usable[d.index]) return d.index;
    throw VulkanError("--device " + request + ": no device with " + need + " matches; devices are:" +
                      listing(infos));
}

}  // namespace

const char* deviceTypeName(VkPhysicalDeviceType type) {
    switch (type) {
        case VK_PHYSICAL_DEVICE_TYPE_DISCRETE_GPU: return "discrete GPU";
        case VK_PHYSICAL_DEVICE_TYPE_INTEGRATED_GPU: return "integrated GPU";
        case VK_PHYSICAL_DEVICE_TYPE_VIRTUAL_GPU: return "virtual GPU";
        case VK_PHYSICAL_DEVICE_TYPE_CPU: return "CPU";
        default: return "other";
    }
}

std::vector<DeviceInfo> Context::listDevices() {
    VkInstance instance = createInstance(false, false);
    std::vector<DeviceInfo> infos;
    try {
        std::vector<VkPhysicalDevice> devices = physicalDevices(instance);
        for (std::uint32_t i = 0; i < devices.size(); ++i) infos.push_back(describe(devices[i], i));
    } catch (...) {
        vkDestroyInstance(instance, nullptr);
        throw;
    }
    vkDestroyInstance(instance, nullptr);
    return infos;
}

Context::Context(const ContextOptions& options) {
    if (options.validation && !hasLayer(kValidationLayer))
        throw VulkanError(std::string("validation requested but ") + kValidationLayer +
                          " is not installed (Debian package vulkan-validationlayers)");
    const bool debugUtils = options.validation && hasInstanceExtension(VK_EXT_DEBUG_UTILS_EXTENSION_NAME);
    for (const std::string& e : options.instanceExtensions)
        if (!hasInstanceExtension(e.c_str()))
            throw VulkanError("the Vulkan loader lacks the instance extension " + e + " (needed to present to a window)");
    instance_ = createInstance(options.validation, debugUtils, options.instanceExtensions);
    try {
        if (debugUtils) {
            VkDebugUtilsMessengerCreateInfoEXT ci{VK_STRUCTURE_TYPE_DEBUG_UTILS_MESSENGER_CREATE_INFO_EXT};
            ci.messageSeverity =
                VK_DEBUG_UTILS_MESSAGE_SEVERITY_WARNING_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT;
            ci.messageType = VK_DEBUG_UTILS_MESSAGE_TYPE_GENERAL_BIT_EXT | VK_DEBUG_UTILS_MESSAGE_TYPE_VALIDATION_BIT_EXT |
                             VK_DEBUG_UTILS_MESSAGE_TYPE_PERFORMANCE_BIT_EXT;
            ci.pfnUserCallback = &Context::onDebugMessage;
            ci.pUserData = this;
            auto create = reinterpret_cast<PFN_vkCreateDebugUtilsMessengerEXT>(
                vkGetInstanceProcAddr(instance_, "vkCreateDebugUtilsMessengerEXT"));
            if (!create) throw VulkanError("vkCreateDebugUtilsMessengerEXT not available");
            SRBF_VK_CHECK(create(instance_, &ci, nullptr, &messenger_));
        }

        std::vector<VkPhysicalDevice> devices = physicalDevices(instance_);
        std::vector<DeviceInfo> infos;
        for (std::uint32_t i = 0; i < devices.size(); ++i) infos.push_back(describe(devices[i], i));
        const bool present = bool(options.presentSupport);
        std::vector<int> families(devices.size(), -1);
        std::vector<bool> usable(devices.size(), false);
        for (std::uint32_t i = 0; i < devices.size(); ++i) {
            if (present && !hasDeviceExtension(devices[i], VK_KHR_SWAPCHAIN_EXTENSION_NAME)) continue;
            std::function<bool(std::uint32_t)> canPresent;
            if (present) canPresent = [&](std::uint32_t f) { return options.presentSupport(instance_, devices[i], f); };
            families[i] = computeQueueFamily(devices[i], nullptr, canPresent);
            usable[i] = families[i] >= 0;
        }
        const std::uint32_t chosen = chooseDevice(
            infos, usable, present ? "a compute queue that can present to this display" : "a compute queue",
            options.device);
        physical_ = devices[chosen];
        info_ = infos[chosen];
        queueFamily_ = std::uint32_t(families[chosen]);
        vkGetPhysicalDeviceMemoryProperties(physical_, &memory_);

        const float priority = 1.0f;
        VkDeviceQueueCreateInfo queue{VK_STRUCTURE_TYPE_DEVICE_QUEUE_CREATE_INFO};
        queue.queueFamilyIndex = queueFamily_;
        queue.queueCount = 1;
        queue.pQueuePriorities = &priority;
        const char* swapchain = VK_KHR_SWAPCHAIN_EXTENSION_NAME;
        VkDeviceCreateInfo dci{VK_STRUCTURE_TYPE_DEVICE_CREATE_INFO};
        dci.queueCreateInfoCount = 1;
        dci.pQueueCreateInfos = &queue;
        if (present) {
            dci.enabledExtensionCount = 1;
            dci.ppEnabledExtensionNames = &swapchain;
        }
        SRBF_VK_CHECK(vkCreateDevice(physical_, &dci, nullptr, &device_));
        vkGetDeviceQueue(device_, queueFamily_, 0, &queue_);

        VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
        pool.flags = VK_COMMAND_POOL_CREATE_TRANSIENT_BIT;
        pool.queueFamilyIndex = queueFamily_;
        SRBF_VK_CHECK(vkCreateCommandPool(device_, &pool, nullptr, &commandPool_));

        if (info_.timestamps) {
            VkQueryPoolCreateInfo qp{VK_STRUCTURE_TYPE_QUERY_POOL_CREATE_INFO};
            qp.queryType = VK_QUERY_TYPE_TIMESTAMP;
            qp.queryCount = 2;
            SRBF_VK_CHECK(vkCreateQueryPool(device_, &qp, nullptr, &queryPool_));
        }
    } catch (...) {
        destroy();
        throw;
    }
}

Context::~Context() { destroy(); }

void Context::destroy() {
    if (device_) {
        vkDeviceWaitIdle(device_);
        if (queryPool_) vkDestroyQueryPool(device_, queryPool_, nullptr);
        if (commandPool_) vkDestroyCommandPool(device_, commandPool_, nullptr);
        vkDestroyDevice(device_, nullptr);
        device_ = VK_NULL_HANDLE;
    }
    if (messenger_) {
        auto destroy = reinterpret_cast<PFN_vkDestroyDebugUtilsMessengerEXT>(
            vkGetInstanceProcAddr(instance_, "vkDestroyDebugUtilsMessengerEXT"));
        if (destroy) destroy(instance_, messenger_, nullptr);
        messenger_ = VK_NULL_HANDLE;
    }
    if (instance_) {
        vkDestroyInstance(instance_, nullptr);
        instance_ = VK_NULL_HANDLE;
    }
}

VKAPI_ATTR VkBool32 VKAPI_CALL Context::onDebugMessage(VkDebugUtilsMessageSeverityFlagBitsEXT severity,
                                                      VkDebugUtilsMessageTypeFlagsEXT,
                                                      const VkDebugUtilsMessengerCallbackDataEXT* data, void* user) {
    auto* self = static_cast<Context*>(user);
    ++self->validationMessages_;
    std::fprintf(stderr, "vulkan %s: %s\n",
                 (severity & VK_DEBUG_UTILS_MESSAGE_SEVERITY_ERROR_BIT_EXT) ? "error" : "warning",
                 data && data->pMessage ? data->pMessage : "(no message)");
    return VK_FALSE;
}

std::uint32_t Context::findMemoryType(std::uint32_t typeBits, VkMemoryPropertyFlags required) const {
    for (std::uint32_t i = 0; i < memory_.memoryTypeCount; ++i)
        if ((typeBits & (1u << i)) && (memory_.memoryTypes[i].propertyFlags & required) == required) return i;
    return UINT32_MAX;
}

double Context::submit(const std::function<void(VkCommandBuffer)>& record) {
    VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
    ai.commandPool = commandPool_;
    ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
    ai.commandBufferCount = 1;
    VkCommandBuffer cmd = VK_NULL_HANDLE;
    SRBF_VK_CHECK(vkAllocateCommandBuffers(device_, &ai, &cmd));
    VkFence fence = VK_NULL_HANDLE;
    double ms = 0.0;
    try {
        VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        SRBF_VK_CHECK(vkBeginCommandBuffer(cmd, &bi));
        if (queryPool_) {
            vkCmdResetQueryPool(cmd, queryPool_, 0, 2);
            vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_TOP_OF_PIPE_BIT, queryPool_, 0);
        }
        record(cmd);
        if (queryPool_) vkCmdWriteTimestamp(cmd, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, queryPool_, 1);
        SRBF_VK_CHECK(vkEndCommandBuffer(cmd));

        VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
        SRBF_VK_CHECK(vkCreateFence(device_, &fi, nullptr, &fence));
        VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cmd;
        SRBF_VK_CHECK(vkQueueSubmit(queue_, 1, &si, fence));
        SRBF_VK_CHECK(vkWaitForFences(device_, 1, &fence, VK_TRUE, UINT64_MAX));
        if (queryPool_) {
            std::uint64_t stamps[2] = {0, 0};
            SRBF_VK_CHECK(vkGetQueryPoolResults(device_, queryPool_, 0, 2, sizeof(stamps), stamps, sizeof(std::uint64_t),
                                                VK_QUERY_RESULT_64_BIT | VK_QUERY_RESULT_WAIT_BIT));
            const std::uint64_t mask =
                info_.timestampValidBits >= 64 ? ~std::uint64_t(0) : (std::uint64_t(1) << info_.timestampValidBits) - 1;
            ms = double((stamps[1] - stamps[0]) & mask) * double(info_.timestampPeriodNs) * 1e-6;
        }
    } catch (...) {
        if (fence) vkDestroyFence(device_, fence, nullptr);
        vkFreeCommandBuffers(device_, commandPool_, 1, &cmd);
        throw;
    }
    vkDestroyFence(device_, fence, nullptr);
    vkFreeCommandBuffers(device_, commandPool_, 1, &cmd);
    return ms;
}

}  // namespace srbf::gpu
