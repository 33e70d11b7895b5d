#include "render/renderer.h"

#include <glad/gl.h>

#include <algorithm>
#include <chrono>
#include <cmath>
#include <vector>

#include "mesh/primitive_mesh.h"
#include "render/simplify.h"

namespace corrode {

struct Renderer::GpuMesh {
    GLuint vao = 0, vbo = 0, ebo = 0, fieldVbo = 0;
    GLsizei indexCount = 0;
    uint64_t version = ~uint64_t(0);
    // The simplified mesh for drawing (render/simplify.h): its own index list over the same
    // vertices (positions, the full mesh's normals, fields).
    GLuint simpVao = 0, simpEbo = 0;
    GLsizei simpCount = 0;
    uint64_t simpVersion = ~uint64_t(0);
    float simpError = -1.0f;   // local units, the target it was made for
    bool useSimplified = false;
    int framesSinceSimplify = 0;  // frames drawn since the last simplification
    double lastSimplifyMs = 0.0;  // its wall time, and when it ended
    std::chrono::steady_clock::time_point simplifiedAt{};
    GLsizei drawCount() const { return useSimplified ? simpCount : indexCount; }
    // The etch (issue 27): where acid or its heat has worked on the surface, kept by the renderer
    // as a coarse grid in the body's frame (the running maximum of what the vertices showed), so
    // the marks stay once the acid is used up. Attribute 3, its own buffer; absent: 0.
    ScalarGrid etch;
    GLuint etchVbo = 0;
    bool etchValid = false;  // etchVbo matches the current vertices
    double fieldTime = -1.0;                 // world time the fields were sampled at
    uint64_t fieldVersion = ~uint64_t(0);    // mesh version they were sampled for
    void setEtch(const std::vector<float>& perVertex) {
        if (!etchVbo) glCreateBuffers(1, &etchVbo);
        glNamedBufferData(etchVbo, GLsizeiptr(perVertex.size() * sizeof(float)),
                          perVertex.empty() ? nullptr : perVertex.data(), GL_DYNAMIC_DRAW);
        for (GLuint v : {vao, simpVao}) enableEtch(v);
        etchValid = true;
    }
    void enableEtch(GLuint v) const {
        if (!v || !etchVbo) return;
        glVertexArrayVertexBuffer(v, 2, etchVbo, 0, sizeof(float));
        glEnableVertexArrayAttrib(v, 3);
        glVertexArrayAttribFormat(v, 3, 1, GL_FLOAT, GL_FALSE, 0);
        glVertexArrayAttribBinding(v, 3, 2);
    }
    // A new mesh: the etch buffer no longer matches the vertices until setEtch (attribute 3 off
    // reads the constant 0).
    void disableEtch() {
        for (GLuint v : {vao, simpVao})
            if (v) glDisableVertexArrayAttrib(v, 3);
        etchValid = false;
    }
    GLuint drawVao() const { return useSimplified ? simpVao : vao; }
    // What the depth passes draw: the drawn triangles simplified again, by position only (only
    // silhouettes matter there), when the body is drawn simplified.
    GLuint casterVao = 0, casterEbo = 0;
    GLsizei casterCount = 0;
    GLuint castVao() const { return useSimplified && casterCount > 0 ? casterVao : drawVao(); }
    GLsizei castCount() const { return useSimplified && casterCount > 0 ? casterCount : drawCount(); }
    void setCaster(const std::vector<uint32_t>& indices) {
        if (!casterVao) {
            glCreateVertexArrays(1, &casterVao);
            glCreateBuffers(1, &casterEbo);
            glVertexArrayElementBuffer(casterVao, casterEbo);
            glVertexArrayVertexBuffer(casterVao, 0, vbo, 0, sizeof(float) * 6);
            glEnableVertexArrayAttrib(casterVao, 0);
            glVertexArrayAttribFormat(casterVao, 0, 3, GL_FLOAT, GL_FALSE, 0);
            glVertexArrayAttribBinding(casterVao, 0, 0);
        }
        glNamedBufferData(casterEbo, GLsizeiptr(indices.size() * sizeof(uint32_t)),
                          indices.empty() ? nullptr : indices.data(), GL_DYNAMIC_DRAW);
        casterCount = GLsizei(indices.size());
    }
    void setSimplified(const std::vector<uint32_t>& indices) {
        if (!simpVao) {
            glCreateVertexArrays(1, &simpVao);
            glCreateBuffers(1, &simpEbo);
            glVertexArrayElementBuffer(simpVao, simpEbo);
            glVertexArrayVertexBuffer(simpVao, 0, vbo, 0, sizeof(float) * 6);
            for (GLuint a = 0; a < 2; ++a) {
                glEnableVertexArrayAttrib(simpVao, a);
                glVertexArrayAttribFormat(simpVao, a, 3, GL_FLOAT, GL_FALSE, a * 3 * sizeof(float));
                glVertexArrayAttribBinding(simpVao, a, 0);
            }
            glVertexArrayVertexBuffer(simpVao, 1, fieldVbo, 0, sizeof(float) * 2);
            glEnableVertexArrayAttrib(simpVao, 2);
            glVertexArrayAttribFormat(simpVao, 2, 2, GL_FLOAT, GL_FALSE, 0);
            glVertexArrayAttribBinding(simpVao, 2, 1);
            if (etchValid) enableEtch(simpVao);
        }
        glNamedBufferData(simpEbo, GLsizeiptr(indices.size() * sizeof(uint32_t)),
                          indices.empty() ? nullptr : indices.data(), GL_DYNAMIC_DRAW);
        simpCount = GLsizei(indices.size());
    }
    ~GpuMesh() {
        if (simpVao) glDeleteVertexArrays(1, &simpVao);
        if (casterVao) glDeleteVertexArrays(1, &casterVao);
        if (casterEbo) glDeleteBuffers(1, &casterEbo);
        if (etchVbo) glDeleteBuffers(1, &etchVbo);
        if (simpEbo) glDeleteBuffers(1, &simpEbo);
        if (vao) glDeleteVertexArrays(1, &vao);
        if (vbo) glDeleteBuffers(1, &vbo);
        if (ebo) glDeleteBuffers(1, &ebo);
        if (fieldVbo) glDeleteBuffers(1, &fieldVbo);
    }
    void set(const TriMesh& m) {
        if (!vao) {
            glCreateVertexArrays(1, &vao);
            glCreateBuffers(1, &vbo);
            glCreateBuffers(1, &ebo);
            glVertexArrayVertexBuffer(vao, 0, vbo, 0, sizeof(float) * 6);
            glVertexArrayElementBuffer(vao, ebo);
            for (GLuint a = 0; a < 2; ++a) {
                glEnableVertexArrayAttrib(vao, a);
                glVertexArrayAttribFormat(vao, a, 3, GL_FLOAT, GL_FALSE, a * 3 * sizeof(float));
                glVertexArrayAttribBinding(vao, a, 0);
            }
            // Attribute 2: per-vertex surface fields (acid stain, heat glow) in [0, 1].
            glCreateBuffers(1, &fieldVbo);
            glVertexArrayVertexBuffer(vao, 1, fieldVbo, 0, sizeof(float) * 2);
            glEnableVertexArrayAttrib(vao, 2);
            glVertexArrayAttribFormat(vao, 2, 2, GL_FLOAT, GL_FALSE, 0);
            glVertexArrayAttribBinding(vao, 2, 1);
        }
        std::vector<float> interleaved(m.positions.size() * 6);
        for (size_t i = 0; i < m.positions.size(); ++i) {
            const Vec3 n = i < m.normals.size() ? m.normals[i] : Vec3(0, 1, 0);
            float* v = &interleaved[i * 6];
            v[0] = m.positions[i].x; v[1] = m.positions[i].y; v[2] = m.positions[i].z;
            v[3] = n.x; v[4] = n.y; v[5] = n.z;
        }
        // glNamedBufferData re-specifies storage; sizes change every frame as surfaces move.
        glNamedBufferData(vbo, GLsizeiptr(interleaved.size() * sizeof(float)),
                          interleaved.empty() ? nullptr : interleaved.data(), GL_DYNAMIC_DRAW);
        glNamedBufferData(ebo, GLsizeiptr(m.indices.size() * sizeof(uint32_t)),
                          m.indices.empty() ? nullptr : m.indices.data(), GL_DYNAMIC_DRAW);
        indexCount = GLsizei(m.indices.size());
        vertexCount = m.positions.size();
        setFields(nullptr);
        disableEtch();
    }
    // fields: 2 floats per vertex, or null for none (zeros).
    void setFields(const float* fields) {
        std::vector<float> zeros;
        if (!fields) {
            zeros.assign(vertexCount * 2, 0.0f);
            fields = zeros.data();
        }
        glNamedBufferData(fieldVbo, GLsizeiptr(vertexCount * 2 * sizeof(float)),
                          vertexCount ? fields : nullptr, GL_DYNAMIC_DRAW);
    }
    size_t vertexCount = 0;
    bool overlay = false;  // the fields hold the tau_c overlay, not acid and heat
};

Renderer::Renderer() = default;
Renderer::~Renderer() {
    stains.releaseGl();
    if (mDepthFbo) glDeleteFramebuffers(1, &mDepthFbo);
    if (mDepthTex) glDeleteTextures(1, &mDepthTex);
}

std::string Renderer::init() {
    if (std::string err = mMeshShader.load("mesh.vert", "pbr.frag"); !err.empty()) return err;
    if (std::string err = mGroundShader.load("mesh.vert", "ground.frag"); !err.empty()) return err;
    mGround = std::make_unique<GpuMesh>();
    TriMesh ground;
    const float s = 1.0f;  // unit quad, scaled by the model matrix
    ground.positions = {Vec3(-s, 0, -s), Vec3(s, 0, -s), Vec3(s, 0, s), Vec3(-s, 0, s)};
    ground.normals.assign(4, Vec3(0, 1, 0));
    ground.indices = {0, 2, 1, 0, 3, 2};  // CCW seen from above
    mGround->set(ground);
    mDroplet = std::make_unique<GpuMesh>();
    mDroplet->set(makeSphereMesh(1.0f, 16, 8));  // unit sphere, scaled per ball
    if (std::string err = mWaterShader.load("water.vert", "water.frag"); !err.empty()) return err;
    mLiquid = std::make_unique<GpuMesh>();
    mBoxEdges = std::make_unique<GpuMesh>();
    mUnitBox = std::make_unique<GpuMesh>();
    mUnitBox->set(makeBoxMesh(Vec3(1.0f)));
    {
        TriMesh cube;  // corners of [0,1]^3; "indices" are line pairs here
        for (int c = 0; c < 8; ++c) cube.positions.push_back(Vec3(float(c & 1), float((c >> 1) & 1), float((c >> 2) & 1)));
        cube.normals.assign(8, Vec3(0, 1, 0));
        for (int c = 0; c < 8; ++c)
            for (int a = 0; a < 3; ++a)
                if (!(c & (1 << a))) {
                    cube.indices.push_back(uint32_t(c));
                    cube.indices.push_back(uint32_t(c | (1 << a)));
                }
        mBoxEdges->set(cube);
    }
    if (std::string err = bubbles.init(); !err.empty()) return err;
    return fumes.init();
}

void Renderer::forgetWorld() {
    mBodies.clear();
    if (mLiquid) mLiquid->version = ~uint64_t(0);
    fumes.clear();
    mLastTime = -1.0;
    stains.clear();
    mNextImpact = 0;
    mSplashes.clear();
}

void Renderer::takeImpacts(const World& world) {
    mSplashes.clear();
    const double now = world.time();
    if (now < mLastTime) {  // the clock went back (a reset): the old stains go, old impacts are not new
        stains.clear();
        mNextImpact = world.impactCount();
    }
    if (world.impactCount() < mNextImpact) mNextImpact = 0;  // another world
    const float half = settings.groundHalfSize;
    if (stains.size() != std::max(16, settings.stainMapSize) || stains.halfSize() != half)
        stains.reset(half, settings.stainMapSize);
    for (const ProjectileImpact& im : world.impacts()) {
        if (im.sequence < mNextImpact) continue;
        mNextImpact = im.sequence + 1;
        if (settings.splashes && now - im.time < double(fumes.settings.splashLife)) mSplashes.push_back(im);
        if (settings.groundStains && im.body < 0) stains.add(im);
    }
    stains.advance(now);
    mStainTex = settings.groundStains ? stains.upload() : 0u;
}

void Renderer::upload(const Body& body, GpuMesh* gpu) {
    // The vertex count check also keeps setFields() below within the mesh it fills.
    if (gpu->version != body.meshVersion || gpu->vertexCount != body.mesh().positions.size()) {
        gpu->set(body.mesh());
        gpu->version = body.meshVersion;
    }
    // The tau_c overlay: field x is log(tau_c) on the ramp's [0, 1], y unused.
    if (settings.showCriticalShear && body.erosion.erodible) {
        const TriMesh& m = body.mesh();
        mFieldScratch.resize(m.positions.size() * 2);
        const float lo = std::log(std::max(settings.criticalShearMin, 1e-6f));
        const float hi = std::log(std::max(settings.criticalShearMax, settings.criticalShearMin * 1.01f));
        const bool map = body.erosion.criticalShear.cellCount() > 0;
        for (size_t i = 0; i < m.positions.size(); ++i) {
            const float tau = map ? body.erosion.criticalShear.sample(m.positions[i])
                                  : body.erosion.material.criticalShearStress;
            mFieldScratch[i * 2] = std::clamp((std::log(std::max(tau, 1e-6f)) - lo) / (hi - lo), 0.0f, 1.0f);
            mFieldScratch[i * 2 + 1] = 0.0f;
        }
        gpu->setFields(mFieldScratch.data());
        gpu->overlay = true;
        return;
    }
    if (gpu->overlay) {  // the overlay was switched off: back to the chemical fields
        gpu->overlay = false;
        gpu->setFields(nullptr);
        gpu->version = ~uint64_t(0);
    }
    // Surface colour from the chemical grids: acid stain and heat glow at each vertex.
    if (!receivedAcid(body.ledger.total) || body.chem.acid.cellCount() == 0) return;
    // Nothing to resample while the world stands still (a paused app, a benchmark).
    if (gpu->fieldTime == mRenderTime && gpu->fieldVersion == gpu->version) return;
    gpu->fieldTime = mRenderTime;
    gpu->fieldVersion = gpu->version;
    const TriMesh& m = body.mesh();
    mFieldScratch.resize(m.positions.size() * 2);
    const float ambient = settings.ambientTemperature;
    for (size_t i = 0; i < m.positions.size(); ++i) {
        // Acid lives in the film just outside the surface: sample half a cell out.
        const Vec3 p = m.positions[i] + m.normals[i] * (0.5f * body.levelSet.spacing());
        const float acid = body.chem.acid.sample(p);
        const float temp = body.chem.temperature.sample(m.positions[i]);
        mFieldScratch[i * 2] = std::min(1.0f, acid / settings.acidStainConcentration);
        mFieldScratch[i * 2 + 1] = std::clamp((temp - ambient) / settings.glowTemperatureRise, 0.0f, 1.0f);
    }
    gpu->setFields(mFieldScratch.data());
    if (settings.etch) updateEtch(body, gpu);
}

void Renderer::updateEtch(const Body& body, GpuMesh* gpu) {
    // A grid 4 times coarser than the level set, so the mark covers the surface that the acid
    // uncovers under where it was (the surface moves inwards as metal goes).
    const GridShape& fine = body.levelSet.shape();
    GridShape coarse;
    coarse.spacing = 4.0f * fine.spacing;
    coarse.origin = fine.origin;
    coarse.size = (fine.size + Vec3i(3)) / 4;
    if (gpu->etch.shape().size != coarse.size || gpu->etch.shape().spacing != coarse.spacing ||
        gpu->etch.shape().origin != coarse.origin)
        gpu->etch.reset(coarse, 0.0f);
    const TriMesh& m = body.mesh();
    // Record: the strongest stain or glow seen at each vertex, into the cells around it.
    for (size_t i = 0; i < m.positions.size(); ++i) {
        const float mark = std::max(mFieldScratch[i * 2], 0.7f * mFieldScratch[i * 2 + 1]);
        if (mark <= 0.02f) continue;
        const Vec3 c = coarse.toIndex(m.positions[i]);
        const Vec3i lo = glm::clamp(Vec3i(glm::floor(c)), Vec3i(0), coarse.size - 1);
        const Vec3i hi = glm::clamp(lo + 1, Vec3i(0), coarse.size - 1);
        for (int k = lo.z; k <= hi.z; ++k)
            for (int j = lo.y; j <= hi.y; ++j)
                for (int ii = lo.x; ii <= hi.x; ++ii) {
                    float& e = gpu->etch.at(ii, j, k);
                    e = std::max(e, std::min(1.0f, 1.5f * mark));
                }
    }
    // Read back at every vertex (trilinear, smooth over the coarse cells).
    mEtchScratch.resize(m.positions.size());
    for (size_t i = 0; i < m.positions.size(); ++i) mEtchScratch[i] = gpu->etch.sample(m.positions[i]);
    gpu->setEtch(mEtchScratch);
}

void Renderer::drawMesh(const GpuMesh& mesh, const glm::mat4& model, const glm::vec3& color,
                        int checker, const glm::vec3& emissive, int overlay) {
    if (mesh.drawCount() == 0) return;
    mMeshShader.set("uOverlay", overlay);
    mMeshShader.set("uEmissive", emissive);
    mMeshShader.set("uModel", model);
    mMeshShader.set("uNormalMatrix", glm::mat3(glm::transpose(glm::inverse(model))));
    mMeshShader.set("uColor", color);
    mMeshShader.set("uChecker", checker);
    glBindVertexArray(mesh.drawVao());
    glDrawElements(GL_TRIANGLES, mesh.drawCount(), GL_UNSIGNED_INT, nullptr);
}

void Renderer::setMaterial(float metallic, float roughness, float alpha) {
    mMeshShader.set("uMetallic", metallic);
    mMeshShader.set("uRoughness", roughness);
    mMeshShader.set("uAlpha", alpha);
}

void Renderer::updateDrawIndices(const Body& body, GpuMesh* gpu, const OrbitCamera& camera, int height) {
    constexpr GLsizei kMinIndices = 3 * 2000;  // small meshes are drawn as they are
    gpu->useSimplified = false;
    if (!settings.simplifyMeshes || gpu->indexCount < kMinIndices || height <= 0) return;
    // About simplifyPixels at the body's nearest point to the eye, in the mesh's (local) units.
    WorldBounds wb;
    wb.addBox(body.pose().matrix(), body.localMin, body.localMax);
    const glm::vec3 eye = camera.eye();
    const float dist = std::max(glm::length(eye - glm::clamp(eye, wb.lo, wb.hi)), camera.nearPlane);
    const float err = worldErrorForPixels(settings.simplifyPixels, dist, camera.fovY, height) /
                      std::max(body.pose().scale, 1e-6f);
    // Again when the mesh changed, or when the camera moved enough to change the target by 1.5x.
    const bool stale = gpu->simpVersion != gpu->version || gpu->simpError <= 0.0f ||
                       err < gpu->simpError / 1.5f || err > gpu->simpError * 1.5f;
    if (stale) {
        const auto t0 = std::chrono::steady_clock::now();
        simplifyForDrawing(body.mesh(), err, &mIndexScratch, &mSimplifyScratch, settings.simplifyFeatureCurvature,
                           settings.simplifyFeatureError);
        // Triangle order for the vertex cache: about 4% of the showcase's frame CPU under llvmpipe.
        optimizeForVertexCache(&mIndexScratch, body.mesh().positions.size(), &mCacheScratch);
        gpu->setSimplified(mIndexScratch);
        simplifyForCasting(body.mesh(), mIndexScratch, settings.casterErrorScale * err, &mCasterScratch);
        gpu->setCaster(mCasterScratch);
        gpu->simpVersion = gpu->version;
        gpu->simpError = err;
        gpu->framesSinceSimplify = 0;
        gpu->simplifiedAt = std::chrono::steady_clock::now();
        gpu->lastSimplifyMs = std::chrono::duration<double, std::milli>(gpu->simplifiedAt - t0).count();
        stats.simplifyMs += gpu->lastSimplifyMs;
        ++stats.simplified;
    }
    gpu->useSimplified = true;
}

void Renderer::drawDepthPasses(const World& world) {
    mShadowOn = mContactOn = false;
    WorldBounds casters;
    for (const Body& b : world.bodies()) {
        const auto it = mBodies.find(b.id);
        if (it != mBodies.end() && it->second->drawCount() > 0)
            casters.addBox(b.pose().matrix(), b.localMin, b.localMax);
    }
    for (const Projectile& p : world.projectiles().projectiles()) {
        casters.add(p.position - glm::vec3(p.radius));
        casters.add(p.position + glm::vec3(p.radius));
    }
    if (casters.empty()) return;
    const float groundY = 0.0f;
    auto drawCasters = [&](const DepthPass& pass) {
        for (const Body& b : world.bodies()) {
            const GpuMesh& g = *mBodies[b.id];
            pass.draw(g.castVao(), g.castCount(), b.pose().matrix());
        }
        for (const Projectile& p : world.projectiles().projectiles())
            pass.draw(mDroplet->vao, mDroplet->indexCount,
                      glm::scale(glm::translate(glm::mat4(1.0f), p.position), glm::vec3(p.radius)));
    };
    if (settings.shadows) {
        if (mShadow.size() != std::max(16, settings.shadowMapSize)) {
            if (!mShadow.init(settings.shadowMapSize, true).empty()) return;
        }
        // Receivers: the casters and the ground their shadows fall on (each box corner carried
        // along the light down to the ground).
        const glm::vec3 l = glm::normalize(settings.lightDir);
        WorldBounds fit = casters;
        if (settings.drawGround && l.y > 0.05f) {
            for (int c = 0; c < 8; ++c) {
                const glm::vec3 p((c & 1) ? casters.hi.x : casters.lo.x, (c & 2) ? casters.hi.y : casters.lo.y,
                                  (c & 4) ? casters.hi.z : casters.lo.z);
                fit.add(p - l * (std::max(p.y - groundY, 0.0f) / l.y));
            }
        }
        mShadow.begin(fitSunProjection(fit, l, mShadow.size(), &mShadowTexel), 2.0f, 4.0f, settings.cullBackFaces);
        drawCasters(mShadow);
        mShadow.end();
        mShadowOn = true;
    }
    if (settings.contactShadows && settings.drawGround && casters.lo.y < groundY + 4.0f * settings.contactRadius) {
        if (mContact.size() == 0 && !mContact.init(256, false, true).empty()) return;
        mContactHeight = std::max(0.5f, 6.0f * settings.contactRadius);
        mContact.begin(fitContactProjection(casters, groundY, 3.0f * settings.contactRadius, mContactHeight), 0.0f, 0.0f);
        drawCasters(mContact);
        mContact.end();
        // Read the mip whose texels are about the radius wide (2 / m[0][0] m span `size` texels).
        const float texel = 2.0f / mContact.viewProj()[0][0] / float(mContact.size());
        mContact.selectHeightLevel(int(std::lround(std::log2(std::max(settings.contactRadius / texel, 1.0f)))));
        mContactOn = true;
    }
}

void Renderer::setLightingUniforms() {
    for (ShaderProgram* p : {&mMeshShader, &mGroundShader}) setLightingUniforms(*p);
    if (mShadowOn) glBindTextureUnit(1, mShadow.texture());
    if (mContactOn) glBindTextureUnit(2, mContact.heightTexture());
}

void Renderer::setLightingUniforms(const ShaderProgram& s) {
    s.set("uShadowMap", 1);
    s.set("uContactMap", 2);
    s.set("uShadows", mShadowOn ? 1 : 0);
    s.set("uContact", mContactOn ? 1 : 0);
    if (mShadowOn) {
        s.set("uLightViewProj", mShadow.viewProj());
        s.set("uShadowTexel", mShadowTexel);
        s.set("uShadowSoftness", settings.shadowSoftness);
    }
    if (mContactOn) {
        s.set("uContactViewProj", mContact.viewProj());
        s.set("uContactHeight", mContactHeight);
        s.set("uContactRadius", settings.contactRadius);
        s.set("uContactStrength", settings.contactStrength);

    }
    s.set("uGroundY", 0.0f);
    s.set("uSunColor", glm::vec3(1.0f, 0.97f, 0.92f) * 1.1f);
    s.set("uSkyZenith", glm::vec3(0.22f, 0.30f, 0.42f));
    s.set("uSkyHorizon", glm::vec3(0.52f, 0.55f, 0.60f));
    s.set("uGroundBounce", glm::vec3(0.26f, 0.25f, 0.23f));
}

void Renderer::render(const World& world, const OrbitCamera& camera, int width, int height) {
    // Drop GPU meshes of bodies that no longer exist, upload changed ones, pick what to draw.
    stats = RenderStats{};
    mRenderTime = world.time();
    takeImpacts(world);
    for (auto it = mBodies.begin(); it != mBodies.end();) {
        bool alive = false;
        for (const Body& b : world.bodies()) alive |= (b.id == it->first);
        it = alive ? std::next(it) : mBodies.erase(it);
    }
    for (const Body& b : world.bodies()) {
        auto& gpu = mBodies[b.id];
        if (!gpu) gpu = std::make_unique<GpuMesh>();
        ++gpu->framesSinceSimplify;
        // A simplified body whose mesh changed again soon after its last simplification keeps its
        // last mesh for a few frames (resimplifyFrames): making it again costs about what drawing
        // it does.
        const size_t tris = b.mesh().indices.size();
        const bool changed = gpu->version != b.meshVersion || gpu->vertexCount != b.mesh().positions.size();
        bool soon = gpu->framesSinceSimplify < settings.resimplifyFrames;
        if (!soon && settings.resimplifyTimeShare > 0.0f && changed) {
            const double since = std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() -
                                                                           gpu->simplifiedAt).count();
            soon = gpu->lastSimplifyMs > double(settings.resimplifyTimeShare) * since;
        }
        const bool hold = changed && soon && gpu->useSimplified && settings.simplifyMeshes && !settings.showCriticalShear &&
                          std::abs(double(tris) - double(gpu->indexCount)) < 0.2 * double(gpu->indexCount);
        if (hold) {
            ++stats.held;
        } else {
            upload(b, gpu.get());
            updateDrawIndices(b, gpu.get(), camera, height);
        }
        stats.bodyTrianglesFull += size_t(gpu->indexCount / 3);
        stats.bodyTrianglesDrawn += size_t(gpu->drawCount() / 3);
    }
    drawDepthPasses(world);
    glViewport(0, 0, width, height);
    glClearColor(settings.background.x, settings.background.y, settings.background.z, 1.0f);
    glClear(GL_COLOR_BUFFER_BIT | GL_DEPTH_BUFFER_BIT);
    glEnable(GL_DEPTH_TEST);
    glDisable(GL_CULL_FACE);
    glPolygonMode(GL_FRONT_AND_BACK, settings.wireframe ? GL_LINE : GL_FILL);

