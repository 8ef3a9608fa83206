#pragma once
// What every GPU test binary shares: one Vulkan context with validation on (creating a lavapipe
// device is cheap, compiling its pipelines is not), a fixture that fails any test during which
// the validation layer spoke, and a scratch folder. A missing device is a failure, not a skip.
#include <gtest/gtest.h>

#include <filesystem>

#include "file_util.h"
#include "gpu/context.h"

namespace srbf::test {

inline gpu::Context& gpuContext() {
    static gpu::Context ctx(gpu::ContextOptions{.validation = true, .device = ""});
    return ctx;
}

class GpuTest : public ::testing::Test {
protected:
    void SetUp() override { before_ = gpuContext().validationMessages(); }
    void TearDown() override {
        EXPECT_EQ(gpuContext().validationMessages(), before_) << "the validation layer reported problems (see stderr)";
    }
    std::uint32_t before_ = 0;
};

}  // namespace srbf::test
