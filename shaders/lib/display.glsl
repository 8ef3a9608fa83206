// Turning accumulated radiance into 8-bit display pixels: the PNG preview (src/io/image.cpp)
// and the interactive preview's kernel (shaders/preview_display.comp) share these formulas.
#ifndef SRBF_DISPLAY_GLSL
#define SRBF_DISPLAY_GLSL
#include "common.glsl"

SRBF_BEGIN

// The sRGB transfer function (IEC 61966-2-1) of a linear value, clamped to [0, 1] first.
SRBF_FN float srgbEncode(float linear) {
    float v = clamp(linear, 0.0f, 1.0f);
    return v <= 0.0031308f ? 12.92f * v : 1.055f * pow(v, 1.0f / 2.4f) - 0.055f;
}

// Its inverse: the linear value that srgbEncode takes to `encoded` in [0, 1].
SRBF_FN float srgbDecode(float encoded) {
    float v = clamp(encoded, 0.0f, 1.0f);
    return v <= 0.04045f ? v / 12.92f : pow((v + 0.055f) / 1.055f, 2.4f);
}

const uint kDisplayGroupSize = 8u;      // workgroups of 8 x 8 target pixels
const uint kDisplayOrderRgba = 0u;      // bytes R, G, B, A in memory (R8G8B8A8, A8B8G8R8_PACK32)
const uint kDisplayOrderBgra = 1u;      // bytes B, G, R, A in memory (B8G8R8A8)
const uint kDisplayBackground = 0xff202020u;  // opaque dark grey around the letterboxed image

struct DisplayPush {
    uvec4 source;    // accumulated image width, height; unused, unused
    uvec4 target;    // target (swapchain) width, height, kDisplayOrder*, unused
    uvec4 viewport;  // where the image lands in the target: x, y, width, height
    vec4 scale;      // x: factor from accumulated sums to radiance (2^exposure / samples)
};

// The largest rectangle of the source's aspect ratio centred in the target.
SRBF_FN uvec4 letterbox(uvec2 source, uvec2 target) {
    // In 32-bit integers (exact): every extent is below 2^16, far above any device's limit.
    uint w = target.x, h = target.y;
    if (target.x * source.y > target.y * source.x)
        w = (target.y * source.x) / source.y;
    else
        h = (target.x * source.y) / source.x;
    w = max(w, 1u);
    h = max(h, 1u);
    return uvec4((target.x - w) / 2u, (target.y - h) / 2u, w, h);
}

// The source pixel shown at target pixel `t` (nearest), or false outside the viewport.
SRBF_FN bool displaySource(DisplayPush pc, uvec2 t, OUT(uvec2) s) {
    s = uvec2(0u);
    if (t.x < pc.viewport.x || t.y < pc.viewport.y || t.x >= pc.viewport.x + pc.viewport.z ||
        t.y >= pc.viewport.y + pc.viewport.w)
        return false;
    uvec2 local = t - uvec2(pc.viewport.x, pc.viewport.y);
    s.x = min((local.x * pc.source.x) / pc.viewport.z, pc.source.x - 1u);
    s.y = min((local.y * pc.source.y) / pc.viewport.w, pc.source.y - 1u);
    return true;
}

// Radiance to an opaque 8-bit sRGB pixel in the given byte order; NaN/Inf show as magenta
// (as in the PNG preview).
SRBF_FN uint displayPixel(vec3 radiance, uint order) {
    bool finite = !(any(isnan(radiance)) || any(isinf(radiance)));
    uint r = 255u, g = 0u, b = 255u;
    if (finite) {
        r = uint(srgbEncode(radiance.x) * 255.0f + 0.5f);
        g = uint(srgbEncode(radiance.y) * 255.0f + 0.5f);
        b = uint(srgbEncode(radiance.z) * 255.0f + 0.5f);
    }
    if (order == kDisplayOrderBgra) return b | (g << 8u) | (r << 16u) | (255u << 24u);
    return r | (g << 8u) | (b << 16u) | (255u << 24u);
}

SRBF_END

#endif
