// End-to-end runs of the aorl command-line tool, as a user would type them.

#include <filesystem>
#include <fstream>
#include <sstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>
#include <nlohmann/json.hpp>

#include "../support/command.hpp"

namespace {

using ::testing::HasSubstr;
using ::testing::Not;

using aorl::test_support::CommandResult;
using aorl::test_support::run_aorl;

std::filesystem::path fresh_dir(const std::string& name) {
  const auto dir = std::filesystem::temp_directory_path() / ("aorl_cli_" + name);
  std::filesystem::remove_all(dir);
  return dir;
}

nlohmann::json read_json(const std::filesystem::path& file) {
  std::ifstream in(file);
  return nlohmann::json::parse(in);
}

std::string read_text(const std::filesystem::path& file) {
  std::ifstream in(file);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

TEST(Cli, EverySubcommandHasHelp) {
  for (const char* sub : {"simulate", "tune-integrator", "calibrate", "scenario"}) {
    const CommandResult r = run_aorl(std::string(sub) + " --help");
    EXPECT_EQ(r.status, 0) << sub;
    EXPECT_THAT(r.output, HasSubstr("--")) << sub;
  }
  EXPECT_EQ(run_aorl("--help").status, 0);
}

TEST(Cli, TuneThenSimulateVibrations) {
  const auto dir = fresh_dir("vib");
  const CommandResult tune =
      run_aorl("tune-integrator --scenario vibrations --seconds 0.5 --out " + (dir / "tune").string());
  ASSERT_EQ(tune.status, 0) << tune.output;
  const auto t = read_json(dir / "tune" / "summary.json");
  const double gain = t.at("gain").get<double>();
  EXPECT_GT(gain, 0.1);
  EXPECT_LT(gain, 0.618);
  EXPECT_GT(t.at("rms").get<double>(), 0.0);

  const CommandResult sim = run_aorl("simulate --scenario vibrations --seconds 1 --seed 4 --gain " +
                                     std::to_string(gain) + " --out " + (dir / "sim").string());
  ASSERT_EQ(sim.status, 0) << sim.output;
  const auto s = read_json(dir / "sim" / "summary.json");
  for (const char* key : {"rms", "rms_x", "rms_y", "controller", "gain", "seed", "seconds"}) {
    EXPECT_TRUE(s.contains(key)) << key;
  }
  EXPECT_EQ(s.at("controller"), "integrator");
  EXPECT_EQ(s.at("seed"), 4);
  const double rms = s.at("rms").get<double>();
  EXPECT_NEAR(rms * rms, std::pow(s.at("rms_x").get<double>(), 2) + std::pow(s.at("rms_y").get<double>(), 2), 1e-12);
  for (const char* file : {"telemetry.csv", "telemetry.fits", "residual_psd.csv", "scenario.toml"}) {
    EXPECT_TRUE(std::filesystem::exists(dir / "sim" / file)) << file;
  }
  // 1 s at 1 kHz: a header and 1000 rows.
  const std::string csv = read_text(dir / "sim" / "telemetry.csv");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1001);

  // The open loop leaves the full disturbance: the integrator must do better.
  const CommandResult open = run_aorl("simulate --scenario vibrations --seconds 1 --seed 4 --controller none --out " +
                          (dir / "open").string());
  ASSERT_EQ(open.status, 0) << open.output;
  EXPECT_GT(read_json(dir / "open" / "summary.json").at("rms").get<double>(), 1.3 * rms);

  // The resolved scenario reruns to the same numbers.
  const CommandResult again = run_aorl("simulate --scenario " + (dir / "sim" / "scenario.toml").string() +
                           " --seconds 1 --seed 4 --gain " + std::to_string(gain) + " --out " +
                           (dir / "again").string());
  ASSERT_EQ(again.status, 0) << again.output;
  EXPECT_EQ(read_json(dir / "again" / "summary.json").at("rms"), s.at("rms"));
}

// By default the gain search runs 1 s or 500 frames, whichever is longer: on the 18 Hz lab presets 1 s would be 18
// frames, too short to rank gains (it picks 0.2 instead of about 0.47 there).
TEST(Cli, DefaultGainSearchLengthFollowsTheLoopRate) {
  const auto dir = fresh_dir("tune_default");
  const auto gain_of = [&dir](const std::string& name, const std::string& extra) {
    const CommandResult r =
        run_aorl("simulate --scenario lab-vibrations --seconds 27.8 " + extra + " --out " + (dir / name).string());
    EXPECT_EQ(r.status, 0) << r.output;
    return read_json(dir / name / "summary.json").at("gain").get<double>();
  };
  const double by_default = gain_of("default", "");
  EXPECT_EQ(by_default, gain_of("frames500", "--tune-seconds 27.7778"));
  EXPECT_NE(by_default, gain_of("one_second", "--tune-seconds 1"));
  EXPECT_GT(by_default, 0.3);
  // aorl tune-integrator searches the same way by default.
  const CommandResult tune = run_aorl("tune-integrator --scenario lab-vibrations --out " + (dir / "tune").string());
  ASSERT_EQ(tune.status, 0) << tune.output;
  EXPECT_EQ(read_json(dir / "tune" / "summary.json").at("gain").get<double>(), by_default);
  EXPECT_NEAR(read_json(dir / "tune" / "summary.json").at("seconds").get<double>(), 500.0 / 18.0, 1e-9);
}

// A varying vibration is redrawn every 500 frames: in the simulator the default search covers 20 draws (one draw tunes
// the gain to that draw alone: with seed 1 a draw of small amplitude, where the noise makes the lowest gain best), and
// a search over fewer draws says so.
TEST(Cli, DefaultGainSearchCoversDrawsOfAVaryingVibration) {
  const auto dir = fresh_dir("tune_varying");
  const auto run = [&dir](const std::string& name, const std::string& extra) {
    const CommandResult r = run_aorl("simulate --scenario lab-varying-vibration --seconds 27.8 " + extra + " --out " +
                                     (dir / name).string());
    EXPECT_EQ(r.status, 0) << r.output;
    return std::make_pair(read_json(dir / name / "summary.json").at("gain").get<double>(), r.output);
  };
  const auto [by_default, default_output] = run("default", "");
  const auto [one_draw, one_draw_output] = run("one_draw", "--tune-seconds 27.7778");
  EXPECT_EQ(by_default, run("draws20", "--tune-seconds 555.5556").first);
  EXPECT_THAT(default_output, Not(HasSubstr("warning")));
  EXPECT_THAT(one_draw_output, HasSubstr("warning: each run of the gain search is 500 frames, 1 draw(s)"));
  EXPECT_GT(by_default, 0.5);
  EXPECT_LT(one_draw, 0.5 * by_default);
  // aorl tune-integrator warns the same way, naming its own option.
  const CommandResult tune = run_aorl("tune-integrator --scenario lab-varying-vibration --seconds 27.7778 --out " +
                                      (dir / "tune").string());
  ASSERT_EQ(tune.status, 0) << tune.output;
  EXPECT_THAT(tune.output, HasSubstr("1 draw(s) of the varying vibration (redrawn every 500 frames), so the gain is "
                                     "tuned to those draws; give a longer --seconds"));
  EXPECT_EQ(read_json(dir / "tune" / "summary.json").at("gain").get<double>(), one_draw);
}

// The identification run of LQG and the predictive controller is 20 s or 8192 frames, whichever is longer (or 60
// frames per frame of a predictive controller's history, below): on the 18 Hz lab presets 20 s are 360 frames, in
// which the identification finds none of the vibrations.
TEST(Cli, DefaultIdentificationLengthFollowsTheLoopRate) {
  const auto dir = fresh_dir("id_default");
  const auto run = [&dir](const std::string& name, const std::string& extra) {
    const CommandResult r = run_aorl("simulate --scenario lab-vibrations --controller lqg --seconds 27.8 " + extra +
                                     " --out " + (dir / name).string());
    EXPECT_EQ(r.status, 0) << r.output;
    return read_json(dir / name / "summary.json");
  };
  const auto by_default = run("default", "");
  const auto short_run = run("twenty", "--id-seconds 20");
  EXPECT_NEAR(by_default.at("identification").at("seconds").get<double>(), 8192.0 / 18.0, 1e-9);
  EXPECT_TRUE(by_default.at("gain").is_null());  // LQG has no loop gain
  EXPECT_LT(by_default.at("rms").get<double>(), 0.5 * short_run.at("rms").get<double>());  // 0.0090 against 0.0190
}

// A predictive controller's long history lengthens the default identification to 60 frames per frame of it.
TEST(Cli, DefaultIdentificationLengthFollowsThePredictorsHistory) {
  const auto dir = fresh_dir("id_history");
  const CommandResult r = run_aorl("simulate --scenario lab-vibrations --controller predictive --history 200 "
                                   "--seconds 1 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_NEAR(read_json(dir / "summary.json").at("identification").at("seconds").get<double>(), 60.0 * 200 / 18.0,
              1e-9);
}

// --startup reaches the predictive controller's fit, and summary.json says how it was fitted.
TEST(Cli, SimulateRecordsThePredictiveControllersFit) {
  const auto dir = fresh_dir("predictive_fit");
  const CommandResult r = run_aorl("simulate --scenario powerlaw --controller predictive --history 48 --startup "
                                   "--id-seconds 5 --seconds 0.5 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const auto identification = read_json(dir / "summary.json").at("identification");
  EXPECT_EQ(identification.at("history_frames").get<int>(), 48);
  EXPECT_TRUE(identification.at("startup").get<bool>());
  EXPECT_EQ(identification.at("seed").get<int>(), 1001);

  // --averages: exponential averages of the past beside the history; an identification too short for them to
  // settle is a clear error.
  const CommandResult averaged = run_aorl("simulate --scenario powerlaw --controller predictive --history 8 "
                                          "--averages 10,50 --startup --id-seconds 5 --seconds 0.5 --out " +
                                          dir.string());
  ASSERT_EQ(averaged.status, 0) << averaged.output;
  EXPECT_EQ(read_json(dir / "summary.json").at("identification").at("average_frames"),
            nlohmann::json::array({10.0, 50.0}));
  const CommandResult too_short = run_aorl("simulate --scenario powerlaw --controller predictive --history 8 "
                                           "--averages 1000 --id-seconds 5 --seconds 0.5 --out " + dir.string());
  EXPECT_NE(too_short.status, 0);
  EXPECT_NE(too_short.output.find("after 6000 frames for the averages to settle"), std::string::npos)
      << too_short.output;
}

TEST(Cli, CalibrateWritesTheSensorResponse) {
  const auto dir = fresh_dir("cal");
  const CommandResult r = run_aorl("calibrate --scenario vibrations --tilts 0,0.5,1,2 --out " + dir.string());
  ASSERT_EQ(r.status, 0) << r.output;
  const std::string csv = read_text(dir / "calibration.csv");
  EXPECT_THAT(csv, HasSubstr("tilt_x,tilt_y,cog_x,cog_y"));
  std::istringstream lines(csv);
  std::string line;
  std::getline(lines, line);
  int rows = 0;
  while (std::getline(lines, line)) {
    double tx, ty, cx, cy;
    ASSERT_EQ(std::sscanf(line.c_str(), "%lf,%lf,%lf,%lf", &tx, &ty, &cx, &cy), 4) << line;
    EXPECT_NEAR(cx, tx, 0.02 + 0.01 * tx);  // gain ~0.99 and bias ~-0.002 lambda/D
    ++rows;
  }
  EXPECT_EQ(rows, 4);
}

TEST(Cli, BadInputIsAClearError) {
  const auto dir = fresh_dir("bad");
  CommandResult r = run_aorl("simulate --scenario vibrations --set loop.lag_frame=2 --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("loop.lag_frame"));
  r = run_aorl("simulate --scenario nosuch --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("nosuch"));
  r = run_aorl("simulate --scenario vibrations --set loop.rate_hz=fast --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("loop.rate_hz"));
  EXPECT_THAT(r.output, HasSubstr("fast"));
  r = run_aorl("calibrate --tilts 1,x --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("'x'"));
  std::filesystem::create_directories(dir);
  std::ofstream(dir / "broken.toml") << "[loop]\nrate_hz = \n";
  r = run_aorl("simulate --scenario " + (dir / "broken.toml").string() + " --out " + dir.string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("broken.toml:2"));
  // The [bench] table is checked in the simulator too (it used to be read only with --bench).
  r = run_aorl("simulate --scenario lab-vibrations --seconds 1 --set bench.slm.nope=1 --out " + (dir / "b").string());
  EXPECT_EQ(r.status, 2);
  EXPECT_THAT(r.output, HasSubstr("bench.slm.nope"));
}

// Values that ran something else than asked: a negative --gain ran a gain search, nan/inf an open loop reported as
// "gain nan"; --seed -1 and 1e23 were the same realization.
TEST(Cli, GainAndSeedOutOfTheirDomainAreErrors) {
  const auto dir = fresh_dir("gain_seed");
  for (const char* gain : {"-2", "0", "nan", "inf", "-inf"}) {
    const CommandResult r = run_aorl(std::string("simulate --scenario vibrations --seconds 0.1 --gain ") + gain +
                                     " --out " + (dir / "g").string());
    EXPECT_GT(r.status, 0) << gain << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr("--gain")) << gain;
    EXPECT_FALSE(std::filesystem::exists(dir / "g" / "summary.json")) << gain;
  }
  for (const char* seed : {"-1", "1e23", "18446744073709551616", "3.5", "x"}) {
    const CommandResult r = run_aorl(std::string("simulate --scenario vibrations --seconds 0.1 --gain 0.3 --seed ") +
                                     seed + " --out " + (dir / "s").string());
    EXPECT_GT(r.status, 0) << seed << ": " << r.output;
    EXPECT_THAT(r.output, HasSubstr("--seed")) << seed;
  }
  // A duration whose telemetry cannot be held says so (it was "unexpected error: std::bad_alloc").
  const CommandResult huge = run_aorl("simulate --scenario vibrations --seconds 1e9 --gain 0.3 --out " +
                                      (dir / "h").string());
  EXPECT_GT(huge.status, 0);
  EXPECT_THAT(huge.output, HasSubstr("--seconds = 1000000000 is 1e+12 frames at 1000 Hz"));
  for (const char* seed : {"-1", "1e23", "3.5"}) {
    for (const char* learner : {"hindsight-ls", "rdpg"}) {
      const CommandResult r = run_aorl(std::string("train --scenario vibrations --learner ") + learner +
                                       " --episodes 1 --seed " + seed + " --out " + (dir / "t").string());
      EXPECT_GT(r.status, 0) << learner << " " << seed << ": " << r.output;
      EXPECT_THAT(r.output, HasSubstr("--seed")) << learner << " " << seed;
      EXPECT_FALSE(std::filesystem::exists(dir / "t" / "summary.json")) << learner << " " << seed;
    }
  }
  const CommandResult largest = run_aorl("simulate --scenario vibrations --seconds 0.1 --gain 0.3 "
                                         "--seed 18446744073709551615 --out " + (dir / "s").string());
  EXPECT_EQ(largest.status, 0) << largest.output;
}

// A folder that holds another command's run is refused unless --overwrite, which replaces it; the same command may
// run into its own folder again.
TEST(Cli, AnOutFolderOfAnotherRunIsRefusedUnlessOverwritten) {
  const auto dir = fresh_dir("reuse");
  const std::string sim = "simulate --scenario vibrations --seconds 0.1 --gain 0.3 --out " + dir.string();
  ASSERT_EQ(run_aorl(sim).status, 0);
  ASSERT_EQ(run_aorl(sim + " --seed 2").status, 0);
  const std::string tune = "tune-integrator --scenario vibrations --seconds 0.1 --out " + dir.string();
  CommandResult r = run_aorl(tune);
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("holds a run of `aorl simulate`"));
  EXPECT_TRUE(std::filesystem::exists(dir / "telemetry.csv"));
  r = run_aorl(tune + " --overwrite");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_FALSE(std::filesystem::exists(dir / "telemetry.csv"));  // the simulate run's files are gone
  EXPECT_EQ(read_text(dir / ".aorl-run"), "tune-integrator\n");
  // Training into another command's run is refused as well, before any work.
  r = run_aorl("train --scenario vibrations --episodes 1 --out " + dir.string());
  EXPECT_GT(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("holds a run of `aorl tune-integrator`"));
  // A run folder written without the marker (by an older aorl) counts as another run.
  std::filesystem::remove(dir / ".aorl-run");
  EXPECT_GT(run_aorl(sim).status, 0);
  // A folder without a run is used as it is.
  const auto plain = fresh_dir("reuse_plain");
  std::filesystem::create_directories(plain);
  std::ofstream(plain / "notes.txt") << "mine\n";
  EXPECT_EQ(run_aorl("simulate --scenario vibrations --seconds 0.1 --gain 0.3 --out " + plain.string()).status, 0);
  EXPECT_EQ(read_text(plain / "notes.txt"), "mine\n");
}

TEST(Cli, ScenarioShowAndKeys) {
  CommandResult r = run_aorl("scenario show --scenario powerlaw --set disturbance.power_law.rms=0.5");
  ASSERT_EQ(r.status, 0) << r.output;
  EXPECT_THAT(r.output, HasSubstr("rms = 0.5"));
  r = run_aorl("scenario keys");
  ASSERT_EQ(r.status, 0);
  EXPECT_THAT(r.output, HasSubstr("loop.lag_frames = 3"));
  r = run_aorl("scenario list");
  EXPECT_THAT(r.output, HasSubstr("varying-vibration"));
}

}  // namespace
