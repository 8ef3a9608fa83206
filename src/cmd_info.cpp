// `srbf info`: the Vulkan devices with the limits that matter here, and the build.
#include <cstdio>
#include <memory>
#include <string>

#include "commands.h"
#include "gpu/context.h"
#include "io/image.h"

#ifndef SRBF_BUILD_TYPE
#define SRBF_BUILD_TYPE "unknown"
#endif

namespace srbf::cli {

void addInfo(CLI::App& app) {
    auto file = std::make_shared<std::string>();
    CLI::App* cmd = app.add_subcommand(
        "info", "List Vulkan devices with the limits that matter here, and the build; or what made an image (FILE)");
    cmd->add_option("FILE", *file, "An EXR srbf wrote: print its size, its srbf: attributes and whether it holds an accumulation");
    cmd->callback([file] {
        if (!file->empty()) {
            const io::Image image = io::readImage(*file, io::TexelPolicy::Raw);
            std::printf("%s: %dx%d, %s\n", file->c_str(), image.width, image.height,
                        image.sums.empty() ? "no accumulation (cannot be resumed or merged)"
                                           : "exact accumulation (can be resumed and merged)");
            for (const auto& [key, value] : image.metadata) std::printf("  %s = %s\n", key.c_str(), value.c_str());
            return;
        }
        std::printf("srbf %s, build type %s, Vulkan headers 1.%d.%d\n", SRBF_VERSION, SRBF_BUILD_TYPE,
                    VK_API_VERSION_MINOR(VK_HEADER_VERSION_COMPLETE), VK_HEADER_VERSION);
        const auto devices = gpu::Context::listDevices();
        std::printf("%zu Vulkan device(s); the default choice prefers discrete, integrated, virtual, then CPU:\n",
                    devices.size());
        for (const gpu::DeviceInfo& d : devices) {
            std::printf("  [%u] %s (%s), Vulkan %u.%u.%u, driver %s\n", d.index, d.name.c_str(),
                        gpu::deviceTypeName(d.type), VK_API_VERSION_MAJOR(d.apiVersion),
                        VK_API_VERSION_MINOR(d.apiVersion), VK_API_VERSION_PATCH(d.apiVersion), d.driver.c_str());
            std::printf("      compute queue %s, timestamps %s (%.3f ns/tick), subgroup size %u\n",
                        d.hasComputeQueue ? "yes" : "NO", d.timestamps ? "yes" : "no", d.timestampPeriodNs,
                        d.subgroupSize);
            std::printf("      workgroup: %u invocations, size %u x %u x %u, count %u x %u x %u\n",
                        d.maxWorkgroupInvocations, d.maxWorkgroupSize[0], d.maxWorkgroupSize[1],
                        d.maxWorkgroupSize[2], d.maxWorkgroupCount[0], d.maxWorkgroupCount[1],
                        d.maxWorkgroupCount[2]);
            std::printf("      storage buffer range %.1f MiB, texel buffer elements %u, push constants %u B, "
                        "device-local memory %.2f GiB\n",
                        double(d.maxStorageBufferRange) / (1024.0 * 1024.0), d.maxTexelBufferElements,
                        d.maxPushConstantsSize, double(d.deviceLocalBytes) / (1024.0 * 1024.0 * 1024.0));
        }
    });
}

}  // namespace srbf::cli
