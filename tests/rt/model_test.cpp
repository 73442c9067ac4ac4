// The runtime policy file: round trip, and a clear error for every kind of bad file.

#include "aorl/rt/model.hpp"

#include <cstring>
#include <filesystem>
#include <limits>
#include <fstream>
#include <string>

#include <gmock/gmock.h>
#include <gtest/gtest.h>

namespace aorl::rt {
namespace {

using ::testing::HasSubstr;

std::string error_of(std::span<const std::uint8_t> bytes) {
  try {
    decode(bytes, "test.aorlrt");
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

void put32(std::vector<std::uint8_t>& bytes, std::size_t at, std::uint32_t v) {
  for (int k = 0; k < 4; ++k) bytes[at + k] = static_cast<std::uint8_t>(v >> (8 * k));
}

// Recomputes the trailing checksum after a deliberate header edit (so that the header check, not the checksum,
// must catch it).
void reseal(std::vector<std::uint8_t>& bytes) {
  put32(bytes, bytes.size() - 4, crc32(std::span(bytes).first(bytes.size() - 4)));
}

TEST(RtModel, Crc32OfAKnownString) {
  const std::string s = "123456789";  // the standard check value of CRC-32/IEEE
  EXPECT_EQ(crc32({reinterpret_cast<const std::uint8_t*>(s.data()), s.size()}), 0xcbf43926u);
}

TEST(RtModel, EncodeDecodeRoundTripIsExact) {
  Model m = random_model(2, 2, 8, 6, Gate::kSigmoid, 0.7f, 5);
  m.description = "obs=2 act=2 lstm=8 fc=6 gate=sigmoid limit=0.7 (odd length)";
  m.input_offset[1] = 0.25f;
  m.input_scale[3] = -2.0f;
  m.output_offset[0] = 0.125f;
  const auto bytes = encode(m);
  EXPECT_EQ(bytes.size() % 4, 0u);
  EXPECT_EQ(std::memcmp(bytes.data(), kMagic, 8), 0);
  const Model back = decode(bytes);
  EXPECT_EQ(back.observation_size, 2u);
  EXPECT_EQ(back.action_size, 2u);
  EXPECT_EQ(back.lstm_size, 8u);
  EXPECT_EQ(back.hidden_size, 6u);
  EXPECT_EQ(back.gate, Gate::kSigmoid);
  EXPECT_EQ(back.description, m.description);
  EXPECT_EQ(back.input_offset, m.input_offset);
  EXPECT_EQ(back.input_scale, m.input_scale);
  EXPECT_EQ(back.w_input, m.w_input);
  EXPECT_EQ(back.w_recurrent, m.w_recurrent);
  EXPECT_EQ(back.bias, m.bias);
  EXPECT_EQ(back.fc_weight, m.fc_weight);
  EXPECT_EQ(back.fc_bias, m.fc_bias);
  EXPECT_EQ(back.out_weight, m.out_weight);
  EXPECT_EQ(back.out_bias, m.out_bias);
  EXPECT_EQ(back.output_scale, m.output_scale);
  EXPECT_EQ(back.output_offset, m.output_offset);
  EXPECT_EQ(encode(back), bytes);
}

TEST(RtModel, SaveLoadThroughAFile) {
  const auto dir = std::filesystem::temp_directory_path() / "aorl_rt_model_test";
  std::filesystem::remove_all(dir);
  const Model m = random_model(3, 1, 4, 5, Gate::kHardSigmoidTorch, 2.0f, 9);
  save(m, dir / "sub" / "policy.aorlrt");
  EXPECT_FALSE(std::filesystem::exists(dir / "sub" / "policy.aorlrt.tmp"));
  const Model back = load(dir / "sub" / "policy.aorlrt");
  EXPECT_EQ(encode(back), encode(m));
  EXPECT_THROW(load(dir / "missing.aorlrt"), Error);
  try {
    load(dir / "missing.aorlrt");
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("missing.aorlrt"));
  }
}

TEST(RtModel, RandomModelIsDeterministic) {
  EXPECT_EQ(encode(random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 3)),
            encode(random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 3)));
  EXPECT_NE(encode(random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 3)),
            encode(random_model(2, 2, 16, 16, Gate::kHardSigmoidKeras, 1.0f, 4)));
}

TEST(RtModel, AnotherFileIsRejected) {
  const std::string text = "PK\x03\x04 a torch archive, not a runtime policy";
  EXPECT_THAT(error_of({reinterpret_cast<const std::uint8_t*>(text.data()), text.size()}),
              HasSubstr("not an aorl runtime policy file"));
  EXPECT_THAT(error_of({}), HasSubstr("not an aorl runtime policy file"));
}

