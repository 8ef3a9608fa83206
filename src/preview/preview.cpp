#include "preview/preview.h"

#define GLFW_INCLUDE_VULKAN
#include <GLFW/glfw3.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <stdexcept>
#include <string>
#include <vector>

#include <glm/gtc/matrix_transform.hpp>

#include "gpu/check.h"
#include "gpu/context.h"
#include "preview/display.h"
#include "render/renderer.h"

namespace srbf::preview {

namespace {

// GLFW reports errors through one global callback; the last one explains a failed call.
std::string& lastGlfwError() {
    static std::string error;
    return error;
}

void onGlfwError(int code, const char* description) {
    lastGlfwError() = std::string(description ? description : "unknown error") + " (GLFW error " +
                      std::to_string(code) + ")";
}

bool envSet(const char* name) {
    const char* v = std::getenv(name);
    return v && *v;
}

const char* formatName(VkFormat f) {
    switch (f) {
        case VK_FORMAT_B8G8R8A8_UNORM: return "B8G8R8A8_UNORM";
        case VK_FORMAT_B8G8R8A8_SRGB: return "B8G8R8A8_SRGB";
        case VK_FORMAT_R8G8B8A8_UNORM: return "R8G8B8A8_UNORM";
        case VK_FORMAT_R8G8B8A8_SRGB: return "R8G8B8A8_SRGB";
        case VK_FORMAT_A8B8G8R8_UNORM_PACK32: return "A8B8G8R8_UNORM_PACK32";
        case VK_FORMAT_A8B8G8R8_SRGB_PACK32: return "A8B8G8R8_SRGB_PACK32";
        default: return "other";
    }
}

const char* presentModeName(VkPresentModeKHR m) {
    switch (m) {
        case VK_PRESENT_MODE_MAILBOX_KHR: return "mailbox";
        case VK_PRESENT_MODE_FIFO_KHR: return "fifo";
        default: return "other";
    }
}

// The window, its surface and swapchain, and what a frame needs to be shown in it. Owns every
// Vulkan object it creates; the Context must outlive it.
class Window {
public:
    Window(gpu::Context& ctx, int width, int height, const std::string& title) : ctx_(ctx) {
        glfwWindowHint(GLFW_CLIENT_API, GLFW_NO_API);
        glfwWindowHint(GLFW_RESIZABLE, GLFW_TRUE);
        window_ = glfwCreateWindow(width, height, title.c_str(), nullptr, nullptr);
        if (!window_) throw std::runtime_error("cannot create a window: " + lastGlfwError());
        try {
            glfwSetWindowUserPointer(window_, this);
            glfwSetFramebufferSizeCallback(window_, [](GLFWwindow* w, int, int) { self(w).resized_ = true; });
            glfwSetWindowRefreshCallback(window_, [](GLFWwindow* w) { self(w).damaged_ = true; });
            glfwSetKeyCallback(window_, [](GLFWwindow* w, int key, int, int action, int) {
                if (key == GLFW_KEY_ESCAPE && action == GLFW_PRESS) glfwSetWindowShouldClose(w, GLFW_TRUE);
            });
            glfwSetMouseButtonCallback(window_, [](GLFWwindow* w, int button, int action, int) {
                if (button == GLFW_MOUSE_BUTTON_LEFT) self(w).dragging_ = action == GLFW_PRESS;
            });
            glfwSetCursorPosCallback(window_, [](GLFWwindow* w, double x, double y) {
                Window& s = self(w);
                if (s.dragging_ && s.haveCursor_) {
                    s.dragX_ += x - s.cursorX_;
                    s.dragY_ += y - s.cursorY_;
                }
                s.cursorX_ = x;
                s.cursorY_ = y;
                s.haveCursor_ = true;
            });
            glfwSetScrollCallback(window_, [](GLFWwindow* w, double, double dy) { self(w).scroll_ += dy; });

            SRBF_VK_CHECK(glfwCreateWindowSurface(ctx.instance(), window_, nullptr, &surface_));
            VkBool32 supported = VK_FALSE;
            SRBF_VK_CHECK(vkGetPhysicalDeviceSurfaceSupportKHR(ctx.physicalDevice(), ctx.queueFamily(), surface_,
                                                               &supported));
            if (!supported)
                throw std::runtime_error("the Vulkan device " + ctx.info().name + " cannot present to this window");

            VkDevice dev = ctx.device();
            VkCommandPoolCreateInfo pool{VK_STRUCTURE_TYPE_COMMAND_POOL_CREATE_INFO};
            pool.flags = VK_COMMAND_POOL_CREATE_RESET_COMMAND_BUFFER_BIT;
            pool.queueFamilyIndex = ctx.queueFamily();
            SRBF_VK_CHECK(vkCreateCommandPool(dev, &pool, nullptr, &pool_));
            VkCommandBufferAllocateInfo ai{VK_STRUCTURE_TYPE_COMMAND_BUFFER_ALLOCATE_INFO};
            ai.commandPool = pool_;
            ai.level = VK_COMMAND_BUFFER_LEVEL_PRIMARY;
            ai.commandBufferCount = 1;
            SRBF_VK_CHECK(vkAllocateCommandBuffers(dev, &ai, &cmd_));
            VkFenceCreateInfo fi{VK_STRUCTURE_TYPE_FENCE_CREATE_INFO};
            SRBF_VK_CHECK(vkCreateFence(dev, &fi, nullptr, &fence_));
            VkSemaphoreCreateInfo si{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
            SRBF_VK_CHECK(vkCreateSemaphore(dev, &si, nullptr, &acquired_));
            recreate();
        } catch (...) {
            destroy();
            throw;
        }
    }
    ~Window() { destroy(); }
    Window(const Window&) = delete;
    Window& operator=(const Window&) = delete;

    GLFWwindow* handle() const { return window_; }
    bool shouldClose() const { return glfwWindowShouldClose(window_); }
    void setTitle(const std::string& t) { glfwSetWindowTitle(window_, t.c_str()); }
    VkExtent2D extent() const { return extent_; }
    VkFormat format() const { return format_; }
    VkPresentModeKHR presentMode() const { return presentMode_; }
    // Whether the window shows less than the last image (exposed, resized, nothing shown yet).
    bool needsRedraw() const { return damaged_ || resized_; }

    // Mouse motion since the last call: drag in pixels, scroll in wheel steps.
    bool takeMotion(double* dx, double* dy, double* scroll) {
        *dx = dragX_;
        *dy = dragY_;
        *scroll = scroll_;
        dragX_ = dragY_ = scroll_ = 0.0;
        return *dx != 0.0 || *dy != 0.0 || *scroll != 0.0;
    }

    // Shows `accum` (sourceW x sourceH sums, times `scale`). Returns false when nothing was
    // presented (minimised window, or an out-of-date swapchain that was recreated).
    bool present(Display& display, const gpu::Buffer& accum, std::uint32_t sourceW, std::uint32_t sourceH,
                 float scale) {
        if (resized_ || swapchain_ == VK_NULL_HANDLE) recreate();
        if (swapchain_ == VK_NULL_HANDLE) return false;  // minimised: nothing to draw into
        VkDevice dev = ctx_.device();
        std::uint32_t index = 0;
        VkResult r = vkAcquireNextImageKHR(dev, swapchain_, UINT64_MAX, acquired_, VK_NULL_HANDLE, &index);
        if (r == VK_ERROR_OUT_OF_DATE_KHR) {
            recreate();
            return false;
        }
        SRBF_VK_CHECK(r);  // VK_SUBOPTIMAL_KHR is a success: present this one, recreate after
        if (r == VK_SUBOPTIMAL_KHR) resized_ = true;

        const DisplayPush pc = makeDisplayPush(sourceW, sourceH, extent_.width, extent_.height, order_, scale);
        SRBF_VK_CHECK(vkResetCommandBuffer(cmd_, 0));
        VkCommandBufferBeginInfo bi{VK_STRUCTURE_TYPE_COMMAND_BUFFER_BEGIN_INFO};
        bi.flags = VK_COMMAND_BUFFER_USAGE_ONE_TIME_SUBMIT_BIT;
        SRBF_VK_CHECK(vkBeginCommandBuffer(cmd_, &bi));
        display.record(cmd_, accum, pixels_, pc);
        VkImageMemoryBarrier toCopy{VK_STRUCTURE_TYPE_IMAGE_MEMORY_BARRIER};
        toCopy.srcAccessMask = 0;
        toCopy.dstAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        toCopy.oldLayout = VK_IMAGE_LAYOUT_UNDEFINED;  // every pixel is overwritten
        toCopy.newLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
        toCopy.srcQueueFamilyIndex = toCopy.dstQueueFamilyIndex = VK_QUEUE_FAMILY_IGNORED;
        toCopy.image = images_[index];
        toCopy.subresourceRange = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 1, 0, 1};
        // Source stage = the stage the acquire semaphore is waited at, so the transition follows it.
        vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_TRANSFER_BIT, 0, 0, nullptr, 0,
                             nullptr, 1, &toCopy);
        VkBufferImageCopy region{};
        region.imageSubresource = {VK_IMAGE_ASPECT_COLOR_BIT, 0, 0, 1};
        region.imageExtent = {extent_.width, extent_.height, 1};
        vkCmdCopyBufferToImage(cmd_, pixels_.handle(), images_[index], VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL, 1,
                               &region);
        VkImageMemoryBarrier toPresent = toCopy;
        toPresent.srcAccessMask = VK_ACCESS_TRANSFER_WRITE_BIT;
        toPresent.dstAccessMask = 0;
        toPresent.oldLayout = VK_IMAGE_LAYOUT_TRANSFER_DST_OPTIMAL;
        toPresent.newLayout = VK_IMAGE_LAYOUT_PRESENT_SRC_KHR;
        vkCmdPipelineBarrier(cmd_, VK_PIPELINE_STAGE_TRANSFER_BIT, VK_PIPELINE_STAGE_BOTTOM_OF_PIPE_BIT, 0, 0, nullptr,
                             0, nullptr, 1, &toPresent);
        SRBF_VK_CHECK(vkEndCommandBuffer(cmd_));

