// aorl critic-check: whether a training run's critic points its actor where the return improves (critic_check.hpp).

#ifdef AORL_RL_COMMANDS

#include <cstdio>
#include <fstream>
#include <sstream>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"
#include "aorl/rl/critic_check.hpp"
#include "commands.hpp"
#include "common.hpp"

namespace aorl::cli {

namespace {

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  if (!in) fail("{}: cannot read (is it a folder written by `aorl train`?)", file.string());
  std::stringstream text;
  text << in.rdbuf();
  return text.str();
}

}  // namespace

void add_critic_check(CLI::App& app) {
  struct Options {
    std::string run;
    std::int64_t episodes = 0;
    rl::CriticCheckOptions check;
    std::string out;
  };
  auto options = std::make_shared<Options>();
  CLI::App* cmd = app.add_subcommand(
      "critic-check",
      "Compare a training run's critic gradient dQ/da with the measured effect of each command on the return");
  cmd->add_option("--run", options->run, "Folder of `aorl train` (its checkpoint.pt, scenario.toml, rdpg.toml)")
      ->required();
  cmd->add_option("--episodes", options->episodes,
                  "Episodes to sample (environment seeds 1 .. N); default: the run's evaluation episodes")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--frames", options->check.frames_per_episode, "Frames sampled per episode")
      ->check(CLI::PositiveNumber)
      ->capture_default_str();
  cmd->add_option("--first-frame", options->check.first_frame, "Earliest sampled frame of an episode")
      ->check(CLI::NonNegativeNumber)
      ->capture_default_str();
  cmd->add_option("--delta-rad", options->check.delta_rad,
                  "Offset of the command for the measured derivative, rad (default: 1 % of the action limit)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--horizon", options->check.horizon,
                  "Frames of discounted return after the offset command (default: until gamma^k < 1e-3, at most "
                  "half an episode)")
      ->check(CLI::PositiveNumber);
  cmd->add_option("--out", options->out, "Output JSON file (default: RUN/critic_check.json)");

  cmd->callback([options] {
    const std::filesystem::path run = options->run;
    const std::filesystem::path checkpoint = run / "checkpoint.pt";
    if (!std::filesystem::exists(checkpoint)) fail("{}: no such file (a folder of `aorl train`?)", checkpoint.string());
    const config::Scenario scenario = config::load_scenario((run / "scenario.toml").string());
    rl::RdpgConfig config;
    rl::apply_rdpg_table(config, "[rdpg]\n" + read_text(run / "rdpg.toml"), (run / "rdpg.toml").string());
    if (config.residual) {
      fail("{}: a residual run (rdpg.residual = true): aorl critic-check measures the returns of commands given to the "
           "loop alone, not of corrections to a base controller",
           run.string());
    }
    const RunEnvironment environment = open_environment(scenario, "", run);
    rl::Rdpg learner(config, *environment.env);
    learner.load_checkpoint(checkpoint);
    for (std::int64_t s = 1; s <= options->episodes; ++s) options->check.seeds.push_back(static_cast<std::uint64_t>(s));
    std::printf("critic check of %s (%lld iterations, gamma %g): %lld episodes x %lld frames x %lld axes, each "
                "measured with two episodes...\n",
                checkpoint.string().c_str(), static_cast<long long>(learner.counters.iterations), config.gamma,
                static_cast<long long>(options->episodes > 0 ? options->episodes : config.eval_episodes),
                static_cast<long long>(options->check.frames_per_episode),
                static_cast<long long>(learner.network.action_size));
    std::fflush(stdout);
    const rl::CriticCheck check = rl::check_critic(learner, options->check);

    const std::filesystem::path out =
        options->out.empty() ? run / "critic_check.json" : std::filesystem::path(options->out);
    nlohmann::json json = rl::to_json(check);
    json["checkpoint"] = checkpoint.string();
    json["iterations"] = learner.counters.iterations;
    io::write_json(out, json);
    std::printf("dQ/da against the measured d(return)/da over %zu samples (offset %.3g rad, return over %lld frames, "
                "truncation weight %.2g):\n"
                "  cosine %.3f, same sign %.0f %%, slope %.3f (1 = the right size)\n"
                "  Q %.4g against the measured return %.4g (correlation %.3f)\n-> %s\n",
                check.samples.size(), check.delta_rad, static_cast<long long>(check.horizon), check.truncation_weight,
                check.cosine, 100.0 * check.sign_agreement, check.slope, check.q_mean, check.return_mean,
                check.q_return_correlation, out.string().c_str());
  });
}

}  // namespace aorl::cli

#endif  // AORL_RL_COMMANDS