    const float aspect = height > 0 ? float(width) / float(height) : 1.0f;
    mMeshShader.use();
    mMeshShader.set("uViewProj", camera.projection(aspect) * camera.view());
    mMeshShader.set("uEye", camera.eye());
    mMeshShader.set("uLightDir", glm::normalize(settings.lightDir));
    mMeshShader.set("uBackground", settings.background);
    setLightingUniforms();

    if (settings.drawGround) {
        const glm::mat4 model = glm::scale(glm::mat4(1.0f), glm::vec3(settings.groundHalfSize, 1, settings.groundHalfSize));
        mGroundShader.use();
        mGroundShader.set("uViewProj", camera.projection(aspect) * camera.view());
        mGroundShader.set("uModel", model);
        mGroundShader.set("uNormalMatrix", glm::mat3(1.0f));
        mGroundShader.set("uColor", glm::vec3(0.42f, 0.40f, 0.37f));
        mGroundShader.set("uLightDir", glm::normalize(settings.lightDir));
        mGroundShader.set("uBackground", settings.background);
        mGroundShader.set("uStains", mStainTex ? 1 : 0);
        mGroundShader.set("uStainMap", 3);
        mGroundShader.set("uStainHalfSize", stains.halfSize());
        if (mStainTex) glBindTextureUnit(3, mStainTex);
        glBindVertexArray(mGround->vao);
        glDrawElements(GL_TRIANGLES, mGround->indexCount, GL_UNSIGNED_INT, nullptr);
        mMeshShader.use();
    }
    if (settings.cullBackFaces) {
        glEnable(GL_CULL_FACE);
        glCullFace(GL_BACK);
    }
    for (const Body& b : world.bodies()) {
        const GpuMesh& gpu = *mBodies[b.id];
        setMaterial(b.erosion.erodible ? 0.0f : 1.0f, b.erosion.erodible ? settings.erodibleRoughness : settings.metalRoughness);
        drawMesh(gpu, b.pose().matrix(), b.color, 0, glm::vec3(0.0f), gpu.overlay ? 1 : 0);
    }
    glDisable(GL_CULL_FACE);
    // Acid balls in flight: glossy, translucent, faintly glowing droplets over the opaque scene.
    if (!world.projectiles().projectiles().empty()) {
        glEnable(GL_BLEND);
        glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);  // premultiplied
        glEnable(GL_CULL_FACE);  // the near side only: the far side would show through in bands
        setMaterial(0.0f, 0.12f, settings.acidBallOpacity);
        for (const Projectile& p : world.projectiles().projectiles()) {
            const glm::mat4 model = glm::scale(glm::translate(glm::mat4(1.0f), p.position), glm::vec3(p.radius));
            drawMesh(*mDroplet, model, glm::vec3(0.25f, 0.6f, 0.1f), 0, settings.acidGlow * 0.5f);
        }
        glDisable(GL_BLEND);
        glDisable(GL_CULL_FACE);
    }
    setMaterial(0.0f, 0.6f);
    glBindVertexArray(0);
    if (settings.drawFluidBox && world.fluid().enabled && world.fluid().built) {
        // The fluid's box: its edges, faint, so walls the water stops at are seen.
        const FluidPart& f = world.fluid();
        const Vec3 lo = f.config.origin, ext = Vec3(f.config.resolution) * f.config.spacing;
        const glm::mat4 model = f.config.pose.matrix() * glm::scale(glm::translate(glm::mat4(1.0f), lo), ext);
        mMeshShader.set("uEmissive", glm::vec3(0.25f, 0.32f, 0.38f));
        mMeshShader.set("uModel", model);
        mMeshShader.set("uNormalMatrix", glm::mat3(1.0f));
        mMeshShader.set("uColor", glm::vec3(0.0f));
        mMeshShader.set("uChecker", 0);
        glBindVertexArray(mBoxEdges->vao);
        glDrawElements(GL_LINES, mBoxEdges->indexCount, GL_UNSIGNED_INT, nullptr);
        glBindVertexArray(0);
        // The wave paddles (kinematic solids), where they are now.
        for (const FluidKinematicSolid& k : f.settings.kinematicSolids) {
            const Vec3 c = k.center + k.offset(f.state.time);
            const glm::mat4 m = f.config.pose.matrix() * glm::scale(glm::translate(glm::mat4(1.0f), c), k.halfExtents);
            drawMesh(*mUnitBox, m, glm::vec3(0.55f, 0.42f, 0.3f), 0);
        }
    }
    // Bubbles in the liquid, before its surface (which tints what lies under it).
    if (settings.drawBubbles && world.fluid().enabled) {
        bubbles.settings.sizeScale = settings.bubbleScale;
        bubbles.draw(world, camera.projection(aspect) * camera.view(), settings.lightDir, float(height), camera.fovY);
    }
    if (settings.drawLiquid && world.fluid().enabled) drawLiquid(world, camera, width, height);
    // Fumes and sparks: advanced by the simulated time since the last frame, drawn last.
    const double now = world.time();
    if (now < mLastTime) fumes.clear();
    const double gap = mLastTime < 0.0 || now < mLastTime ? 0.0 : std::min(now - mLastTime, 1.0);
    mLastTime = now;
    if (settings.drawFumes) {
        fumes.settings.puffsPerMol = settings.fumesPerMol;
        const int steps = gap > 0.0 ? std::max(1, int(std::ceil(gap * 60.0 - 1e-6))) : 0;
        for (int s = 0; s < steps; ++s) fumes.update(world, float(gap / steps), settings.ambientTemperature);
        for (const ProjectileImpact& im : mSplashes) fumes.splash(im.point, im.normal, im.radius);
        fumes.draw(camera.projection(aspect) * camera.view(), camera.eye(), float(height), camera.fovY);
    } else {
        fumes.clear();
    }
    glPolygonMode(GL_FRONT_AND_BACK, GL_FILL);
}