        const VkPipelineStageFlags waitStage = VK_PIPELINE_STAGE_TRANSFER_BIT;
        VkSubmitInfo si{VK_STRUCTURE_TYPE_SUBMIT_INFO};
        si.waitSemaphoreCount = 1;
        si.pWaitSemaphores = &acquired_;
        si.pWaitDstStageMask = &waitStage;
        si.commandBufferCount = 1;
        si.pCommandBuffers = &cmd_;
        si.signalSemaphoreCount = 1;
        si.pSignalSemaphores = &rendered_[index];  // one per image: reused only once that image returns
        SRBF_VK_CHECK(vkQueueSubmit(ctx_.queue(), 1, &si, fence_));
        // One frame in flight: the render passes before and after wait anyway.
        SRBF_VK_CHECK(vkWaitForFences(dev, 1, &fence_, VK_TRUE, UINT64_MAX));
        SRBF_VK_CHECK(vkResetFences(dev, 1, &fence_));

        VkPresentInfoKHR pi{VK_STRUCTURE_TYPE_PRESENT_INFO_KHR};
        pi.waitSemaphoreCount = 1;
        pi.pWaitSemaphores = &rendered_[index];
        pi.swapchainCount = 1;
        pi.pSwapchains = &swapchain_;
        pi.pImageIndices = &index;
        r = vkQueuePresentKHR(ctx_.queue(), &pi);
        if (r == VK_ERROR_OUT_OF_DATE_KHR || r == VK_SUBOPTIMAL_KHR) {
            resized_ = true;  // it was presented (suboptimal) or dropped (out of date); recreate next frame
            return r == VK_SUBOPTIMAL_KHR;
        }
        SRBF_VK_CHECK(r);
        damaged_ = false;
        return true;
    }

private:
    static Window& self(GLFWwindow* w) { return *static_cast<Window*>(glfwGetWindowUserPointer(w)); }

