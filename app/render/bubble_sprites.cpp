#include "render/bubble_sprites.h"

#include <glad/gl.h>

#include <algorithm>
#include <cmath>

namespace corrode {

BubbleSprites::~BubbleSprites() {
    if (mVao) glDeleteVertexArrays(1, &mVao);
    if (mVbo) glDeleteBuffers(1, &mVbo);
}

std::string BubbleSprites::init() {
    if (std::string err = mShader.load("bubble.vert", "bubble.frag"); !err.empty()) return err;
    glCreateVertexArrays(1, &mVao);
    glCreateBuffers(1, &mVbo);
    glVertexArrayVertexBuffer(mVao, 0, mVbo, 0, sizeof(float) * 4);
    glEnableVertexArrayAttrib(mVao, 0);
    glVertexArrayAttribFormat(mVao, 0, 4, GL_FLOAT, GL_FALSE, 0);
    glVertexArrayAttribBinding(mVao, 0, 0);
    return {};
}

void BubbleSprites::draw(const World& world, const glm::mat4& viewProj, const glm::vec3& lightDir,
                         float viewportHeight, float fovY) {
    const BubbleSystem& b = world.bubbles().system;
    if (!settings.enabled || !mVao || b.size() == 0) return;
    const Transform& frame = world.fluid().config.pose;
    mUpload.resize(b.size() * 4);
    for (size_t i = 0; i < b.size(); ++i) {
        const Vec3 p = frame.toWorld(b.position[i]);
        float* v = &mUpload[i * 4];
        v[0] = p.x;
        v[1] = p.y;
        v[2] = p.z;
        v[3] = b.radius[i] * frame.scale * settings.sizeScale;
    }
    glNamedBufferData(mVbo, GLsizeiptr(mUpload.size() * sizeof(float)), mUpload.data(), GL_STREAM_DRAW);
    mShader.use();
    mShader.set("uViewProj", viewProj);
    mShader.set("uPixelsPerMetreAtUnit", viewportHeight / (2.0f * std::tan(0.5f * fovY)));
    mShader.set("uMinPixels", settings.minPixels);
    mShader.set("uLightDir", glm::normalize(lightDir));
    mShader.set("uTint", settings.tint);
    glEnable(GL_PROGRAM_POINT_SIZE);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);  // premultiplied alpha
    glDepthMask(GL_FALSE);
    glBindVertexArray(mVao);
    glDrawArrays(GL_POINTS, 0, GLsizei(b.size()));
    glBindVertexArray(0);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
}

}  // namespace corrode
