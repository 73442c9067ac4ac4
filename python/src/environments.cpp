// TipTiltEnv and VectorEnv: the simulator's loop::TipTiltEnvironment behind the Gymnasium step contract. Seeds and
// the Gymnasium spaces are handled by python/aorl/envs.py; here: input checks, stepping, and the returned arrays.

#include <time.h>

#include <algorithm>
#include <memory>
#include <vector>

#include <fmt/format.h>
#include <pybind11/stl.h>

#include "aorl/loop/tiptilt_env.hpp"
#include "bindings.hpp"

namespace aorl::python {

namespace {

constexpr Eigen::Index kSize = 2;  // tip/tilt: 2 observations, 2 actions

/// One environment. Gymnasium's order is enforced: step() needs a reset() first and raises once the episode ended.
class TipTiltEnv {
 public:
  explicit TipTiltEnv(const ScenarioHandle& scenario) : env_(scenario.scenario), action_(kSize) {}

  py::array_t<double> reset(std::uint64_t seed) {
    const Eigen::VectorXd& observation = env_.reset(seed);
    started_ = true;
    ended_ = false;
    return vector_array(observation);
  }

  // (observation, reward, terminated, truncated, info): the episode is truncated at its length, never terminated.
  py::tuple step(py::handle action) {
    if (!started_) throw std::runtime_error("step() before reset(): call reset() first");
    if (ended_) {
      throw std::runtime_error(fmt::format("the episode ended (truncated after {} frames): call reset() before "
                                           "step()", env_.episode_length()));
    }
    read_vector(action, kSize, "action", true, action_);
    const loop::Step& s = env_.step(action_);
    ended_ = s.done;
    static const py::handle runaway_key = PyUnicode_InternFromString("runaway");  // kept for the process's life
    py::dict info;
    info[runaway_key] = py::bool_(s.runaway);
    return py::make_tuple(vector_array(s.observation), s.reward, false, s.done, std::move(info));
  }

  const loop::TipTiltEnvironment& env() const { return env_; }
  bool started() const { return started_; }

 private:
  loop::TipTiltEnvironment env_;
  Eigen::VectorXd action_;
  bool started_ = false;
  bool ended_ = false;
};

/// N environments stepped in one call, with Gymnasium's next-step autoreset: the step after an environment's last
/// frame resets it (its action is ignored, reward 0, not done) and returns its first observation. Environment i runs
/// the episodes with seeds s_i + k N, k = 0, 1, ..., s_i = base + i or given (N = 1: base, base + 1, ... as
/// `aorl simulate` does).
class VectorEnv {
 public:
  VectorEnv(const ScenarioHandle& scenario, std::size_t num_envs) {
    if (num_envs < 1) throw py::value_error(fmt::format("num_envs = {}: must be at least 1", num_envs));
    envs_.reserve(num_envs);
    for (std::size_t i = 0; i < num_envs; ++i) {
      envs_.push_back(std::make_unique<loop::TipTiltEnvironment>(scenario.scenario));
    }
    bases_.assign(num_envs, 0);
    episode_.assign(num_envs, 0);
    ended_.assign(num_envs, 0);
  }

  std::size_t size() const { return envs_.size(); }

  /// Starts episode 0 of every environment i from seed base + i.
  py::array_t<double> reset(std::uint64_t base) {
    for (std::size_t i = 0; i < envs_.size(); ++i) bases_[i] = base + i;
    std::fill(episode_.begin(), episode_.end(), 0);
    return reset_all();
  }

  /// Starts episode 0 of every environment i from seed seeds[i].
  py::array_t<double> reset_seeds(const std::vector<std::uint64_t>& seeds) {
    if (seeds.size() != envs_.size()) {
      throw py::value_error(fmt::format("seed: {} seeds for {} environments", seeds.size(), envs_.size()));
    }
    bases_ = seeds;
    std::fill(episode_.begin(), episode_.end(), 0);
    return reset_all();
  }

  /// Starts the next episode of every environment.
  py::array_t<double> reset_next() {
    if (!started_) throw std::runtime_error("reset_next() before reset(seed)");
    for (auto& k : episode_) ++k;
    return reset_all();
  }

