// The observer's terms p = M(q) q̇, Cᵀ(q, q̇) q̇ and g(q) of a Pinocchio model in one O(n)
// Newton–Euler pass, without forming M or the Coriolis matrix (De Luca & Ferrajoli, "A
// modified Newton-Euler method for dynamic computations in robot fault detection and
// control", ICRA 2009).
//
// Derivation (spatial algebra, Featherstone's notation; v = (linear, angular) as Pinocchio).
// Let S_i be the motion subspace of joint i, v_i = Σ_{k ∈ path(i)} S_k q̇_k the velocity of
// body i, I_i its spatial inertia, h_i = I_i v_i its momentum, and
// H_i = Σ_{j ∈ subtree(i)} h_j the momentum of the subtree carried by joint i, all in one
// frame. The kinetic energy is T = ½ Σ_j v_jᵀ I_j v_j.
//
// * Momentum. ∂v_j/∂q̇_i = S_i for j in subtree(i), so
//       p_i = ∂T/∂q̇_i = Σ_{j ∈ subtree(i)} S_iᵀ I_j v_j = S_iᵀ H_i        (+ armature_i q̇_i).
// * Cᵀq̇. With the Christoffel C (Ṁ = C + Cᵀ), Lagrange's equations read
//   ṗ = τ + ∂T/∂q − g, so Cᵀq̇ = ∂T/∂q (the paper's eq. 4). Turning joint i by ε moves
//   subtree(i) rigidly by exp(ε S_i): for k strictly inside the subtree, δS_k = ε S_i × S_k
//   (S_i itself is unchanged), hence δv_j = ε S_i × (v_j − v_i), and
//   δI_j = ε (S_i ×* I_j − I_j S_i ×). Using (a×)ᵀ = −a×* and h_j = I_j v_j:
//       δT_j / ε = h_jᵀ (S_i × (v_j − v_i)) − h_jᵀ (S_i × v_j) = −h_jᵀ (S_i × v_i)
//                = h_jᵀ (v_i × S_i) = −S_iᵀ (v_i ×* h_j),
//   so (Cᵀq̇)_i = ∂T/∂q_i = −S_iᵀ (v_i ×* H_i). Armature is constant: it adds nothing here.
// * Gravity. With the base accelerating by −g (Pinocchio's trick), the static wrench on
//   body j is I_j a_j^g with a_j^g the pure linear acceleration −g expressed in frame j;
//   g_i = S_iᵀ Σ_{j ∈ subtree(i)} I_j a_j^g.
// Every product S_iᵀ (·) is frame-invariant, so the pass runs in the local frames: a forward
// pass for liMi(q), v_i, h_i and a_i^g, a backward pass that transports H and the static
// wrench to the parent (liMi.act) and projects them on S_i. Cost: one SE3 product, one motion
// and two force transports, two inertia products per joint; no n×n quantity.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "pinocchio/algorithm/joint-configuration.hpp"
#include "pinocchio/algorithm/kinematics.hpp"
#include "pinocchio/multibody.hpp"
#include "pinocchio/parsers/urdf.hpp"
#include "pinocchio/serialization.hpp"
#include "sensorless/sensorless.hpp"

namespace sensorless {

namespace {

using pinocchio::Inertia;
using pinocchio::Motion;
using pinocchio::SE3;

struct Joint {
  int parent;          // index in the joint array of the parent body, −1 for the base
  std::size_t iv;      // index in q, q̇
  bool revolute;       // else prismatic
  int axis_id;         // 0, 1, 2: the axis is e_x, e_y, e_z (no sign); −1: any other axis
  Eigen::Vector3d axis;  // unit axis in the joint frame
  SE3 placement;       // parent joint frame → this joint frame at q = 0
  Inertia inertia;     // of the body moved by the joint, in its joint frame
  double armature;     // rotor inertia [kg·m²]
};

struct Work {
  Eigen::Matrix3d R;          // liMi: rotation, parent frame ← this frame
  Eigen::Vector3d t;          //       translation, in the parent frame [m]
  Eigen::Vector3d v, w;       // body velocity: linear [m/s], angular [rad/s]
  Eigen::Vector3d hl, ha;     // momentum h = I v: linear [N·s], angular [N·m·s]; then H
  Eigen::Vector3d fl, fa;     // static wrench I a^g: force [N], moment [N·m]; then subtree
  Eigen::Vector3d ag;         // −gravity in this frame [m/s²]
};

}  // namespace

const char* pinocchio_version() { return PINOCCHIO_VERSION; }

struct ArmDynamics::Impl {
  pinocchio::Model model;
  std::vector<Joint> joints;
  std::vector<Work> work;
  std::vector<double> gbuf;  // g(q) of the last pass (the friction load term needs it)
  Eigen::Vector3d minus_gravity;
  bool has_friction = false;
  std::vector<double> fv, fc, off, fl, fs, vst;  // friction coefficients, scale applied
  double vs = 0.01;

