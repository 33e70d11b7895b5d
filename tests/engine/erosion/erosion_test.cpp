// The erosion and settling laws (erosion/erosion.h): eqs 7, 8 and 10 against hand values, and the
// validation messages.

#include "erosion/erosion.h"

#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <string>

namespace corrode {
namespace {

TEST(ErosionLaw, ShearStressIsAPowerLaw) {
    ErosionMaterial mat;
    mat.K = 2.0f;
    mat.m = 0.5f;
    // Eq 7: tau = K theta^m; 2 * sqrt(25) = 10 Pa.
    EXPECT_FLOAT_EQ(shearStress(mat, 25.0f), 10.0f);
    EXPECT_EQ(shearStress(mat, 0.0f), 0.0f);
    EXPECT_EQ(shearStress(mat, -1.0f), 0.0f);
    mat.m = 1.0f;  // Newtonian: linear
    EXPECT_FLOAT_EQ(shearStress(mat, 25.0f), 50.0f);
}

TEST(ErosionLaw, RateIsZeroAtAndBelowTheCriticalStress) {
    ErosionMaterial mat;
    mat.k = 3.0e-3f;
    mat.a = 1.0f;
    // Eq 8: eps = k (tau - tau_c)^a above tau_c, exactly 0 at and below it.
    EXPECT_EQ(erosionRate(mat, 5.0f, 2.0f), 3.0e-3f * 3.0f);
    EXPECT_EQ(erosionRate(mat, 2.0f, 2.0f), 0.0f);
    EXPECT_EQ(erosionRate(mat, 1.0f, 2.0f), 0.0f);
    EXPECT_EQ(erosionRate(mat, std::nanf(""), 2.0f), 0.0f);
    mat.a = 2.0f;
    EXPECT_FLOAT_EQ(erosionRate(mat, 5.0f, 2.0f), 3.0e-3f * 9.0f);
}

TEST(Settling, StokesSpeedMatchesTheHandValue) {
    SedimentSettings s;
    s.particleRadius = 1.0e-4f;
    s.particleDensity = 2650.0f;
    // 2/9 r^2 (rho_s - rho_f) g / mu = 2/9 * 1e-8 * 1650 * 9.81 / 1e-3 = 0.035970 m/s.
    const double hand = 2.0 / 9.0 * 1e-8 * 1650.0 * 9.81 / 1e-3;
    const float us = stokesSettlingSpeed(s, 1000.0f, 1.0e-3f, 9.81f);
    std::printf("stokes settling speed %.7f m/s, hand %.7f m/s (tolerance 1e-6 relative)\n", us,
                hand);
    EXPECT_NEAR(us, hand, 1e-6 * hand);
    EXPECT_EQ(stokesSettlingSpeed(s, SettlingFluid{}, 9.81f), us);
    // Lighter particles rise: negative speed along gravity.
    s.particleDensity = 900.0f;
    EXPECT_LT(stokesSettlingSpeed(s, 1000.0f, 1.0e-3f, 9.81f), 0.0f);
}

TEST(Settling, RichardsonZakiHindering) {
    SedimentSettings s;  // c_max 0.7, n 5
    // f(0.35) = 1 - 0.5^5 = 0.96875 (exact in binary).
    std::printf("f(0.35) = %.8f (expected 0.96875), f(0.7) = %g, f(0.9) = %g\n",
                hinderedSettling(s, 0.35f), hinderedSettling(s, 0.7f), hinderedSettling(s, 0.9f));
    EXPECT_NEAR(hinderedSettling(s, 0.35f), 0.96875f, 1e-6f);
    EXPECT_EQ(hinderedSettling(s, 0.7f), 0.0f);
    EXPECT_EQ(hinderedSettling(s, 0.9f), 0.0f);
    EXPECT_EQ(hinderedSettling(s, 0.0f), 1.0f);
    EXPECT_EQ(hinderedSettling(s, -0.1f), 1.0f);
    // Monotone: nothing settles faster than at c = 0.
    float prev = 1.0f;
    for (float c = 0.0f; c <= 0.75f; c += 0.01f) {
        const float f = hinderedSettling(s, c);
        EXPECT_LE(f, prev);
        EXPECT_GE(f, 0.0f);
        prev = f;
    }
    EXPECT_FLOAT_EQ(sedimentFraction(s, 265.0f), 0.1f);
}

// Each bad value gives a message naming its field.
TEST(ErosionValidate, BadValuesNameTheField) {
    EXPECT_EQ(validateErosionMaterial(ErosionMaterial{}), "");
    auto expectField = [](const std::string& msg, const std::string& field) {
        std::printf("  %-22s -> \"%s\"\n", field.c_str(), msg.c_str());
        EXPECT_EQ(msg.rfind(field + " ", 0), 0u) << msg;
    };
    struct Case {
        const char* field;
        void (*bad)(ErosionMaterial*);
    };
    const Case cases[] = {
        {"K", [](ErosionMaterial* m) { m->K = 0.0f; }},
        {"K", [](ErosionMaterial* m) { m->K = INFINITY; }},
        {"m", [](ErosionMaterial* m) { m->m = 0.0f; }},
        {"m", [](ErosionMaterial* m) { m->m = 1.5f; }},
        {"k", [](ErosionMaterial* m) { m->k = -1.0f; }},
        {"a", [](ErosionMaterial* m) { m->a = 0.0f; }},
        {"a", [](ErosionMaterial* m) { m->a = 5.0f; }},
        {"criticalShearStress", [](ErosionMaterial* m) { m->criticalShearStress = -0.5f; }},
        {"criticalShearStress", [](ErosionMaterial* m) { m->criticalShearStress = NAN; }},
    };
    for (const Case& c : cases) {
        ErosionMaterial mat;
        c.bad(&mat);
        expectField(validateErosionMaterial(mat), c.field);
    }
    EXPECT_EQ(validateSedimentSettings(SedimentSettings{}), "");
    EXPECT_EQ(validateSedimentSettings(SedimentSettings{}, SettlingFluid{}), "");
    struct SCase {
        const char* field;
        void (*bad)(SedimentSettings*, SettlingFluid*);
    };
    const SCase scases[] = {
        {"particleRadius", [](SedimentSettings* s, SettlingFluid*) { s->particleRadius = 0.0f; }},
        {"particleRadius", [](SedimentSettings* s, SettlingFluid*) { s->particleRadius = 0.1f; }},
        {"particleDensity", [](SedimentSettings* s, SettlingFluid*) { s->particleDensity = -1.0f; }},
        {"particleDensity", [](SedimentSettings* s, SettlingFluid*) { s->particleDensity = 900.0f; }},
        {"maxFraction", [](SedimentSettings* s, SettlingFluid*) { s->maxFraction = 0.0f; }},
        {"maxFraction", [](SedimentSettings* s, SettlingFluid*) { s->maxFraction = 1.2f; }},
        {"exponent", [](SedimentSettings* s, SettlingFluid*) { s->exponent = 0.0f; }},
        {"density", [](SedimentSettings*, SettlingFluid* f) { f->density = 0.0f; }},
        {"viscosity", [](SedimentSettings*, SettlingFluid* f) { f->viscosity = -1e-3f; }},
    };
    for (const SCase& c : scases) {
        SedimentSettings s;
        SettlingFluid f;
        c.bad(&s, &f);
        expectField(validateSedimentSettings(s, f), c.field);
    }
    // Lighter particles are fine for the settings alone (no fluid to compare with).
    SedimentSettings light;
    light.particleDensity = 900.0f;
    EXPECT_EQ(validateSedimentSettings(light), "");
}

}  // namespace
}  // namespace corrode
