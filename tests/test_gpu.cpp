// GPU tests: the Vulkan core (buffers, staging, texel buffers, push constants, timestamps,
// validation) and the lobe library run on the GPU against the very same functions on the CPU.
// A missing Vulkan device is a failure, not a skip: CI installs lavapipe.
#include <gtest/gtest.h>

#include "gpu_test_util.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numeric>
#include <random>
#include <vector>

#include "gpu/buffer.h"
#include "gpu/check.h"
#include "gpu/kernel.h"
#include "lib/test_sg_layout.glsl"
#include "spv/test_sg.spv.h"
#include "spv/test_texel.spv.h"
#include "spv/render_mis.spv.h"
#include "lib/render_layout.glsl"

using namespace srbf;
using test::GpuTest;

static_assert(sizeof(SgProbeIn) == 64, "SgProbeIn must match std430 (4 x vec4)");
static_assert(sizeof(SgProbeOut) == 128, "SgProbeOut must match std430 (7 x vec4 + uvec4)");
static_assert(offsetof(SgProbeOut, rng) == 112, "SgProbeOut::rng offset must match std430");

namespace {

std::span<const std::uint32_t> spirv(const std::uint32_t* words, std::size_t bytes) {
    return {words, bytes / sizeof(std::uint32_t)};
}

}  // namespace

TEST_F(GpuTest, DeviceIsAvailableAndDescribed) {
    const gpu::DeviceInfo& info = test::gpuContext().info();
    std::printf("device: %s (%s), driver %s\n", info.name.c_str(), gpu::deviceTypeName(info.type), info.driver.c_str());
    EXPECT_TRUE(info.hasComputeQueue);
    EXPECT_GE(info.maxWorkgroupInvocations, 64u);
    EXPECT_GT(info.maxStorageBufferRange, 0u);
    EXPECT_FALSE(gpu::Context::listDevices().empty());
}

TEST_F(GpuTest, DeviceSelectionByIndexAndNameAndErrors) {
    const std::string name = test::gpuContext().info().name;
    gpu::Context byIndex(gpu::ContextOptions{.validation = false, .device = std::to_string(test::gpuContext().info().index)});
    EXPECT_EQ(byIndex.info().name, name);
    gpu::Context byName(gpu::ContextOptions{.validation = false, .device = name.substr(0, 4)});
    EXPECT_EQ(byName.info().name.substr(0, 4), name.substr(0, 4));
    EXPECT_THROW(gpu::Context(gpu::ContextOptions{.validation = false, .device = "99"}), gpu::VulkanError);
    EXPECT_THROW(gpu::Context(gpu::ContextOptions{.validation = false, .device = "no-such-gpu-xyz"}),
                 gpu::VulkanError);
}

TEST_F(GpuTest, CheckMacroNamesCallFileAndResult) {
    try {
        SRBF_VK_CHECK(VK_ERROR_OUT_OF_DEVICE_MEMORY);
        FAIL() << "no throw";
    } catch (const gpu::VulkanError& e) {
        const std::string what = e.what();
        EXPECT_NE(what.find("test_gpu.cpp:"), std::string::npos) << what;
        EXPECT_NE(what.find("VK_ERROR_OUT_OF_DEVICE_MEMORY"), std::string::npos) << what;
    }
}

