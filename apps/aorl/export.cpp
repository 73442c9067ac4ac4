// aorl export: write a trained policy as a runtime policy file (DIR/policy.aorlrt), readable without LibTorch.

#ifdef AORL_HAVE_TORCH

#include <cstdio>

#include "aorl/core/error.hpp"
#include "aorl/rl/export.hpp"
#include "aorl/rt/model.hpp"
#include "commands.hpp"
#include "rl_controller.hpp"

namespace aorl::cli {

void add_export(CLI::App& app) {
  struct Options {
    std::string policy;
    std::string out;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "export", "Write a trained policy as a runtime policy file for the real-time runtime (no LibTorch needed)");
  cmd->add_option("--policy", options->policy,
                  "A training run's folder, its policy folder (DIR/policy), or a policy.pt")
      ->required();
  cmd->add_option("--out", options->out, "Output file; default: policy.aorlrt beside policy.pt");

  cmd->callback([options] {
    const std::string policy = resolve_policy(options->policy);
    std::filesystem::path file;
    if (runtime_only(policy)) {
      // A linear hindsight-ls policy is written as a runtime file by the training itself: copied if --out asks.
      const std::filesystem::path source = std::filesystem::is_directory(policy)
                                               ? std::filesystem::path(policy) / "policy.aorlrt"
                                               : std::filesystem::path(policy);
      file = options->out.empty() ? source : std::filesystem::path(options->out);
      if (file != source) {
        try {
          rt::save(rt::load(source), file);
        } catch (const rt::Error& e) {
          fail("{}", e.what());
        }
      }
    } else {
      file = rl::export_policy(policy, options->out);
    }
    const rt::Model model = rt::load(file);
    std::printf("%s (format version %u, %zu bytes): obs=%u act=%u lstm=%u fc=%u gate=%s", file.string().c_str(),
                rt::format_version(model), static_cast<std::size_t>(std::filesystem::file_size(file)),
                model.observation_size, model.action_size, model.lstm_size, model.hidden_size,
                rt::to_string(model.gate).c_str());
    if (model.command_history != 1) std::printf(" hist=%u", model.command_history);
    if (model.command_integral) std::printf(" integral=1");
    if (model.observation_history != 1) std::printf(" obs_hist=%u", model.observation_history);
    for (std::size_t k = 0; k < model.input_memory.size(); ++k) {
      std::printf("%s%u", k == 0 ? " memory=" : ",", model.input_memory[k]);
    }
    if (model.pseudo_open_loop != 0) std::printf(" pol=%u", model.pseudo_open_loop);
    for (std::size_t k = 0; k < model.input_segments.size(); ++k) {
      std::printf("%s%u", k == 0 ? " seg=" : ",", model.input_segments[k]);
    }
    if (model.linear()) {
      std::printf(" linear=1");
    } else if (!model.skip_weight.empty()) {
      std::printf(" skip=1");
    }
    std::printf("\n");
  });
}

}  // namespace aorl::cli

#endif  // AORL_HAVE_TORCH
