// The discrete momentum observer and the 2R arm: the arithmetic of Python's
// `sensorless.core.observer.observer_step` and `sensorless.core.planar2r.Planar2R`, operation
// by operation in the same order (exp and the trigonometric functions of the C library may
// differ from numpy's vectorized ones by one unit in the last place).
#include <algorithm>
#include <cmath>
#include <string>

#include "sensorless/sensorless.hpp"

#ifndef SENSORLESS_VERSION
#define SENSORLESS_VERSION "unknown"
#endif

namespace sensorless {

const char* version() { return SENSORLESS_VERSION; }

namespace {

void check_finite(const char* name, const double* x, std::size_t n) {
  for (std::size_t i = 0; i < n; ++i)
    if (!std::isfinite(x[i]))
      throw InputError(std::string(name) + " must be finite, got a non-finite value at index " +
                       std::to_string(i));
}

std::string repr(double x) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.17g", x);
  return buf;
}

}  // namespace

// ------------------------------------------------------------------------------ Planar2R
Planar2R::Planar2R(const Planar2RParams& p) {
  const double v[] = {p.m1, p.m2, p.l1, p.l2, p.I1, p.I2, p.h1, p.h2};
  for (double x : v)
    if (!(x > 0.0 && std::isfinite(x)))
      throw InputError("Planar2RParams: masses, lengths and inertias must be finite and > 0");
  if (!(p.g0 >= 0.0 && std::isfinite(p.g0)))
    throw InputError("Planar2RParams.g0 must be finite and >= 0 m/s²");
  if (p.h1 > p.l1 || p.h2 > p.l2)
    throw InputError("Planar2RParams: centre of mass must lie on the link (h_k <= l_k)");
  a_ = p.I1 + p.m1 * (p.h1 * p.h1) + p.I2 + p.m2 * (p.l1 * p.l1 + p.h2 * p.h2);
  b_ = p.m2 * p.l1 * p.h2;
  delta_ = p.I2 + p.m2 * (p.h2 * p.h2);
  g1_ = p.g0 * (p.m1 * p.h1 + p.m2 * p.l1);
  g2_ = p.g0 * p.m2 * p.h2;
}

void Planar2R::terms(const double* q, const double* qd, double* p, double* alpha, double* g) {
  const double c2 = std::cos(q[1]);
  const double m12 = delta_ + b_ * c2;
  p[0] = (a_ + 2.0 * b_ * c2) * qd[0] + m12 * qd[1];
  p[1] = m12 * qd[0] + delta_ * qd[1];
  const double s12 = std::sin(q[0] + q[1]);
  const double h = b_ * std::sin(q[1]);
  const double g0 = g1_ * std::sin(q[0]) + g2_ * s12, g1 = g2_ * s12;
  alpha[0] = g0;  // eq. (4): α_i = g_i − ½ q̇ᵀ (∂M/∂q_i) q̇, ∂M/∂q1 = 0
  alpha[1] = g1 + h * qd[0] * (qd[0] + qd[1]);
  if (g != nullptr) {
    g[0] = g0;
    g[1] = g1;
  }
}

// ---------------------------------------------------------------------- MomentumObserver
MomentumObserver::MomentumObserver(Dynamics& model, std::vector<double> K)
    : model_(&model), n_(model.n()), K_(std::move(K)) {
  if (K_.size() != n_)
    throw InputError("K must have " + std::to_string(n_) + " entries, got " +
                     std::to_string(K_.size()));
  for (std::size_t i = 0; i < n_; ++i)
    if (!(K_[i] > 0.0 && std::isfinite(K_[i])))
      throw InputError("K must be finite and > 0 [1/s], got K[" + std::to_string(i) +
                       "] = " + repr(K_[i]));
  for (auto* v : {&phi_, &p_, &alpha_, &g_, &r_, &p_new_, &alpha_new_, &g_new_})
    v->assign(n_, 0.0);
}

void MomentumObserver::reset(double t, const double* q, const double* qd) {
  if (!std::isfinite(t)) throw InputError("t must be finite [s], got " + repr(t));
  check_finite("q", q, n_);
  check_finite("qd", qd, n_);
  model_->terms(q, qd, p_.data(), alpha_.data(), g_.data());
  std::fill(r_.begin(), r_.end(), 0.0);
  t_ = t;
  phi_dt_ = -1.0;
  started_ = true;
}

void MomentumObserver::restore(double t, const double* p, const double* alpha,
                               const double* r) {
  if (!std::isfinite(t)) throw InputError("t must be finite [s], got " + repr(t));
  check_finite("p", p, n_);
  check_finite("alpha", alpha, n_);
  check_finite("r", r, n_);
  std::copy(p, p + n_, p_.begin());
  std::copy(alpha, alpha + n_, alpha_.begin());
  std::copy(r, r + n_, r_.begin());
  t_ = t;
  phi_dt_ = -1.0;
  started_ = true;
}