TEST_F(GpuTest, BufferRoundTripMappedAndStaged) {
    std::vector<std::uint32_t> data(100000);
    std::iota(data.begin(), data.end(), 7u);
    for (gpu::HostAccess access : {gpu::HostAccess::Auto, gpu::HostAccess::Staged}) {
        gpu::Buffer b(test::gpuContext(), data.size() * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, VK_FORMAT_UNDEFINED, access);
        EXPECT_EQ(b.hostVisible(), access == gpu::HostAccess::Auto && b.hostVisible());
        b.upload(std::span<const std::uint32_t>(data));
        EXPECT_EQ(b.download<std::uint32_t>(data.size()), data);
        // Partial transfers at an offset.
        std::uint32_t patch[3] = {1u, 2u, 3u};
        b.upload(patch, sizeof(patch), 40);
        std::uint32_t back[3] = {};
        b.download(back, sizeof(back), 40);
        EXPECT_EQ(back[0], 1u);
        EXPECT_EQ(back[2], 3u);
        EXPECT_THROW(b.upload(patch, sizeof(patch), b.size() - 4), gpu::VulkanError);
    }
    // Move-only ownership: the moved-from buffer is empty, the moved-to one holds the data.
    gpu::Buffer a(test::gpuContext(), 16, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    gpu::Buffer c = std::move(a);
    EXPECT_EQ(a.handle(), VkBuffer(VK_NULL_HANDLE));
    EXPECT_NE(c.handle(), VkBuffer(VK_NULL_HANDLE));
}

TEST_F(GpuTest, TexelBufferPushConstantsAndTimestamps) {
    const std::uint32_t n = 1000;
    std::vector<float> texels(n * 4);
    for (std::size_t i = 0; i < texels.size(); ++i) texels[i] = float(i) * 0.25f - 3.0f;
    gpu::Buffer source(test::gpuContext(), texels.size() * 4, VK_BUFFER_USAGE_UNIFORM_TEXEL_BUFFER_BIT,
                       VK_FORMAT_R32G32B32A32_SFLOAT);
    source.upload(std::span<const float>(texels));
    gpu::Buffer out(test::gpuContext(), texels.size() * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT, VK_FORMAT_UNDEFINED,
                    gpu::HostAccess::Staged);
    gpu::Kernel kernel(test::gpuContext(), "test_texel", spirv(kSpv_test_texel, sizeof(kSpv_test_texel)), 8);
    struct {
        std::uint32_t count;
        float scale;
    } push{n, 2.0f};
    const double ms = kernel.run({&source, &out}, gpu::groupsFor(n, 64), 1, 1, &push, sizeof(push));
    std::vector<float> got = out.download<float>(texels.size());
    for (std::size_t i = 0; i < texels.size(); ++i) ASSERT_EQ(got[i], texels[i] * 2.0f) << i;
    if (test::gpuContext().info().timestamps) {
        EXPECT_GT(ms, 0.0);
    }
    // Wrong push-constant size and wrong binding count are caught before Vulkan sees them.
    EXPECT_THROW(kernel.run({&source, &out}, 1, 1, 1, &push, 4), std::invalid_argument);
    EXPECT_THROW(kernel.run({&source}, 1, 1, 1, &push, sizeof(push)), std::invalid_argument);
}

// ---- the lobe library on the GPU against the CPU -------------------------------------------

namespace {

vec3 randomDirection(std::mt19937& rng) {
    std::normal_distribution<float> n;
    vec3 v(n(rng), n(rng), n(rng));
    return normalize(v);
}

// Inputs that cover the library's range: sharpness log-uniform in [1e-3, 1e4], axes at and
// near the poles and along x/y, directions near and opposite the axis, u at its edges.
std::vector<SgProbeIn> makeProbeInputs(std::size_t count) {
    std::mt19937 rng(20261212);
    std::uniform_real_distribution<float> uni(0.0f, 1.0f);
    auto sharpness = [&] { return std::pow(10.0f, -3.0f + 7.0f * uni(rng)); };
    const float uMax = 1.0f - 1.0f / 16777216.0f;
    std::vector<SgProbeIn> in(count);
    for (std::size_t i = 0; i < count; ++i) {
        vec3 a = randomDirection(rng);
        switch (i % 8) {
            case 0: a = vec3(0.0f, 0.0f, 1.0f); break;
            case 1: a = vec3(0.0f, 0.0f, -1.0f); break;
            case 2: a = normalize(vec3(1e-4f * (uni(rng) - 0.5f), 1e-4f * (uni(rng) - 0.5f), -1.0f)); break;
            case 3: a = normalize(vec3(1e-4f * (uni(rng) - 0.5f), 1e-4f * (uni(rng) - 0.5f), 1.0f)); break;
            case 4: a = vec3(1.0f, 0.0f, 0.0f); break;
            default: break;
        }
        vec3 b = (i % 5 == 0) ? -a : randomDirection(rng);
        const float la = sharpness();
        const float lb = (i % 5 == 0) ? la : sharpness();
        vec3 w = randomDirection(rng);
        if (i % 3 == 0) w = normalize(a + (0.01f / std::sqrt(la)) * randomDirection(rng));  // near the axis
        if (i % 7 == 0) w = -a;
        vec2 u(uni(rng), uni(rng));
        if (i % 11 == 0) u = vec2(0.0f, 0.0f);
        if (i % 13 == 0) u = vec2(uMax, uMax);
        in[i].a = vec4(a, la);
        in[i].b = vec4(b, lb);
        in[i].w = vec4(w, -50.0f + 100.0f * uni(rng));
        in[i].u = vec4(u, -50.0f + 100.0f * uni(rng), 0.0f);
    }
    return in;
}

bool allFinite(const vec4& v) {
    return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z) && std::isfinite(v.w);
}

struct Worst {
    double error = 0.0;
    std::size_t index = 0;
    int component = 0;
};

// Largest |gpu - cpu| / max(|cpu|, floor[c]) over items and components c. A floor of 1 makes
// the comparison absolute for values of order 1 (unit vectors, logarithms, u coordinates);
// wrap[c] compares a [0,1) coordinate modulo 1 (the seam of phi).
void compare(const char* field, const std::vector<vec4>& gpu, const std::vector<vec4>& cpu, vec4 floor,
             double tolerance, bvec4 wrap = bvec4(false)) {
    Worst worst;
    for (std::size_t i = 0; i < gpu.size(); ++i)
        for (int c = 0; c < 4; ++c) {
            const double g = gpu[i][c], r = cpu[i][c];
            double d = std::abs(g - r);
            if (wrap[c]) d = std::min(d, 1.0 - d);
            const double e = d / std::max(std::abs(r), double(floor[c]));
            if (!(e <= worst.error)) worst = {e, i, c};
        }
    std::printf("  %-8s max relative difference %.3g (item %zu, component %d)\n", field, worst.error, worst.index,
                worst.component);
    EXPECT_LE(worst.error, tolerance) << field << " item " << worst.index << " component " << worst.component
                                      << ": gpu " << gpu[worst.index][worst.component] << " cpu "
                                      << cpu[worst.index][worst.component];
}

}  // namespace

