// Equivalent quantities and the Rayleigh time step against hand-computed values.
#include <gtest/gtest.h>

#include <cmath>

#include "engine/material.hpp"

using namespace ss;

TEST(Material, EffectiveModulusOfIdenticalMaterials) {
  // E* = E / (2 (1 - nu^2)) for two identical bodies: 2e8 / (2 * 0.91) = 1.0989011e8 Pa.
  Material m{2e8, 0.3, 7900};
  EXPECT_NEAR(effective_modulus(m, m), 1.0989010989e8, 1e-2);
}

TEST(Material, EffectiveModulusOfDifferentMaterials) {
  // (0.91/2e8 + 0.75/1e9)^-1 = (4.55e-9 + 0.75e-9)^-1 = 1.886792e8 Pa.
  Material a{2e8, 0.3, 7900}, b{1e9, 0.5, 2000};
  EXPECT_NEAR(effective_modulus(a, b), 1.0 / 5.3e-9, 1.0);
}

TEST(Material, EffectiveShearModulus) {
  // G = 2e8 / 2.6 = 7.6923e7; G* = (2 * 1.7 / G)^-1 = G / 3.4 = 2.262443e7 Pa.
  Material m{2e8, 0.3, 7900};
  EXPECT_NEAR(effective_shear_modulus(m, m), 2e8 / 2.6 / 3.4, 1e-3);
}

TEST(Material, EffectiveRadiusAndMass) {
  EXPECT_DOUBLE_EQ(effective_radius(10e-6, 10e-6), 5e-6);
  EXPECT_NEAR(effective_radius(10e-6, 30e-6), 7.5e-6, 1e-18);
  EXPECT_DOUBLE_EQ(effective_mass(2.0, 2.0), 1.0);
}

TEST(Material, DampingRatioLimits) {
  EXPECT_DOUBLE_EQ(damping_ratio_beta(0.0), 1.0);  // finite limit at e -> 0
  EXPECT_DOUBLE_EQ(damping_ratio_beta(1.0), 0.0);
  // e = 0.6: -ln 0.6 / sqrt(pi^2 + ln^2 0.6) = 0.5108256 / 3.1828549 = 0.1604915.
  EXPECT_NEAR(damping_ratio_beta(0.6), 0.16049, 1e-5);
  EXPECT_TRUE(std::isfinite(damping_ratio_beta(1e-300)));
  EXPECT_NEAR(damping_ratio_beta(1e-300), 1.0, 0.01);
}

TEST(Material, RayleighTime) {
  // pi * 5e-6 * sqrt(2 * 7900 * 1.3 / 2e8) / (0.163 * 0.3 + 0.8766)
  // = 1.5708e-5 * sqrt(1.027e-4) / 0.9255 = 1.5708e-5 * 1.013410e-2 / 0.9255 = 1.72000e-7 s.
  Material m{2e8, 0.3, 7900};
  EXPECT_NEAR(rayleigh_time(5e-6, m), 1.72000e-7, 2e-10);
  // The reference time step (0.1 of it, D = 10 um) is "about 8 ns" per spreading-scene.md
  // for the smallest particles of the powder (R about 2.5 um).
  EXPECT_NEAR(0.1 * rayleigh_time(2.5e-6, m), 8.6e-9, 0.2e-9);
}

TEST(Material, SurfaceEnergyScaling) {
  // gamma_sim = gamma_ref (E_sim / E_ref)^(2/5): 0.5 mJ/m^2 at 2e8 -> 2e7 Pa is 0.5e-3 * 0.1^0.4.
  EXPECT_NEAR(scaled_surface_energy(0.5e-3, 2e7, 2e8), 0.5e-3 * 0.39810717, 1e-10);
  EXPECT_DOUBLE_EQ(scaled_surface_energy(0.5e-3, 2e8, 2e8), 0.5e-3);
}

TEST(Material, PullOffForce) {
  EXPECT_NEAR(jkr_pull_off_force(0.5e-3, 5e-6), 1.5 * M_PI * 0.5e-3 * 5e-6, 1e-20);
}
