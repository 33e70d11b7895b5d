// Render tests: known scenes drawn offscreen (EGL surfaceless, Mesa llvmpipe) with assertions on
// the pixels.
#include <gtest/gtest.h>

#include <glad/gl.h>
#include <imgui.h>
#include <imgui_impl_opengl3.h>
#include <unistd.h>

#include <cmath>
#include <memory>

#include "render/camera.h"
#include "render/framebuffer.h"
#include "render/gl_context_egl.h"
#include "render/renderer.h"
#include "ui/panels.h"

namespace corrode {
namespace {

constexpr int kW = 256, kH = 192;

class RenderTest : public ::testing::Test {
protected:
    static void SetUpTestSuite() {
        sContext = std::make_unique<EglContext>();
        sError = sContext->create();
    }
    static void TearDownTestSuite() { sContext.reset(); }
    void SetUp() override {
        ASSERT_TRUE(sError.empty()) << sError;
        ASSERT_TRUE(mFbo.create(kW, kH));
        mFbo.bind();
        ASSERT_TRUE(mRenderer.init().empty());
    }

    static World sphereAt(const Vec3& p) {
        World w;
        BodyDef b;
        b.shape = sphere(0.3f);
        b.resolution = 32;
        b.pose.translation = p;
        b.color = Vec3(0.9f, 0.2f, 0.2f);
        EXPECT_EQ(w.addBody(b), "");
        return w;
    }
    // Pixel (x right, y down) where a world point lands.
    static glm::ivec2 project(const OrbitCamera& cam, const Vec3& p) {
        const glm::vec4 c = cam.projection(float(kW) / kH) * cam.view() * glm::vec4(p, 1.0f);
        const glm::vec2 ndc = glm::vec2(c) / c.w;
        return glm::ivec2(int((ndc.x * 0.5f + 0.5f) * kW), int((0.5f - ndc.y * 0.5f) * kH));
    }
    static bool isBackground(const Image& img, int x, int y, const glm::vec3& bg) {
        const uint8_t* p = img.pixel(x, y);
        for (int c = 0; c < 3; ++c)
            if (std::abs(int(p[c]) - int(std::lround(bg[c] * 255.0f))) > 1) return false;
        return true;
    }

