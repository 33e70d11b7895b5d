#pragma once
// The scene's acid baths (AcidSources::baths, chem/acid_sources.h) drawn as translucent liquid:
// a box from the ground to each bath's level, around the bodies, over the opaque scene already in
// the bound framebuffer (depth tested, not written). A bath is a chemistry boundary condition,
// not a fluid: this shows where it is. Needs a current GL 4.5 context.

#include <string>
#include <vector>

#include "render/camera.h"
#include "render/shader.h"
#include "world.h"

namespace corrode {

class BathDrawer {
public:
    BathDrawer() = default;
    ~BathDrawer();
    BathDrawer(const BathDrawer&) = delete;
    BathDrawer& operator=(const BathDrawer&) = delete;

    std::string init();
    // The box spans the bodies' world bounds (at the start: call fit() after a scene load) plus
    // `margin` m at the sides.
    void fit(const World& world, float margin = 0.15f);
    void draw(const World& world, const OrbitCamera& camera, int width, int height);

private:
    ShaderProgram mShader;
    unsigned mVao = 0, mVbo = 0;
    Vec3 mLo{0.0f}, mHi{0.0f};
    bool mFitted = false;
};

}  // namespace corrode
