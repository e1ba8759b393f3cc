// sensorless: the generalized-momentum residual of De Luca & Mattone (ICRA 2005) for a C++
// control loop. Units are SI: joint positions [rad | m], velocities [rad/s | m/s], torques
// [N·m | N], momenta [N·m·s]. Every array argument is `n` contiguous doubles.
//
// The public API depends on the standard library only (Pinocchio stays behind ArmDynamics'
// implementation), so a controller links `sensorless::sensorless` without Eigen or Boost.
// Objects are not thread-safe: give each loop its own (they hold their workspace).
// Nothing allocates after construction, except `reset` of a detector's history (none) — the
// per-sample calls `terms`, `update` and `level` do not allocate.
#pragma once

#include <cstddef>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <vector>

namespace sensorless {

/// The version of the library (also the Python package's).
const char* version();
/// The Pinocchio version the library was built against (it must be the one loaded).
const char* pinocchio_version();

/// A bad argument (wrong size, non-positive gain, non-finite sample, time not increasing).
class InputError : public std::invalid_argument {
 public:
  using std::invalid_argument::invalid_argument;
};

/// What the observer needs of a rigid arm `M(q) q̈ + C(q, q̇) q̇ + g(q) = τ + τ_c` (eq. 1):
/// the momentum balance `ṗ = τ + τ_c − α(q, q̇)`, `α = g − Cᵀq̇ (+ friction)` (eq. 4).
class Dynamics {
 public:
  virtual ~Dynamics() = default;
  /// Number of joints.
  virtual std::size_t n() const = 0;
  /// `p = M(q) q̇` [N·m·s], `alpha = g − Cᵀq̇ + τ_f(q̇, g)` [N·m] and `g(q)` [N·m] at
  /// `q` [rad], `qd` [rad/s]; each output `n` doubles (`g` may be null).
  virtual void terms(const double* q, const double* qd, double* p, double* alpha,
                     double* g) = 0;
};

/// Joint friction `τ_f = s (F_v q̇ + (F_c + F_l |g(q)| + F_s exp(−(q̇/v_st)²)) tanh(q̇ / v_s)
/// + τ_0)` [N·m], as the Python `JointFriction` (empty `load`: no load term; empty `scale`:
/// s = 1; empty `stribeck`: no Stribeck term).
struct JointFriction {
  std::vector<double> viscous;  ///< F_v [N·m·s/rad], >= 0
  std::vector<double> coulomb;  ///< F_c [N·m], >= 0
  std::vector<double> offset;   ///< τ_0 [N·m]
  double smooth_velocity = 0.01;  ///< v_s [rad/s], > 0
  std::vector<double> load;     ///< F_l [-], >= 0, or empty
  std::vector<double> scale;    ///< s [-], > 0, or empty
  std::vector<double> stribeck;  ///< F_s [N·m], >= 0, or empty
  std::vector<double> stribeck_velocity;  ///< v_st [rad/s], > 0 (with `stribeck`)
};

/// A serial (or tree) arm of revolute and prismatic joints from a Pinocchio model, with
/// armature, payloads already in its inertias, and optional friction. `terms` is one O(n)
/// Newton–Euler pass that forms neither M nor C (derivation in arm_dynamics.cpp).
class ArmDynamics final : public Dynamics {
 public:
  /// From `pinocchio::Model::saveToString()` (Python: `model.saveToString()`): locked
  /// joints, armature, gravity and identified inertias carry over.
  static ArmDynamics from_serialized(const std::string& model_text);
  /// From a URDF file (every joint free; gravity `(0, 0, −9.81)` m/s² unless given).
  static ArmDynamics from_urdf(const std::string& path,
                               const std::vector<double>& gravity = {0.0, 0.0, -9.81});

  /// Movable, not copyable; a moved-from object may only be assigned to or destroyed.
  ArmDynamics(ArmDynamics&&) noexcept;
  ArmDynamics& operator=(ArmDynamics&&) noexcept;
  ~ArmDynamics() override;

  std::size_t n() const override;
  void terms(const double* q, const double* qd, double* p, double* alpha, double* g) override;
  /// Add friction to `alpha` (replaces any earlier one).
  void set_friction(const JointFriction& friction);
  /// Joint names, base to tip (Pinocchio order).
  std::vector<std::string> joint_names() const;
  /// The Pinocchio model it holds, serialized (round trip of `from_serialized`).
  std::string serialized() const;

 private:
  struct Impl;
  explicit ArmDynamics(std::unique_ptr<Impl> impl);
  std::unique_ptr<Impl> impl_;
};

/// The paper's planar 2R arm under gravity in closed form (Python `Planar2R`, same formulas).
struct Planar2RParams {
  double m1 = 0.193, m2 = 0.073;     ///< masses [kg]
  double l1 = 0.1492, l2 = 0.381;    ///< link lengths [m]
  double I1 = 0.0015, I2 = 1.949e-4; ///< inertias about the centres of mass [kg·m²]
  double h1 = 0.1032, h2 = 0.084;    ///< joint → centre of mass [m]
  double g0 = 9.81;                  ///< gravity [m/s²]
};

class Planar2R final : public Dynamics {
 public:
  explicit Planar2R(const Planar2RParams& params = {});
  std::size_t n() const override { return 2; }
  void terms(const double* q, const double* qd, double* p, double* alpha, double* g) override;

