// The extension module _aorl: errors, scenarios, telemetry files; the environments, controllers, runtime and compare
// are bound in their own files.

#include <cmath>
#include <cstring>
#include <filesystem>

#include <pybind11/stl.h>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "bindings.hpp"
#ifdef AORL_PYTHON_RT
#include "aorl/rt/model.hpp"
#endif

namespace aorl::python {

py::object to_python(const nlohmann::json& value) {
  // Kept for the process's life: a static py::object would be released after the interpreter has finalized.
  static const py::handle loads = py::object(py::module_::import("json").attr("loads")).release();
  return loads(value.dump());
}

namespace {

// The fast path of read_vector: a native-endian float64 1-D numpy array of `size`, read in place (true), else false.
bool read_float64_array(py::handle value, Eigen::Index size, Eigen::Ref<Eigen::VectorXd> out) {
  if (!py::detail::npy_api::get().PyArray_Check_(value.ptr())) return false;
  const auto* array = reinterpret_cast<const py::detail::PyArray_Proxy*>(value.ptr());
  const auto* descr = reinterpret_cast<const py::detail::PyArrayDescr_Proxy*>(array->descr);
  if (descr->type_num != py::detail::npy_api::NPY_DOUBLE_ || descr->byteorder == '>' || array->nd != 1 ||
      array->dimensions[0] != size) {
    return false;
  }
  for (Eigen::Index i = 0; i < size; ++i) std::memcpy(&out[i], array->data + i * array->strides[0], sizeof(double));
  return true;
}

}  // namespace

void read_vector(py::handle value, Eigen::Index size, const char* what, bool finite, Eigen::Ref<Eigen::VectorXd> out) {
  if (read_float64_array(value, size, out)) {
    if (finite && !out.allFinite()) {
      throw py::value_error(fmt::format("{}: [{}] is not finite (NaN or infinite component)", what,
                                        fmt::join(out.data(), out.data() + size, ", ")));
    }
    return;
  }
  py::array array = py::array::ensure(value);
  if (!array) {
    throw py::type_error(fmt::format("{}: expected an array of {} numbers, got {}", what, size,
                                     py::str(py::type::of(value).attr("__name__")).cast<std::string>()));
  }
  require_real(array, what);
  if (array.ndim() != 1 || array.shape(0) != size) {
    throw py::value_error(
        fmt::format("{}: shape ({}) does not match the expected ({},)", what, shape_text(array), size));
  }
  const auto doubles = py::array_t<double, py::array::forcecast>::ensure(array);
  const auto v = doubles.unchecked<1>();
  for (Eigen::Index i = 0; i < size; ++i) out[i] = v(i);
  if (finite && !out.allFinite()) {
    throw py::value_error(fmt::format("{}: [{}] is not finite (NaN or infinite component)", what,
                                      fmt::join(out.data(), out.data() + size, ", ")));
  }
}

void require_real(const py::array& array, const char* what) {
  const char kind = array.dtype().kind();
  if (kind != 'f' && kind != 'i' && kind != 'u') {
    throw py::type_error(fmt::format("{}: dtype {} is not a real number type (expected float64, float32 or an integer "
                                     "type)", what, py::str(array.dtype()).cast<std::string>()));
  }
}

std::string shape_text(const py::array& array) {
  std::string shape;
  for (py::ssize_t d = 0; d < array.ndim(); ++d) shape += (d ? ", " : "") + std::to_string(array.shape(d));
  return array.ndim() == 1 ? shape + "," : shape;
}

py::array_t<double> vector_array(const Eigen::Ref<const Eigen::VectorXd>& v) {
  py::array_t<double> out(v.size());
  std::copy(v.data(), v.data() + v.size(), out.mutable_data());
  return out;
}

py::array_t<double> matrix_array(const Eigen::Ref<const Eigen::MatrixXd>& m) {
  py::array_t<double> out({m.rows(), m.cols()});
  auto a = out.mutable_unchecked<2>();
  for (Eigen::Index r = 0; r < m.rows(); ++r) {
    for (Eigen::Index c = 0; c < m.cols(); ++c) a(r, c) = m(r, c);
  }
  return out;
}

namespace {

ScenarioHandle load(const std::string& source, const std::vector<std::string>& overrides) {
  return {config::load_scenario(source, overrides), source, "", "", overrides};
}

ScenarioHandle parse(const std::string& text, const std::string& source, const std::string& base_dir,
                     const std::vector<std::string>& overrides) {
  return {config::parse_scenario(text, source, base_dir, overrides), "", text, base_dir, overrides};
}

// The handle with one more override, loaded as the first one was (the error names the key and value as --set does).
ScenarioHandle with_override(const ScenarioHandle& h, const std::string& assignment) {
  std::vector<std::string> overrides = h.overrides;
  overrides.push_back(assignment);
  if (h.source.empty()) {
    ScenarioHandle out = parse(h.text, h.scenario.name, h.base_dir, overrides);
    return out;
  }
  return load(h.source, overrides);
}

// A telemetry table (FITS or CSV) as (column names, rows x columns float64 array).
py::tuple read_table(const std::string& file) {
  const std::filesystem::path path(file);
  const std::string name = path.filename().string();
  const bool fits = name.ends_with(".fits") || name.ends_with(".fits.gz") || name.ends_with(".fit");
  io::CsvTable table;
  {
    py::gil_scoped_release release;
    table = fits ? io::read_fits(path) : io::read_csv(path);
  }
  return py::make_tuple(table.columns, matrix_array(table.data));
}

}  // namespace

void bind_scenario(py::module_& m) {
  py::class_<ScenarioHandle>(m, "ScenarioHandle", "A resolved scenario (wrapped by aorl.Scenario).")
      .def_property_readonly("name", [](const ScenarioHandle& h) { return h.scenario.name; })
      .def_property_readonly("description", [](const ScenarioHandle& h) { return h.scenario.description; })
      .def_property_readonly("source", [](const ScenarioHandle& h) { return h.source; })
      .def_property_readonly("overrides", [](const ScenarioHandle& h) { return h.overrides; })
      .def_property_readonly("rate_hz", [](const ScenarioHandle& h) { return h.scenario.loop.rate_hz; })
      .def_property_readonly("lag_frames", [](const ScenarioHandle& h) { return h.scenario.loop.lag_frames; })
      .def_property_readonly("episode_length", [](const ScenarioHandle& h) { return h.scenario.loop.episode_length; })
      .def_property_readonly("action_limit_rad",
                             [](const ScenarioHandle& h) { return h.scenario.loop.action_limit_rad; })
      .def_property_readonly("sensor_model", [](const ScenarioHandle& h) { return h.scenario.sensor.model; })
      .def("to_toml", [](const ScenarioHandle& h) { return config::to_toml(h.scenario); })
      .def("with_override", &with_override, py::arg("assignment"))
      .def("__copy__", [](const ScenarioHandle& h) { return h; })
      .def("__deepcopy__", [](const ScenarioHandle& h, py::dict) { return h; });
  m.def("load_scenario", &load, py::arg("source"), py::arg("overrides") = std::vector<std::string>{},
        "Loads a preset or a TOML file with overrides \"dotted.key=value\".");
  m.def("parse_scenario", &parse, py::arg("text"), py::arg("source"), py::arg("base_dir"),
        py::arg("overrides") = std::vector<std::string>{}, "Parses scenario TOML text.");
  m.def("preset_names", &config::preset_names, "Names of the embedded presets.");
  m.def("describe_keys", &config::describe_keys, "One line per scenario key: \"dotted.key = default  # doc\".");
  m.def("read_table", &read_table, py::arg("file"),
        "A FITS or CSV table as (column names, rows x columns float64 array).");
}

}  // namespace aorl::python

PYBIND11_MODULE(_aorl, m) {
  using namespace aorl::python;
  m.doc() = "The compiled core of the aorl Python package (use `import aorl`).";
  // aorl::Error (and the runtime's errors) reach Python as aorl.Error, a ValueError, with the C++ message unchanged.
  // Kept for the process's life (a static py::object would be released after the interpreter has finalized).
  static auto* error = new py::exception<aorl::Error>(m, "Error", PyExc_ValueError);
  py::register_exception_translator([](std::exception_ptr p) {
    try {
      if (p) std::rethrow_exception(p);
    } catch (const aorl::Error& e) {
      (*error)(e.what());
#ifdef AORL_PYTHON_RT
    } catch (const aorl::rt::Error& e) {
      (*error)(e.what());
#endif
    }
  });
  bind_scenario(m);
  bind_environments(m);
  bind_controllers(m);
  bind_runtime(m);
  bind_compare(m);
}