const double* MomentumObserver::update(double t, const double* q, const double* qd,
                                       const double* tau_prev) {
  if (!started_) throw std::logic_error("MomentumObserver.update called before reset(t, q, qd)");
  if (!std::isfinite(t)) throw InputError("t must be finite [s], got " + repr(t));
  const double dt = t - t_;
  if (!(dt > 0.0))
    throw InputError("sample time must increase: t=" + repr(t) + " after t=" + repr(t_));
  check_finite("q", q, n_);
  check_finite("qd", qd, n_);
  check_finite("tau_prev", tau_prev, n_);
  model_->terms(q, qd, p_new_.data(), alpha_new_.data(), g_new_.data());
  if (dt != phi_dt_) {  // exp(−K Δt) only when the sample time changes
    for (std::size_t i = 0; i < n_; ++i) phi_[i] = std::exp(-K_[i] * dt);
    phi_dt_ = dt;
  }
  for (std::size_t i = 0; i < n_; ++i) {
    const double tau_c_mean =
        (p_new_[i] - p_[i]) / dt - tau_prev[i] + 0.5 * (alpha_[i] + alpha_new_[i]);
    r_[i] = phi_[i] * r_[i] + (1.0 - phi_[i]) * tau_c_mean;
  }
  p_.swap(p_new_);
  alpha_.swap(alpha_new_);
  g_.swap(g_new_);
  t_ = t;
  return r_.data();
}

// ---------------------------------------------------------------------- StateLevels
StateLevels::StateLevels(const StateThresholdCoefficients& c, Dynamics* model)
    : c_(c), model_(model), n_(c.ma.size()) {
  if (n_ == 0) throw InputError("thresholds: ma must have one entry per joint");
  for (const auto* v : {&c_.mb, &c_.mc, &c_.band, &c_.md})
    if (v->size() != n_)
      throw InputError("thresholds: ma, mb, mc, band and md must have " + std::to_string(n_) +
                       " entries each");
  if (!(c_.v_band > 0.0 && std::isfinite(c_.v_band)))
    throw InputError("thresholds: v_band must be finite and > 0 rad/s, got " + repr(c_.v_band));
  if (c_.hold_samples < 1) throw InputError("thresholds: hold_samples must be >= 1");
  if (!(c_.collision_factor >= 1.0 && std::isfinite(c_.collision_factor)))
    throw InputError("thresholds: collision_factor must be finite and >= 1");
  if (c_.load_term && model_ == nullptr)
    throw InputError("thresholds with a load term need the model (for g(q))");
  if (model_ != nullptr && model_->n() != n_)
    throw InputError("model has " + std::to_string(model_->n()) + " joints, the thresholds " +
                     std::to_string(n_));
  if (!(c_.me.empty() || c_.me.size() == n_))
    throw InputError("thresholds: me must have " + std::to_string(n_) + " entries or none");
  own_ = c_.load_term ? 2 * n_ + 2 : n_ + 2;  // where the |q̇_i| features start
  width_ = c_.me.empty() ? own_ : own_ + n_;
  block_.assign(c_.hold_samples * width_, 0.0);
  suffix_.assign(c_.hold_samples * width_, -INFINITY);
  prefix_.assign(width_, -INFINITY);
  feature_.assign(width_, 0.0);
  held_.assign(width_, 0.0);
  level_.assign(n_, 0.0);
  qd_prev_.assign(n_, 0.0);
  for (auto* v : {&p_, &a_, &g_, &zero_}) v->assign(n_, 0.0);
}

void StateLevels::set_model(Dynamics* model) {
  if (c_.load_term && model == nullptr)
    throw InputError("thresholds with a load term need the model (for g(q))");
  if (model != nullptr && model->n() != n_)
    throw InputError("model has " + std::to_string(model->n()) + " joints, the thresholds " +
                     std::to_string(n_));
  model_ = model;
}

void StateLevels::reset() {
  std::fill(suffix_.begin(), suffix_.end(), -INFINITY);
  std::fill(prefix_.begin(), prefix_.end(), -INFINITY);
  pos_ = 0;
  started_ = false;
}