 private:
  double a_, b_, delta_, g1_, g2_;
};

/// Discrete momentum observer (eq. 5): exact zero-order-hold solution of `ṙ = K(τ_c − r)`
/// (eq. 7) with the trapezoid on `α`, for any (also non-uniform) sample times:
///
///   τ̄_c,k = (p_k − p_{k−1}) / Δt_k − τ_{k−1} + (α_{k−1} + α_k) / 2
///   r_k   = Φ_k r_{k−1} + (1 − Φ_k) τ̄_c,k,   Φ_k = exp(−K Δt_k)
///
/// The same arithmetic, in the same order, as Python's `observer_step`.
class MomentumObserver {
 public:
  /// `model` must outlive the observer; `K` (n) [1/s], each > 0 and finite.
  MomentumObserver(Dynamics& model, std::vector<double> K);
  std::size_t n() const { return n_; }
  /// Start at time `t` [s] with `r = 0` from `q` [rad], `qd` [rad/s].
  void reset(double t, const double* q, const double* qd);
  /// Residual `r` (n) [N·m] at time `t` [s] > the previous one; `tau_prev` [N·m] is the torque
  /// applied since the previous sample. Throws InputError (state unchanged) on a time that
  /// does not increase or a non-finite input. The pointer stays valid until the next call.
  const double* update(double t, const double* q, const double* qd, const double* tau_prev);
  /// Continue from a state: time `t` [s], momentum `p`, `alpha` and residual `r` (n each) of
  /// the last sample (e.g. a state carried over to a model whose parameters changed).
  void restore(double t, const double* p, const double* alpha, const double* r);
  bool started() const { return started_; }
  double t() const { return t_; }
  const double* r() const { return r_.data(); }
  const double* p() const { return p_.data(); }
  const double* alpha() const { return alpha_.data(); }
  const double* g() const { return g_.data(); }  ///< g(q) at the last sample [N·m]
  const std::vector<double>& K() const { return K_; }

 private:
  Dynamics* model_;
  std::size_t n_;
  std::vector<double> K_, phi_, p_, alpha_, g_, r_, p_new_, alpha_new_, g_new_;
  double t_ = 0.0, phi_dt_ = -1.0;
  bool started_ = false;
};

/// State-dependent two-level collision thresholds (Python `StateLevels`): each sample,
/// the lower (contact) level of joint i is
///
///   θ_i = m a_i + m b_i H‖q̇‖ + m c_i H‖q̈‖ + β F_c,i H(exp(−(q̇_i / v_band)²)) + m d_i H|g_i(q)|
///         + m e_i H|q̇_i|
///
/// with q̈ the backward difference of q̇ over the actual step (0 at the first sample) and H
/// the maximum over the last `hold_samples` samples; the upper (collision) level is
/// `collision_factor · θ`. The coefficients are `StateThresholds.coefficients()`.
struct StateThresholdCoefficients {
  std::vector<double> ma, mb, mc, band, md;  ///< (n) each [N·m, N·m·s/rad, N·m·s²/rad, N·m, -]
  double v_band = 0.05;                       ///< [rad/s], > 0
  std::size_t hold_samples = 30;              ///< >= 1
  bool load_term = false;                     ///< the m d H|g| term (then give a model)
  double collision_factor = 2.0;              ///< >= 1
  std::vector<double> me;                     ///< (n) [N·m·s/rad] the own-speed term, or empty
};

class StateLevels {
 public:
  /// `model` (for g(q)) is needed with a load term and must then outlive the detector.
  explicit StateLevels(const StateThresholdCoefficients& c, Dynamics* model = nullptr);
  std::size_t n() const { return n_; }
  double collision_factor() const { return c_.collision_factor; }
  /// Forget the peak hold and the previous sample.
  void reset();
  /// Lower level (n) [N·m] at time `t` [s] from `qd` [rad/s] and `q` [rad] (read only with a
  /// load term). Throws InputError, state unchanged, on a non-finite value or a time that
  /// does not increase. The pointer stays valid until the next call.
  const double* level(double t, const double* qd, const double* q);
  /// Compute g(q) with `model` from now on (e.g. after a payload changed its inertias); the
  /// peak hold is kept. `model` must outlive the detector.
  void set_model(Dynamics* model);
  /// Whether the level has the m d H|g| term (then `level` reads q).
  bool load_term() const { return c_.load_term; }
  /// Time of the previous sample [s], NaN before the first.
  double t_prev() const { return started_ ? t_prev_ : std::numeric_limits<double>::quiet_NaN(); }

 private:
  StateThresholdCoefficients c_;
  Dynamics* model_;
  std::size_t n_, width_, own_ = 0, pos_ = 0;
  std::vector<double> block_, suffix_, prefix_, feature_, held_, level_, qd_prev_;
  std::vector<double> p_, a_, g_, zero_;  // the model's terms, for g(q)
  double t_prev_ = 0.0;
  bool started_ = false;
};

/// eq. (8): the collided link is the last joint whose |r_i| exceeds its level: 1…n, or 0.
int isolate_link(const double* r, const double* level, std::size_t n);

/// Residual over a recorded log, sample by sample with MomentumObserver's arithmetic:
/// `t` (N) [s] strictly increasing, `q`, `qd`, `tau` (N × n, row-major) [rad, rad/s, N·m],
/// `tau[k]` applied over `[t_k, t_{k+1}]`; writes `r` (N × n) [N·m], `r[0] = 0`.
void residual_batch(Dynamics& model, const std::vector<double>& K, std::size_t N,
                    const double* t, const double* q, const double* qd, const double* tau,
                    double* r);

/// The residual from precomputed terms `p`, `alpha` (N × n) — the same recursion as
/// residual_batch, for a caller that already has them (offline analysis also needs `g`).
void residual_from_terms(const std::vector<double>& K, std::size_t N, std::size_t n,
                         const double* t, const double* p, const double* alpha,
                         const double* tau, double* r);

/// `p`, `alpha`, `g` (each N × n, row-major) for `q`, `qd` (N × n).
void terms_batch(Dynamics& model, std::size_t N, const double* q, const double* qd, double* p,
                 double* alpha, double* g);

}  // namespace sensorless
