// Python bindings of the native core (nanobind): `sensorless._native`. Every call keeps the
// GIL: a Dynamics object's workspace serves one call at a time (one model may be shared by a
// live monitor and an offline analysis in two threads). The Python classes in
// `sensorless.core` keep their names and validation and call these when present; inputs here
// must already be float64, C-contiguous, of the right shape (TypeError or ValueError if not).
#include <nanobind/nanobind.h>
#include <nanobind/ndarray.h>
#include <nanobind/stl/optional.h>
#include <nanobind/stl/string.h>
#include <nanobind/stl/vector.h>

#include <cstring>
#include <optional>

// The per-sample calls take and return numpy arrays through the NumPy C API: a type and
// layout check and PyArray_SimpleNew cost tens of nanoseconds, nanobind's generic ndarray
// import and export some hundreds — more than the 2R's whole update.
#define NPY_NO_DEPRECATED_API NPY_1_7_API_VERSION
#include <numpy/arrayobject.h>

#include "sensorless/sensorless.hpp"

namespace nb = nanobind;
using namespace nb::literals;
using sensorless::Dynamics;

namespace {

using Vec = nb::ndarray<const double, nb::ndim<1>, nb::c_contig, nb::device::cpu>;
using Mat = nb::ndarray<const double, nb::ndim<2>, nb::c_contig, nb::device::cpu>;
using Array2 = nb::ndarray<nb::numpy, double, nb::ndim<2>>;

const double* vec(const char* name, const Vec& a, std::size_t n) {
  if (a.shape(0) != n)
    throw sensorless::InputError(std::string(name) + " must have shape (" + std::to_string(n) +
                                 ",), got (" + std::to_string(a.shape(0)) + ",)");
  return a.data();
}

const double* mat(const char* name, const Mat& a, std::size_t N, std::size_t n) {
  if (a.shape(0) != N || a.shape(1) != n)
    throw sensorless::InputError(std::string(name) + " must have shape (" + std::to_string(N) +
                                 ", " + std::to_string(n) + ")");
  return a.data();
}

// A new numpy array owning `size` doubles (freed with the array).
template <class Array>
Array new_array(std::initializer_list<std::size_t> shape, double** data) {
  std::size_t size = 1;
  for (auto s : shape) size *= s;
  auto* buf = new double[size > 0 ? size : 1];
  nb::capsule owner(buf, [](void* p) noexcept { delete[] static_cast<double*>(p); });
  *data = buf;
  return Array(buf, shape.size(), shape.begin(), owner);
}

// A new numpy float64 array of shape (n,) holding x.
nb::object copy_vec(const double* x, std::size_t n) {
  npy_intp dims[1] = {static_cast<npy_intp>(n)};
  PyObject* a = PyArray_SimpleNew(1, dims, NPY_DOUBLE);
  if (a == nullptr) throw nb::python_error();
  std::memcpy(PyArray_DATA(reinterpret_cast<PyArrayObject*>(a)), x, n * sizeof(double));
  return nb::steal(a);
}

// The data of `o` if it is a numpy float64 C-contiguous array of shape (n,); else TypeError
// (the Python API then converts the argument or names what is wrong with it).
const double* sample(const char* name, nb::handle o, std::size_t n) {
  PyObject* p = o.ptr();
  if (PyArray_Check(p)) {
    auto* a = reinterpret_cast<PyArrayObject*>(p);
    if (PyArray_TYPE(a) == NPY_DOUBLE && PyArray_NDIM(a) == 1 &&
        PyArray_DIM(a, 0) == static_cast<npy_intp>(n) && PyArray_IS_C_CONTIGUOUS(a))
      return static_cast<const double*>(PyArray_DATA(a));
  }
  throw nb::type_error((std::string(name) + " must be a float64 numpy array of shape (" +
                        std::to_string(n) + ",)").c_str());
}

}  // namespace

