#include "render/bath.h"

#include <glad/gl.h>

#include <algorithm>

namespace corrode {

BathDrawer::~BathDrawer() {
    if (mVbo) glDeleteBuffers(1, &mVbo);
    if (mVao) glDeleteVertexArrays(1, &mVao);
}

std::string BathDrawer::init() {
    if (std::string err = mShader.load("bath.vert", "bath.frag"); !err.empty()) return err;
    glCreateVertexArrays(1, &mVao);
    glCreateBuffers(1, &mVbo);
    glNamedBufferData(mVbo, GLsizeiptr(sizeof(float) * 6 * 30), nullptr, GL_DYNAMIC_DRAW);
    glVertexArrayVertexBuffer(mVao, 0, mVbo, 0, GLsizei(sizeof(float) * 6));
    glEnableVertexArrayAttrib(mVao, 0);
    glEnableVertexArrayAttrib(mVao, 1);
    glVertexArrayAttribFormat(mVao, 0, 3, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribFormat(mVao, 1, 3, GL_FLOAT, GL_FALSE, GLuint(sizeof(float) * 3));
    glVertexArrayAttribBinding(mVao, 0, 0);
    glVertexArrayAttribBinding(mVao, 1, 0);
    return "";
}

void BathDrawer::fit(const World& world, float margin) {
    mLo = Vec3(1e30f);
    mHi = Vec3(-1e30f);
    for (const Body& b : world.bodies())
        for (int c = 0; c < 8; ++c) {
            const Vec3 l((c & 1) ? b.localMax.x : b.localMin.x, (c & 2) ? b.localMax.y : b.localMin.y,
                         (c & 4) ? b.localMax.z : b.localMin.z);
            const Vec3 w = b.pose().toWorld(l);
            mLo = glm::min(mLo, w);
            mHi = glm::max(mHi, w);
        }
    mFitted = !world.bodies().empty();
    if (mFitted) {
        mLo -= Vec3(margin);
        mHi += Vec3(margin);
    }
}

void BathDrawer::draw(const World& world, const OrbitCamera& camera, int width, int height) {
    const std::vector<AcidBath>& baths = world.settings.sources.baths;
    // With a fluid the baths are its initial acid liquid, which the renderer draws itself.
    if (baths.empty() || !mFitted || world.fluid().present || width <= 0 || height <= 0) return;
    const RigidSettings& rs = world.settings.rigid;
    const float floor = rs.ground ? rs.groundHeight : mLo.y;
    float level = floor;
    for (const AcidBath& b : baths) level = std::max(level, b.level);
    if (level <= floor) return;
    // Five faces (no bottom): the top at the level and the four sides down to the floor.
    const float x0 = mLo.x, x1 = mHi.x, z0 = mLo.z, z1 = mHi.z, y0 = floor + 1e-3f, y1 = level;
    std::vector<float> v;
    auto quad = [&](Vec3 a, Vec3 b, Vec3 c, Vec3 d, Vec3 n) {
        for (const Vec3& p : {a, b, c, a, c, d}) v.insert(v.end(), {p.x, p.y, p.z, n.x, n.y, n.z});
    };
    quad({x0, y1, z0}, {x1, y1, z0}, {x1, y1, z1}, {x0, y1, z1}, {0, 1, 0});
    quad({x0, y0, z1}, {x1, y0, z1}, {x1, y1, z1}, {x0, y1, z1}, {0, 0, 1});
    quad({x0, y0, z0}, {x0, y1, z0}, {x1, y1, z0}, {x1, y0, z0}, {0, 0, -1});
    quad({x1, y0, z0}, {x1, y1, z0}, {x1, y1, z1}, {x1, y0, z1}, {1, 0, 0});
    quad({x0, y0, z0}, {x0, y0, z1}, {x0, y1, z1}, {x0, y1, z0}, {-1, 0, 0});
    glNamedBufferSubData(mVbo, 0, GLsizeiptr(v.size() * sizeof(float)), v.data());
    mShader.use();
    mShader.set("uViewProj", camera.projection(float(width) / float(height)) * camera.view());
    mShader.set("uEye", camera.eye());
    mShader.set("uLightDir", glm::normalize(glm::vec3(0.4f, 1.0f, 0.3f)));
    mShader.set("uColor", glm::vec3(0.45f, 0.85f, 0.35f));
    mShader.set("uOpacity", 0.12f);
    glEnable(GL_DEPTH_TEST);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);
    glDisable(GL_CULL_FACE);
    glBindVertexArray(mVao);
    glDrawArrays(GL_TRIANGLES, 0, GLsizei(v.size() / 6));
    glBindVertexArray(0);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
}

}  // namespace corrode
