// `srbf preview`: the display kernel against the shared formulas on the CPU (no display
// needed), the one-line failure without a display, and, where a display or xvfb-run exists,
// a few presented frames under the validation layer.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdlib>
#include <filesystem>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "cli_util.h"
#include "gpu/buffer.h"
#include "gpu_test_util.h"
#include "preview/display.h"

namespace fs = std::filesystem;
using srbf::test::Result;
using srbf::test::runSrbf;
using srbf::test::scratch;

namespace {

class PreviewDisplay : public srbf::test::GpuTest {};

std::uint8_t channel(std::uint32_t pixel, int byte) { return std::uint8_t(pixel >> (8 * byte)); }

TEST(PreviewDisplayMath, LetterboxAndPixels) {
    // Same aspect fills the target; wider and taller sources are centred.
    EXPECT_EQ(srbf::letterbox(glm::uvec2(64, 64), glm::uvec2(512, 512)), glm::uvec4(0, 0, 512, 512));
    EXPECT_EQ(srbf::letterbox(glm::uvec2(64, 32), glm::uvec2(100, 100)), glm::uvec4(0, 25, 100, 50));
    EXPECT_EQ(srbf::letterbox(glm::uvec2(64, 64), glm::uvec2(700, 400)), glm::uvec4(150, 0, 400, 400));
    EXPECT_EQ(srbf::letterbox(glm::uvec2(1000, 1), glm::uvec2(10, 10)), glm::uvec4(0, 4, 10, 1));  // at least 1 row

    using srbf::displayPixel;
    const float inf = std::numeric_limits<float>::infinity(), nan = std::numeric_limits<float>::quiet_NaN();
    // sRGB(0.18) = 0.4614 -> 118; clamped below 0 and above 1; opaque.
    EXPECT_EQ(displayPixel(glm::vec3(0.18f, 0.0f, 2.0f), srbf::kDisplayOrderRgba), 0xffff0076u);
    EXPECT_EQ(displayPixel(glm::vec3(0.18f, -1.0f, 1.0f), srbf::kDisplayOrderBgra), 0xff7600ffu);
    EXPECT_EQ(displayPixel(glm::vec3(nan, 0.5f, 0.5f), srbf::kDisplayOrderRgba), 0xffff00ffu);  // magenta
    EXPECT_EQ(displayPixel(glm::vec3(0.5f, inf, 0.5f), srbf::kDisplayOrderBgra), 0xffff00ffu);
}

TEST_F(PreviewDisplay, KernelMatchesSharedFormulas) {
    srbf::gpu::Context& ctx = srbf::test::gpuContext();
    srbf::preview::Display display(ctx);
    const std::uint32_t sw = 24, sh = 16;
    std::vector<glm::vec4> sums(sw * sh);
    std::mt19937 rng(7);
    std::uniform_real_distribution<float> u(-0.5f, 6.0f);
    for (glm::vec4& s : sums) s = glm::vec4(u(rng), u(rng), u(rng), 0.0f);
    sums[5].x = std::numeric_limits<float>::quiet_NaN();
    sums[17].z = std::numeric_limits<float>::infinity();
    srbf::gpu::Buffer accum = srbf::gpu::Buffer::storage(ctx, std::span<const glm::vec4>(sums));

    struct Case {
        std::uint32_t w, h, order;
    };
    for (const Case c : {Case{24, 16, srbf::kDisplayOrderBgra}, Case{100, 40, srbf::kDisplayOrderRgba},
                         Case{31, 77, srbf::kDisplayOrderBgra}, Case{7, 5, srbf::kDisplayOrderRgba}}) {
        SCOPED_TRACE(std::to_string(c.w) + "x" + std::to_string(c.h));
        const float scale = 0.25f;
        const srbf::DisplayPush pc = srbf::preview::makeDisplayPush(sw, sh, c.w, c.h, c.order, scale);
        srbf::gpu::Buffer pixels(ctx, VkDeviceSize(c.w) * c.h * 4, VK_BUFFER_USAGE_STORAGE_BUFFER_BIT);
        ctx.submit([&](VkCommandBuffer cmd) { display.record(cmd, accum, pixels, pc); });
        const std::vector<std::uint32_t> got = pixels.download<std::uint32_t>(std::size_t(c.w) * c.h);
        int inside = 0;
        for (std::uint32_t y = 0; y < c.h; ++y)
            for (std::uint32_t x = 0; x < c.w; ++x) {
                const std::uint32_t g = got[y * c.w + x];
                glm::uvec2 s;
                if (!srbf::displaySource(pc, glm::uvec2(x, y), s)) {
                    ASSERT_EQ(g, srbf::kDisplayBackground) << x << "," << y;
                    continue;
                }
                ++inside;
                const std::uint32_t want = srbf::displayPixel(glm::vec3(sums[s.y * sw + s.x]) * scale, c.order);
                // lavapipe's pow differs from libm by a few ulp: a byte may round the other way.
                for (int b = 0; b < 4; ++b)
                    ASSERT_NEAR(int(channel(g, b)), int(channel(want, b)), 1) << x << "," << y << " byte " << b;
            }
        EXPECT_EQ(inside, int(pc.viewport.z * pc.viewport.w));
    }
}

fs::path scene() { return fs::path(SRBF_SCENES) / "test_small.json"; }

bool onPath(const char* tool) {
    return std::system((std::string("command -v ") + tool + " >/dev/null 2>&1").c_str()) == 0;
}

TEST(PreviewCli, FailsInOneLineWithoutDisplay) {
    const fs::path dir = scratch();
    const Result r =
        runSrbf({"preview", scene().string(), "--frames", "1"}, dir, "env -u DISPLAY -u WAYLAND_DISPLAY");
    EXPECT_EQ(r.rc, 1) << r.err;
    EXPECT_EQ(r.err.rfind("srbf: error: ", 0), 0u) << r.err;
    EXPECT_EQ(r.err.find('\n'), r.err.size() - 1) << "not one line: " << r.err;
#if SRBF_HAVE_GLFW
    EXPECT_NE(r.err.find("needs a display"), std::string::npos) << r.err;
#else
    EXPECT_NE(r.err.find("without GLFW"), std::string::npos) << r.err;
#endif
    EXPECT_TRUE(r.out.empty()) << r.out;  // failed before loading the scene
}

// Runs the preview where it can be shown: on the display there is, else on a virtual one.
TEST(PreviewCli, PresentsFramesWithoutValidationMessages) {
#if !SRBF_HAVE_GLFW
    GTEST_SKIP() << "built without GLFW";
#else
    const bool display = (std::getenv("DISPLAY") && *std::getenv("DISPLAY")) ||
                         (std::getenv("WAYLAND_DISPLAY") && *std::getenv("WAYLAND_DISPLAY"));
    if (!display && !onPath("xvfb-run")) GTEST_SKIP() << "no display, and no xvfb-run to make one";
    const std::string prefix = display ? "" : "xvfb-run -a";
    const fs::path dir = scratch();
    const Result r = runSrbf({"preview", scene().string(), "--frames", "5", "--spp-per-frame", "2", "--validate"},
                             dir, prefix);
    ASSERT_EQ(r.rc, 0) << r.err;
    EXPECT_NE(r.out.find("preview: 5 frames, 10 spp"), std::string::npos) << r.out;
    EXPECT_EQ(r.err.find("vulkan"), std::string::npos) << r.err;

    // An AOV is rendered once and shown every frame; --spp caps the accumulation.
    const Result aov = runSrbf({"preview", scene().string(), "--aov", "normal", "--frames", "3", "--validate"}, dir,
                               prefix);
    ASSERT_EQ(aov.rc, 0) << aov.err;
    EXPECT_NE(aov.out.find("preview: 3 frames, 1 spp"), std::string::npos) << aov.out;
    const Result capped = runSrbf(
        {"preview", scene().string(), "--spp", "3", "--spp-per-frame", "2", "--frames", "4", "--validate"}, dir, prefix);
    ASSERT_EQ(capped.rc, 0) << capped.err;
    EXPECT_NE(capped.out.find("preview: 4 frames, 3 spp"), std::string::npos) << capped.out;
#endif
}

}  // namespace