// The paper's state, k = 1, is written as version 1 (byte 52 reserved, 0), which readers of version 1 read; a
// command history k > 1 as version 2 with k at byte 52 and k previous commands in the inputs.
TEST(RtModel, CommandHistoryIsFormatVersion2) {
  auto get32 = [](const std::vector<std::uint8_t>& b, std::size_t at) {
    return std::uint32_t{b[at]} | std::uint32_t{b[at + 1]} << 8 | std::uint32_t{b[at + 2]} << 16 |
           std::uint32_t{b[at + 3]} << 24;
  };
  const auto paper = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1));
  EXPECT_EQ(get32(paper, 8), 1u);
  EXPECT_EQ(get32(paper, 52), 0u);
  EXPECT_EQ(decode(paper).command_history, 1u);

  const Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 3);
  EXPECT_EQ(m.input_size(), 8u);
  EXPECT_EQ(m.w_input.size(), 4u * 4u * 8u);
  auto bytes = encode(m);
  EXPECT_EQ(get32(bytes, 8), 2u);
  EXPECT_EQ(format_version(m), 2u);
  EXPECT_EQ(get32(bytes, 52), 3u);
  EXPECT_EQ(bytes.size(), paper.size() + 4 * (2 + 4 * 4) * 4);  // input_offset, input_scale, w_input: 4 more inputs
  const Model back = decode(bytes);
  EXPECT_EQ(back.command_history, 3u);
  EXPECT_EQ(back.w_input, m.w_input);
  EXPECT_EQ(back.input_scale, m.input_scale);
  // A history of 0 in version 2, or any value in version 1's reserved field, is an error.
  put32(bytes, 52, 0);
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("command_history = 0 is out of range"));
  auto v1 = paper;
  put32(v1, 52, 3);
  reseal(v1);
  EXPECT_THAT(error_of(v1), HasSubstr("unknown flags"));
  Model wrong = m;
  wrong.input_scale.resize(4);
  EXPECT_THROW(encode(wrong), Error);
}

// The command integral is flag bit 0 of a version 3 file; the flag in an older version, or an unknown flag, is an
// error.
TEST(RtModel, TheCommandIntegralIsFormatVersion3) {
  auto get32 = [](const std::vector<std::uint8_t>& b, std::size_t at) {
    return std::uint32_t{b[at]} | std::uint32_t{b[at + 1]} << 8 | std::uint32_t{b[at + 2]} << 16 |
           std::uint32_t{b[at + 3]} << 24;
  };
  const auto history = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 3));
  const Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 3, true);
  EXPECT_EQ(m.input_size(), 10u);
  EXPECT_EQ(format_version(m), 3u);
  auto bytes = encode(m);
  EXPECT_EQ(get32(bytes, 8), 3u);
  EXPECT_EQ(get32(bytes, 12), kFlagCommandIntegral);
  EXPECT_EQ(get32(bytes, 52), 3u);
  EXPECT_EQ(bytes.size(), history.size() + 4 * (2 + 4 * 4) * 2);  // two more inputs: the sum of each command
  const Model back = decode(bytes);
  EXPECT_TRUE(back.command_integral);
  EXPECT_EQ(back.command_history, 3u);
  EXPECT_EQ(back.w_input, m.w_input);
  EXPECT_FALSE(decode(history).command_integral);
  auto unknown = bytes;
  put32(unknown, 12, kFlagCommandIntegral | 4u);
  reseal(unknown);
  EXPECT_THAT(error_of(unknown), HasSubstr("unknown flags"));
  put32(bytes, 8, 2);  // the flag in a version 2 file
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("unknown flags"));
}

