#include "render/image.h"

#include <chrono>
#include <cstdio>
#include <ctime>

#define STB_IMAGE_WRITE_IMPLEMENTATION
#pragma GCC diagnostic push
#pragma GCC diagnostic ignored "-Wmissing-field-initializers"
#include <stb_image_write.h>
#pragma GCC diagnostic pop

namespace corrode {

std::string writePng(const std::string& path, const Image& image) {
    if (image.width <= 0 || image.height <= 0) return "cannot write empty image to " + path;
    const std::string tmp = path + ".tmp";
    if (!stbi_write_png(tmp.c_str(), image.width, image.height, 4, image.rgba.data(),
                        image.width * 4)) {
        std::remove(tmp.c_str());
        return "cannot write PNG " + path;
    }
    if (std::rename(tmp.c_str(), path.c_str()) != 0) return "cannot rename " + tmp + " to " + path;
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
