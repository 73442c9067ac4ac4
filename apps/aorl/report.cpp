// aorl report: figures like the paper's and an HTML index from a run folder.

#include <cstdio>

#include "aorl/report/report.hpp"
#include "commands.hpp"

namespace aorl::cli {

void add_report(CLI::App& app) {
  auto dir = std::make_shared<std::string>();
  CLI::App* cmd = app.add_subcommand("report", "Render figures (PNG, gnuplot) and index.html from a run folder");
  cmd->add_option("dir", *dir, "Run folder (train, evaluate, simulate or compare output)")->required();
  cmd->callback([dir] {
    const report::Report r = report::render(*dir);
    for (const auto& f : r.figures) std::printf("  %s (%zu points)\n", f.file.string().c_str(), f.points);
    if (r.index.empty()) {
      std::printf("nothing to report in %s\n", dir->c_str());
    } else {
      std::printf("-> %s\n", r.index.string().c_str());
    }
  });
}

}  // namespace aorl::cli