const double* StateLevels::level(double t, const double* qd, const double* q) {
  if (!std::isfinite(t)) throw InputError("t must be finite [s], got " + repr(t));
  if (started_ && !(t > t_prev_))
    throw InputError("sample time must increase: t=" + repr(t) + " after t=" + repr(t_prev_));
  check_finite("qd", qd, n_);
  if (c_.load_term) {
    if (q == nullptr) throw InputError("this detector has a load term: give q");
    check_finite("q", q, n_);
  }
  double* f = feature_.data();
  double s = 0.0;
  for (std::size_t i = 0; i < n_; ++i) s += qd[i] * qd[i];
  f[0] = std::sqrt(s);  // ‖q̇‖
  s = 0.0;
  if (started_) {
    const double dt = t - t_prev_;
    for (std::size_t i = 0; i < n_; ++i) {
      const double qdd = (qd[i] - qd_prev_[i]) / dt;
      s += qdd * qdd;
    }
  }
  f[1] = std::sqrt(s);  // ‖q̈‖, 0 at the first sample
  for (std::size_t i = 0; i < n_; ++i) {
    const double x = qd[i] / c_.v_band;
    f[2 + i] = std::exp(-(x * x));  // the stiction band's weight
  }
  if (c_.load_term) {
    model_->terms(q, zero_.data(), p_.data(), a_.data(), g_.data());
    for (std::size_t i = 0; i < n_; ++i) f[n_ + 2 + i] = std::abs(g_[i]);
  }
  if (!c_.me.empty())
    for (std::size_t i = 0; i < n_; ++i) f[own_ + i] = std::abs(qd[i]);  // |q̇_i|
  std::copy(qd, qd + n_, qd_prev_.begin());
  t_prev_ = t;
  started_ = true;
  // peak hold: the van Herk / Gil-Werman blocks of Python's SlidingMax (constant work)
  const std::size_t w = c_.hold_samples;
  if (pos_ == w) {  // block complete: its suffix maxima serve the next w samples
    for (std::size_t j = 0; j < width_; ++j) {
      double m = -INFINITY;
      for (std::size_t k = w; k-- > 0;) {
        m = std::max(m, block_[k * width_ + j]);
        suffix_[k * width_ + j] = m;
      }
    }
    std::fill(prefix_.begin(), prefix_.end(), -INFINITY);
    pos_ = 0;
  }
  const std::size_t i = pos_;
  for (std::size_t j = 0; j < width_; ++j) {
    block_[i * width_ + j] = f[j];
    prefix_[j] = std::max(prefix_[j], f[j]);
    held_[j] = i + 1 < w ? std::max(prefix_[j], suffix_[(i + 1) * width_ + j]) : prefix_[j];
  }
  pos_ = i + 1;
  const double* h = held_.data();
  for (std::size_t k = 0; k < n_; ++k) {  // the order of StateThresholds.from_held
    double lv = c_.ma[k] + c_.mb[k] * h[0];
    lv += c_.mc[k] * h[1];
    lv += c_.band[k] * h[2 + k];
    if (c_.load_term) lv = lv + c_.md[k] * h[n_ + 2 + k];
    if (!c_.me.empty()) lv = lv + c_.me[k] * h[own_ + k];
    level_[k] = lv;
  }
  return level_.data();
}

int isolate_link(const double* r, const double* level, std::size_t n) {
  for (std::size_t i = n; i-- > 0;)
    if (std::abs(r[i]) > level[i]) return static_cast<int>(i) + 1;
  return 0;
}

// --------------------------------------------------------------------------------- batch
void terms_batch(Dynamics& model, std::size_t N, const double* q, const double* qd, double* p,
                 double* alpha, double* g) {
  const std::size_t n = model.n();
  for (std::size_t k = 0; k < N; ++k)
    model.terms(q + k * n, qd + k * n, p + k * n, alpha + k * n, g ? g + k * n : nullptr);
}

namespace {
void check_increasing(const double* t, std::size_t N) {
  for (std::size_t k = 0; k < N; ++k)
    if (!std::isfinite(t[k])) throw InputError("t must be finite, got t[" + std::to_string(k) + "] = " + repr(t[k]));
  for (std::size_t k = 1; k < N; ++k)
    if (!(t[k] > t[k - 1]))
      throw InputError("t must be strictly increasing: t[" + std::to_string(k) +
                       "] = " + repr(t[k]) + " s after " + repr(t[k - 1]) + " s");
}
}  // namespace

void residual_from_terms(const std::vector<double>& K, std::size_t N, std::size_t n,
                         const double* t, const double* p, const double* alpha,
                         const double* tau, double* r) {
  if (K.size() != n) throw InputError("K must have " + std::to_string(n) + " entries");
  check_increasing(t, N);
  if (N == 0) return;
  std::vector<double> phi(n, 1.0);
  double phi_dt = -1.0;
  std::fill(r, r + n, 0.0);
  for (std::size_t k = 1; k < N; ++k) {
    const double dt = t[k] - t[k - 1];
    if (dt != phi_dt) {
      for (std::size_t i = 0; i < n; ++i) phi[i] = std::exp(-K[i] * dt);
      phi_dt = dt;
    }
    const double *pk = p + k * n, *pp = pk - n, *ak = alpha + k * n, *ap = ak - n;
    const double* tp = tau + (k - 1) * n;
    const double* rp = r + (k - 1) * n;
    double* rk = r + k * n;
    for (std::size_t i = 0; i < n; ++i) {
      const double tau_c_mean = (pk[i] - pp[i]) / dt - tp[i] + 0.5 * (ap[i] + ak[i]);
      rk[i] = phi[i] * rp[i] + (1.0 - phi[i]) * tau_c_mean;
    }
  }
}

void residual_batch(Dynamics& model, const std::vector<double>& K, std::size_t N,
                    const double* t, const double* q, const double* qd, const double* tau,
                    double* r) {
  const std::size_t n = model.n();
  check_increasing(t, N);
  if (N == 0) return;
  MomentumObserver obs(model, K);
  obs.reset(t[0], q, qd);
  std::fill(r, r + n, 0.0);
  for (std::size_t k = 1; k < N; ++k) {
    const double* rk = obs.update(t[k], q + k * n, qd + k * n, tau + (k - 1) * n);
    std::copy(rk, rk + n, r + k * n);
  }
}

}  // namespace sensorless
