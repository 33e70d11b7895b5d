#include "render/image.h"

#include <cerrno>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <vector>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb_image_write.h>
#pragma GCC diagnostic pop

namespace corrode {

std::string writePng(const std::string& path, const Image& image) {
    if (image.width <= 0 || image.height <= 0) return "cannot write empty image to " + path;
    // Encoded in memory, then written with every write checked: stbi_write_png does not check
    // its fwrite, so a full disk left a truncated PNG under the final name (issue 28).
    std::vector<unsigned char> png;
    auto collect = [](void* context, void* data, int size) {
        auto* out = static_cast<std::vector<unsigned char>*>(context);
        out->insert(out->end(), static_cast<unsigned char*>(data), static_cast<unsigned char*>(data) + size);
    };
    if (!stbi_write_png_to_func(collect, &png, image.width, image.height, 4, image.rgba.data(), image.width * 4) ||
        png.empty())
        return "cannot encode PNG " + path;
    const std::string tmp = path + ".tmp";
    FILE* f = std::fopen(tmp.c_str(), "wb");
    if (!f) return "cannot write PNG " + path + ": cannot create " + tmp + ": " + std::strerror(errno);
    const bool wrote = std::fwrite(png.data(), 1, png.size(), f) == png.size();
    const int err = errno;
    const bool closed = std::fclose(f) == 0;
    if (!wrote || !closed) {
        const int e = !wrote ? err : errno;
        std::remove(tmp.c_str());
        return "cannot write PNG " + path + ": " + std::strerror(e);
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) {
        const int e = errno;
        std::remove(tmp.c_str());
        return "cannot rename " + tmp + " to " + path + ": " + std::strerror(e);
    }
    return {};
}

std::string timestampedName(const std::string& prefix) {
    const auto now = std::chrono::system_clock::now();
    const std::time_t t = std::chrono::system_clock::to_time_t(now);
    const int ms = int(std::chrono::duration_cast<std::chrono::milliseconds>(now.time_since_epoch()).count() % 1000);
    std::tm tm{};
    localtime_r(&t, &tm);
    char buf[64];
    std::strftime(buf, sizeof buf, "%Y%m%d-%H%M%S", &tm);
    char out[128];
    std::snprintf(out, sizeof out, "%s-%s-%03d.png", prefix.c_str(), buf, ms);
    return out;
}

}  // namespace corrode
