#include "world.h"

namespace corrode {

BodyId World::addBody(Body body) {
    body.id = mNextId++;
    mBodies.push_back(std::move(body));
    return mBodies.back().id;
}

Body* World::findBody(BodyId id) {
    for (auto& b : mBodies)
        if (b.id == id) return &b;
    return nullptr;
}

void World::step(float dt) {
    mProfile = StepProfile{};
    ScopedTimer total(&mProfile.total);
    mTime += dt;
    ++mSteps;
}

size_t World::triangleCount() const {
    size_t n = 0;
    for (const auto& b : mBodies) n += b.mesh.triangleCount();
    return n;
}

}  // namespace corrode
