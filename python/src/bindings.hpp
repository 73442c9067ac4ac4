#pragma once
// Pieces shared by the files of the Python extension module _aorl (python/aorl wraps it in the public API).

#include <string>

#include <Eigen/Core>
#include <nlohmann/json.hpp>
#include <pybind11/numpy.h>
#include <pybind11/pybind11.h>

#include "aorl/config/scenario.hpp"

namespace aorl::python {

namespace py = pybind11;

/// The scenario a Python aorl.Scenario holds: the resolved scenario and how it was loaded, so that set() can load it
/// again with one more override and report errors exactly as the CLI's --set does.
struct ScenarioHandle {
  config::Scenario scenario;
  std::string source;                   ///< Preset name or TOML file path; "" when built from TOML text.
  std::string text;                     ///< The TOML text, when built from text.
  std::string base_dir;                 ///< Resolves relative paths of TOML text.
  std::vector<std::string> overrides;   ///< "dotted.key=value" in the order applied.
};

/// A JSON value as the Python object json.loads() gives.
py::object to_python(const nlohmann::json& value);

/// Reads `value` as a 1-D array of `size` real numbers (float64 after conversion) into `out`, for the argument
/// `what`: raises TypeError for a non-numeric dtype (bool, complex, object, str), ValueError for another shape or, if
/// `finite`, for a NaN or infinite component (naming the argument and the values).
void read_vector(py::handle value, Eigen::Index size, const char* what, bool finite, Eigen::Ref<Eigen::VectorXd> out);

/// Raises TypeError, naming the argument `what`, unless `array` has a real number dtype (floating or integer).
void require_real(const py::array& array, const char* what);

/// An array's shape as Python writes it, without the parentheses: "3," or "2, 1".
std::string shape_text(const py::array& array);

/// A new float64 array holding `v`.
py::array_t<double> vector_array(const Eigen::Ref<const Eigen::VectorXd>& v);

/// A new float64 array (rows x cols, C order) holding `m`.
py::array_t<double> matrix_array(const Eigen::Ref<const Eigen::MatrixXd>& m);

void bind_scenario(py::module_& m);
void bind_environments(py::module_& m);
void bind_controllers(py::module_& m);
void bind_runtime(py::module_& m);
void bind_compare(py::module_& m);

}  // namespace aorl::python