    // (Re)creates the swapchain for the window's current size; leaves none while it is 0 x 0.
    void recreate() {
        resized_ = false;
        VkDevice dev = ctx_.device();
        VkPhysicalDevice phys = ctx_.physicalDevice();
        SRBF_VK_CHECK(vkDeviceWaitIdle(dev));
        VkSurfaceCapabilitiesKHR caps;
        SRBF_VK_CHECK(vkGetPhysicalDeviceSurfaceCapabilitiesKHR(phys, surface_, &caps));
        VkExtent2D extent = caps.currentExtent;
        if (extent.width == UINT32_MAX) {  // the surface takes the swapchain's size: use the window's
            int w = 0, h = 0;
            glfwGetFramebufferSize(window_, &w, &h);
            extent.width = std::clamp(std::uint32_t(std::max(w, 0)), caps.minImageExtent.width, caps.maxImageExtent.width);
            extent.height =
                std::clamp(std::uint32_t(std::max(h, 0)), caps.minImageExtent.height, caps.maxImageExtent.height);
        }
        if (extent.width == 0 || extent.height == 0) {
            destroySwapchain(swapchain_);
            extent_ = {0, 0};
            return;
        }
        if (!(caps.supportedUsageFlags & VK_IMAGE_USAGE_TRANSFER_DST_BIT))
            throw std::runtime_error("the window's swapchain images cannot be copied to (no TRANSFER_DST usage)");

        if (format_ == VK_FORMAT_UNDEFINED) chooseFormatAndMode();
        std::uint32_t count = caps.minImageCount + 1;
        if (caps.maxImageCount > 0) count = std::min(count, caps.maxImageCount);
        VkCompositeAlphaFlagBitsKHR alpha = VK_COMPOSITE_ALPHA_OPAQUE_BIT_KHR;
        if (!(caps.supportedCompositeAlpha & alpha))
            for (VkCompositeAlphaFlagBitsKHR a : {VK_COMPOSITE_ALPHA_INHERIT_BIT_KHR, VK_COMPOSITE_ALPHA_PRE_MULTIPLIED_BIT_KHR,
                                                  VK_COMPOSITE_ALPHA_POST_MULTIPLIED_BIT_KHR})
                if (caps.supportedCompositeAlpha & a) {
                    alpha = a;
                    break;
                }

        VkSwapchainCreateInfoKHR ci{VK_STRUCTURE_TYPE_SWAPCHAIN_CREATE_INFO_KHR};
        ci.surface = surface_;
        ci.minImageCount = count;
        ci.imageFormat = format_;
        ci.imageColorSpace = VK_COLOR_SPACE_SRGB_NONLINEAR_KHR;
        ci.imageExtent = extent;
        ci.imageArrayLayers = 1;
        ci.imageUsage = VK_IMAGE_USAGE_TRANSFER_DST_BIT;
        ci.imageSharingMode = VK_SHARING_MODE_EXCLUSIVE;
        ci.preTransform = caps.currentTransform;
        ci.compositeAlpha = alpha;
        ci.presentMode = presentMode_;
        ci.clipped = VK_TRUE;
        ci.oldSwapchain = swapchain_;
        VkSwapchainKHR created = VK_NULL_HANDLE;
        SRBF_VK_CHECK(vkCreateSwapchainKHR(dev, &ci, nullptr, &created));
        damaged_ = true;
        destroySwapchain(swapchain_);  // retired by the new one; idle after vkDeviceWaitIdle
        swapchain_ = created;
        extent_ = extent;

        std::uint32_t n = 0;
        SRBF_VK_CHECK(vkGetSwapchainImagesKHR(dev, swapchain_, &n, nullptr));
        images_.resize(n);
        SRBF_VK_CHECK(vkGetSwapchainImagesKHR(dev, swapchain_, &n, images_.data()));
        VkSemaphoreCreateInfo si{VK_STRUCTURE_TYPE_SEMAPHORE_CREATE_INFO};
        rendered_.assign(n, VK_NULL_HANDLE);
        for (VkSemaphore& s : rendered_) SRBF_VK_CHECK(vkCreateSemaphore(dev, &si, nullptr, &s));
        pixels_ = gpu::Buffer(ctx_, VkDeviceSize(extent.width) * extent.height * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    }

    // The first 8-bit format the display kernel can fill (its byte order decides the swizzle;
    // UNORM or SRGB alike: the kernel writes sRGB-encoded bytes and the copy converts nothing),
    // and mailbox presentation where offered (does not hold the renderer to the refresh), else fifo.
    void chooseFormatAndMode() {
        VkPhysicalDevice phys = ctx_.physicalDevice();
        std::uint32_t n = 0;
        SRBF_VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(phys, surface_, &n, nullptr));
        std::vector<VkSurfaceFormatKHR> formats(n);
        SRBF_VK_CHECK(vkGetPhysicalDeviceSurfaceFormatsKHR(phys, surface_, &n, formats.data()));
        if (n == 1 && formats[0].format == VK_FORMAT_UNDEFINED) {  // any format goes
            format_ = VK_FORMAT_B8G8R8A8_UNORM;
            order_ = kDisplayOrderBgra;
        } else {
            for (const VkSurfaceFormatKHR& f : formats)
                if (f.colorSpace == VK_COLOR_SPACE_SRGB_NONLINEAR_KHR && displayOrder(f.format, &order_)) {
                    format_ = f.format;
                    break;
                }
        }
        if (format_ == VK_FORMAT_UNDEFINED)
            throw std::runtime_error("the window's surface offers no 8-bit RGBA or BGRA sRGB format (" +
                                     std::to_string(n) + " formats)");
        SRBF_VK_CHECK(vkGetPhysicalDeviceSurfacePresentModesKHR(phys, surface_, &n, nullptr));
        std::vector<VkPresentModeKHR> modes(n);
        SRBF_VK_CHECK(vkGetPhysicalDeviceSurfacePresentModesKHR(phys, surface_, &n, modes.data()));
        presentMode_ = std::find(modes.begin(), modes.end(), VK_PRESENT_MODE_MAILBOX_KHR) != modes.end()
                           ? VK_PRESENT_MODE_MAILBOX_KHR
                           : VK_PRESENT_MODE_FIFO_KHR;  // always supported
    }