  py::tuple step(py::handle actions) {
    if (!started_) throw std::runtime_error("step() before reset(): call reset() first");
    const auto n = static_cast<py::ssize_t>(envs_.size());
    py::array array = py::array::ensure(actions);
    if (!array) throw py::type_error(fmt::format("actions: expected an array of shape ({}, 2)", n));
    require_real(array, "actions");
    if (array.ndim() != 2 || array.shape(0) != n || array.shape(1) != kSize) {
      throw py::value_error(
          fmt::format("actions: shape ({}) does not match the expected ({}, 2)", shape_text(array), n));
    }
    const auto a = py::array_t<double, py::array::c_style | py::array::forcecast>::ensure(array);
    const double* in = a.data();
    for (py::ssize_t i = 0; i < n; ++i) {
      if (!std::isfinite(in[2 * i]) || !std::isfinite(in[2 * i + 1])) {
        throw py::value_error(fmt::format("actions[{}]: [{}, {}] is not finite (NaN or infinite component)", i,
                                          in[2 * i], in[2 * i + 1]));
      }
    }
    py::array_t<double> observations({n, py::ssize_t{kSize}});
    py::array_t<double> rewards(n);
    py::array_t<bool> terminated(n), truncated(n), runaway(n), mask(n);
    double* obs = observations.mutable_data();
    double* rew = rewards.mutable_data();
    bool* trunc = truncated.mutable_data();
    bool* run = runaway.mutable_data();
    std::fill_n(terminated.mutable_data(), n, false);
    std::fill_n(mask.mutable_data(), n, true);
    {
      // step: every environment in this thread, without the GIL.
      py::gil_scoped_release release;
      for (py::ssize_t i = 0; i < n; ++i) {
        loop::TipTiltEnvironment& env = *envs_[static_cast<std::size_t>(i)];
        if (ended_[static_cast<std::size_t>(i)]) {
          ++episode_[static_cast<std::size_t>(i)];
          const Eigen::VectorXd& o = env.reset(seed(static_cast<std::size_t>(i)));
          obs[2 * i] = o[0];
          obs[2 * i + 1] = o[1];
          rew[i] = 0.0;
          trunc[i] = false;
          run[i] = env.current().runaway;
          ended_[static_cast<std::size_t>(i)] = 0;
          continue;
        }
        const loop::Step& s = env.step(Eigen::Map<const Eigen::Vector2d>(in + 2 * i));
        obs[2 * i] = s.observation[0];
        obs[2 * i + 1] = s.observation[1];
        rew[i] = s.reward;
        trunc[i] = s.done;
        run[i] = s.runaway;
        ended_[static_cast<std::size_t>(i)] = s.done ? 1 : 0;
      }
    }
    py::dict info;
    info["runaway"] = runaway;
    info["_runaway"] = mask;
    return py::make_tuple(observations, rewards, terminated, truncated, info);
  }

  /// The seed of each environment's current episode.
  std::vector<std::uint64_t> episode_seeds() const {
    std::vector<std::uint64_t> out(envs_.size());
    for (std::size_t i = 0; i < envs_.size(); ++i) out[i] = seed(i);
    return out;
  }

  const loop::TipTiltEnvironment& env(std::size_t i) const { return *envs_.at(i); }

 private:
  std::uint64_t seed(std::size_t i) const { return bases_[i] + episode_[i] * envs_.size(); }

  py::array_t<double> reset_all() {
    const auto n = static_cast<py::ssize_t>(envs_.size());
    py::array_t<double> observations({n, py::ssize_t{kSize}});
    double* obs = observations.mutable_data();
    {
      py::gil_scoped_release release;
      for (std::size_t i = 0; i < envs_.size(); ++i) {
        const Eigen::VectorXd& o = envs_[i]->reset(seed(i));
        obs[2 * i] = o[0];
        obs[2 * i + 1] = o[1];
      }
    }
    std::fill(ended_.begin(), ended_.end(), 0);
    started_ = true;
    return observations;
  }