    static std::unique_ptr<EglContext> sContext;
    static std::string sError;
    Framebuffer mFbo;
    Renderer mRenderer;
};
std::unique_ptr<EglContext> RenderTest::sContext;
std::string RenderTest::sError;

TEST_F(RenderTest, ContextIsCoreProfile45) {
    GLint major = 0, minor = 0, mask = 0;
    glGetIntegerv(GL_MAJOR_VERSION, &major);
    glGetIntegerv(GL_MINOR_VERSION, &minor);
    glGetIntegerv(GL_CONTEXT_PROFILE_MASK, &mask);
    EXPECT_GE(major * 10 + minor, 45);
    EXPECT_TRUE(mask & GL_CONTEXT_CORE_PROFILE_BIT);
}

TEST_F(RenderTest, EmptySceneIsAllBackground) {
    mRenderer.settings.drawGround = false;
    World empty;
    const OrbitCamera cam = OrbitCamera::lookAt(Vec3(0, 0, 3), Vec3(0), 0.8f);
    mRenderer.render(empty, cam, kW, kH);
    const Image img = readPixels(kW, kH);
    for (int y = 0; y < kH; y += 7)
        for (int x = 0; x < kW; x += 7)
            ASSERT_TRUE(isBackground(img, x, y, mRenderer.settings.background)) << x << "," << y;
}

TEST_F(RenderTest, ObjectIsWhereTheCameraPutsIt) {
    mRenderer.settings.drawGround = false;
    const OrbitCamera cam = OrbitCamera::lookAt(Vec3(0, 0, 3), Vec3(0), 0.8f);
    for (const Vec3 p : {Vec3(0.0f), Vec3(0.7f, 0.0f, 0.0f), Vec3(-0.5f, 0.4f, 0.0f)}) {
        const World w = sphereAt(p);
        mRenderer.render(w, cam, kW, kH);
        const Image img = readPixels(kW, kH);
        const glm::ivec2 c = project(cam, p);
        ASSERT_TRUE(c.x >= 0 && c.x < kW && c.y >= 0 && c.y < kH);
        const uint8_t* px = img.pixel(c.x, c.y);
        EXPECT_FALSE(isBackground(img, c.x, c.y, mRenderer.settings.background)) << "sphere at " << p.x;
        EXPECT_GT(px[0], px[1] + 40) << "the sphere is red";
        // A point the sphere (radius 0.3) cannot cover: 0.6 m beside it.
        const glm::ivec2 off = project(cam, p + Vec3(0.0f, -0.6f, 0.0f));
        if (off.y < kH) {
            EXPECT_TRUE(isBackground(img, off.x, off.y, mRenderer.settings.background));
        }
    }
}

TEST_F(RenderTest, LightingShadesTheLitSideBrighter) {
    mRenderer.settings.drawGround = false;
    mRenderer.settings.lightDir = Vec3(1, 0, 0);
    const OrbitCamera cam = OrbitCamera::lookAt(Vec3(0, 0, 3), Vec3(0), 0.8f);
    mRenderer.render(sphereAt(Vec3(0)), cam, kW, kH);
    const Image img = readPixels(kW, kH);
    const glm::ivec2 right = project(cam, Vec3(0.2f, 0, 0.2f));
    const glm::ivec2 left = project(cam, Vec3(-0.2f, 0, 0.2f));
    EXPECT_GT(int(img.pixel(right.x, right.y)[0]), int(img.pixel(left.x, left.y)[0]) + 30);
}

TEST_F(RenderTest, GroundPlaneIsDrawnBelowTheHorizon) {
    const OrbitCamera cam = OrbitCamera::lookAt(Vec3(0, 1.5f, 3), Vec3(0), 0.8f);
    World empty;
    mRenderer.render(empty, cam, kW, kH);
    const Image img = readPixels(kW, kH);
    const glm::ivec2 g = project(cam, Vec3(0, 0, 0.5f));
    EXPECT_FALSE(isBackground(img, g.x, g.y, mRenderer.settings.background));
    EXPECT_TRUE(isBackground(img, kW / 2, 2, mRenderer.settings.background));  // sky
}

TEST_F(RenderTest, ShadersAreFoundFromAnotherWorkingDirectory) {
    char cwd[4096];
    ASSERT_NE(getcwd(cwd, sizeof cwd), nullptr);
    ASSERT_EQ(chdir("/"), 0);
    Renderer other;
    const std::string err = other.init();
    ASSERT_EQ(chdir(cwd), 0);
    EXPECT_TRUE(err.empty()) << err;
}

TEST_F(RenderTest, ImGuiPanelIsDrawn) {
    // A wider target than the other tests: the Scene panel is 300 px wide at x = 10.
    constexpr int kPW = 640, kPH = 400;
    Framebuffer fbo;
    ASSERT_TRUE(fbo.create(kPW, kPH));
    mRenderer.settings.drawGround = false;
    IMGUI_CHECKVERSION();
    ImGui::CreateContext();
    ImGuiIO& io = ImGui::GetIO();
    io.IniFilename = nullptr;
    io.DisplaySize = ImVec2(float(kPW), float(kPH));
    io.DeltaTime = 1.0f / 60.0f;
    ImGui::StyleColorsDark();
    ASSERT_TRUE(ImGui_ImplOpenGL3_Init("#version 450"));

    World world;
    AppState app;
    for (int frame = 0; frame < 2; ++frame) {  // ImGui sizes auto-fit windows on the 2nd frame
        ImGui_ImplOpenGL3_NewFrame();
        ImGui::NewFrame();
        drawScenePanel(&app);
        ImGui::Render();
        fbo.bind();
        mRenderer.render(world, OrbitCamera::lookAt(Vec3(0, 0, 3), Vec3(0), 0.8f), kPW, kPH);
        ImGui_ImplOpenGL3_RenderDrawData(ImGui::GetDrawData());
    }
    const Image img = readPixels(kPW, kPH);
    // Inside the panel (from its title bar down 40 px): not the scene background.
    int panel = 0, samples = 0;
    for (int y = 14; y < 54; y += 4)
        for (int x = 20; x < 300; x += 5, ++samples) panel += !isBackground(img, x, y, mRenderer.settings.background);
    EXPECT_GT(panel, samples * 9 / 10);  // text and widgets vary, the panel's fill dominates
    // Right of the panel: the background.
    for (int y = 10; y < kPH; y += 20) EXPECT_TRUE(isBackground(img, 450, y, mRenderer.settings.background)) << y;
    // The title bar is ImGui's dark style: a blue-grey, bluer than red.
    const uint8_t* title = img.pixel(150, 18);
    EXPECT_GT(int(title[2]), int(title[0]));

    ImGui_ImplOpenGL3_Shutdown();
    ImGui::DestroyContext();
}

}  // namespace
}  // namespace corrode