    void destroySwapchain(VkSwapchainKHR& swapchain) {
        VkDevice dev = ctx_.device();
        for (VkSemaphore s : rendered_)
            if (s) vkDestroySemaphore(dev, s, nullptr);
        rendered_.clear();
        images_.clear();
        if (swapchain) vkDestroySwapchainKHR(dev, swapchain, nullptr);
        swapchain = VK_NULL_HANDLE;
    }

    void destroy() {
        VkDevice dev = ctx_.device();
        if (dev) vkDeviceWaitIdle(dev);
        destroySwapchain(swapchain_);
        pixels_ = gpu::Buffer();
        if (acquired_) vkDestroySemaphore(dev, acquired_, nullptr);
        if (fence_) vkDestroyFence(dev, fence_, nullptr);
        if (pool_) vkDestroyCommandPool(dev, pool_, nullptr);  // frees cmd_
        if (surface_) vkDestroySurfaceKHR(ctx_.instance(), surface_, nullptr);
        if (window_) glfwDestroyWindow(window_);
        acquired_ = VK_NULL_HANDLE;
        fence_ = VK_NULL_HANDLE;
        pool_ = VK_NULL_HANDLE;
        surface_ = VK_NULL_HANDLE;
        window_ = nullptr;
    }

    gpu::Context& ctx_;
    GLFWwindow* window_ = nullptr;
    VkSurfaceKHR surface_ = VK_NULL_HANDLE;
    VkSwapchainKHR swapchain_ = VK_NULL_HANDLE;
    VkFormat format_ = VK_FORMAT_UNDEFINED;
    std::uint32_t order_ = kDisplayOrderBgra;
    VkPresentModeKHR presentMode_ = VK_PRESENT_MODE_FIFO_KHR;
    VkExtent2D extent_{0, 0};
    std::vector<VkImage> images_;
    std::vector<VkSemaphore> rendered_;  // per swapchain image: the copy into it is done
    VkSemaphore acquired_ = VK_NULL_HANDLE;
    VkFence fence_ = VK_NULL_HANDLE;
    VkCommandPool pool_ = VK_NULL_HANDLE;
    VkCommandBuffer cmd_ = VK_NULL_HANDLE;
    gpu::Buffer pixels_;  // the display kernel's output, copied into the acquired image
    bool resized_ = false, damaged_ = true, dragging_ = false, haveCursor_ = false;
    double cursorX_ = 0, cursorY_ = 0, dragX_ = 0, dragY_ = 0, scroll_ = 0;
};

// Turns the camera about its target: yaw about its up vector, pitch about its right vector
// (kept off the poles), dolly by the wheel. Radians per pixel and zoom per wheel step.
void orbit(scene::Camera& cam, double dx, double dy, double scroll) {
    const glm::vec3 up = glm::normalize(cam.up);
    glm::vec3 offset = cam.eye - cam.target;
    const float yaw = float(-dx) * 0.01f;
    offset = glm::vec3(glm::rotate(glm::mat4(1.0f), yaw, up) * glm::vec4(offset, 0.0f));
    const glm::vec3 right = glm::normalize(glm::cross(-offset, up));
    const float angle = std::acos(std::clamp(glm::dot(glm::normalize(offset), up), -1.0f, 1.0f));
    const float limit = glm::radians(5.0f);
    const float pitch = std::clamp(float(-dy) * 0.01f, limit - angle, (glm::pi<float>() - limit) - angle);
    // A positive turn about `right` moves the eye away from `up`: angle + pitch stays in range.
    offset = glm::vec3(glm::rotate(glm::mat4(1.0f), pitch, right) * glm::vec4(offset, 0.0f));
    offset *= std::pow(0.9f, float(scroll));
    cam.eye = cam.target + offset;
}

}  // namespace

