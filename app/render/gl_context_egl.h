#pragma once
// An OpenGL 4.5 core context on EGL's surfaceless platform (Mesa): no X server, no window.
// Rendering goes to framebuffer objects. Shared by the render tests and the headless runner.

#include <string>

namespace corrode {

class EglContext {
public:
    EglContext() = default;
    ~EglContext();
    EglContext(const EglContext&) = delete;
    EglContext& operator=(const EglContext&) = delete;

    // Creates the context, makes it current and loads GL with glad. Returns an empty string on
    // success, else what failed (with the EGL error code).
    std::string create();
    bool valid() const { return mContext != nullptr; }
    std::string renderer() const;  // GL_RENDERER

private:
    void* mDisplay = nullptr;
    void* mContext = nullptr;
};

}  // namespace corrode
