#pragma once
// An offscreen RGBA8 + depth framebuffer, and pixel readback (rows top-down, RGBA).

#include <cstddef>
#include <cstdint>
#include <vector>

namespace corrode {

struct Image {
    int width = 0, height = 0;
    std::vector<uint8_t> rgba;  // width * height * 4, first row is the top of the picture
    const uint8_t* pixel(int x, int y) const { return &rgba[(size_t(y) * width + x) * 4]; }
};

class Framebuffer {
public:
    Framebuffer() = default;
    ~Framebuffer();
    Framebuffer(const Framebuffer&) = delete;
    Framebuffer& operator=(const Framebuffer&) = delete;

    bool create(int width, int height);  // false if the FBO is incomplete
    void bind() const;
    int width() const { return mWidth; }
    int height() const { return mHeight; }

private:
    void destroy();
    unsigned mFbo = 0, mColor = 0, mDepth = 0;
    int mWidth = 0, mHeight = 0;
};

// Reads the currently bound read framebuffer (a window's back buffer or an FBO).
Image readPixels(int width, int height);

}  // namespace corrode
