// aorl scenario: list the presets, show a resolved scenario, document every key.

#include <cstdio>

#include "commands.hpp"
#include "common.hpp"

namespace aorl::cli {

void add_scenario(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand("scenario", "List presets, show a resolved scenario, list every key");
  cmd->require_subcommand(1);

  cmd->add_subcommand("list", "List the embedded presets")->callback([] {
    for (const auto& name : config::preset_names()) {
      const config::Scenario s = config::load_scenario(name);
      std::printf("%-20s %s\n", name.c_str(), s.description.c_str());
    }
  });

  auto show = std::make_shared<ScenarioOptions>();
  CLI::App* show_cmd = cmd->add_subcommand("show", "Print the fully resolved scenario as TOML");
  show->add_to(*show_cmd);
  show_cmd->callback([show] { std::printf("%s\n", config::to_toml(show->load()).c_str()); });

  cmd->add_subcommand("keys", "Every scenario key with its default, range and unit")->callback([] {
    std::printf("%s", config::describe_keys().c_str());
  });
}

}  // namespace aorl::cli
