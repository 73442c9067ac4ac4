// aorl calibrate: the sensor response, centre of gravity against applied tilt (the paper's calibration figure).

#include <sstream>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/optics/tiptilt_imager.hpp"
#include "commands.hpp"
#include "common.hpp"

namespace aorl::cli {
namespace {

std::vector<double> parse_list(const std::string& text) {
  std::vector<double> values;
  std::stringstream ss(text);
  for (std::string item; std::getline(ss, item, ',');) {
    try {
      std::size_t used = 0;
      values.push_back(std::stod(item, &used));
      if (item.find_first_not_of(" \t", used) != std::string::npos) throw std::invalid_argument(item);
    } catch (const std::exception&) {
      fail("--tilts: '{}' is not a number (expected a comma-separated list such as -1,-0.5,0,0.5,1)", item);
    }
  }
  if (values.empty()) fail("--tilts: the list is empty");
  return values;
}

}  // namespace

void add_calibrate(CLI::App& app) {
  struct Options {
    ScenarioOptions scenario;
    std::string tilts = "-4,-2,-1,-0.5,-0.1,0,0.1,0.5,1,2,4";
    std::string out;
    bool overwrite = false;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand("calibrate", "Sensor response: centre of gravity for tilts applied along x");
  options->scenario.add_to(*cmd);
  cmd->add_option("--tilts", options->tilts, "Comma-separated tilts, lambda/D")->capture_default_str();
  cmd->add_option("--out", options->out, "Output folder")->required();
  add_overwrite_option(*cmd, options->overwrite);

  cmd->callback([options] {
    const config::Scenario scenario = options->scenario.load();
    const std::vector<double> tilts = parse_list(options->tilts);
    const std::filesystem::path dir = prepare_output(options->out, scenario, "calibrate", options->overwrite);
    optics::TipTiltImager imager(scenario.optics);
    Eigen::MatrixXd table(static_cast<Eigen::Index>(tilts.size()), 4);
    for (std::size_t i = 0; i < tilts.size(); ++i) {
      const Eigen::Vector2d cog = scenario.sensor.model == "optics" ? imager.centre_of_gravity(tilts[i], 0.0)
                                                                    : Eigen::Vector2d(tilts[i], 0.0);
      table.row(static_cast<Eigen::Index>(i)) << tilts[i], 0.0, cog[0], cog[1];
    }
    io::write_csv(dir / "calibration.csv", {"tilt_x", "tilt_y", "cog_x", "cog_y"}, table);
    std::printf("calibration of %zu tilts (N=%d, q=%d, field +-%g lambda/D) -> %s\n", tilts.size(),
                scenario.optics.pupil_samples, scenario.optics.focal_q, scenario.optics.focal_num_airy,
                (dir / "calibration.csv").string().c_str());
  });
}

}  // namespace aorl::cli
