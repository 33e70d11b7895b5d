#include "rigid/rigid_solver.h"

#include <algorithm>
#include <cmath>
#include <limits>
#include <tuple>

#include "core/assert.h"
#include "core/parallel.h"
#include "core/profile.h"

namespace corrode {

namespace {

constexpr uint32_t kFeatureOfB = 0x80000000u;  // feature bit: the point belongs to body B

bool isFinite(const Vec3& v) { return std::isfinite(v.x) && std::isfinite(v.y) && std::isfinite(v.z); }

bool isFinite(const RigidBody& b) {
    const Quat& q = b.pose.rotation;
    return isFinite(b.pose.translation) && isFinite(b.linearVelocity) &&
           isFinite(b.angularVelocity) && std::isfinite(q.x) && std::isfinite(q.y) &&
           std::isfinite(q.z) && std::isfinite(q.w);
}

// skew(a) b = a x b (glm matrices are column-major: each Vec3 is a column).
Mat3 skew(const Vec3& a) {
    return Mat3(Vec3(0.0f, a.z, -a.y), Vec3(-a.z, 0.0f, a.x), Vec3(a.y, -a.x, 0.0f));
}

// Orthonormal tangents of a unit normal (Duff et al. 2017), a deterministic function of n.
void tangentBasis(const Vec3& n, Vec3* t1, Vec3* t2) {
    const float sign = std::copysign(1.0f, n.z);
    const float a = -1.0f / (sign + n.z);
    const float b = n.x * n.y * a;
    *t1 = Vec3(1.0f + sign * n.x * n.x * a, sign * b, -sign * n.x);
    *t2 = Vec3(b, sign + n.y * n.y * a, -n.y);
}

// q <- normalize(q + 1/2 (0, theta) q): rotation by the small rotation vector theta (rad, world).
Quat rotateBy(const Quat& q, const Vec3& theta) {
    const Quat dq = Quat(0.0f, theta.x, theta.y, theta.z) * q;
    Quat r(q.w + 0.5f * dq.w, q.x + 0.5f * dq.x, q.y + 0.5f * dq.y, q.z + 0.5f * dq.z);
    return glm::normalize(r);
}

// World box of a body's local box (m): the 8 corners moved by the pose.
void worldBox(const RigidBody& body, const RigidShape& shape, Vec3* outMin, Vec3* outMax) {
    Vec3 lo(std::numeric_limits<float>::max()), hi(-std::numeric_limits<float>::max());
    for (int c = 0; c < 8; ++c) {
        const Vec3 p((c & 1) ? shape.localMax.x : shape.localMin.x,
                     (c & 2) ? shape.localMax.y : shape.localMin.y,
                     (c & 4) ? shape.localMax.z : shape.localMin.z);
        const Vec3 w = body.pose.toWorld(p);
        lo = glm::min(lo, w);
        hi = glm::max(hi, w);
    }
    *outMin = lo;
    *outMax = hi;
}

// Largest distance (m, world) from the centre of mass to a corner of the local box.
float boundingRadius(const RigidBody& body, const RigidShape& shape) {
    float r2 = 0.0f;
    for (int c = 0; c < 8; ++c) {
        const Vec3 p((c & 1) ? shape.localMax.x : shape.localMin.x,
                     (c & 2) ? shape.localMax.y : shape.localMin.y,
                     (c & 4) ? shape.localMax.z : shape.localMin.z);
        const Vec3 d = p - body.comLocal();
        r2 = std::max(r2, glm::dot(d, d));
    }
    return std::sqrt(r2) * body.pose.scale;
}

bool boxesOverlap(const Vec3& aMin, const Vec3& aMax, const Vec3& bMin, const Vec3& bMax,
                  float margin) {
    return aMin.x <= bMax.x + margin && bMin.x <= aMax.x + margin && aMin.y <= bMax.y + margin &&
           bMin.y <= aMax.y + margin && aMin.z <= bMax.z + margin && bMin.z <= aMax.z + margin;
}

}  // namespace

void RigidSolver::wakeTouching(const std::vector<RigidShape>& shapes, int index, float margin,
                               std::vector<RigidBody>* bodies) {
    CORRODE_ASSERT(shapes.size() == bodies->size(), "one shape per body");
    CORRODE_ASSERT(index >= 0 && size_t(index) < bodies->size(), "body index");
    Vec3 lo, hi;
    worldBox((*bodies)[size_t(index)], shapes[size_t(index)], &lo, &hi);
    for (size_t j = 0; j < bodies->size(); ++j) {
        RigidBody& other = (*bodies)[j];
        if (int(j) == index || !other.dynamic || !other.sleeping) continue;
        Vec3 olo, ohi;
        worldBox(other, shapes[j], &olo, &ohi);
        if (boxesOverlap(lo, hi, olo, ohi, margin)) other.wake();
    }
}

void RigidSolver::step(const RigidSettings& settings, float dt, const Vec3& gravity,
                       const std::vector<RigidShape>& shapes, std::vector<RigidBody>* bodies,
                       RigidStats* stats) {
    CORRODE_ASSERT(shapes.size() == bodies->size(), "one shape per body");
    RigidStats localStats;
    RigidStats& st = stats ? *stats : localStats;
    st = RigidStats{};
    if (!(dt > 0.0f)) return;
    const size_t n = bodies->size();

    // 1. Detect contacts on the poses at the start of the step.
    {
        ScopedTimer timer(&st.detectMs);
        detect(settings, dt, shapes, bodies, &st);
    }

    ScopedTimer timer(&st.solveMs);
    mBackup = *bodies;
    mSolverBodies.resize(n);
    for (size_t i = 0; i < n; ++i) {
        const RigidBody& b = (*bodies)[i];
        SolverBody& sb = mSolverBodies[i];
        sb.com = b.worldCom();
        sb.rotation = b.pose.rotation;
        sb.active = b.dynamic && !b.sleeping;
        sb.v = sb.active ? b.linearVelocity : Vec3(0.0f);
        sb.w = sb.active ? b.angularVelocity : Vec3(0.0f);
        sb.invMass = sb.active ? b.inverseMass() : 0.0f;
        sb.invInertia = sb.active ? b.worldInverseInertia() : Mat3(0.0f);
        if (sb.active) ++st.awakeBodies;
    }

    // 2-5. Sub-steps on the contacts found above (Box2D v3's soft step).
    const int substeps = std::clamp(settings.substeps, 1, 16);
    const float h = dt / float(substeps);
    prepareContacts(settings, h, shapes, *bodies, &st);
    for (int sub = 0; sub < substeps; ++sub) {
        integrateVelocities(settings, h, gravity, *bodies);
        warmStart();
        for (int it = 0; it < settings.velocityIterations; ++it)
            solveContacts(settings, h, /*useBias=*/true);
        integratePositions(h);
        for (int it = 0; it < settings.relaxIterations; ++it)
            solveContacts(settings, h, /*useBias=*/false);
    }
    applyRestitution(settings);

    // Write back: pose.translation follows from the COM so the grid keeps its place in the body.
    for (size_t i = 0; i < n; ++i) {
        const SolverBody& sb = mSolverBodies[i];
        RigidBody& b = (*bodies)[i];
        if (!sb.active) continue;
        b.pose.rotation = sb.rotation;
        b.pose.translation = sb.com - sb.rotation * (b.pose.scale * b.comLocal());
        b.linearVelocity = sb.v;
        b.angularVelocity = sb.w;
        if (!isFinite(b)) {
            b = mBackup[i];
            b.linearVelocity = Vec3(0.0f);
            b.angularVelocity = Vec3(0.0f);
            st.nonFinite = true;
        }
    }

    // 6. Sleeping.
    for (size_t i = 0; i < n; ++i) {
        RigidBody& b = (*bodies)[i];
        if (!b.dynamic) continue;
        if (mSolverBodies[i].active) {
            const bool slow = glm::length(b.linearVelocity) < settings.sleepLinearSpeed &&
                              glm::length(b.angularVelocity) < settings.sleepAngularSpeed;
            b.sleepTimer = slow ? b.sleepTimer + dt : 0.0f;
            if (settings.allowSleep && b.sleepTimer >= settings.sleepTime) {
                b.sleeping = true;
                b.linearVelocity = Vec3(0.0f);
                b.angularVelocity = Vec3(0.0f);
            }
        }
        if (b.sleeping) ++st.sleepingBodies;
    }

    // Keep this step's contact forces (impulse per sub-step / h) to warm-start the next step.
    mCache.clear();
    for (const RigidContact& c : mContacts)
        mCache.push_back({idOf(shapes, c.bodyA), idOf(shapes, c.bodyB), c.localPointA, c.normalImpulse / h,
                          c.tangentImpulse / h});
    std::stable_sort(mCache.begin(), mCache.end(),
                     [](const CachedImpulse& x, const CachedImpulse& y) {
                         return std::tie(x.a, x.b) < std::tie(y.a, y.b);
                     });
}

void RigidSolver::detect(const RigidSettings& settings, float dt,
                         const std::vector<RigidShape>& shapes, std::vector<RigidBody>* bodies,
                         RigidStats* stats) {
    const size_t n = bodies->size();
    std::vector<RigidBody>& bs = *bodies;
    mWorldMin.resize(n);
    mWorldMax.resize(n);
    for (size_t i = 0; i < n; ++i) worldBox(bs[i], shapes[i], &mWorldMin[i], &mWorldMax[i]);

    // Speculative margin of a body: how far its points may move towards another in one step.
    auto reach = [&](size_t i) {
        const RigidBody& b = bs[i];
        if (!b.dynamic || b.sleeping) return 0.0f;
        return dt * (glm::length(b.linearVelocity) +
                     glm::length(b.angularVelocity) * boundingRadius(b, shapes[i]));
    };
    auto active = [&](size_t i) { return bs[i].dynamic && !bs[i].sleeping; };

    // Broad phase: all pairs in index order, ground first for each body.
    mPairs.clear();
    for (size_t i = 0; i < n; ++i) {
        if (settings.ground && active(i)) {
            ++stats->pairsTested;
            const float margin = settings.speculativeDistance + reach(i);
            if (mWorldMin[i].y <= settings.groundHeight + margin)
                mPairs.push_back({int(i), kGround, margin});
        }
        for (size_t j = i + 1; j < n; ++j) {
            if (!active(i) && !active(j)) continue;
            ++stats->pairsTested;
            const float margin = settings.speculativeDistance + reach(i) + reach(j);
            if (boxesOverlap(mWorldMin[i], mWorldMax[i], mWorldMin[j], mWorldMax[j], margin))
                mPairs.push_back({int(i), int(j), margin});
        }
    }
    stats->pairsOverlapping = int(mPairs.size());

    // Narrow phase: one output buffer per pair, so the result does not depend on threads.
    if (mPairScratch.size() < mPairs.size()) mPairScratch.resize(mPairs.size());
    if (mPairContacts.size() < mPairs.size()) mPairContacts.resize(mPairs.size());
    parallelFor(0, int64_t(mPairs.size()), 1, [&](int64_t p0, int64_t p1) {
        for (int64_t p = p0; p < p1; ++p)
            detectPair(settings, shapes, bs, mPairs[size_t(p)], &mPairScratch[size_t(p)],
                       &mPairContacts[size_t(p)]);
    });

    // Merge in pair order; a sleeping body touched by a moving awake body wakes. "Moving" uses
    // the velocities at the start of the step, so a body resting on a sleeper does not wake it.
    mContacts.clear();
    for (size_t p = 0; p < mPairs.size(); ++p) {
        const Pair& pair = mPairs[p];
        stats->candidatePoints += int(mPairScratch[p].candidates.size());
        const std::vector<RigidContact>& cs = mPairContacts[p];
        if (cs.empty()) continue;
        if (pair.b != kGround) {
            RigidBody& a = bs[size_t(pair.a)];
            RigidBody& b = bs[size_t(pair.b)];
            auto moving = [&](const RigidBody& body) {
                return body.dynamic && !body.sleeping &&
                       (glm::length(body.linearVelocity) >= settings.sleepLinearSpeed ||
                        glm::length(body.angularVelocity) >= settings.sleepAngularSpeed);
            };
            if (a.dynamic && a.sleeping && moving(b)) {
                a.wake();
                ++stats->wokenByContact;
            } else if (b.dynamic && b.sleeping && moving(a)) {
                b.wake();
                ++stats->wokenByContact;
            }
        }
        for (const RigidContact& c : cs) {
            mContacts.push_back(c);
            stats->maxPenetration = std::max(stats->maxPenetration, -c.separation);
        }
    }
    stats->contacts = int(mContacts.size());
}

void RigidSolver::detectPair(const RigidSettings& settings, const std::vector<RigidShape>& shapes,
                             const std::vector<RigidBody>& bodies, const Pair& pair,
                             PairScratch* scratch, std::vector<RigidContact>* out) const {
    std::vector<Candidate>* candidates = &scratch->candidates;
    candidates->clear();
    out->clear();
    const RigidBody& a = bodies[size_t(pair.a)];
    const RigidShape& shapeA = shapes[size_t(pair.a)];
    const float margin = pair.margin;

    if (pair.b == kGround) {
        // Points of A against the plane y = groundHeight: s = y - h, normal +Y.
        if (shapeA.surfacePoints) {
            const std::vector<Vec3>& pts = *shapeA.surfacePoints;
            for (size_t k = 0; k < pts.size(); ++k) {
                const Vec3 w = a.pose.toWorld(pts[k]);
                const float s = w.y - settings.groundHeight;
                if (s < margin)
                    candidates->push_back({w - Vec3(0.0f, 0.5f * s, 0.0f), Vec3(0, 1, 0), s,
                                           uint32_t(k)});
            }
        }
    } else {
        const RigidBody& b = bodies[size_t(pair.b)];
        const RigidShape& shapeB = shapes[size_t(pair.b)];
        // Points of `pb` (P) against the field of `fb` (F). flip: P is body B of the pair.
        auto test = [&](const RigidBody& pb, const RigidShape& ps, const RigidBody& fb,
                        const RigidShape& fs, size_t fIndex, bool flip) {
            if (!ps.surfacePoints || !fs.phi) return;
            const ScalarGrid& grid = *fs.phi;
            const GridShape& g = grid.shape();
            const float h = g.spacing;
            // Trilinear samples are defined between the first and last cell centres.
            const Vec3 gridLo = g.origin + 0.5f * h;
            const Vec3 gridHi = g.origin + g.extent() - 0.5f * h;
            const float phiLimit = std::min(margin / fb.pose.scale, fs.band - h);
            // Reject P's points outside F's grown world box, in P's local frame.
            Vec3 boxLo(std::numeric_limits<float>::max()), boxHi(-boxLo);
            for (int c = 0; c < 8; ++c) {
                const Vec3 wc((c & 1) ? mWorldMax[fIndex].x + margin : mWorldMin[fIndex].x - margin,
                              (c & 2) ? mWorldMax[fIndex].y + margin : mWorldMin[fIndex].y - margin,
                              (c & 4) ? mWorldMax[fIndex].z + margin : mWorldMin[fIndex].z - margin);
                const Vec3 lc = pb.pose.toLocal(wc);
                boxLo = glm::min(boxLo, lc);
                boxHi = glm::max(boxHi, lc);
            }
            // P local -> F local: q = M p + t.
            const Quat rel = glm::inverse(fb.pose.rotation) * pb.pose.rotation;
            const Mat3 m = glm::mat3_cast(rel) * (pb.pose.scale / fb.pose.scale);
            const Vec3 t = fb.pose.toLocal(pb.pose.translation);
            const std::vector<Vec3>& pts = *ps.surfacePoints;
            for (size_t k = 0; k < pts.size(); ++k) {
                const Vec3& p = pts[k];
                if (p.x < boxLo.x || p.y < boxLo.y || p.z < boxLo.z || p.x > boxHi.x ||
                    p.y > boxHi.y || p.z > boxHi.z)
                    continue;
                const Vec3 q = m * p + t;
                if (q.x < gridLo.x || q.y < gridLo.y || q.z < gridLo.z || q.x > gridHi.x ||
                    q.y > gridHi.y || q.z > gridHi.z)
                    continue;  // outside the grid: no contact
                const float phi = grid.sample(q);
                if (!(phi < phiLimit)) continue;
                // Normal: the field's gradient. It is shorter than 1 near an edge or corner of
                // the solid (central differences straddle the kink), where its direction is
                // ambiguous (a point on P's face over F's edge would be pushed sideways). There it
                // is blended with the point owner's own surface normal, each weighted by how close
                // to unit length it is (w = 0 at |g| <= 0.86, about an edge's, 1 at |g| >= 0.96),
                // so a face normal wins over an edge's and coincident edges give their bisector.
                const Vec3 gF = fb.pose.dirToWorld(gradient(grid, q));
                const float lenF = glm::length(gF);
                if (!(lenF > 0.1f)) continue;  // clamped or medial-axis region: no usable normal
                Vec3 nF = gF / lenF;  // out of F, towards P
                const float wF = std::clamp((lenF - 0.86f) * 10.0f, 0.0f, 1.0f);
                if (wF < 1.0f && ps.phi) {  // F's normal is ambiguous here: ask P's surface
                    const Vec3 gP = pb.pose.dirToWorld(gradient(*ps.phi, p));
                    const float lenP = glm::length(gP);
                    if (lenP > 0.1f) {
                        float wP = std::clamp((lenP - 0.86f) * 10.0f, 0.0f, 1.0f);
                        float wFF = wF;
                        if (wFF + wP <= 0.0f) wFF = wP = 1.0f;  // both ambiguous: the bisector
                        const Vec3 blend = wFF * nF - wP * gP / lenP;
                        const float len = glm::length(blend);
                        if (len > 1e-3f) nF = blend / len;
                    }
                }
                const float s = phi * fb.pose.scale;             // m, world
                const Vec3 w = pb.pose.toWorld(p);
                // Normal from B to A; the contact point is midway between P's point and F's
                // surface (w - s nF).
                const Vec3 normal = flip ? -nF : nF;
                const uint32_t feature = uint32_t(k) | (flip ? kFeatureOfB : 0u);
                candidates->push_back({w - 0.5f * s * nF, normal, s, feature});
            }
        };
        test(a, shapeA, b, shapeB, size_t(pair.b), false);
        test(b, shapeB, a, shapeA, size_t(pair.a), true);
    }
    if (candidates->empty()) return;

    // Reduction to at most maxContactsPerPair contacts that span the patch (the usual 4-point
    // manifold reduction, then farthest-point spread):
    //   1. the deepest (the lowest index among those within slop/4 of the deepest, so that float
    //      noise between near-equal points does not flip the choice from step to step);
    //   2. the farthest from it; 3. the largest triangle with 1-2; 4. the largest triangle on
    //      the other side of 1-2; 5+. the farthest from all kept.
    // Distances and areas are measured in the tangent plane of the deepest contact and weighted
    // by w(s) = 1 / (1 + ((s - s_min) / slop)^2), which prefers the deepest point of each
    // footprint (a bottom corner over the side-face point above it). Ties: the lower index.
    const std::vector<Candidate>& cands = *candidates;
    const int maxContacts = std::max(1, settings.maxContactsPerPair);
    const float slop = std::max(settings.slop, 1e-5f);
    float sMin = cands[0].separation;
    for (const Candidate& c : cands) sMin = std::min(sMin, c.separation);
    size_t first = 0;
    while (cands[first].separation > sMin + 0.25f * slop) ++first;
    const Vec3 n0 = cands[first].normal;
    auto weight = [&](size_t k) {
        const float e = (cands[k].separation - sMin) / slop;
        return 1.0f / (1.0f + e * e);
    };
    auto planar = [&](const Vec3& d) { return d - n0 * glm::dot(d, n0); };
    std::vector<size_t>& kept = scratch->kept;  // at most maxContacts
    kept.clear();
    kept.push_back(first);
    auto argmax = [&](auto score) {
        float best = 0.0f;
        size_t next = cands.size();
        for (size_t k = 0; k < cands.size(); ++k) {
            const float v = score(k) * weight(k);
            if (v > best) {
                best = v;
                next = k;
            }
        }
        return next;  // cands.size(): nothing with a positive score
    };
    const Vec3 p0 = cands[first].point;
    if (maxContacts >= 2) {
        const size_t k1 = argmax([&](size_t k) {
            const Vec3 d = planar(cands[k].point - p0);
            return glm::dot(d, d);
        });
        if (k1 < cands.size()) {
            kept.push_back(k1);
            const Vec3 edge = cands[k1].point - p0;
            auto signedArea = [&](size_t k) {
                return glm::dot(glm::cross(edge, cands[k].point - p0), n0);
            };
            if (maxContacts >= 3) {
                const size_t k2 = argmax([&](size_t k) { return std::abs(signedArea(k)); });
                if (k2 < cands.size()) {
                    kept.push_back(k2);
                    const float side = signedArea(k2) > 0.0f ? 1.0f : -1.0f;
                    if (maxContacts >= 4) {
                        const size_t k3 = argmax([&](size_t k) { return -side * signedArea(k); });
                        if (k3 < cands.size()) kept.push_back(k3);
                    }
                }
            }
        }
    }
    if (int(kept.size()) < maxContacts && kept.size() >= 4) {
        std::vector<float>& dist2 = scratch->dist2;
        dist2.assign(cands.size(), std::numeric_limits<float>::max());
        for (size_t k = 0; k < cands.size(); ++k)
            for (size_t j : kept) {
                const Vec3 d = planar(cands[k].point - cands[j].point);
                dist2[k] = std::min(dist2[k], glm::dot(d, d));
            }
        while (int(kept.size()) < maxContacts) {
            const size_t k = argmax([&](size_t i) { return dist2[i]; });
            if (k >= cands.size()) break;  // every footprint coincides with a kept one
            kept.push_back(k);
            for (size_t i = 0; i < cands.size(); ++i) {
                const Vec3 d = planar(cands[i].point - cands[k].point);
                dist2[i] = std::min(dist2[i], glm::dot(d, d));
            }
        }
    }
    // One normal per flat patch: contacts within ~20 degrees of the deepest's normal share the
    // depth-weighted mean normal of all candidates in that cone. Per-point SDF normals differ
    // slightly near the (cell-rounded) edges of a face, and such position-dependent normals are
    // non-conservative: in a stack they pump energy into rocking. Curved or multi-facet contacts
    // (normals farther apart) keep their own normals.
    Vec3 patchNormal(0.0f);
    const float cosCone = 0.94f;  // cos 20 degrees
    for (size_t k = 0; k < cands.size(); ++k)
        if (glm::dot(cands[k].normal, n0) > cosCone) patchNormal += weight(k) * cands[k].normal;
    patchNormal = glm::normalize(patchNormal);
    for (size_t k : kept) {
        const Candidate& c = cands[k];
        RigidContact rc;
        rc.bodyA = pair.a;
        rc.bodyB = pair.b;
        rc.feature = c.feature;
        rc.point = c.point;
        rc.localPointA = a.pose.toLocal(c.point);
        rc.normal = glm::dot(c.normal, n0) > cosCone ? patchNormal : c.normal;
        rc.separation = c.separation;
        out->push_back(rc);
    }
}

namespace {

// Soft constraint coefficients (Box2D v3 b2MakeSoft): a spring-damper of frequency `hertz` and
// damping ratio `zeta`, integrated implicitly over a sub-step h.
struct Softness {
    float biasRate = 0.0f;      // 1/s: bias velocity per metre of penetration
    float massScale = 1.0f;
    float impulseScale = 0.0f;
};

Softness makeSoft(float hertz, float zeta, float h) {
    if (!(hertz > 0.0f)) return Softness{};
    const float omega = 2.0f * float(kPi) * hertz;
    const float a1 = 2.0f * zeta + h * omega;
    const float a2 = h * omega * a1;
    const float a3 = 1.0f / (1.0f + a2);
    return {omega / a1, a2 * a3, a3};
}

}  // namespace

void RigidSolver::prepareContacts(const RigidSettings& settings, float h,
                                  const std::vector<RigidShape>& shapes,
                                  const std::vector<RigidBody>& bodies, RigidStats* stats) {
    static const SolverBody kGroundBody{};  // static: zero mass and velocity
    mCacheUsed.assign(mCache.size(), 0);
    // Contacts with a static (or sleeping) body are twice as stiff, as in Box2D v3.
    const float hertz = std::min(settings.contactHertz, 0.25f / h);
    const Softness soft = makeSoft(hertz, settings.contactDampingRatio, h);
    const Softness staticSoft = makeSoft(2.0f * hertz, settings.contactDampingRatio, h);
    for (RigidContact& c : mContacts) {
        const SolverBody& a = mSolverBodies[size_t(c.bodyA)];
        const SolverBody& b = c.bodyB == kGround ? kGroundBody : mSolverBodies[size_t(c.bodyB)];
        const RigidBody& ra = bodies[size_t(c.bodyA)];
        c.armA = c.point - a.com;
        c.armB = c.bodyB == kGround ? c.point : c.point - b.com;
        c.localArmA = glm::inverse(a.rotation) * c.armA;
        c.localArmB = c.bodyB == kGround ? c.point : glm::inverse(b.rotation) * c.armB;
        if (c.bodyB == kGround) {
            c.friction = std::sqrt(ra.friction * settings.groundFriction);
            c.restitution = std::max(ra.restitution, settings.groundRestitution);
        } else {
            const RigidBody& rb = bodies[size_t(c.bodyB)];
            c.friction = std::sqrt(ra.friction * rb.friction);
            c.restitution = std::max(ra.restitution, rb.restitution);
        }
        const Softness& sc = a.active && b.active ? soft : staticSoft;
        c.biasRate = sc.biasRate;
        c.massScale = sc.massScale;
        c.impulseScale = sc.impulseScale;
        tangentBasis(c.normal, &c.tangent1, &c.tangent2);
        // Effective mass along a direction d: 1 / (1/mA + 1/mB + (rA x d).IA^-1(rA x d) + ...).
        auto effectiveMass = [&](const Vec3& d) {
            const Vec3 ca = glm::cross(c.armA, d), cb = glm::cross(c.armB, d);
            const float k = a.invMass + b.invMass + glm::dot(ca, a.invInertia * ca) +
                            glm::dot(cb, b.invInertia * cb);
            return k > 0.0f ? 1.0f / k : 0.0f;
        };
        c.normalMass = effectiveMass(c.normal);
        c.tangentMass1 = effectiveMass(c.tangent1);
        c.tangentMass2 = effectiveMass(c.tangent2);
        const Vec3 dv = a.v + glm::cross(a.w, c.armA) - b.v - glm::cross(b.w, c.armB);
        c.approachSpeed = glm::dot(dv, c.normal);
        c.normalImpulse = 0.0f;
        c.maxNormalImpulse = 0.0f;
        c.tangentImpulse = Vec3(0.0f);
        if (settings.warmStarting) {
            // The nearest unused contact of the same pair from the last step, in A's frame.
            const CachedImpulse key{idOf(shapes, c.bodyA), idOf(shapes, c.bodyB), Vec3(0.0f), 0.0f,
                                    Vec3(0.0f)};
            const auto range = std::equal_range(
                mCache.begin(), mCache.end(), key,
                [](const CachedImpulse& x, const CachedImpulse& y) {
                    return std::tie(x.a, x.b) < std::tie(y.a, y.b);
                });
            float best = settings.warmStartDistance * settings.warmStartDistance;
            size_t found = mCache.size();
            for (auto it = range.first; it != range.second; ++it) {
                const size_t k = size_t(it - mCache.begin());
                const Vec3 d = it->localPointA - c.localPointA;
                const float d2 = glm::dot(d, d);
                if (!mCacheUsed[k] && d2 <= best) {
                    best = d2;
                    found = k;
                }
            }
            if (found < mCache.size()) {
                mCacheUsed[found] = 1;
                ++stats->warmStarted;
                const CachedImpulse& ci = mCache[found];
                c.normalImpulse = ci.normalForce * h;
                const Vec3 t = ci.tangentForce * h;
                c.tangentImpulse = t - c.normal * glm::dot(t, c.normal);
            }
        }
    }
}

void RigidSolver::integrateVelocities(const RigidSettings& settings, float h,
                                      const Vec3& gravity, const std::vector<RigidBody>& bodies) {
    for (size_t i = 0; i < mSolverBodies.size(); ++i) {
        SolverBody& sb = mSolverBodies[i];
        if (!sb.active) continue;
        sb.v += gravity * h;
        sb.v *= 1.0f / (1.0f + h * settings.linearDamping);
        sb.w *= 1.0f / (1.0f + h * settings.angularDamping);
        if (settings.gyroscopic) {
            // Implicit Euler on I dw/dt = -w x I w in body axes, one Newton step (Catto 2015):
            // f(w) = I (w - w0) + h w x I w,  J = I + h (skew(w) I - skew(I w)),  w -= J^-1 f.
            const Mat3& inertia = bodies[i].inertiaLocal();
            const Vec3 wb = glm::inverse(sb.rotation) * sb.w;
            const Vec3 iw = inertia * wb;
            const Vec3 f = h * glm::cross(wb, iw);
            const Mat3 jac = inertia + h * (skew(wb) * inertia - skew(iw));
            if (std::abs(glm::determinant(jac)) > 0.0f) {
                const Vec3 wNew = wb - glm::inverse(jac) * f;
                if (isFinite(wNew)) sb.w = sb.rotation * wNew;
            }
        }
        const float speed = glm::length(sb.w);
        if (speed > settings.maxAngularSpeed) sb.w *= settings.maxAngularSpeed / speed;
    }
}

void RigidSolver::integratePositions(float h) {
    for (SolverBody& sb : mSolverBodies) {
        if (!sb.active) continue;
        sb.com += sb.v * h;
        sb.rotation = rotateBy(sb.rotation, sb.w * h);
    }
}

void RigidSolver::applyImpulse(const RigidContact& c, const Vec3& p) {
    SolverBody& a = mSolverBodies[size_t(c.bodyA)];
    a.v += a.invMass * p;
    a.w += a.invInertia * glm::cross(c.armA, p);
    if (c.bodyB != kGround) {
        SolverBody& b = mSolverBodies[size_t(c.bodyB)];
        b.v -= b.invMass * p;
        b.w -= b.invInertia * glm::cross(c.armB, p);
    }
}

Vec3 RigidSolver::relativeVelocity(const RigidContact& c) const {
    const SolverBody& a = mSolverBodies[size_t(c.bodyA)];
    Vec3 dv = a.v + glm::cross(a.w, c.armA);
    if (c.bodyB != kGround) {
        const SolverBody& b = mSolverBodies[size_t(c.bodyB)];
        dv -= b.v + glm::cross(b.w, c.armB);
    }
    return dv;
}

void RigidSolver::warmStart() {
    for (const RigidContact& c : mContacts) {
        const Vec3 p = c.normal * c.normalImpulse + c.tangentImpulse;
        if (p != Vec3(0.0f)) applyImpulse(c, p);
    }
}

void RigidSolver::solveContacts(const RigidSettings& settings, float h, bool useBias) {
    const float invH = 1.0f / h;
    for (RigidContact& c : mContacts) {
        const SolverBody& a = mSolverBodies[size_t(c.bodyA)];
        const bool bActive = c.bodyB != kGround && mSolverBodies[size_t(c.bodyB)].active;
        if (!a.active && !bActive) continue;
        // Current separation, linearised about detection: the material points that met at
        // `point` have moved apart by (pA - pB) since.
        const Vec3 pA = a.com + a.rotation * c.localArmA;
        Vec3 pB = c.point;
        if (c.bodyB != kGround) {
            const SolverBody& b = mSolverBodies[size_t(c.bodyB)];
            pB = b.com + b.rotation * c.localArmB;
        }
        const float s = c.separation + glm::dot(c.normal, pA - pB);
        // Normal: a gap s > 0 may close within the sub-step (speculative: v_n >= -s/h); within
        // the slop the contact is rigid (v_n >= 0); a penetration beyond the slop is pushed out
        // by the soft spring (bias), which the relax sweeps (useBias = false) then take back out
        // of the velocities.
        float bias = 0.0f, massScale = 1.0f, impulseScale = 0.0f;
        if (s > 0.0f) {
            bias = s * invH;
        } else if (useBias && s < -settings.slop) {
            bias = std::max(c.biasRate * (s + settings.slop), -settings.maxPushOutSpeed);
            massScale = c.massScale;
            impulseScale = c.impulseScale;
        }
        {
            const float vn = glm::dot(relativeVelocity(c), c.normal);
            const float impulse =
                -c.normalMass * massScale * (vn + bias) - impulseScale * c.normalImpulse;
            const float total = std::max(c.normalImpulse + impulse, 0.0f);
            const float delta = total - c.normalImpulse;
            c.normalImpulse = total;
            c.maxNormalImpulse = std::max(c.maxNormalImpulse, total);
            applyImpulse(c, c.normal * delta);
        }
        // Friction: impulse in the tangent plane, clamped to the disc mu * lambda_n.
        {
            const Vec3 dv = relativeVelocity(c);
            const float l1 = -c.tangentMass1 * glm::dot(dv, c.tangent1);
            const float l2 = -c.tangentMass2 * glm::dot(dv, c.tangent2);
            Vec3 total = c.tangentImpulse + l1 * c.tangent1 + l2 * c.tangent2;
            const float maxF = c.friction * c.normalImpulse;
            const float len = glm::length(total);
            if (len > maxF) total *= len > 0.0f ? maxF / len : 0.0f;
            const Vec3 delta = total - c.tangentImpulse;
            c.tangentImpulse = total;
            applyImpulse(c, delta);
        }
    }
}

void RigidSolver::applyRestitution(const RigidSettings& settings) {
    // Contacts that approached faster than the threshold and took an impulse bounce to
    // v_n = -e v_n0 (Box2D v3); a few sweeps share the bounce between simultaneous contacts.
    for (int it = 0; it < settings.restitutionIterations; ++it) {
        for (RigidContact& c : mContacts) {
            if (c.restitution <= 0.0f || c.approachSpeed > -settings.restitutionThreshold ||
                c.maxNormalImpulse <= 0.0f)
                continue;
            const float vn = glm::dot(relativeVelocity(c), c.normal);
            const float impulse = -c.normalMass * (vn + c.restitution * c.approachSpeed);
            const float total = std::max(c.normalImpulse + impulse, 0.0f);
            const float delta = total - c.normalImpulse;
            c.normalImpulse = total;
            applyImpulse(c, c.normal * delta);
        }
    }
}

}  // namespace corrode
