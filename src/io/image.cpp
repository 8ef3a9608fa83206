#include "io/image.h"

#include <algorithm>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <exception>
#include <fstream>
#include <limits>
#include <memory>
#include <string>

#include <ImfChannelList.h>
#include <ImfFrameBuffer.h>
#include <ImfHeader.h>
#include <ImfInputFile.h>
#include <ImfOutputFile.h>
#include <ImfPixelType.h>
#include <ImfStringAttribute.h>
#include <ImfVersion.h>

#include <stb_image.h>
#include <stb_image_write.h>

#include "io/atomic_file.h"
#include "io/files.h"
#include "lib/display.glsl"

namespace srbf::io {

namespace {

[[noreturn]] void fail(const std::filesystem::path& path, const std::string& what) {
    throw ImageError(path.string() + ": " + what);
}

// The EXR channels of Image::sums, in their order within a pixel.
std::vector<std::string> sumChannelNames() {
    std::vector<std::string> names;
    for (const char* c : {"R", "G", "B"})
        for (int k = 0; k < 4; ++k) names.push_back(std::string("srbf.sum.") + c + std::to_string(k));
    names.push_back("srbf.sum.dropped");
    return names;
}

enum class Format { Exr, Hdr };

// The format comes from the first bytes, never from the name: a text file called x.exr must
// be reported as "not an image", not fed to OpenEXR.
Format detectFormat(const std::filesystem::path& path) {
    std::error_code ec;
    if (!std::filesystem::exists(path, ec)) fail(path, "cannot open: no such file");
    if (std::filesystem::is_directory(path, ec)) fail(path, "cannot open: is a directory");
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, std::string("cannot open: ") + std::strerror(errno));
    char magic[16] = {};
    in.read(magic, sizeof magic);
    const std::streamsize n = in.gcount();
    if (n == 0) fail(path, "empty file (0 bytes)");
    if (n >= 4 && std::memcmp(magic, "\x76\x2f\x31\x01", 4) == 0) return Format::Exr;
    if (n >= 2 && magic[0] == '#' && magic[1] == '?') return Format::Hdr;
    fail(path, "not an OpenEXR or Radiance .hdr file (unrecognised magic number)");
}

std::string channelNames(const Imf::ChannelList& channels) {
    std::string s;
    for (auto it = channels.begin(); it != channels.end(); ++it) {
        if (!s.empty()) s += ", ";
        s += it.name();
    }
    return s.empty() ? "none" : s;
}

Image readExr(const std::filesystem::path& path) {
    try {
        Imf::InputFile file(path.c_str());
        const Imf::Header& header = file.header();
        const Imath::Box2i dw = header.dataWindow();
        const long long w = static_cast<long long>(dw.max.x) - dw.min.x + 1;
        const long long h = static_cast<long long>(dw.max.y) - dw.min.y + 1;
        if (w <= 0 || h <= 0) fail(path, "zero-size image");
        if (w * h > (1LL << 31)) fail(path, "image too large (" + std::to_string(w) + "x" + std::to_string(h) + ")");
        // Some OpenEXR versions read a truncated file without an exception and leave the
        // missing scanlines as they were: refuse it up front.
        if (!file.isComplete()) fail(path, "truncated or incomplete EXR (some scanlines or tiles are missing)");

        const Imf::ChannelList& channels = header.channels();
        const bool rgb = channels.findChannel("R") && channels.findChannel("G") && channels.findChannel("B");
        const bool grey = !rgb && channels.findChannel("Y");
        if (!rgb && !grey)
            fail(path, "no R, G, B or Y channels (channels: " + channelNames(channels) + ")");
        static const char* const kRgb[] = {"R", "G", "B"};
        static const char* const kGrey[] = {"Y"};
        for (int i = 0; i < (rgb ? 3 : 1); ++i) {
            const char* name = rgb ? kRgb[i] : kGrey[i];
            const Imf::Channel* c = channels.findChannel(name);
            if (c->xSampling != 1 || c->ySampling != 1)
                fail(path, std::string("channel ") + name + " is subsampled, which is not supported");
        }

        Image image(static_cast<int>(w), static_cast<int>(h));
        // A data window other than the display window: a crop of a larger image.
        const Imath::Box2i display = header.displayWindow();
        if (dw != display) {
            image.originX = dw.min.x - display.min.x;
            image.originY = dw.min.y - display.min.y;
            image.fullWidth = display.max.x - display.min.x + 1;
            image.fullHeight = display.max.y - display.min.y + 1;
        }
        const std::size_t xs = 3 * sizeof(float);
        const std::size_t ys = xs * static_cast<std::size_t>(w);
        Imf::FrameBuffer fb;
        // Slice::Make shifts the base pointer so that the data window's corner lands on rgb[0];
        // rows go by y, so row 0 is the top whatever the file's line order.
        if (rgb) {
            for (int c = 0; c < 3; ++c)
                fb.insert(c == 0 ? "R" : c == 1 ? "G" : "B",
                          Imf::Slice::Make(Imf::FLOAT, image.rgb.data() + c, dw, xs, ys));
        } else {
            fb.insert("Y", Imf::Slice::Make(Imf::FLOAT, image.rgb.data(), dw, xs, ys));
        }
        const std::vector<std::string> sumNames = sumChannelNames();
        bool hasSums = true;
        for (const std::string& n : sumNames) {
            const Imf::Channel* ch = channels.findChannel(n);
            hasSums = hasSums && ch && ch->type == Imf::UINT;
        }
        if (hasSums) {
            image.sums.assign(std::size_t(w) * std::size_t(h) * kSumWordsPerPixel, 0u);
            for (int c = 0; c < kSumWordsPerPixel; ++c)
                fb.insert(sumNames[std::size_t(c)],
                          Imf::Slice::Make(Imf::UINT, image.sums.data() + c, dw, kSumWordsPerPixel * sizeof(std::uint32_t),
                                           kSumWordsPerPixel * sizeof(std::uint32_t) * std::size_t(w)));
        }
        for (auto it = channels.begin(); it != channels.end(); ++it) {
            const std::string name = it.name();
            if (name.find('.') == std::string::npos || name.rfind("srbf.sum.", 0) == 0 || it.channel().type == Imf::UINT ||
                it.channel().xSampling != 1 || it.channel().ySampling != 1)
                continue;
            image.layers.emplace_back(name, std::vector<float>(std::size_t(w) * std::size_t(h), 0.0f));
        }
        for (auto& [name, values] : image.layers)
            fb.insert(name, Imf::Slice::Make(Imf::FLOAT, values.data(), dw, sizeof(float), sizeof(float) * std::size_t(w)));
        file.setFrameBuffer(fb);
        file.readPixels(dw.min.y, dw.max.y);
        if (grey) {
            for (std::size_t i = 0; i < image.rgb.size(); i += 3) image.rgb[i + 1] = image.rgb[i + 2] = image.rgb[i];
        }
        for (auto it = header.begin(); it != header.end(); ++it)
            if (const auto* s = dynamic_cast<const Imf::StringAttribute*>(&it.attribute());
                s && std::string(it.name()).rfind("srbf:", 0) == 0)
                image.metadata.emplace_back(it.name(), s->value());
        return image;
    } catch (const ImageError&) {
        throw;
    } catch (const std::exception& e) {  // Iex::BaseExc derives from std::exception
        fail(path, std::string("cannot read EXR: ") + e.what());
    }
}

// stb reads past the end of its input as zeros without saying so, and on a truncated
// run-length-encoded scanline it then spins for ever (a run count of 0 never advances). So feed
// it through callbacks: remember whether it asked for bytes after the end (a truncated file),
// and hand it '\n' bytes from there on, which end every header token and are a literal run
// of 10 in RLE data, so every decoding loop in stb finishes.
struct HdrSource {
    const unsigned char* data;
    std::size_t size;
    std::size_t pos = 0;
    bool overran = false;
};

int hdrRead(void* user, char* out, int n) {
    auto* s = static_cast<HdrSource*>(user);
    const std::size_t left = s->size - s->pos;
    if (left == 0) {
        s->overran = true;
        std::memset(out, '\n', static_cast<std::size_t>(std::max(n, 0)));
        return n;
    }
    const std::size_t k = std::min<std::size_t>(left, static_cast<std::size_t>(n));
    std::memcpy(out, s->data + s->pos, k);
    s->pos += k;
    return static_cast<int>(k);
}

void hdrSkip(void* user, int n) {
    auto* s = static_cast<HdrSource*>(user);
    if (n < 0) {
        s->pos -= std::min<std::size_t>(s->pos, static_cast<std::size_t>(-n));
        return;
    }
    if (static_cast<std::size_t>(n) > s->size - s->pos) {
        s->overran = true;
        s->pos = s->size;
    } else {
        s->pos += static_cast<std::size_t>(n);
    }
}

int hdrEof(void* user) {
    auto* s = static_cast<HdrSource*>(user);
    return s->pos >= s->size ? 1 : 0;
}

// stb_image's failure strings are terse ("unsupported format"): say what it checked.
std::string hdrProblem(const std::vector<unsigned char>& bytes, const char* stbReason) {
    const std::string reason = stbReason ? stbReason : "unknown error";
    auto startsWith = [&](const char* s) {
        const std::size_t n = std::strlen(s);
        return bytes.size() >= n && std::memcmp(bytes.data(), s, n) == 0;
    };
    if (!startsWith("#?RADIANCE\n") && !startsWith("#?RGBE\n"))
        return "signature is not #?RADIANCE or #?RGBE";
    if (reason == "unsupported format") return "header has no FORMAT=32-bit_rle_rgbe line (XYZE is not supported)";
    if (reason == "unsupported data layout")
        return "resolution line is not \"-Y <height> +X <width>\" (other orientations are not supported)";
    if (reason == "too large") return "image too large";
    return "corrupt pixel data (stb_image: " + reason + ")";
}

Image readHdr(const std::filesystem::path& path) {
    std::ifstream in(path, std::ios::binary);
    if (!in) fail(path, std::string("cannot open: ") + std::strerror(errno));
    std::vector<unsigned char> bytes((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
    if (in.bad()) fail(path, "read error");

    // stb_image's own checks accept only "#?RADIANCE" / "#?RGBE", FORMAT=32-bit_rle_rgbe and
    // the "-Y h +X w" layout (row 0 at the top); it does not flip unless asked to.
    stbi_set_flip_vertically_on_load_thread(0);
    HdrSource src{bytes.data(), bytes.size()};
    const stbi_io_callbacks io{hdrRead, hdrSkip, hdrEof};
    int w = 0, h = 0, comp = 0;
    std::unique_ptr<float, void (*)(void*)> data(stbi_loadf_from_callbacks(&io, &src, &w, &h, &comp, 3),
                                                 stbi_image_free);
    if (src.overran) fail(path, "truncated Radiance .hdr (the file ends early)");
    if (!data) fail(path, "bad Radiance .hdr: " + hdrProblem(bytes, stbi_failure_reason()));
    if (w <= 0 || h <= 0) fail(path, "zero-size image");
    Image image(w, h);
    std::memcpy(image.rgb.data(), data.get(), image.rgb.size() * sizeof(float));
    return image;
}

void applyPolicy(const std::filesystem::path& path, Image& image, TexelPolicy policy, TexelReport& r) {
    r = TexelReport{};
    bool anyFinite = false;
    long long firstBad = -1;
    float lo = std::numeric_limits<float>::infinity(), hi = -lo;
    long long firstHuge = -1;
    for (std::size_t i = 0; i < image.rgb.size(); ++i) {
        const float v = image.rgb[i];
        if (std::isnan(v)) {
            ++r.nan;
        } else if (std::isinf(v)) {
            ++r.inf;
        } else {
            if (std::abs(v) > kMaxInputValue && firstHuge < 0) firstHuge = static_cast<long long>(i);
            anyFinite = true;
            lo = std::min(lo, v);
            hi = std::max(hi, v);
            if (v < 0.0f) ++r.negative;
            continue;
        }
        if (firstBad < 0) firstBad = static_cast<long long>(i / 3);
    }
    if (anyFinite) {
        r.minValue = lo;
        r.maxValue = hi;
    }
    if (policy == TexelPolicy::Raw) return;
    if (r.nan + r.inf > 0) {
        const long long x = firstBad % image.width, y = firstBad / image.width;
        fail(path, std::to_string(r.nan + r.inf) + " non-finite values (" + std::to_string(r.nan) + " NaN, " +
                       std::to_string(r.inf) + " Inf), first at texel (" + std::to_string(x) + ", " +
                       std::to_string(y) + ")");
    }
    if (firstHuge >= 0) {
        const long long t = firstHuge / 3;
        char value[32];
        std::snprintf(value, sizeof(value), "%.4g", double(image.rgb[std::size_t(firstHuge)]));
        fail(path, "texel (" + std::to_string(t % image.width) + ", " + std::to_string(t / image.width) + ") is " +
                       value + ", beyond the largest value accepted (1e20: sums and ratios over the map must "
                       "stay within float range)");
    }
    if (r.negative > 0)
        for (float& v : image.rgb) v = std::max(v, 0.0f);
}

void checkImage(const std::filesystem::path& path, const Image& image) {
    if (image.width <= 0 || image.height <= 0) fail(path, "cannot write a zero-size image");
    if (image.rgb.size() != std::size_t(image.width) * std::size_t(image.height) * 3)
        fail(path, "cannot write: pixel buffer does not match " + std::to_string(image.width) + "x" +
                       std::to_string(image.height) + " RGB");
}

std::uint8_t srgbByte(float linear) { return static_cast<std::uint8_t>(std::lround(srgbEncode(linear) * 255.0f)); }

}  // namespace

Image readImage(const std::filesystem::path& path, TexelPolicy policy, TexelReport* report) {
    if (const std::string problem = inputFileProblem(path); !problem.empty()) fail(path, problem);
    Image image = detectFormat(path) == Format::Exr ? readExr(path) : readHdr(path);
    TexelReport local;
    applyPolicy(path, image, policy, report ? *report : local);
    return image;
}

void writeExr(const std::filesystem::path& path, const Image& image) {
    checkImage(path, image);
    if (!image.sums.empty() && image.sums.size() != std::size_t(image.width) * std::size_t(image.height) * kSumWordsPerPixel)
        fail(path, "cannot write: the accumulation does not match the image's size");
    for (const auto& [name, values] : image.layers)
        if (values.size() != std::size_t(image.width) * std::size_t(image.height) || name.find('.') == std::string::npos ||
            name == "R" || name == "G" || name == "B" || name.rfind("srbf.sum.", 0) == 0)
            fail(path, "cannot write: channel " + name + " is not a layer.channel of the image's size");
    try {
        writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
            // A crop: its pixels as the data window within the whole image's display window.
            const bool crop = image.fullWidth > 0 && image.fullHeight > 0;
            const Imath::Box2i data(Imath::V2i(image.originX, image.originY),
                                    Imath::V2i(image.originX + image.width - 1, image.originY + image.height - 1));
            const Imath::Box2i display = crop ? Imath::Box2i(Imath::V2i(0, 0), Imath::V2i(image.fullWidth - 1, image.fullHeight - 1)) : data;
            Imf::Header header(display, data);
            header.compression() = Imf::ZIP_COMPRESSION;
            const std::vector<std::string> sumNames = sumChannelNames();
            for (const char* c : {"R", "G", "B"}) header.channels().insert(c, Imf::Channel(Imf::FLOAT));
            if (!image.sums.empty())
                for (const std::string& c : sumNames) header.channels().insert(c, Imf::Channel(Imf::UINT));
            for (const auto& [name, values] : image.layers) header.channels().insert(name, Imf::Channel(Imf::FLOAT));
            for (const auto& [name, value] : image.metadata) header.insert(name, Imf::StringAttribute(value));
            Imf::OutputFile file(tmp.c_str(), header);
            Imf::FrameBuffer fb;
            // Slice::Make places the data window's corner on element 0 (as readImage reads it).
            const std::size_t xs = 3 * sizeof(float), ys = xs * std::size_t(image.width);
            for (int c = 0; c < 3; ++c)
                fb.insert(c == 0 ? "R" : c == 1 ? "G" : "B", Imf::Slice::Make(Imf::FLOAT, image.rgb.data() + c, data, xs, ys));
            const std::size_t sx = kSumWordsPerPixel * sizeof(std::uint32_t);
            if (!image.sums.empty())
                for (int c = 0; c < kSumWordsPerPixel; ++c)
                    fb.insert(sumNames[std::size_t(c)],
                              Imf::Slice::Make(Imf::UINT, image.sums.data() + c, data, sx, sx * std::size_t(image.width)));
            for (const auto& [name, values] : image.layers)
                fb.insert(name, Imf::Slice::Make(Imf::FLOAT, values.data(), data, sizeof(float), sizeof(float) * std::size_t(image.width)));
            file.setFrameBuffer(fb);
            file.writePixels(image.height);
        });
    } catch (const ImageError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, std::string("cannot write EXR: ") + e.what());
    }
}

