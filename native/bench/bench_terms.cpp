// bench_terms MODEL: per-sample cost [µs] in C++ of
//   * Pinocchio's crba + computeCoriolisMatrix + computeGeneralizedGravity (what an observer
//     built on the matrices calls each sample, as the C++ observer libraries do);
//   * Pinocchio's rnea (M q̇ with zero gravity) + Coriolis matrix + gravity (the Python
//     reference's calls);
//   * sensorless::ArmDynamics::terms (the O(n) pass) and MomentumObserver::update.
// MODEL is a serialized Pinocchio model (`model.saveToString()`). Prints one JSON object.
#include <sensorless/sensorless.hpp>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <random>
#include <sstream>
#include <vector>

#include "pinocchio/algorithm/crba.hpp"
#include "pinocchio/algorithm/rnea.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/serialization.hpp"

namespace {
template <class F>
double best_us(F&& f, int reps, int rounds = 7) {  // best of rounds: the least disturbed
  double best = 1e300;
  for (int r = 0; r < rounds; ++r) {
    const auto t0 = std::chrono::steady_clock::now();
    for (int k = 0; k < reps; ++k) f(k);
    const auto t1 = std::chrono::steady_clock::now();
    best = std::min(best, std::chrono::duration<double, std::micro>(t1 - t0).count() / reps);
  }
  return best;
}
volatile double sink;
}  // namespace

int main(int argc, char** argv) {
  if (argc != 2) {
    std::fprintf(stderr, "usage: bench_terms MODEL\n");
    return 2;
  }
  std::ifstream in(argv[1]);
  std::stringstream text;
  text << in.rdbuf();
  pinocchio::Model model;
  model.loadFromString(text.str());
  pinocchio::Data data(model);
  pinocchio::Model model0 = model;
  model0.gravity.setZero();
  pinocchio::Data data0(model0);
  auto arm = sensorless::ArmDynamics::from_serialized(text.str());
  const int n = model.nv, S = 1024, reps = 20000;
  std::mt19937 gen(0);
  std::uniform_real_distribution<double> u(-1.0, 1.0);
  std::vector<Eigen::VectorXd> q(S, Eigen::VectorXd(n)), v(S, Eigen::VectorXd(n));
  for (int s = 0; s < S; ++s)
    for (int i = 0; i < n; ++i) q[s][i] = u(gen), v[s][i] = u(gen);
  const Eigen::VectorXd zero = Eigen::VectorXd::Zero(n);
  std::vector<double> p(n), a(n), g(n), tau(n, 0.1);

  const double crba_us = best_us(
      [&](int k) {
        const int s = k % S;
        pinocchio::crba(model, data, q[s]);
        pinocchio::computeCoriolisMatrix(model, data, q[s], v[s]);
        pinocchio::computeGeneralizedGravity(model, data, q[s]);
        sink = data.M(0, 0) + data.C(0, 0) + data.g[0];
      },
      reps);
  const double rnea_us = best_us(
      [&](int k) {
        const int s = k % S;
        pinocchio::rnea(model0, data0, q[s], zero, v[s]);
        pinocchio::computeCoriolisMatrix(model, data, q[s], v[s]);
        pinocchio::computeGeneralizedGravity(model, data, q[s]);
        sink = data0.tau[0] + data.C(0, 0) + data.g[0];
      },
      reps);
  const double terms_us = best_us(
      [&](int k) {
        const int s = k % S;
        arm.terms(q[s].data(), v[s].data(), p.data(), a.data(), g.data());
        sink = p[0] + a[0];
      },
      reps);
  sensorless::MomentumObserver obs(arm, std::vector<double>(n, 50.0));
  obs.reset(0.0, q[0].data(), v[0].data());
  const double update_us = best_us(
      [&](int k) {
        static double t = 0.0;
        t += 1e-3;
        const int s = k % S;
        sink = obs.update(t, q[s].data(), v[s].data(), tau.data())[0];
      },
      reps);
  std::printf(
      "{\"joints\": %d, \"pinocchio_crba_coriolis_gravity_us\": %.4f, "
      "\"pinocchio_rnea_coriolis_gravity_us\": %.4f, \"terms_us\": %.4f, \"update_us\": %.4f}\n",
      n, crba_us, rnea_us, terms_us, update_us);
  return 0;
}
