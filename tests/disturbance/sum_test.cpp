// The sum of sources: each source has its own stream, so adding one leaves the others' realizations unchanged.

#include <cstring>
#include <memory>

#include <gtest/gtest.h>

#include "aorl/disturbance/sources.hpp"

namespace aorl::disturbance {
namespace {

const PowerLawParams kPowerLaw{.index = -8.0 / 3.0, .f_min_hz = 2.0, .rms = 0.4, .axes = {0, 1}};
const VibrationParams kVibration{.axis = 0, .frequency_hz = 20.0, .amplitude = 0.3, .phase_rad = {}};
const VaryingVibrationParams kVarying{.axis = 1,
                                      .amplitude_min = 0.1,
                                      .amplitude_max = 0.5,
                                      .frequency_min_hz = 0.0,
                                      .frequency_max_hz = 1.8,
                                      .redraw_every = 100};

Eigen::MatrixXd run(Sum& sum, std::size_t n) {
  Eigen::MatrixXd values(static_cast<Eigen::Index>(n), 2);
  Eigen::VectorXd out(2);
  for (std::size_t k = 0; k < n; ++k) {
    out.setConstant(123.0);  // value() overwrites
    sum.value(k, out);
    values.row(static_cast<Eigen::Index>(k)) = out.transpose();
  }
  return values;
}

TEST(Sum, AddingASourceLeavesTheOthersUnchanged) {
  const RandomStreams streams(99);
  const std::size_t n = 1000;

  Sum two(2);
  two.add(std::make_unique<PowerLaw>(kPowerLaw));
  two.add(std::make_unique<Vibration>(kVibration));
  two.reset(streams, n, 1000.0);
  const Eigen::MatrixXd before = run(two, n);

  Sum three(2);
  three.add(std::make_unique<PowerLaw>(kPowerLaw));
  three.add(std::make_unique<Vibration>(kVibration));
  three.add(std::make_unique<VaryingVibration>(kVarying));
  three.reset(streams, n, 1000.0);
  const Eigen::MatrixXd after = run(three, n);
  ASSERT_EQ(three.size(), 3u);

  const auto& law_two = dynamic_cast<const PowerLaw&>(two.source(0));
  const auto& law_three = dynamic_cast<const PowerLaw&>(three.source(0));
  EXPECT_EQ(std::memcmp(law_two.series().data(), law_three.series().data(),
                        sizeof(double) * static_cast<std::size_t>(law_two.series().size())),
            0);
  EXPECT_EQ(dynamic_cast<const Vibration&>(two.source(1)).phase_rad(),
            dynamic_cast<const Vibration&>(three.source(1)).phase_rad());

  // The x axis has no varying vibration: identical; y differs by exactly the new source.
  EXPECT_TRUE(before.col(0) == after.col(0));
  VaryingVibration alone(kVarying);
  Rng rng = streams.stream("disturbance", 2);
  alone.reset(rng, n, 1000.0);
  Eigen::VectorXd out(2);
  for (std::size_t k = 0; k < n; ++k) {
    out.setZero();
    alone.add_to(k, out);
    ASSERT_NEAR(after(static_cast<Eigen::Index>(k), 1) - before(static_cast<Eigen::Index>(k), 1), out(1), 1e-15);
  }
}

TEST(Sum, IdenticalSourcesGetDifferentStreamsAndEpisodesRepeat) {
  Sum sum(2);
  sum.add(std::make_unique<PowerLaw>(kPowerLaw));
  sum.add(std::make_unique<PowerLaw>(kPowerLaw));
  sum.reset(RandomStreams(5), 512, 1000.0);
  const auto& a = dynamic_cast<const PowerLaw&>(sum.source(0));
  const auto& b = dynamic_cast<const PowerLaw&>(sum.source(1));
  EXPECT_GT((a.series() - b.series()).cwiseAbs().maxCoeff(), 0.05);

  const Eigen::MatrixXd first = run(sum, 512);
  sum.reset(RandomStreams(6), 512, 1000.0);
  const Eigen::MatrixXd other = run(sum, 512);
  sum.reset(RandomStreams(5), 512, 1000.0);
  const Eigen::MatrixXd again = run(sum, 512);
  EXPECT_TRUE(first == again);
  EXPECT_FALSE(first == other);
  EXPECT_NEAR(first.col(0).squaredNorm() / 512, 2 * 0.4 * 0.4 + 2 * a.series().col(0).dot(b.series().col(0)) / 512,
              1e-12);
}

}  // namespace
}  // namespace aorl::disturbance
