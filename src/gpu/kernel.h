#pragma once
// A compute pipeline built from SPIR-V embedded in the binary (see cmake/shaders.cmake), with
// one descriptor set and push constants. The set's bindings and their types are read from the
// SPIR-V (descriptorBindings): the shader's declarations are the only ones.
#include <vulkan/vulkan.h>

#include <cstdint>
#include <span>
#include <string>
#include <utility>
#include <vector>

namespace srbf::gpu {

class Buffer;
class Context;

class Kernel {
public:
    Kernel(Context& context, std::string name, std::span<const std::uint32_t> spirv, std::uint32_t pushConstantBytes = 0);
    ~Kernel();
    Kernel(const Kernel&) = delete;
    Kernel& operator=(const Kernel&) = delete;

    // Binds buffers[i] to binding i (texel-buffer bindings use the buffer's view; a buffer for a
    // binding the shader does not declare, or compiled away, is ignored), pushes `push`,
    // dispatches `groups` workgroups, waits. Returns the GPU time in ms.
    double run(std::span<const Buffer* const> buffers, std::uint32_t groupsX, std::uint32_t groupsY = 1,
               std::uint32_t groupsZ = 1, const void* push = nullptr, std::uint32_t pushBytes = 0);
    double run(std::initializer_list<const Buffer*> buffers, std::uint32_t groupsX, std::uint32_t groupsY = 1,
               std::uint32_t groupsZ = 1, const void* push = nullptr, std::uint32_t pushBytes = 0) {
        return run(std::span<const Buffer* const>(buffers.begin(), buffers.size()), groupsX, groupsY, groupsZ, push,
                   pushBytes);
    }

    // Records the same work into an open command buffer. The kernel has one descriptor set,
    // written here: a command buffer may record a kernel once (batch different kernels), as
    // a second record would change the bindings of the first.
    void record(VkCommandBuffer cmd, std::span<const Buffer* const> buffers, std::uint32_t groupsX,
                std::uint32_t groupsY, std::uint32_t groupsZ, const void* push, std::uint32_t pushBytes);

    const std::string& name() const { return name_; }

private:
    void destroy();
    void bind(std::span<const Buffer* const> buffers);

    Context& context_;
    std::string name_;
    std::vector<std::pair<std::uint32_t, VkDescriptorType>> bindings_;  // binding number, type
    std::uint32_t pushConstantBytes_ = 0;
    VkShaderModule module_ = VK_NULL_HANDLE;
    VkDescriptorSetLayout setLayout_ = VK_NULL_HANDLE;
    VkPipelineLayout layout_ = VK_NULL_HANDLE;
    VkPipeline pipeline_ = VK_NULL_HANDLE;
    VkDescriptorPool pool_ = VK_NULL_HANDLE;
    VkDescriptorSet set_ = VK_NULL_HANDLE;
};

// The descriptor bindings of set 0 that a compute shader's SPIR-V declares, in binding order:
// uniform and storage texel buffers, uniform and storage buffers. Throws std::runtime_error
// naming `name` for malformed SPIR-V, another descriptor set, or another kind of resource.
std::vector<std::pair<std::uint32_t, VkDescriptorType>> descriptorBindings(const std::string& name,
                                                                          std::span<const std::uint32_t> spirv);

// Workgroups needed to cover `items` with groups of `groupSize`.
inline std::uint32_t groupsFor(std::uint64_t items, std::uint32_t groupSize) {
    return std::uint32_t((items + groupSize - 1) / groupSize);
}

}  // namespace srbf::gpu
