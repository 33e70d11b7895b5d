#include "render/framebuffer.h"

#include <glad/gl.h>

#include <cstring>

namespace corrode {

Framebuffer::~Framebuffer() { destroy(); }

void Framebuffer::destroy() {
    if (mFbo) glDeleteFramebuffers(1, &mFbo);
    if (mColor) glDeleteRenderbuffers(1, &mColor);
    if (mDepth) glDeleteRenderbuffers(1, &mDepth);
    mFbo = mColor = mDepth = 0;
}

bool Framebuffer::create(int width, int height) {
    destroy();
    mWidth = width;
    mHeight = height;
    glCreateRenderbuffers(1, &mColor);
    glNamedRenderbufferStorage(mColor, GL_RGBA8, width, height);
    glCreateRenderbuffers(1, &mDepth);
    glNamedRenderbufferStorage(mDepth, GL_DEPTH24_STENCIL8, width, height);
    glCreateFramebuffers(1, &mFbo);
    glNamedFramebufferRenderbuffer(mFbo, GL_COLOR_ATTACHMENT0, GL_RENDERBUFFER, mColor);
    glNamedFramebufferRenderbuffer(mFbo, GL_DEPTH_STENCIL_ATTACHMENT, GL_RENDERBUFFER, mDepth);
    return glCheckNamedFramebufferStatus(mFbo, GL_FRAMEBUFFER) == GL_FRAMEBUFFER_COMPLETE;
}

void Framebuffer::bind() const {
    glBindFramebuffer(GL_FRAMEBUFFER, mFbo);
    glViewport(0, 0, mWidth, mHeight);
}

Image readPixels(int width, int height) {
    Image img;
    img.width = width;
    img.height = height;
    img.rgba.resize(size_t(width) * height * 4);
    std::vector<uint8_t> raw(img.rgba.size());
    glPixelStorei(GL_PACK_ALIGNMENT, 1);
    glReadPixels(0, 0, width, height, GL_RGBA, GL_UNSIGNED_BYTE, raw.data());
    const size_t row = size_t(width) * 4;
    for (int y = 0; y < height; ++y)  // GL rows are bottom-up
        std::memcpy(&img.rgba[size_t(y) * row], &raw[size_t(height - 1 - y) * row], row);
    return img;
}

}  // namespace corrode
