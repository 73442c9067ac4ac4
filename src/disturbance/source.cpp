#include "aorl/disturbance/source.hpp"

namespace aorl::disturbance {

void Sum::reset(const RandomStreams& streams, std::size_t n_frames, double rate_hz) {
  for (std::size_t i = 0; i < sources_.size(); ++i) {
    Rng rng = streams.stream("disturbance", i);
    sources_[i]->reset(rng, n_frames, rate_hz);
  }
}

void Sum::value(std::size_t k, Eigen::Ref<Eigen::VectorXd> out) {
  out.setZero();
  for (auto& source : sources_) source->add_to(k, out);
}

}  // namespace aorl::disturbance
