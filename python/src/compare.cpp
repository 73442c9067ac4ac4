// aorl.compare: the CLI's `aorl compare` command itself (apps/aorl/compare.cpp), run in-process on the arguments that
// python/aorl/analysis.py builds, so that Python gets exactly what the command writes.

#include <algorithm>
#include <string>
#include <vector>

#include <CLI/CLI.hpp>
#include <pybind11/stl.h>

#include "aorl/core/error.hpp"
#include "bindings.hpp"
#include "commands.hpp"

namespace aorl::python {

namespace {

// Runs `aorl <arguments>` for the compare subcommand; CLI11's parse errors become aorl::Error with its message.
void run_compare(const std::vector<std::string>& arguments) {
  if (arguments.empty() || arguments.front() != "compare") throw py::value_error("arguments must start with compare");
  CLI::App app{"aorl"};
  app.require_subcommand(1);
  cli::add_compare(app);
  std::vector<std::string> reversed(arguments.rbegin(), arguments.rend());  // CLI11 takes them last first
  py::gil_scoped_release release;
  try {
    app.parse(reversed);
  } catch (const CLI::ParseError& e) {
    fail("aorl {}: {}", fmt::join(arguments, " "), e.what());
  }
}

}  // namespace

void bind_compare(py::module_& m) {
  m.def("run_compare", &run_compare, py::arg("arguments"),
        "Runs `aorl compare ...` in-process (arguments without the program name, e.g. [\"compare\", \"--out\", d]).");
}

}  // namespace aorl::python
