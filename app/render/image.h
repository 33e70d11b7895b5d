#pragma once
// PNG output through stb_image_write, written to a temporary name and renamed.

#include <string>

#include "render/framebuffer.h"

namespace corrode {

// Returns an empty string on success, else a message naming the path.
std::string writePng(const std::string& path, const Image& image);
// "corrode-YYYYmmdd-HHMMSS-mmm.png" for screenshots.
std::string timestampedName(const std::string& prefix);

}  // namespace corrode