TEST_F(GpuTest, LobeLibraryMatchesCpu) {
    const std::size_t n = 8192;
    std::vector<SgProbeIn> in = makeProbeInputs(n);
    gpu::Buffer inBuf = gpu::Buffer::storage(test::gpuContext(), std::span<const SgProbeIn>(in));
    gpu::Buffer outBuf(test::gpuContext(), n * sizeof(SgProbeOut), VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
    gpu::Kernel kernel(test::gpuContext(), "test_sg", spirv(kSpv_test_sg, sizeof(kSpv_test_sg)), 4);
    const std::uint32_t count = n;
    kernel.run({&inBuf, &outBuf}, gpu::groupsFor(n, 64), 1, 1, &count, 4);
    std::vector<SgProbeOut> gpuOut = outBuf.download<SgProbeOut>(n);

    std::vector<SgProbeOut> cpuOut(n);
    for (std::size_t i = 0; i < n; ++i) cpuOut[i] = runSgProbe(in[i], std::uint32_t(i));

    auto field = [&](const std::vector<SgProbeOut>& v, vec4 SgProbeOut::*member) {
        std::vector<vec4> f(v.size());
        for (std::size_t i = 0; i < v.size(); ++i) f[i] = v[i].*member;
        return f;
    };
    for (std::size_t i = 0; i < n; ++i) {
        for (vec4 SgProbeOut::*m : {&SgProbeOut::eval, &SgProbeOut::product, &SgProbeOut::misc, &SgProbeOut::sampled,
                                    &SgProbeOut::invert, &SgProbeOut::frameT, &SgProbeOut::frameB}) {
            ASSERT_TRUE(allFinite(gpuOut[i].*m)) << "GPU produced NaN/Inf for item " << i;
            ASSERT_TRUE(allFinite(cpuOut[i].*m)) << "CPU produced NaN/Inf for item " << i;
        }
        // Integer hashing is exact on both sides.
        ASSERT_EQ(gpuOut[i].rng, cpuOut[i].rng) << i;
    }
    // phi (u.y of sgInvert) is undefined on the axis and its antipode and ill-conditioned
    // near them (error ~ position error / sin theta): compare it only where sin theta > 1e-2.
    for (std::size_t i = 0; i < n; ++i) {
        const vec3 axis = vec3(in[i].a);
        const vec3 dirs[2] = {vec3(cpuOut[i].sampled), vec3(in[i].w)};
        for (int k = 0; k < 2; ++k)
            if (length(cross(axis, dirs[k])) < 1e-2f) gpuOut[i].invert[2 * k + 1] = cpuOut[i].invert[2 * k + 1] = 0.0f;
    }
    std::printf("GPU vs CPU on %zu probes (%s):\n", n, test::gpuContext().info().name.c_str());
    // Values built from exp/log: 1e-5 relative (lavapipe's exp/log differ from libm by a few
    // ulp). Unit vectors, logarithms and [0,1) coordinates: 1e-5 absolute (floor 1).
    const float rel = 1e-30f;
    compare("eval", field(gpuOut, &SgProbeOut::eval), field(cpuOut, &SgProbeOut::eval), vec4(rel, rel, rel, 1), 1e-5);
    compare("product", field(gpuOut, &SgProbeOut::product), field(cpuOut, &SgProbeOut::product), vec4(1, 1, 1, rel),
            1e-5);
    compare("misc", field(gpuOut, &SgProbeOut::misc), field(cpuOut, &SgProbeOut::misc), vec4(1, rel, rel, rel), 1e-5);
    compare("sample", field(gpuOut, &SgProbeOut::sampled), field(cpuOut, &SgProbeOut::sampled), vec4(1, 1, 1, rel),
            1e-5);
    compare("invert", field(gpuOut, &SgProbeOut::invert), field(cpuOut, &SgProbeOut::invert), vec4(1), 1e-5,
            bvec4(false, true, false, true));
    compare("frameT", field(gpuOut, &SgProbeOut::frameT), field(cpuOut, &SgProbeOut::frameT), vec4(1), 1e-5);
    compare("frameB", field(gpuOut, &SgProbeOut::frameB), field(cpuOut, &SgProbeOut::frameB), vec4(1), 1e-5);
}

TEST(Kernel, BindingsAreReadFromTheSpirv) {
    // A kernel's descriptor bindings come from its SPIR-V: a uniform texel buffer and a storage
    // buffer here, each render kernel's 13 in render_layout.glsl's numbering (the env texels a
    // uniform texel buffer, materials and env maps uniform buffers, the accumulation and the
    // progress storage buffers, the other tables storage texel buffers); malformed code and
    // resources of another set are refused, naming the kernel.
    using Bindings = std::vector<std::pair<std::uint32_t, VkDescriptorType>>;
    EXPECT_EQ(gpu::descriptorBindings("test_texel", spirv(kSpv_test_texel, sizeof(kSpv_test_texel))),
              (Bindings{{0, VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER}, {1, VK_DESCRIPTOR_TYPE_STORAGE_BUFFER}}));
    const Bindings render = gpu::descriptorBindings("render_mis", spirv(kSpv_render_mis, sizeof(kSpv_render_mis)));
    ASSERT_EQ(render.size(), kRenderBindings);
    for (const auto& [binding, type] : render) {
        const VkDescriptorType expected =
            binding == kBindEnvTexels                                ? VK_DESCRIPTOR_TYPE_UNIFORM_TEXEL_BUFFER
            : binding == kBindMaterials || binding == kBindEnvMaps   ? VK_DESCRIPTOR_TYPE_UNIFORM_BUFFER
            : binding == kBindAccum || binding == kBindProgress      ? VK_DESCRIPTOR_TYPE_STORAGE_BUFFER
                                                                     : VK_DESCRIPTOR_TYPE_STORAGE_TEXEL_BUFFER;
        EXPECT_EQ(type, expected) << "binding " << binding;
    }
    std::vector<std::uint32_t> cut(kSpv_test_texel, kSpv_test_texel + 40);
    EXPECT_THROW(
        {
            try {
                gpu::descriptorBindings("cut", cut);
            } catch (const std::runtime_error& e) {
                EXPECT_NE(std::string(e.what()).find("kernel cut: SPIR-V: truncated"), std::string::npos) << e.what();
                throw;
            }
        },
        std::runtime_error);
    EXPECT_THROW(gpu::descriptorBindings("words", std::vector<std::uint32_t>{1, 2, 3, 4, 5, 6}), std::runtime_error);
}
