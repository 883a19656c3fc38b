#pragma once
// Eigen -> numpy results of the per-tick bindings: a fresh float64 array, cheaply.
//
// nanobind's own Eigen -> numpy export goes through a Python-level array construction from a buffer description
// (a format string parsed per call), about 1 us per array; a tick's torque is a small vector returned every tick,
// so the tick bindings make it with numpy.empty(n) (one C call) and fill its buffer with memcpy instead. The result
// is a new, writable, C-contiguous float64 array owned by the caller, as before.

#include <nanobind/nanobind.h>

#include <Eigen/Core>

#include <cstring>

namespace locoqp::bindings {

inline nanobind::object freshVector(const Eigen::VectorXd& x) {
  // numpy.empty, looked up once and kept for the process (never released: no Python object destroyed at exit)
  static PyObject* const empty = nanobind::object(nanobind::module_::import_("numpy").attr("empty")).release().ptr();
  nanobind::object n = nanobind::steal(PyLong_FromSsize_t(static_cast<Py_ssize_t>(x.size())));
  nanobind::object out = nanobind::steal(PyObject_CallOneArg(empty, n.ptr()));
  if (!out.is_valid()) throw nanobind::python_error();
  Py_buffer view;
  if (PyObject_GetBuffer(out.ptr(), &view, PyBUF_WRITABLE | PyBUF_C_CONTIGUOUS) != 0) throw nanobind::python_error();
  std::memcpy(view.buf, x.data(), static_cast<std::size_t>(x.size()) * sizeof(double));
  PyBuffer_Release(&view);
  return out;
}

}  // namespace locoqp::bindings
