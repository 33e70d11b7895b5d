#include "render/gl_context_egl.h"

#include <glad/gl.h>
// glad first: it refuses to follow GL/gl.h.
#include <EGL/egl.h>
#include <EGL/eglext.h>

#include <cstdio>

namespace corrode {
namespace {

std::string eglError(const char* what) {
    char buf[96];
    std::snprintf(buf, sizeof buf, "%s failed (EGL error 0x%04x)", what, eglGetError());
    return buf;
}

}  // namespace

EglContext::~EglContext() {
    if (mDisplay) {
        eglMakeCurrent(mDisplay, EGL_NO_SURFACE, EGL_NO_SURFACE, EGL_NO_CONTEXT);
        if (mContext) eglDestroyContext(mDisplay, mContext);
        eglTerminate(mDisplay);
    }
}

std::string EglContext::create() {
    EGLDisplay dpy =
        eglGetPlatformDisplay(EGL_PLATFORM_SURFACELESS_MESA, EGL_DEFAULT_DISPLAY, nullptr);
    if (dpy == EGL_NO_DISPLAY) return eglError("eglGetPlatformDisplay(surfaceless)");
    EGLint major = 0, minor = 0;
    if (!eglInitialize(dpy, &major, &minor)) return eglError("eglInitialize");
    mDisplay = dpy;

    const EGLint cfgAttr[] = {EGL_SURFACE_TYPE, 0, EGL_RENDERABLE_TYPE, EGL_OPENGL_BIT,
                              EGL_RED_SIZE, 8, EGL_GREEN_SIZE, 8, EGL_BLUE_SIZE, 8,
                              EGL_ALPHA_SIZE, 8, EGL_DEPTH_SIZE, 24, EGL_NONE};
    EGLConfig cfg = nullptr;
    EGLint n = 0;
    if (!eglChooseConfig(dpy, cfgAttr, &cfg, 1, &n) || n < 1) return eglError("eglChooseConfig");
    if (!eglBindAPI(EGL_OPENGL_API)) return eglError("eglBindAPI(OpenGL)");
    const EGLint ctxAttr[] = {EGL_CONTEXT_MAJOR_VERSION, 4, EGL_CONTEXT_MINOR_VERSION, 5,
                              EGL_CONTEXT_OPENGL_PROFILE_MASK,
                              EGL_CONTEXT_OPENGL_CORE_PROFILE_BIT, EGL_NONE};
    EGLContext ctx = eglCreateContext(dpy, cfg, EGL_NO_CONTEXT, ctxAttr);
    if (ctx == EGL_NO_CONTEXT) return eglError("eglCreateContext(GL 4.5 core)");
    mContext = ctx;
    if (!eglMakeCurrent(dpy, EGL_NO_SURFACE, EGL_NO_SURFACE, ctx)) return eglError("eglMakeCurrent");
    const int version = gladLoadGL(eglGetProcAddress);
    if (version == 0) return "gladLoadGL failed: no GL entry points";
    if (GLAD_VERSION_MAJOR(version) * 10 + GLAD_VERSION_MINOR(version) < 45)
        return "OpenGL 4.5 core is required, got " + std::to_string(GLAD_VERSION_MAJOR(version)) +
               "." + std::to_string(GLAD_VERSION_MINOR(version));
    return {};
}

std::string EglContext::renderer() const {
    const GLubyte* s = glGetString(GL_RENDERER);
    return s ? reinterpret_cast<const char*>(s) : "";
}

}  // namespace corrode
