#include "gpu/kernel.h"

#include <algorithm>
#include <map>
#include <set>
#include <stdexcept>

#include "gpu/buffer.h"
#include "gpu/check.h"
#include "gpu/context.h"

namespace srbf::gpu {

std::vector<std::pair<std::uint32_t, VkDescriptorType>> descriptorBindings(const std::string& name,
                                                                          std::span<const std::uint32_t> spirv) {
    auto fail = [&](const std::string& what) { return std::runtime_error("kernel " + name + ": SPIR-V: " + what); };
    if (spirv.size() < 5 || spirv[0] != 0x07230203u) throw fail("not a SPIR-V module");
    // SPIR-V opcodes, storage classes and decorations (the SPIR-V specification, section 3).
    enum : std::uint32_t { kOpTypeImage = 25, kOpTypeSampledImage = 27, kOpTypeStruct = 30, kOpTypePointer = 32,
                           kOpVariable = 59, kOpDecorate = 71 };
    enum : std::uint32_t { kUniformConstant = 0, kUniform = 2, kStorageBuffer = 12 };
    enum : std::uint32_t { kBufferBlock = 3, kBinding = 33, kDescriptorSet = 34 };
    enum : std::uint32_t { kDimBuffer = 5 };
    std::map<std::uint32_t, std::uint32_t> binding, set;
    std::set<std::uint32_t> bufferBlock, structs;                       // struct ids (decorated BufferBlock)
    std::map<std::uint32_t, std::pair<std::uint32_t, std::uint32_t>> image;  // id -> (dim, sampled)
    std::map<std::uint32_t, std::uint32_t> sampledImage;                // id -> image type
    std::map<std::uint32_t, std::pair<std::uint32_t, std::uint32_t>> pointer;  // id -> (class, type)
    std::vector<std::pair<std::uint32_t, std::uint32_t>> variables;     // (id, pointer type)
    for (std::size_t i = 5; i < spirv.size();) {
        const std::uint32_t count = spirv[i] >> 16, op = spirv[i] & 0xffffu;
        if (count == 0 || i + count > spirv.size()) throw fail("truncated instruction");
        const std::uint32_t* w = &spirv[i];
        if (op == kOpDecorate && count >= 3) {
            if (w[2] == kBinding && count >= 4) binding[w[1]] = w[3];
            if (w[2] == kDescriptorSet && count >= 4) set[w[1]] = w[3];
            if (w[2] == kBufferBlock) bufferBlock.insert(w[1]);
        } else if (op == kOpTypeImage && count >= 8) {
            image[w[1]] = {w[3], w[7]};
        } else if (op == kOpTypeSampledImage && count >= 3) {
            sampledImage[w[1]] = w[2];
        } else if (op == kOpTypeStruct) {
            structs.insert(w[1]);
        } else if (op == kOpTypePointer && count >= 4) {
            pointer[w[1]] = {w[2], w[3]};
        } else if (op == kOpVariable && count >= 4) {
            variables.emplace_back(w[2], w[1]);
        }
        i += count;
    }
    std::vector<std::pair<std::uint32_t, VkDescriptorType>> out;
    for (const auto& [id, type] : variables) {
        if (!binding.count(id)) continue;
        if (set.count(id) && set[id] != 0) throw fail("binding " + std::to_string(binding[id]) + " is not in set 0");
        const auto p = pointer.find(type);
        if (p == pointer.end()) throw fail("a resource whose type is not a pointer");
        VkDescriptorType t;
        const std::uint32_t pointee = p->second.second;
        if (p->second.first == kStorageBuffer ||
            (p->second.first == kUniform && structs.count(pointee) && bufferBlock.count(pointee))) {
            t = VK_DESCRIPTOR_TYPE_STORAGE_BUFFER;
        } else if (p->second.first == kUniform && structs.count(pointee)) {
            t = VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER;
        } else {
            const std::uint32_t img = sampledImage.count(pointee) ? sampledImage[pointee] : pointee;
            const auto im = image.find(img);
            if (p->second.first != kUniformConstant || im == image.end() || im->second.first != kDimBuffer)
                throw fail("binding " + std::to_string(binding[id]) + " is neither a buffer nor a texel buffer");
            t = im->second.second == 2 ? VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER : VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER;
        }
        out.emplace_back(binding[id], t);
    }
    std::sort(out.begin(), out.end(), [](const auto& a, const auto& b) { return a.first < b.first; });
    for (std::size_t i = 1; i < out.size(); ++i)
        if (out[i].first == out[i - 1].first) throw fail("binding " + std::to_string(out[i].first) + " declared twice");
    return out;
}

Kernel::Kernel(Context& context, std::string name, std::span<const std::uint32_t> spirv, std::uint32_t pushConstantBytes)
    : context_(context), name_(std::move(name)), bindings_(descriptorBindings(name_, spirv)),
      pushConstantBytes_(pushConstantBytes) {
    VkDevice dev = context.device();
    if (pushConstantBytes_ > context.info().maxPushConstantsSize)
        throw VulkanError("kernel " + name_ + ": " + std::to_string(pushConstantBytes_) +
                          " bytes of push constants exceed the device limit of " +
                          std::to_string(context.info().maxPushConstantsSize));
    try {
        VkShaderModuleCreateInfo mi{VK_STRUCTURE_TYPE_SHADER_MODULE_CREATE_INFO};
        mi.codeSize = spirv.size_bytes();
        mi.pCode = spirv.data();
        SRBF_VK_CHECK(vkCreateShaderModule(dev, &mi, nullptr, &module_));

        std::vector<VkDescriptorSetLayoutBinding> layoutBindings;
        std::map<VkDescriptorType, std::uint32_t> typeCounts;
        for (const auto& [binding, type] : bindings_) {
            VkDescriptorSetLayoutBinding b{};
            b.binding = binding;
            b.descriptorType = type;
            b.descriptorCount = 1;
            b.stageFlags = VK_SHADER_STAGE_COMPUTE_BIT;
            layoutBindings.push_back(b);
            ++typeCounts[type];
        }
        VkDescriptorSetLayoutCreateInfo li{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_LAYOUT_CREATE_INFO};
        li.bindingCount = std::uint32_t(layoutBindings.size());
        li.pBindings = layoutBindings.data();
        SRBF_VK_CHECK(vkCreateDescriptorSetLayout(dev, &li, nullptr, &setLayout_));

        VkPushConstantRange range{VK_SHADER_STAGE_COMPUTE_BIT, 0, pushConstantBytes_};
        VkPipelineLayoutCreateInfo pli{VK_STRUCTURE_TYPE_PIPELINE_LAYOUT_CREATE_INFO};
        pli.setLayoutCount = 1;
        pli.pSetLayouts = &setLayout_;
        pli.pushConstantRangeCount = pushConstantBytes_ > 0 ? 1 : 0;
        pli.pPushConstantRanges = &range;
        SRBF_VK_CHECK(vkCreatePipelineLayout(dev, &pli, nullptr, &layout_));

        VkComputePipelineCreateInfo ci{VK_STRUCTURE_TYPE_COMPUTE_PIPELINE_CREATE_INFO};
        ci.stage.sType = VK_STRUCTURE_TYPE_PIPELINE_SHADER_STAGE_CREATE_INFO;
        ci.stage.stage = VK_SHADER_STAGE_COMPUTE_BIT;
        ci.stage.module = module_;
        ci.stage.pName = "main";
        ci.layout = layout_;
        SRBF_VK_CHECK(vkCreateComputePipelines(dev, VK_NULL_HANDLE, 1, &ci, nullptr, &pipeline_));

        if (!bindings_.empty()) {
            std::vector<VkDescriptorPoolSize> sizes;
            for (auto [type, count] : typeCounts) sizes.push_back({type, count});
            VkDescriptorPoolCreateInfo dpi{VK_STRUCTURE_TYPE_DESCRIPTOR_POOL_CREATE_INFO};
            dpi.maxSets = 1;
            dpi.poolSizeCount = std::uint32_t(sizes.size());
            dpi.pPoolSizes = sizes.data();
            SRBF_VK_CHECK(vkCreateDescriptorPool(dev, &dpi, nullptr, &pool_));
            VkDescriptorSetAllocateInfo ai{VK_STRUCTURE_TYPE_DESCRIPTOR_SET_ALLOCATE_INFO};
            ai.descriptorPool = pool_;
            ai.descriptorSetCount = 1;
            ai.pSetLayouts = &setLayout_;
            SRBF_VK_CHECK(vkAllocateDescriptorSets(dev, &ai, &set_));
        }
    } catch (...) {
        destroy();
        throw;
    }
}

Kernel::~Kernel() { destroy(); }

void Kernel::destroy() {
    VkDevice dev = context_.device();
    if (pool_) vkDestroyDescriptorPool(dev, pool_, nullptr);
    if (pipeline_) vkDestroyPipeline(dev, pipeline_, nullptr);
    if (layout_) vkDestroyPipelineLayout(dev, layout_, nullptr);
    if (setLayout_) vkDestroyDescriptorSetLayout(dev, setLayout_, nullptr);
    if (module_) vkDestroyShaderModule(dev, module_, nullptr);
    pool_ = VK_NULL_HANDLE;
    pipeline_ = VK_NULL_HANDLE;
    layout_ = VK_NULL_HANDLE;
    setLayout_ = VK_NULL_HANDLE;
    module_ = VK_NULL_HANDLE;
}

void Kernel::bind(std::span<const Buffer* const> buffers) {
    std::vector<VkDescriptorBufferInfo> infos(bindings_.size());
    std::vector<VkBufferView> views(bindings_.size());
    std::vector<VkWriteDescriptorSet> writes;
    for (std::size_t k = 0; k < bindings_.size(); ++k) {
        const auto [i, type] = bindings_[k];
        if (i >= buffers.size() || !buffers[i] || !buffers[i]->handle())
            throw std::invalid_argument("kernel " + name_ + ": binding " + std::to_string(i) + " has no buffer");
        VkWriteDescriptorSet w{VK_STRUCTURE_TYPE_WRITE_DESCRIPTOR_SET};
        w.dstSet = set_;
        w.dstBinding = i;
        w.descriptorCount = 1;
        w.descriptorType = type;
        if (type == VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER || type == VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER) {
            if (!buffers[i]->view())
                throw std::invalid_argument("kernel " + name_ + ": binding " + std::to_string(i) +
                                            " is a texel buffer but the buffer has no texel format");
            views[k] = buffers[i]->view();
            w.pTexelBufferView = &views[k];
        } else {
            infos[k] = {buffers[i]->handle(), 0, VK_WHOLE_SIZE};
            w.pBufferInfo = &infos[k];
        }
        writes.push_back(w);
    }
    vkUpdateDescriptorSets(context_.device(), std::uint32_t(writes.size()), writes.data(), 0, nullptr);
}

void Kernel::record(VkCommandBuffer cmd, std::span<const Buffer* const> buffers, std::uint32_t groupsX,
                    std::uint32_t groupsY, std::uint32_t groupsZ, const void* push, std::uint32_t pushBytes) {
    if (pushBytes != pushConstantBytes_)
        throw std::invalid_argument("kernel " + name_ + ": " + std::to_string(pushBytes) + " bytes of push constants, " +
                                    std::to_string(pushConstantBytes_) + " expected");
    const DeviceInfo& info = context_.info();
    if (groupsX > info.maxWorkgroupCount[0] || groupsY > info.maxWorkgroupCount[1] ||
        groupsZ > info.maxWorkgroupCount[2])
        throw std::invalid_argument("kernel " + name_ + ": dispatch exceeds the device's workgroup count limit");
    bind(buffers);
    vkCmdBindPipeline(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, pipeline_);
    if (set_) vkCmdBindDescriptorSets(cmd, VK_PIPELINE_BIND_POINT_COMPUTE, layout_, 0, 1, &set_, 0, nullptr);
    if (pushBytes > 0) vkCmdPushConstants(cmd, layout_, VK_SHADER_STAGE_COMPUTE_BIT, 0, pushBytes, push);
    vkCmdDispatch(cmd, groupsX, groupsY, groupsZ);
    // Make the kernel's writes visible to later kernels, transfers and the host.
    VkMemoryBarrier barrier{VK_STRUCTURE_TYPE_MEMORY_BARRIER};
    barrier.srcAccessMask = VK_ACCESS_SHADER_WRITE_BIT;
    barrier.dstAccessMask = VK_ACCESS_SHADER_READ_BIT | VK_ACCESS_SHADER_WRITE_BIT | VK_ACCESS_TRANSFER_READ_BIT |
                            VK_ACCESS_HOST_READ_BIT;
    vkCmdPipelineBarrier(cmd, VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT,
                         VK_PIPELINE_STAGE_COMPUTE_SHADER_BIT | VK_PIPELINE_STAGE_TRANSFER_BIT |
                             VK_PIPELINE_STAGE_HOST_BIT,
                         0, 1, &barrier, 0, nullptr, 0, nullptr);
}

double Kernel::run(std::span<const Buffer* const> buffers, std::uint32_t groupsX, std::uint32_t groupsY,
                   std::uint32_t groupsZ, const void* push, std::uint32_t pushBytes) {
    return context_.submit(
        [&](VkCommandBuffer cmd) { record(cmd, buffers, groupsX, groupsY, groupsZ, push, pushBytes); });
}

}  // namespace srbf::gpu