// The input memory is flag bit 1 of a version 4 file: its time constants follow the description, and every
// truncation inside them, a corrupt count or time constant, or the flag in an older version is an error.
TEST(RtModel, TheInputMemoryIsFormatVersion4) {
  auto get32 = [](const std::vector<std::uint8_t>& b, std::size_t at) {
    return std::uint32_t{b[at]} | std::uint32_t{b[at + 1]} << 8 | std::uint32_t{b[at + 2]} << 16 |
           std::uint32_t{b[at + 3]} << 24;
  };
  const auto integral = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 1, true));
  const Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 1, true, {10, 100, 1000});
  EXPECT_EQ(m.input_size(), 2u + 2u * 2u + 3u * 4u);
  EXPECT_EQ(format_version(m), 4u);
  auto bytes = encode(m);
  EXPECT_EQ(get32(bytes, 8), 4u);
  EXPECT_EQ(get32(bytes, 12), kFlagCommandIntegral | kFlagInputMemory);
  const std::size_t at = 56 + (m.description.size() + 7) / 8 * 8;
  EXPECT_EQ(get32(bytes, at), 3u);
  EXPECT_EQ(get32(bytes, at + 4), 10u);
  EXPECT_EQ(get32(bytes, at + 12), 1000u);
  // 16 bytes of time constants (count + 3, padded), then 12 more inputs in input_offset, input_scale and w_input.
  EXPECT_EQ(bytes.size(), integral.size() + 16 + 4 * (2 + 4 * 4) * 12);
  const Model back = decode(bytes);
  EXPECT_EQ(back.input_memory, m.input_memory);
  EXPECT_EQ(back.w_input, m.w_input);
  EXPECT_TRUE(decode(integral).input_memory.empty());
  for (std::size_t n = at; n < at + 16; ++n) EXPECT_THAT(error_of(std::span(bytes).first(n)), HasSubstr("truncated"));
  auto corrupt = bytes;
  put32(corrupt, at, 1000);
  reseal(corrupt);
  EXPECT_THAT(error_of(corrupt), HasSubstr("corrupt input memory: 1000 time constants"));
  corrupt = bytes;
  put32(corrupt, at + 8, 0);
  reseal(corrupt);
  EXPECT_THAT(error_of(corrupt), HasSubstr("input memory time constant 1 = 0 frames is out of range"));
  corrupt = bytes;
  put32(corrupt, 12, kFlagInputMemory);  // averages of a command sum the inputs do not hold
  reseal(corrupt);
  EXPECT_THAT(error_of(corrupt), HasSubstr("needs the command integral"));
  put32(bytes, 8, 3);  // the flag in a version 3 file
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("unknown flags"));
}

// The skip path is flag bit 2 of a version 5 file: skip_weight [A, I] follows output_offset.
TEST(RtModel, TheSkipPathIsFormatVersion5) {
  auto get32 = [](const std::vector<std::uint8_t>& b, std::size_t at) {
    return std::uint32_t{b[at]} | std::uint32_t{b[at + 1]} << 8 | std::uint32_t{b[at + 2]} << 16 |
           std::uint32_t{b[at + 3]} << 24;
  };
  const Model plain = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 1, true, {10});
  Model m = plain;
  m.skip_weight.resize(2 * m.input_size());
  for (std::size_t k = 0; k < m.skip_weight.size(); ++k) m.skip_weight[k] = 0.01f * static_cast<float>(k);
  EXPECT_EQ(format_version(plain), 4u);
  EXPECT_EQ(format_version(m), 5u);
  auto bytes = encode(m);
  EXPECT_EQ(get32(bytes, 8), 5u);
  EXPECT_EQ(get32(bytes, 12), kFlagCommandIntegral | kFlagInputMemory | kFlagSkip);
  EXPECT_EQ(bytes.size(), encode(plain).size() + 4 * m.skip_weight.size());
  const Model back = decode(bytes);
  EXPECT_EQ(back.skip_weight, m.skip_weight);
  EXPECT_EQ(back.out_weight, m.out_weight);
  EXPECT_TRUE(decode(encode(plain)).skip_weight.empty());
  // a skip path of the wrong length, or a non-finite weight, is named
  Model bad = m;
  bad.skip_weight.pop_back();
  EXPECT_THROW(
      {
        try {
          bad.validate();
        } catch (const Error& e) {
          EXPECT_THAT(e.what(), HasSubstr("skip_weight has"));
          throw;
        }
      },
      Error);
  bad = m;
  bad.skip_weight[3] = std::numeric_limits<float>::infinity();
  EXPECT_THROW(bad.validate(), Error);
  // the flag in a version 4 file is unknown; a file without the flag's bytes does not match its header
  put32(bytes, 8, 4);
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("unknown flags"));
  auto no_flag = encode(m);
  put32(no_flag, 12, kFlagCommandIntegral | kFlagInputMemory);
  reseal(no_flag);
  EXPECT_THAT(error_of(no_flag), HasSubstr("corrupt header"));
}