void Renderer::drawLiquid(const World& world, const OrbitCamera& camera, int width, int height) {
    const FluidPart& fluid = world.fluid();
    const TriMesh& mesh = world.liquidMesh();
    if (mesh.indices.empty() || width <= 0 || height <= 0) return;
    if (mLiquid->version != fluid.surfaceVersion || mLiquid->vertexCount != mesh.positions.size()) {
        mLiquid->set(mesh);
        mLiquid->version = fluid.surfaceVersion;
        // Tints from the liquid's scalars at each vertex: acid greenish, sediment muddy.
        mFieldScratch.resize(mesh.positions.size() * 2);
        for (size_t i = 0; i < mesh.positions.size(); ++i) {
            const Vec3 p = mesh.positions[i] - mesh.normals[i] * (0.5f * fluid.config.spacing);
            const FluidScalars s = fluidScalarsAt(fluid, p);
            mFieldScratch[i * 2] = std::clamp(s.acid / settings.acidTintConcentration, 0.0f, 1.0f);
            mFieldScratch[i * 2 + 1] = std::clamp(s.sediment / settings.sedimentTintDensity, 0.0f, 1.0f);
        }
        mLiquid->setFields(mFieldScratch.data());
    }
    // Copy the opaque pass's depth (the bound framebuffer's) into a texture the water reads.
    GLint drawFb = 0;
    glGetIntegerv(GL_DRAW_FRAMEBUFFER_BINDING, &drawFb);
    if (mDepthWidth != width || mDepthHeight != height || !mDepthTex) {
        if (mDepthFbo) glDeleteFramebuffers(1, &mDepthFbo);
        if (mDepthTex) glDeleteTextures(1, &mDepthTex);
        glCreateTextures(GL_TEXTURE_2D, 1, &mDepthTex);
        glTextureStorage2D(mDepthTex, 1, GL_DEPTH24_STENCIL8, width, height);
        glTextureParameteri(mDepthTex, GL_TEXTURE_MIN_FILTER, GL_NEAREST);
        glTextureParameteri(mDepthTex, GL_TEXTURE_MAG_FILTER, GL_NEAREST);
        glTextureParameteri(mDepthTex, GL_TEXTURE_WRAP_S, GL_CLAMP_TO_EDGE);
        glTextureParameteri(mDepthTex, GL_TEXTURE_WRAP_T, GL_CLAMP_TO_EDGE);
        glCreateFramebuffers(1, &mDepthFbo);
        glNamedFramebufferTexture(mDepthFbo, GL_DEPTH_STENCIL_ATTACHMENT, mDepthTex, 0);
        mDepthWidth = width;
        mDepthHeight = height;
    }
    glBlitNamedFramebuffer(GLuint(drawFb), mDepthFbo, 0, 0, width, height, 0, 0, width, height,
                           GL_DEPTH_BUFFER_BIT, GL_NEAREST);
    glBindFramebuffer(GL_DRAW_FRAMEBUFFER, GLuint(drawFb));

    const float aspect = float(width) / float(height);
    mWaterShader.use();
    mWaterShader.set("uViewProj", camera.projection(aspect) * camera.view());
    mWaterShader.set("uEye", camera.eye());
    mWaterShader.set("uLightDir", glm::normalize(settings.lightDir));
    mWaterShader.set("uBackground", settings.background);
    mWaterShader.set("uViewport", glm::vec4(float(width), float(height), 0.0f, 0.0f));
    mWaterShader.set("uNear", camera.nearPlane);
    mWaterShader.set("uFar", camera.farPlane);
    mWaterShader.set("uAbsorption", settings.waterAbsorption);
    mWaterShader.set("uSceneDepth", 0);
    glBindTextureUnit(0, mDepthTex);
    glEnable(GL_BLEND);
    glBlendFunc(GL_ONE, GL_ONE_MINUS_SRC_ALPHA);
    glDepthMask(GL_FALSE);  // the surface does not hide what is behind it from later passes
    glBindVertexArray(mLiquid->vao);
    glDrawElements(GL_TRIANGLES, mLiquid->indexCount, GL_UNSIGNED_INT, nullptr);
    glBindVertexArray(0);
    glDepthMask(GL_TRUE);
    glDisable(GL_BLEND);
    glBindTextureUnit(0, 0);
    mMeshShader.use();
}

}  // namespace corrode
