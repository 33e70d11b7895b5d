// World::saveState / loadState: the state World::step carries from one step to the next besides
// the bodies, for checkpoints (scene/checkpoint.cpp). Kept apart from world.cpp so that a new
// member of World is checked here in one place.
//
// World members, and where each goes:
//   saved in State:  mNextId, mTime, mSteps, mDissolvedMass (clock); mDissolvedAcid,
//                    mAcidFired, mAcidMissed, mAcidPoured, mAcidSpilled, mRetiredLedger, mEdited, mProjectiles (balls),
//                    mPendingShots, mRecorded, mPlayback, mPlayer (its next index),
//                    mRigidSolver's warm-start cache
//   saved per body:  mBodies (scene/checkpoint.cpp writeBody)
//   from the scene:  settings, camera, gravity (public; applySceneSettings)
//   per-step output: mProfile, mFlags (reset at the start of every step)
//   scratch:         mShapeChanged (assigned every step), mRemoved (per step), mAdvectScratch, mReinitScratch,
//                    mComponents, mPieces, mGridPool (recycled grid storage, contents
//                    meaningless), mReserveCells (its reserve's size, made again from the
//                    bodies when they are added), mRigidScratch, mShapeScratch, mHits, mTargets, and the
//                    rigid solver's buffers other than its cache
#include "world.h"

namespace corrode {

// World's size less its two level-set scratch buffers (whose own members are free to change).
constexpr size_t kWorldSizeForStateCheck = 1488;  // 1400 + mAcidFired, mAcidMissed + mGridPool, mReserveCells (scratch)
// A World member added or removed changes this size: say above where it goes (State, a body,
// the scene, or scratch), then update the number. (libstdc++, 64-bit.)
static_assert(sizeof(void*) != 8 ||
                  sizeof(World) - sizeof(AdvectScratch) - sizeof(ReinitScratch) == kWorldSizeForStateCheck,
              "World changed: decide whether the new member belongs in World::State (world_state.cpp)");

World::State World::saveState() const {
    State s;
    s.clock = clock();
    s.dissolvedAcid = mDissolvedAcid;
    s.acidFired = mAcidFired;
    s.acidMissed = mAcidMissed;
    s.acidPoured = mAcidPoured;
    s.acidSpilled = mAcidSpilled;
    s.retiredLedger = mRetiredLedger;
    s.edited = mEdited;
    s.projectiles = mProjectiles.projectiles();
    s.pendingShots = mPendingShots;
    s.recorded = mRecorded;
    s.playback = mPlayback;
    s.playbackNext = mPlayer.next();
    s.warmStart = mRigidSolver.warmStartCache();
    return s;
}

void World::loadState(State s) {
    restoreClock(s.clock);
    mDissolvedAcid = s.dissolvedAcid;
    mAcidFired = s.acidFired;
    mAcidMissed = s.acidMissed;
    mAcidPoured = s.acidPoured;
    mAcidSpilled = s.acidSpilled;
    mRetiredLedger = s.retiredLedger;
    mEdited = std::move(s.edited);
    mProjectiles.restore(std::move(s.projectiles));
    mPendingShots = std::move(s.pendingShots);
    mRecorded = std::move(s.recorded);
    mPlayback = std::move(s.playback);
    mPlayer.seek(s.playbackNext);
    mRigidSolver.restoreWarmStart(std::move(s.warmStart));
}

}  // namespace corrode