// An observation history is flag bit 3 of a version 6 file: u32 k and u32 0 after the input memory.
TEST(RtModel, AnObservationHistoryIsFormatVersion6) {
  const Model plain = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 3, true, {10});
  Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1, 3, true, {10});
  m.observation_history = 4;
  const std::size_t I = m.input_size();
  EXPECT_EQ(I, plain.input_size() + 3u * 2u);
  // widen the arrays that span the inputs (random_model sized them for k = 1)
  m.input_offset.assign(I, 0.0f);
  m.input_scale.assign(I, 1.0f);
  m.w_input.assign(4u * 4u * I, 0.01f);
  EXPECT_EQ(format_version(m), 6u);
  auto bytes = encode(m);
  const std::size_t at = 56 + (m.description.size() + 7) / 8 * 8 + 8;  // after the one-constant memory block
  EXPECT_EQ(bytes[8], 6u);
  EXPECT_EQ(bytes[12], kFlagCommandIntegral | kFlagInputMemory | kFlagObservationHistory);
  EXPECT_EQ(bytes[at], 4u);
  const Model back = decode(bytes);
  EXPECT_EQ(back.observation_history, 4u);
  EXPECT_EQ(back.w_input, m.w_input);
  EXPECT_EQ(decode(encode(plain)).observation_history, 1u);
  for (std::size_t n = at; n < at + 8; ++n) EXPECT_THAT(error_of(std::span(bytes).first(n)), HasSubstr("truncated"));
  auto corrupt = bytes;
  put32(corrupt, at, 1);
  reseal(corrupt);
  EXPECT_THAT(error_of(corrupt), HasSubstr("corrupt observation history 1"));
  put32(bytes, 8, 5);  // the flag in a version 5 file
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("unknown flags"));
}

TEST(RtModel, EveryTruncationIsRejected) {
  const auto bytes = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1));
  for (std::size_t n = 8; n < bytes.size(); ++n) {
    const std::string e = error_of(std::span(bytes).first(n));
    EXPECT_THAT(e, HasSubstr("truncated")) << n;
    EXPECT_THAT(e, HasSubstr("test.aorlrt")) << n;
  }
  auto longer = bytes;
  longer.push_back(0);
  EXPECT_THAT(error_of(longer), HasSubstr("trailing bytes"));
}

TEST(RtModel, NewerVersionIsRejectedByName) {
  auto bytes = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1));
  put32(bytes, 8, kFormatVersion + 1);
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("format version 8 is newer than this build reads (up to 7)"));
  // Even a newer file that is also truncated reports the version first: that is what the user must fix.
  EXPECT_THAT(error_of(std::span(bytes).first(20)), HasSubstr("newer"));
  put32(bytes, 8, 0);
  reseal(bytes);
  EXPECT_THAT(error_of(bytes), HasSubstr("invalid format version 0"));
}

TEST(RtModel, CorruptContentsAreRejected) {
  const auto good = encode(random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1));
  {
    auto bytes = good;
    bytes[100] ^= 0x10;  // a weight bit
    EXPECT_THAT(error_of(bytes), HasSubstr("checksum mismatch"));
  }
  {
    auto bytes = good;
    put32(bytes, 28, 7);  // gate
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("unknown gate activation 7"));
  }
  {
    auto bytes = good;
    put32(bytes, 24, 2);  // architecture
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("unknown architecture 2"));
  }
  {
    auto bytes = good;
    put32(bytes, 40, 5);  // lstm_size no longer matches the data
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("corrupt header"));
  }
  {
    auto bytes = good;
    put32(bytes, 44, 0);  // hidden_size
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("hidden_size = 0 is out of range"));
  }
  {
    auto bytes = good;
    put32(bytes, 12, 1);  // flags
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("unknown flags"));
  }
  {
    // A NaN weight with a valid checksum: the contents check catches it.
    Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1);
    auto bytes = encode(m);
    // header, padded description, input_offset and input_scale
    const std::size_t w_input_at = 56 + (m.description.size() + 7) / 8 * 8 + 4 * 2 * m.input_size();
    const float nan = std::numeric_limits<float>::quiet_NaN();
    std::memcpy(bytes.data() + w_input_at, &nan, 4);
    reseal(bytes);
    EXPECT_THAT(error_of(bytes), HasSubstr("w_input[0] is not finite"));
  }
}

TEST(RtModel, ValidateNamesTheBadArray) {
  Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1);
  m.fc_bias.pop_back();
  try {
    m.validate();
    FAIL();
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr("fc_bias has 2 values, expected 3"));
  }
  EXPECT_THROW(encode(m), Error);
}

TEST(RtModel, SavingANonFiniteModelNamesTheFileAndTheValue) {
  Model m = random_model(2, 2, 4, 3, Gate::kHardSigmoidKeras, 1.0f, 1);
  m.w_recurrent[5] = std::numeric_limits<float>::quiet_NaN();
  const auto file = std::filesystem::temp_directory_path() / "aorl_rt_model_test_nan.aorlrt";
  std::filesystem::remove(file);
  try {
    save(m, file);
    FAIL() << "a NaN weight was saved";
  } catch (const Error& e) {
    EXPECT_THAT(e.what(), HasSubstr(file.string()));
    EXPECT_THAT(e.what(), HasSubstr("w_recurrent[5] is not finite"));
  }
  EXPECT_FALSE(std::filesystem::exists(file));
}

}  // namespace
}  // namespace aorl::rt