Glfw::Glfw() {
    if (!envSet("DISPLAY") && !envSet("WAYLAND_DISPLAY"))
        throw std::runtime_error("srbf preview needs a display, and neither DISPLAY nor WAYLAND_DISPLAY is set "
                                 "(use srbf render, or run under xvfb-run)");
    glfwSetErrorCallback(&onGlfwError);
    if (!glfwInit()) throw std::runtime_error("srbf preview cannot open the display: " + lastGlfwError());
    if (!glfwVulkanSupported()) {
        glfwTerminate();
        throw std::runtime_error("srbf preview: GLFW finds no Vulkan loader that can present to this display");
    }
}

Glfw::~Glfw() { glfwTerminate(); }

void run(const Glfw&, render::PreparedScene& scene, const PreviewOptions& options) {
    std::uint32_t extensionCount = 0;
    const char** extensions = glfwGetRequiredInstanceExtensions(&extensionCount);
    if (!extensions) throw std::runtime_error("srbf preview: no Vulkan surface extensions for this display: " + lastGlfwError());
    gpu::ContextOptions co;
    co.validation = options.validate;
    co.device = options.device;
    co.instanceExtensions.assign(extensions, extensions + extensionCount);
    co.presentSupport = [](VkInstance instance, VkPhysicalDevice device, std::uint32_t family) {
        return glfwGetPhysicalDevicePresentationSupport(instance, device, family) == GLFW_TRUE;
    };
    gpu::Context context(co);
    render::Renderer renderer(context, scene);
    Display display(context);
    gpu::Buffer accum = renderer.createAccumulation();

    const std::uint32_t w = std::uint32_t(scene.camera.width), h = std::uint32_t(scene.camera.height);
    const int zoom = std::max(1, 512 / int(std::max(w, h)));  // small test scenes get a usable window
    Window window(context, int(w) * zoom, int(h) * zoom, "srbf preview");

    const bool aov = options.render.aov != kAovNone;
    std::uint32_t spp = 0, presented = 0;
    double frameMs = 0.0, totalMs = 0.0;
    while (!window.shouldClose() && (options.frames == 0 || presented < options.frames)) {
        const auto start = std::chrono::steady_clock::now();
        glfwPollEvents();
        double dx = 0, dy = 0, scroll = 0;
        if (window.takeMotion(&dx, &dy, &scroll)) {
            orbit(scene.camera, dx, dy, scroll);
            accum = renderer.createAccumulation();
            spp = 0;
        }
        const std::uint32_t target = aov ? 1u : options.maxSpp;
        if (target == 0 || spp < target) {
            const std::uint32_t n = target == 0 ? options.sppPerFrame : std::min(options.sppPerFrame, target - spp);
            renderer.renderPass(accum, options.render, spp, n);
            spp += n;
        } else if (options.frames == 0 && !window.needsRedraw()) {
            glfwWaitEvents();  // converged and shown: sleep until the user does something
            continue;
        }
        const float scale = std::exp2(options.exposure) / (aov ? 1.0f : float(spp));
        if (!window.present(display, accum, w, h, scale)) {
            if (window.extent().width == 0) glfwWaitEventsTimeout(0.1);  // minimised
            continue;
        }
        ++presented;
        const double ms = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - start).count();
        totalMs += ms;
        frameMs = presented == 1 ? ms : 0.9 * frameMs + 0.1 * ms;  // smoothed for the title
        char title[512];
        std::snprintf(title, sizeof(title), "srbf preview: %s | %u spp | %.1f ms/frame", options.title.c_str(),
                      aov ? 1u : spp, frameMs);
        window.setTitle(title);
    }
    const VkExtent2D e = window.extent();
    std::printf("preview: %u frames, %u spp, %.1f ms/frame on %s; swapchain %ux%u %s, %s\n", presented,
                aov ? 1u : spp, presented ? totalMs / presented : 0.0, context.info().name.c_str(), e.width, e.height,
                formatName(window.format()), presentModeName(window.presentMode()));
    if (options.validate && context.validationMessages() > 0)
        throw std::runtime_error(std::to_string(context.validationMessages()) + " Vulkan validation messages");
}

}  // namespace srbf::preview