  explicit Impl(pinocchio::Model m) : model(std::move(m)) {
    const auto nv = static_cast<std::size_t>(model.nv);
    pinocchio::Data data(model);
    // one joint velocity of 1 at the neutral configuration reads each motion subspace
    pinocchio::forwardKinematics(model, data, pinocchio::neutral(model),
                                 Eigen::VectorXd::Ones(model.nv));
    for (pinocchio::JointIndex i = 1; i < static_cast<pinocchio::JointIndex>(model.njoints);
         ++i) {
      const auto& jm = model.joints[i];
      const std::string& name = model.names[i];
      if (jm.nv() != 1)
        throw InputError("joint '" + name + "' (" + jm.shortname() +
                         "): the native core takes revolute and prismatic joints only");
      const Motion s = data.joints[i].v();  // S_i · 1
      const double w = s.angular().norm(), l = s.linear().norm();
      Joint j;
      if (std::abs(w - 1.0) < 1e-12 && l < 1e-12) {
        j.revolute = true;
        j.axis = s.angular() / w;
      } else if (std::abs(l - 1.0) < 1e-12 && w < 1e-12) {
        j.revolute = false;
        j.axis = s.linear() / l;
      } else {
        throw InputError("joint '" + name + "' (" + jm.shortname() +
                         "): neither revolute nor prismatic, not supported natively");
      }
      j.axis_id = -1;
      for (int k = 0; k < 3; ++k)
        if (j.axis[k] == 1.0) j.axis_id = k;  // aligned (Pinocchio's RX, RY, RZ, PX, …)
      if (!data.joints[i].M().isIdentity(1e-12))
        throw InputError("joint '" + name + "': its transform at q = 0 is not the identity");
      const auto parent = model.parents[i];
      j.parent = static_cast<int>(parent) - 1;
      j.iv = static_cast<std::size_t>(jm.idx_v());
      j.placement = model.jointPlacements[i];
      j.inertia = model.inertias[i];
      j.armature = model.armature.size() ? model.armature[jm.idx_v()] : 0.0;
      joints.push_back(j);
    }
    if (joints.size() != nv) throw InputError("model: joints and velocities do not match");
    work.resize(joints.size());
    gbuf.assign(joints.size(), 0.0);
    minus_gravity = -model.gravity.linear();
  }
};

ArmDynamics::ArmDynamics(std::unique_ptr<Impl> impl) : impl_(std::move(impl)) {}
ArmDynamics::ArmDynamics(ArmDynamics&&) noexcept = default;
ArmDynamics& ArmDynamics::operator=(ArmDynamics&&) noexcept = default;
ArmDynamics::~ArmDynamics() = default;

ArmDynamics ArmDynamics::from_serialized(const std::string& model_text) {
  pinocchio::Model model;
  try {
    model.loadFromString(model_text);
  } catch (const std::exception& e) {
    throw InputError(std::string("model_text is not a serialized Pinocchio model: ") +
                     e.what());
  }
  return ArmDynamics(std::make_unique<Impl>(std::move(model)));
}

ArmDynamics ArmDynamics::from_urdf(const std::string& path, const std::vector<double>& gravity) {
  if (gravity.size() != 3 || !std::isfinite(gravity[0]) || !std::isfinite(gravity[1]) ||
      !std::isfinite(gravity[2]))
    throw InputError("gravity must be 3 finite numbers [m/s²]");
  pinocchio::Model model;
  try {
    pinocchio::urdf::buildModel(path, model);
  } catch (const std::exception& e) {
    throw InputError("URDF '" + path + "': " + e.what());
  }
  model.gravity.linear() << gravity[0], gravity[1], gravity[2];
  return ArmDynamics(std::make_unique<Impl>(std::move(model)));
}

std::size_t ArmDynamics::n() const { return impl_->joints.size(); }

std::vector<std::string> ArmDynamics::joint_names() const {
  return {impl_->model.names.begin() + 1, impl_->model.names.end()};
}

std::string ArmDynamics::serialized() const { return impl_->model.saveToString(); }

void ArmDynamics::set_friction(const JointFriction& f) {
  const std::size_t n = this->n();
  auto check = [n](const std::vector<double>& v, const char* name, bool optional) {
    if (!(v.size() == n || (optional && v.empty())))
      throw InputError(std::string("friction.") + name + " must have " + std::to_string(n) +
                       " entries");
  };
  check(f.viscous, "viscous", false);
  check(f.coulomb, "coulomb", false);
  check(f.offset, "offset", false);
  check(f.load, "load", true);
  check(f.scale, "scale", true);
  check(f.stribeck, "stribeck", true);
  check(f.stribeck_velocity, "stribeck_velocity", true);
  if (f.stribeck.empty() != f.stribeck_velocity.empty())
    throw InputError("friction.stribeck and friction.stribeck_velocity go together");
  for (double v : f.stribeck_velocity)
    if (!(v > 0.0 && std::isfinite(v)))
      throw InputError("friction.stribeck_velocity must be > 0 rad/s");
  if (!(f.smooth_velocity > 0.0 && std::isfinite(f.smooth_velocity)))
    throw InputError("friction.smooth_velocity must be > 0 rad/s");
  Impl& m = *impl_;
  m.fv.assign(n, 0.0);
  m.fc.assign(n, 0.0);
  m.off.assign(n, 0.0);
  m.fl.clear();
  m.fs.clear();
  m.vst = f.stribeck_velocity;
  bool any_load = false, any_stribeck = false;
  for (double x : f.load) any_load = any_load || x != 0.0;
  for (double x : f.stribeck) any_stribeck = any_stribeck || x != 0.0;
  for (std::size_t i = 0; i < n; ++i) {
    const double s = f.scale.empty() ? 1.0 : f.scale[i];
    m.fv[i] = s * f.viscous[i];  // the products Python's JointFriction forms once
    m.fc[i] = s * f.coulomb[i];
    m.off[i] = s * f.offset[i];
    if (any_load) m.fl.push_back(s * f.load[i]);
    if (any_stribeck) m.fs.push_back(s * f.stribeck[i]);
  }
  m.vs = f.smooth_velocity;
  m.has_friction = true;
}

void ArmDynamics::terms(const double* q, const double* qd, double* p, double* alpha,
                        double* g) {
  Impl& m = *impl_;
  const std::size_t nj = m.joints.size();
  // forward pass (base → tip), in each joint's frame:
  //   liMi = placement · joint(q_i);  v_i = liMiᵀ v_λ(i) + S_i q̇_i;  a_i^g = R_iᵀ a_λ(i)^g;
  //   h_i = I_i v_i;  f_i = I_i (a_i^g, 0)
  for (std::size_t i = 0; i < nj; ++i) {
    const Joint& j = m.joints[i];
    Work& w = m.work[i];
    const double qi = q[j.iv], vi = qd[j.iv];
    const Eigen::Matrix3d& Rp = j.placement.rotation();
    if (j.revolute) {
      const double c = std::cos(qi), s = std::sin(qi);
      if (j.axis_id >= 0) {  // rotation about a frame axis: two columns mix, one stays
        const int a = j.axis_id, b = (a + 1) % 3, d = (a + 2) % 3;
        w.R.col(a) = Rp.col(a);
        w.R.col(b) = c * Rp.col(b) + s * Rp.col(d);
        w.R.col(d) = c * Rp.col(d) - s * Rp.col(b);
      } else {
        w.R.noalias() = Rp * Eigen::AngleAxisd(qi, j.axis).toRotationMatrix();
      }
      w.t = j.placement.translation();
    } else {
      w.R = Rp;
      w.t.noalias() = j.placement.translation() + Rp * (j.axis * qi);
    }
    if (j.parent < 0) {
      w.v.setZero();
      w.w.setZero();
      w.ag.noalias() = w.R.transpose() * m.minus_gravity;
    } else {  // motion transport to the child frame: (Rᵀ(v − t × ω), Rᵀ ω)
      const Work& wp = m.work[static_cast<std::size_t>(j.parent)];
      w.v.noalias() = w.R.transpose() * (wp.v - w.t.cross(wp.w));
      w.w.noalias() = w.R.transpose() * wp.w;
      // a pure linear acceleration has the same value at every point: only rotate it
      w.ag.noalias() = w.R.transpose() * wp.ag;
    }
    if (j.revolute)
      w.w += j.axis * vi;
    else
      w.v += j.axis * vi;
    // spatial inertia (mass m, centre of mass c, rotational inertia I_c about c):
    //   I (v, ω) = (m (v − c × ω), I_c ω + c × m (v − c × ω))
    const Inertia& I = j.inertia;
    const Eigen::Vector3d& c = I.lever();
    w.hl.noalias() = I.mass() * (w.v - c.cross(w.w));
    w.ha.noalias() = I.inertia() * w.w;
    w.ha += c.cross(w.hl);
    w.fl.noalias() = I.mass() * w.ag;
    w.fa.noalias() = c.cross(w.fl);
  }
  // backward pass (tip → base): project on S_i, then carry the subtree sums to the parent
  for (std::size_t k = nj; k-- > 0;) {
    const Joint& j = m.joints[k];
    Work& w = m.work[k];
    double pi, ct, gi;
    // (v, ω) ×* (H_l, H_a) = (ω × H_l, ω × H_a + v × H_l); (Cᵀq̇)_i = −S_iᵀ (v_i ×* H_i)
    if (j.revolute) {
      pi = j.axis.dot(w.ha);
      ct = -j.axis.dot(w.w.cross(w.ha) + w.v.cross(w.hl));
      gi = j.axis.dot(w.fa);
    } else {
      pi = j.axis.dot(w.hl);
      ct = -j.axis.dot(w.w.cross(w.hl));
      gi = j.axis.dot(w.fl);
    }
    p[j.iv] = pi + j.armature * qd[j.iv];
    alpha[j.iv] = gi - ct;  // eq. (4): α = g − Cᵀq̇
    m.gbuf[j.iv] = gi;
    if (j.parent >= 0) {  // force transport to the parent frame: (R f, R n + t × R f)
      Work& wp = m.work[static_cast<std::size_t>(j.parent)];
      const Eigen::Vector3d hl = w.R * w.hl, fl = w.R * w.fl;
      wp.hl += hl;
      wp.ha.noalias() += w.R * w.ha;
      wp.ha += w.t.cross(hl);
      wp.fl += fl;
      wp.fa.noalias() += w.R * w.fa;
      wp.fa += w.t.cross(fl);
    }
  }
  if (m.has_friction) {  // Python's JointFriction.torque, term by term in its order
    const bool load = !m.fl.empty(), stribeck = !m.fs.empty();
    for (std::size_t i = 0; i < nj; ++i) {
      double level = load ? m.fc[i] + m.fl[i] * std::abs(m.gbuf[i]) : m.fc[i];
      if (stribeck) {
        const double x = qd[i] / m.vst[i];
        level = level + m.fs[i] * std::exp(-(x * x));
      }
      alpha[i] += m.fv[i] * qd[i] + level * std::tanh(qd[i] / m.vs) + m.off[i];
    }
  }
  if (g != nullptr) std::copy(m.gbuf.begin(), m.gbuf.end(), g);
}

}  // namespace sensorless