void writePngPreview(const std::filesystem::path& path, const Image& image, float exposure) {
    checkImage(path, image);
    const float scale = std::exp2(exposure);
    const std::size_t n = std::size_t(image.width) * std::size_t(image.height);
    std::vector<std::uint8_t> bytes(n * 3);
    for (std::size_t i = 0; i < n; ++i) {
        const float* t = &image.rgb[i * 3];
        const bool finite = std::isfinite(t[0]) && std::isfinite(t[1]) && std::isfinite(t[2]);
        for (int c = 0; c < 3; ++c)
            bytes[i * 3 + c] = finite ? srgbByte(t[c] * scale) : (c == 1 ? 0 : 255);  // magenta
    }
    try {
        writeFileAtomically(path, [&](const std::filesystem::path& tmp) {
            // Encoded in memory and written here, since stbi_write_png ignores write errors
            // (a full disk gave a truncated PNG reported as written).
            std::string png;
            auto append = [](void* ctx, void* data, int size) {
                static_cast<std::string*>(ctx)->append(static_cast<const char*>(data), std::size_t(size));
            };
            if (!stbi_write_png_to_func(append, &png, image.width, image.height, 3, bytes.data(), image.width * 3))
                throw ImageError(path.string() + ": cannot encode PNG");
            std::ofstream out(tmp, std::ios::binary);
            out.write(png.data(), std::streamsize(png.size()));
            out.close();
            if (!out) throw ImageError(path.string() + ": cannot write PNG (disk full or not writable?)");
        });
    } catch (const ImageError&) {
        throw;
    } catch (const std::exception& e) {
        fail(path, std::string("cannot write PNG: ") + e.what());
    }
}

}  // namespace srbf::io