NB_MODULE(_native, m) {
  // Model objects cached by Python models that live in module globals are still alive when
  // the interpreter tears nanobind down: that is not a leak of the bindings.
  nb::set_leak_warnings(false);
  if (_import_array() < 0) throw nb::python_error();
  m.doc() = "Native core of sensorless: O(n) momentum terms, momentum observer, batch residual";
  m.attr("__version__") = sensorless::version();
  m.attr("pinocchio_version") = sensorless::pinocchio_version();

  m.def(
      "residual_from_terms",
      [](const Vec& K, const Vec& t, const Mat& p, const Mat& alpha, const Mat& tau) {
        const std::size_t N = t.shape(0), n = K.shape(0);
        std::vector<double> Kv(K.data(), K.data() + n);
        const double *pp = mat("p", p, N, n), *ap = mat("alpha", alpha, N, n),
                     *tp = mat("tau", tau, N, n);
        double* r;
        auto R = new_array<Array2>({N, n}, &r);
        sensorless::residual_from_terms(Kv, N, n, t.data(), pp, ap, tp, r);
        return R;
      },
      "K"_a, "t"_a, "p"_a, "alpha"_a, "tau"_a, "residual (N, n) [N·m] from p, alpha (N, n)");

  m.def(
      "isolate_link",
      [](const Vec& r, const Vec& level) {
        const std::size_t n = r.shape(0);
        return sensorless::isolate_link(r.data(), vec("level", level, n), n);
      },
      "r"_a, "level"_a, "eq. (8): the last joint with |r_i| > level_i, 1..n, or 0");

  nb::class_<Dynamics>(m, "Dynamics")
      .def_prop_ro("n", &Dynamics::n)
      .def(
          "terms",
          [](Dynamics& d, const Vec& q, const Vec& qd) {
            const std::size_t n = d.n();
            std::vector<double> p(n), a(n), g(n);
            d.terms(vec("q", q, n), vec("qd", qd, n), p.data(), a.data(), g.data());
            return nb::make_tuple(copy_vec(p.data(), n), copy_vec(a.data(), n),
                                  copy_vec(g.data(), n));
          },
          "q"_a, "qd"_a, "(p, alpha, g), each (n,): M(q) q̇ [N·m·s], g − Cᵀq̇ (+ friction), g(q)")
      .def(
          "terms_batch",
          [](Dynamics& d, const Mat& q, const Mat& qd) {
            const std::size_t n = d.n(), N = q.shape(0);
            const double* qp = mat("q", q, N, n);
            const double* vp = mat("qd", qd, N, n);
            double *p, *a, *g;
            auto P = new_array<Array2>({N, n}, &p);
            auto A = new_array<Array2>({N, n}, &a);
            auto G = new_array<Array2>({N, n}, &g);
            sensorless::terms_batch(d, N, qp, vp, p, a, g);
            return nb::make_tuple(P, A, G);
          },
          "q"_a, "qd"_a, "(p, alpha, g), each (N, n), for q, qd (N, n)")
      .def(
          "residual_batch",
          [](Dynamics& d, const Vec& K, const Vec& t, const Mat& q, const Mat& qd,
             const Mat& tau) {
            const std::size_t n = d.n(), N = t.shape(0);
            std::vector<double> Kv(vec("K", K, n), vec("K", K, n) + n);
            const double *qp = mat("q", q, N, n), *vp = mat("qd", qd, N, n),
                         *tp = mat("tau", tau, N, n);
            double* r;
            auto R = new_array<Array2>({N, n}, &r);
            sensorless::residual_batch(d, Kv, N, t.data(), qp, vp, tp, r);
            return R;
          },
          "K"_a, "t"_a, "q"_a, "qd"_a, "tau"_a, "residual (N, n) [N·m] over a log, r[0] = 0");

  nb::class_<sensorless::ArmDynamics, Dynamics>(m, "ArmDynamics")
      .def_static("from_serialized", &sensorless::ArmDynamics::from_serialized, "model_text"_a)
      .def_static("from_urdf", &sensorless::ArmDynamics::from_urdf, "path"_a,
                  "gravity"_a = std::vector<double>{0.0, 0.0, -9.81})
      .def(
          "set_friction",
          [](sensorless::ArmDynamics& d, std::vector<double> viscous, std::vector<double> coulomb,
             std::vector<double> offset, double smooth_velocity, std::vector<double> load,
             std::vector<double> scale, std::vector<double> stribeck,
             std::vector<double> stribeck_velocity) {
            d.set_friction({std::move(viscous), std::move(coulomb), std::move(offset),
                            smooth_velocity, std::move(load), std::move(scale),
                            std::move(stribeck), std::move(stribeck_velocity)});
          },
          "viscous"_a, "coulomb"_a, "offset"_a, "smooth_velocity"_a, "load"_a, "scale"_a,
          "stribeck"_a = std::vector<double>{}, "stribeck_velocity"_a = std::vector<double>{})
      .def_prop_ro("joint_names", &sensorless::ArmDynamics::joint_names)
      .def("serialized", &sensorless::ArmDynamics::serialized);

  nb::class_<sensorless::Planar2R, Dynamics>(m, "Planar2R")
      .def(
          "__init__",
          [](sensorless::Planar2R* self, double m1, double m2, double l1, double l2, double I1,
             double I2, double h1, double h2, double g0) {
            new (self) sensorless::Planar2R({m1, m2, l1, l2, I1, I2, h1, h2, g0});
          },
          "m1"_a, "m2"_a, "l1"_a, "l2"_a, "I1"_a, "I2"_a, "h1"_a, "h2"_a, "g0"_a);

  nb::class_<sensorless::StateLevels>(m, "StateLevels")
      .def(
          "__init__",
          [](sensorless::StateLevels* self, const Vec& ma, const Vec& mb, const Vec& mc,
             const Vec& band, const Vec& md, double v_band, std::size_t hold_samples,
             bool load_term, double collision_factor, Dynamics* model, std::vector<double> me) {
            const std::size_t n = ma.shape(0);
            auto v = [n](const char* name, const Vec& a) {
              const double* p = vec(name, a, n);
              return std::vector<double>(p, p + n);
            };
            new (self) sensorless::StateLevels(
                {v("ma", ma), v("mb", mb), v("mc", mc), v("band", band), v("md", md), v_band,
                 hold_samples, load_term, collision_factor, std::move(me)},
                model);
          },
          "ma"_a, "mb"_a, "mc"_a, "band"_a, "md"_a, "v_band"_a, "hold_samples"_a, "load_term"_a,
          "collision_factor"_a, "model"_a.none(), "me"_a = std::vector<double>{},
          nb::keep_alive<1, 11>())
      .def("reset", &sensorless::StateLevels::reset)
      .def("set_model", &sensorless::StateLevels::set_model, "model"_a.none(),
           nb::keep_alive<1, 2>())
      .def(
          "level",
          [](sensorless::StateLevels& d, double t, nb::handle qd, nb::handle q) {
            const std::size_t n = d.n();
            const double* qp = q.is_none() || !d.load_term() ? nullptr : sample("q", q, n);
            return copy_vec(d.level(t, sample("qd", qd, n), qp), n);
          },
          "t"_a, "qd"_a, "q"_a.none() = nb::none(),
          "lower level (n,) [N·m], a new array; qd, q: float64 arrays (n,)")
      .def_prop_ro("t_prev", &sensorless::StateLevels::t_prev);

  nb::class_<sensorless::MomentumObserver>(m, "MomentumObserver")
      .def(
          "__init__",
          [](sensorless::MomentumObserver* self, Dynamics& model, const Vec& K) {
            const double* k = vec("K", K, model.n());
            new (self) sensorless::MomentumObserver(model, {k, k + model.n()});
          },
          "model"_a, "K"_a, nb::keep_alive<1, 2>())
      .def(
          "reset",
          [](sensorless::MomentumObserver& o, double t, const Vec& q, const Vec& qd) {
            o.reset(t, vec("q", q, o.n()), vec("qd", qd, o.n()));
          },
          "t"_a, "q"_a, "qd"_a)
      .def(
          "update",
          [](sensorless::MomentumObserver& o, double t, nb::handle q, nb::handle qd,
             nb::handle tau_prev) {
            const std::size_t n = o.n();
            return copy_vec(o.update(t, sample("q", q, n), sample("qd", qd, n),
                                     sample("tau_prev", tau_prev, n)),
                            n);
          },
          "t"_a, "q"_a, "qd"_a, "tau_prev"_a,
          "residual (n,) [N·m], a new array; q, qd, tau_prev: float64 arrays (n,)")
      .def(
          "restore",
          [](sensorless::MomentumObserver& o, double t, const Vec& p, const Vec& alpha,
             const Vec& r) {
            const std::size_t n = o.n();
            o.restore(t, vec("p", p, n), vec("alpha", alpha, n), vec("r", r, n));
          },
          "t"_a, "p"_a, "alpha"_a, "r"_a, "continue from a state (t, p, alpha, r) [s, N·m·s, N·m, N·m]")
      .def_prop_ro("started", &sensorless::MomentumObserver::started)
      .def_prop_ro("t", &sensorless::MomentumObserver::t)
      // copies of the state (new arrays: not views of the observer's buffers)
      .def_prop_ro("r", [](const sensorless::MomentumObserver& o) { return copy_vec(o.r(), o.n()); },
                   nb::rv_policy::move)
      .def_prop_ro("p", [](const sensorless::MomentumObserver& o) { return copy_vec(o.p(), o.n()); },
                   nb::rv_policy::move)
      .def_prop_ro(
          "alpha", [](const sensorless::MomentumObserver& o) { return copy_vec(o.alpha(), o.n()); },
          nb::rv_policy::move)
      .def_prop_ro("g", [](const sensorless::MomentumObserver& o) { return copy_vec(o.g(), o.n()); },
                   nb::rv_policy::move);
}