  std::vector<std::unique_ptr<loop::TipTiltEnvironment>> envs_;
  std::vector<std::uint64_t> bases_;    // s_i, the seed of episode 0
  std::vector<std::uint64_t> episode_;  // k, the current episode
  std::vector<char> ended_;  // the environment's episode ended: the next step resets it
  bool started_ = false;
};

// The analysis quantities of the current frame, as arrays (copies).
template <typename T, typename Get>
void def_frame(py::class_<T>& c, Get get) {
  c.def_property_readonly(
       "residual", [get](const T& self) { return vector_array(get(self).residual); },
       "True residual r_t = d_t - DM_t / c of the current frame, lambda/D (for analysis; the controller sees the "
       "observation).")
      .def_property_readonly(
          "disturbance", [get](const T& self) { return vector_array(get(self).disturbance); },
          "Disturbance d_t of the current frame, lambda/D.")
      .def_property_readonly(
          "correction", [get](const T& self) { return vector_array(get(self).correction); },
          "Corrector position DM_t of the current frame, rad RMS.")
      .def_property_readonly(
          "applied", [get](const T& self) { return vector_array(get(self).applied); },
          "The last action as queued, after clipping to the action limit, rad RMS (zero after reset); pass it to a "
          "controller as the previous action.");
}

// CPU seconds of this thread per TipTiltEnvironment::step over `frames` steps of zero action from `seed`, in C++
// alone (the reference of the Python overhead in benchmarks/python_env_bench.py); episodes restart when they end,
// outside the timing.
double time_steps(const ScenarioHandle& scenario, std::size_t frames, std::uint64_t seed) {
  const auto cpu_seconds = [] {
    timespec t{};
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &t);
    return static_cast<double>(t.tv_sec) + 1e-9 * static_cast<double>(t.tv_nsec);
  };
  py::gil_scoped_release release;
  loop::TipTiltEnvironment env(scenario.scenario);
  env.reset(seed);
  const Eigen::Vector2d action = Eigen::Vector2d::Zero();
  double elapsed = 0.0;
  std::size_t done = 0;
  while (done < frames) {
    const std::size_t chunk = std::min(frames - done, env.episode_length() - env.frame());
    const double start = cpu_seconds();
    for (std::size_t k = 0; k < chunk; ++k) env.step(action);
    elapsed += cpu_seconds() - start;
    done += chunk;
    if (env.frame() >= env.episode_length()) env.reset(++seed);
  }
  return elapsed / static_cast<double>(frames);
}

}  // namespace

void bind_environments(py::module_& m) {
  m.def("time_steps", &time_steps, py::arg("scenario"), py::arg("frames"), py::arg("seed") = 1,
        "CPU seconds per environment step in C++ alone (zero actions), for benchmarks.");
  py::class_<TipTiltEnv> env(m, "TipTiltEnvCore", "One tip/tilt loop (wrapped by aorl.TipTiltEnv).");
  env.def(py::init<const ScenarioHandle&>(), py::arg("scenario"))
      .def("reset", &TipTiltEnv::reset, py::arg("seed"), "Starts an episode from `seed`; returns o_0.")
      .def("step", &TipTiltEnv::step, py::arg("action"),
           "Applies a_t; returns (o_{t+1}, reward, terminated, truncated, info).")
      .def_property_readonly("frame", [](const TipTiltEnv& e) { return e.env().frame(); })
      .def_property_readonly("started", &TipTiltEnv::started)
      .def_property_readonly("runaway", [](const TipTiltEnv& e) { return e.env().current().runaway; })
      .def_property_readonly("reward", [](const TipTiltEnv& e) { return e.env().current().reward; })
      .def_property_readonly("action_limit", [](const TipTiltEnv& e) { return e.env().action_limit(); })
      .def_property_readonly("episode_length", [](const TipTiltEnv& e) { return e.env().episode_length(); })
      .def_property_readonly("rate_hz", [](const TipTiltEnv& e) { return e.env().rate_hz(); });
  def_frame(env, [](const TipTiltEnv& e) -> const loop::Step& { return e.env().current(); });

  py::class_<VectorEnv>(m, "VectorEnvCore", "N tip/tilt loops stepped in one call (wrapped by aorl.VectorEnv).")
      .def(py::init<const ScenarioHandle&, std::size_t>(), py::arg("scenario"), py::arg("num_envs"))
      .def("reset", &VectorEnv::reset, py::arg("base_seed"))
      .def("reset_seeds", &VectorEnv::reset_seeds, py::arg("seeds"))
      .def("reset_next", &VectorEnv::reset_next)
      .def("step", &VectorEnv::step, py::arg("actions"))
      .def_property_readonly("num_envs", &VectorEnv::size)
      .def_property_readonly("episode_seeds", &VectorEnv::episode_seeds)
      .def(
          "residuals",
          [](const VectorEnv& v) {
            Eigen::MatrixXd r(static_cast<Eigen::Index>(v.size()), kSize);
            for (std::size_t i = 0; i < v.size(); ++i) {
              r.row(static_cast<Eigen::Index>(i)) = v.env(i).current().residual.transpose();
            }
            return matrix_array(r);
          },
          "True residuals of the current frames, (N, 2), lambda/D.");
}

}  // namespace aorl::python
