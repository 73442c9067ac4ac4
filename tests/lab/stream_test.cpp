// ImageStreamIO v2.00 streams: the upstream file sizes and offsets, round trips of every type, circular buffers,
// keywords, and the writer/reader protocol across two processes.

#include "aorl/lab/stream.hpp"

#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <cmath>
#include <cstring>
#include <fstream>
#include <limits>
#include <thread>
#include <vector>

#include <fmt/format.h>
#include <gtest/gtest.h>

#include "aorl/core/error.hpp"
#include "lab_test_support.hpp"

namespace aorl::lab {
namespace {

using namespace std::chrono_literals;
using testing::StreamFolder;

class StreamTest : public StreamFolder {};

// Reads `n` bytes at `offset` of a file.
std::vector<unsigned char> file_bytes(const std::filesystem::path& file, std::size_t offset, std::size_t n) {
  std::ifstream in(file, std::ios::binary);
  in.seekg(static_cast<std::streamoff>(offset));
  std::vector<unsigned char> b(n);
  in.read(reinterpret_cast<char*>(b.data()), static_cast<std::streamsize>(n));
  return b;
}

template <typename T>
T file_value(const std::filesystem::path& file, std::size_t offset) {
  const auto b = file_bytes(file, offset, sizeof(T));
  T v;
  std::memcpy(&v, b.data(), sizeof(T));
  return v;
}

TEST(StreamLayout, MatchesTheUpstreamFileSizes) {
  // A 2x1 float32 stream with the default 10 semaphores, and a 4x4x8 uint16 temporal circular buffer.
  EXPECT_EQ(stream_layout(2 * 4, 0, 10, kMathData, 1, 0).total, 1544u);
  EXPECT_EQ(stream_layout(4 * 4 * 8 * 2, 0, 10, kCircularBuffer | kZAxisTemporal, 8, 0).total, 2112u);
  // Blocks are rounded up to 8 bytes: 3 u8 values take 8, an odd semaphore count pads the PID arrays.
  const StreamLayout odd = stream_layout(3, 1, 3, kMathData, 1, 0);
  EXPECT_EQ(odd.keywords, 384u + 8u);
  EXPECT_EQ(odd.semaphores, 384u + 8u + 128u);
  EXPECT_EQ(odd.semlog, odd.semaphores + 96u);
  EXPECT_EQ(odd.sem_read_pid, odd.semlog + 32u);
  EXPECT_EQ(odd.sem_write_pid, odd.sem_read_pid + 16u);
  EXPECT_EQ(odd.proc_trace, odd.sem_status + 16u);
  EXPECT_EQ(odd.total, odd.proc_trace + 640u);
  // A fast circular buffer of 4 frames: 4 records of 48 bytes then 4 copies of the data.
  const StreamLayout cb = stream_layout(8, 0, 10, kMathData, 1, 4);
  EXPECT_EQ(cb.cb_data, cb.cb_frames + 4u * 48u);
  EXPECT_EQ(cb.total, cb.cb_data + 32u);
}

TEST_F(StreamTest, CreatedFileHasTheUpstreamSizeAndMetadataOffsets) {
  const std::string name = unique("cog");
  Stream s = Stream::create({name, {2, 1}, DataType::f32});
  const auto file = Stream::path_of(name);
  EXPECT_EQ(file, dir_ / (name + ".im.shm"));
  EXPECT_EQ(std::filesystem::file_size(file), 1544u);

  const std::vector<double> xy{0.25, -0.5};
  s.write(xy);
  s.write(xy);
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(file_bytes(file, 0, 4).data()), 4), "2.00");
  EXPECT_EQ(std::string(reinterpret_cast<const char*>(file_bytes(file, 32, name.size()).data()), name.size()), name);
  EXPECT_EQ(file_value<std::uint8_t>(file, 112), 2);        // naxis
  EXPECT_EQ(file_value<std::uint32_t>(file, 116), 2u);      // size[0]
  EXPECT_EQ(file_value<std::uint32_t>(file, 120), 1u);      // size[1]
  EXPECT_EQ(file_value<std::uint64_t>(file, 128), 2u);      // nelement
  EXPECT_EQ(file_value<std::uint8_t>(file, 136), 9);        // datatype f32
  EXPECT_EQ(file_value<std::uint64_t>(file, 144), kMathData);
  EXPECT_EQ(file_value<std::int32_t>(file, 216), ::getpid());  // creatorPID
  EXPECT_EQ(file_value<std::uint8_t>(file, 224), 1);        // shared
  struct stat st {};
  ::stat(file.c_str(), &st);
  EXPECT_EQ(file_value<std::uint64_t>(file, 232), static_cast<std::uint64_t>(st.st_ino));
  EXPECT_EQ(file_value<std::int8_t>(file, 240), -1);        // location: CPU
  EXPECT_EQ(file_value<std::uint16_t>(file, 258), 10);      // sem
  EXPECT_EQ(file_value<std::uint16_t>(file, 260), 10);      // NBproctrace
  EXPECT_EQ(file_value<std::uint64_t>(file, 264), 2u);      // cnt0
  EXPECT_EQ(file_value<std::uint8_t>(file, 288), 0);        // write
  EXPECT_EQ(file_value<std::uint64_t>(file, 312), 8u);      // imdatamemsize
  EXPECT_FLOAT_EQ(file_value<float>(file, 384), 0.25f);     // data right after the metadata, x fastest
  EXPECT_FLOAT_EQ(file_value<float>(file, 388), -0.5f);
  EXPECT_GT(file_value<std::int64_t>(file, 200), 1600000000);  // writetime.tv_sec
  // semReadPID starts at -1 (free); semWritePID holds the writer once it posted.
  const StreamLayout& l = s.layout();
  EXPECT_EQ(file_value<std::int32_t>(file, l.sem_read_pid), -1);
  EXPECT_EQ(file_value<std::int32_t>(file, l.sem_write_pid), ::getpid());
}

TEST_F(StreamTest, CircularBufferFileHasTheUpstreamSizeAndFillsSlicesInTurn) {
  const std::string name = unique("ring");
  StreamSpec spec{name, {4, 4, 8}, DataType::u16};
  spec.circular_buffer = true;
  Stream s = Stream::create(spec);
  EXPECT_EQ(std::filesystem::file_size(Stream::path_of(name)), 2112u);
  EXPECT_EQ(s.frame_elements(), 16u);
  std::vector<double> frame(16);
  for (int k = 0; k < 10; ++k) {
    std::fill(frame.begin(), frame.end(), 100.0 + k);
    s.write(frame);
  }
  // 10 writes into 8 slices: the last went to slice 1, cnt1 names it, the count array holds cnt0 per slice.
  const StreamInfo info = s.info();
  EXPECT_EQ(info.cnt0, 10u);
  EXPECT_EQ(info.cnt1, 1u);
  const auto file = Stream::path_of(name);
  EXPECT_EQ(file_value<std::uint16_t>(file, s.layout().data + 1 * 32), 109);
  EXPECT_EQ(file_value<std::uint16_t>(file, s.layout().data + 7 * 32), 107);
  EXPECT_EQ(file_value<std::uint64_t>(file, s.layout().cnt_array + 1 * 8), 10u);
  EXPECT_EQ(file_value<std::uint64_t>(file, s.layout().cnt_array + 2 * 8), 3u);
  std::vector<double> out(16);
  const ReadResult r = s.read(out);
  ASSERT_TRUE(r.ok);
  EXPECT_EQ(out[0], 109.0);
}

TEST_F(StreamTest, EveryTypeRoundTripsWithRoundingAndSaturation) {
  const std::vector<double> in{1.4, -2.6, 300.0, -1e30, 1e30, 0.5};
  struct Case {
    DataType type;
    std::vector<double> expected;
  };
  const std::vector<Case> cases{
      {DataType::u8, {1, 0, 255, 0, 255, 0}},
      {DataType::i8, {1, -3, 127, -128, 127, 0}},
      {DataType::u16, {1, 0, 300, 0, 65535, 0}},
      {DataType::i16, {1, -3, 300, -32768, 32767, 0}},
      {DataType::u32, {1, 0, 300, 0, 4294967295.0, 0}},
      {DataType::i32, {1, -3, 300, -2147483648.0, 2147483647.0, 0}},
      {DataType::i64, {1, -3, 300, -9223372036854775808.0, 9223372036854775807.0, 0}},
      {DataType::f64, in},
  };
  for (const Case& c : cases) {
    const std::string name = unique(fmt::format("t{}", type_name(c.type)));
    Stream s = Stream::create({name, {6}, c.type});
    s.write(in);
    Stream r = Stream::open(name);
    EXPECT_EQ(r.type(), c.type);
    std::vector<double> out(6);
    ASSERT_TRUE(r.read(out).ok);
    for (std::size_t i = 0; i < 6; ++i) EXPECT_EQ(out[i], c.expected[i]) << type_name(c.type) << " element " << i;
  }
  // float32 keeps float precision.
  Stream f = Stream::create({unique("tf32"), {2}, DataType::f32});
  f.write(std::vector<double>{0.1, -3.0});
  std::vector<double> out(2);
  ASSERT_TRUE(f.read(out).ok);
  EXPECT_EQ(out[0], static_cast<double>(0.1f));
  EXPECT_EQ(parse_type("FLT32"), DataType::f32);
  EXPECT_EQ(parse_type("uint16"), DataType::u16);
  EXPECT_THROW(parse_type("f16"), Error);
}

TEST_F(StreamTest, KeywordsAndFastCircularBuffer) {
  StreamSpec spec{unique("kw"), {2}, DataType::f64};
  spec.keywords = 3;
  spec.cb_frames = 4;
  Stream s = Stream::create(spec);
  s.set_keyword(0, {"UNITS", 'S', 0, 0.0, "lambda/D", "COG units"});
  s.set_keyword(2, {"RATE", 'D', 0, 18.0, "", "Hz"});
  EXPECT_THROW(s.set_keyword(3, {"X", 'L', 0, 0.0, "", ""}), Error);
  EXPECT_THROW(s.set_keyword(1, {"A_NAME_TOO_LONG_", 'L', 0, 0.0, "", ""}), Error);
  for (int k = 0; k < 6; ++k) s.write(std::vector<double>{1.0 * k, 2.0 * k});
  const StreamInfo info = Stream::open(spec.name).info();
  ASSERT_EQ(info.keyword_list.size(), 2u);
  EXPECT_EQ(info.keyword_list[0].name, "UNITS");
  EXPECT_EQ(info.keyword_list[0].text, "lambda/D");
  EXPECT_EQ(info.keyword_list[1].number, 18.0);
  EXPECT_EQ(info.cb_frames, 4u);
  // Six writes into four slots starting after slot 0: the last landed in slot 2 (6 mod 4).
  const auto file = Stream::path_of(spec.name);
  EXPECT_EQ(file_value<std::uint32_t>(file, 296), 2u);   // CBindex
  EXPECT_EQ(file_value<std::uint64_t>(file, 304), 1u);   // CBcycle
  EXPECT_EQ(file_value<double>(file, s.layout().cb_data + 2 * 16), 5.0);
}

// Times are stamped with ImageStreamIO's clock, CLOCK_TAI (upstream's CLOCK_ISIO), not CLOCK_REALTIME: on a machine
// whose kernel knows the TAI offset the two differ by 37 s.
TEST_F(StreamTest, WriteTimesAreOnTheTaiClock) {
  Stream s = Stream::create({unique("tai"), {2}, DataType::f32});
  timespec before{}, after{};
  clock_gettime(CLOCK_TAI, &before);
  s.write(std::vector<double>{1.0, 2.0});
  clock_gettime(CLOCK_TAI, &after);
  const double t0 = static_cast<double>(before.tv_sec) + 1e-9 * static_cast<double>(before.tv_nsec);
  const double t1 = static_cast<double>(after.tv_sec) + 1e-9 * static_cast<double>(after.tv_nsec);
  const StreamInfo info = Stream::open(s.name()).info();
  EXPECT_GE(info.write_time_s, t0 - 1e-6);
  EXPECT_LE(info.write_time_s, t1 + 1e-6);
  EXPECT_GE(stream_clock_s(), t1 - 1e-6);
}

TEST_F(StreamTest, OpenRejectsMissingForeignAndTruncatedFiles) {
  EXPECT_THROW(Stream::open(unique("absent")), Error);
  std::string why;
  EXPECT_FALSE(Stream::try_open(unique("absent"), &why).has_value());
  EXPECT_NE(why.find("does not exist"), std::string::npos);

  const std::string name = unique("old");
  {
    Stream s = Stream::create({name, {2}, DataType::f32});
  }
  const auto file = Stream::path_of(name);
  {
    std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
    f.write("1.04", 4);
  }
  try {
    Stream::open(name);
    FAIL() << "a version 1.04 stream opened";
  } catch (const Error& e) {
    EXPECT_NE(std::string(e.what()).find("1.04"), std::string::npos) << e.what();
  }
  {
    Stream s = Stream::create({name, {2}, DataType::f32});
  }
  std::filesystem::resize_file(file, 1000);
  EXPECT_THROW(Stream::open(name), Error);
}

TEST_F(StreamTest, RecreatedStreamIsSeenAsReplacedAndOldMappingStaysValid) {
  const std::string name = unique("swap");
  Stream writer = Stream::create({name, {2}, DataType::f32});
  Stream reader = Stream::open(name);
  EXPECT_FALSE(reader.replaced());
  Stream again = Stream::create({name, {2}, DataType::f32});
  EXPECT_TRUE(reader.replaced());
  std::vector<double> out(2);
  EXPECT_TRUE(reader.read(out).ok);  // the old mapping still works
  Stream::remove(name);
  EXPECT_TRUE(again.replaced());
}

TEST_F(StreamTest, WaitTimesOutWithoutWriterAndWakesOnWrite) {
  const std::string name = unique("wake");
  Stream writer = Stream::create({name, {2}, DataType::f32});
  Stream reader = Stream::open(name);
  const auto start = std::chrono::steady_clock::now();
  EXPECT_EQ(reader.wait_for_update(0, 50ms), WaitStatus::timeout);
  const auto waited = std::chrono::steady_clock::now() - start;
  EXPECT_GE(waited, 45ms);
  EXPECT_LT(waited, 500ms);
  EXPECT_GE(reader.semaphore_index(), 0);

  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    writer.write(std::vector<double>{1.0, 2.0});
  });
  EXPECT_EQ(reader.wait_for_update(0, 2s), WaitStatus::updated);
  t.join();
  // Two readers in one process get two semaphores.
  Stream second = Stream::open(name);
  second.flush_semaphore();
  EXPECT_GE(second.semaphore_index(), 0);
  EXPECT_NE(second.semaphore_index(), reader.semaphore_index());
}

// A child process writes frames [k, -k] as fast as it can while the parent reads: every frame read is whole, cnt0
// only grows, and the waits see the writes.
TEST_F(StreamTest, TwoProcessesNeverSeeATornFrame) {
  const std::string name = unique("race");
  constexpr int kFrames = 20000;
  Stream::create({name, {64}, DataType::f64});  // made before the fork so that both map the same file
  const pid_t child = ::fork();
  if (child == 0) {
    Stream w = Stream::open(name);
    std::vector<double> frame(64);
    for (int k = 1; k <= kFrames; ++k) {
      for (std::size_t i = 0; i < frame.size(); ++i) frame[i] = (i % 2 ? -1.0 : 1.0) * k;
      w.write(frame);
      if (k % 1000 == 0) std::this_thread::sleep_for(1ms);
    }
    ::_exit(0);
  }
  Stream r = Stream::open(name);
  std::vector<double> out(64);
  std::uint64_t last = 0;
  int reads = 0, torn = 0, waits = 0;
  const auto deadline = std::chrono::steady_clock::now() + 20s;
  while (last < kFrames && std::chrono::steady_clock::now() < deadline) {
    if (r.wait_for_update(last, 2s) == WaitStatus::updated) ++waits;
    const ReadResult res = r.read(out);
    if (!res.ok) continue;
    ++reads;
    EXPECT_GE(res.cnt0, last);
    last = res.cnt0;
    for (std::size_t i = 0; i < out.size(); ++i) {
      if (out[i] != (i % 2 ? -1.0 : 1.0) * static_cast<double>(res.cnt0)) ++torn;
    }
  }
  EXPECT_EQ(testing::wait_child(child, 10s), 0);
  EXPECT_EQ(torn, 0);
  EXPECT_GT(reads, 100);
  EXPECT_GT(waits, 100);
  EXPECT_EQ(r.cnt0(), static_cast<std::uint64_t>(kFrames));
}

// Semaphores are claimed per process: a child reader takes another slot than the parent, and a dead reader's slot is
// free again.
TEST_F(StreamTest, ReadersInTwoProcessesClaimDifferentSemaphores) {
  const std::string name = unique("claim");
  Stream w = Stream::create({name, {1}, DataType::f32});
  Stream mine = Stream::open(name);
  mine.flush_semaphore();
  ASSERT_EQ(mine.semaphore_index(), 0);
  int pipefd[2];
  ASSERT_EQ(::pipe(pipefd), 0);
  const pid_t child = ::fork();
  if (child == 0) {
    Stream theirs = Stream::open(name);
    const WaitStatus s = theirs.wait_for_update(0, 5s);
    const int index = theirs.semaphore_index();
    const int ok = s == WaitStatus::updated ? 1 : 0;
    const int msg[2] = {index, ok};
    if (::write(pipefd[1], msg, sizeof(msg)) < 0) ::_exit(2);
    ::_exit(0);  // without releasing: the slot keeps the dead PID
  }
  std::this_thread::sleep_for(100ms);
  w.write(std::vector<double>{1.0});
  int msg[2] = {-1, 0};
  ASSERT_EQ(::read(pipefd[0], msg, sizeof(msg)), static_cast<ssize_t>(sizeof(msg)));
  EXPECT_EQ(testing::wait_child(child, 5s), 0);
  EXPECT_EQ(msg[0], 1);
  EXPECT_EQ(msg[1], 1);
  EXPECT_EQ(mine.info().read_pids[1], child);
  // The child is gone: a new reader may take its slot.
  Stream later = Stream::open(name);
  later.flush_semaphore();
  EXPECT_EQ(later.semaphore_index(), 1);
  ::close(pipefd[0]);
  ::close(pipefd[1]);
}

// Writes `n` copies of `byte` at `offset` of a file.
void overwrite(const std::filesystem::path& file, std::size_t offset, std::size_t n, unsigned char byte) {
  std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(offset));
  const std::vector<char> b(n, static_cast<char>(byte));
  f.write(b.data(), static_cast<std::streamsize>(n));
}

template <typename T>
void overwrite_value(const std::filesystem::path& file, std::size_t offset, T value) {
  std::fstream f(file, std::ios::in | std::ios::out | std::ios::binary);
  f.seekp(static_cast<std::streamoff>(offset));
  f.write(reinterpret_cast<const char*>(&value), sizeof(T));
}

// The message of the aorl::Error that `f` throws ("" if it throws none).
template <typename F>
std::string error_of(F&& f) {
  try {
    f();
  } catch (const Error& e) {
    return e.what();
  }
  return "";
}

TEST(StreamLayout, SizesTooLargeForAFileSaturateInsteadOfWrapping) {
  // 2^61 f64 elements are 2^64 bytes, which wrapped to a 1536-byte layout.
  const StreamLayout l = stream_layout(~std::uint64_t{0}, 0, 10, kMathData, 1, 0);
  EXPECT_GT(l.total, std::uint64_t{1} << 62);
  EXPECT_GE(l.keywords, l.data);
  const StreamLayout cb = stream_layout(std::uint64_t{1} << 40, 0, 10, kMathData, 1, 0xFFFFFFFFu);
  EXPECT_GT(cb.total, std::uint64_t{1} << 62);
}

TEST_F(StreamTest, CreateRefusesAShapeWhoseBytesOverflow) {
  const std::string name = unique("wrap");
  const std::string why =
      error_of([&] { Stream::create({name, {2147483648u, 1073741824u}, DataType::f64}); });
  EXPECT_NE(why.find("2147483648x1073741824"), std::string::npos) << why;
  EXPECT_NE(why.find("f64"), std::string::npos) << why;
  EXPECT_FALSE(std::filesystem::exists(Stream::path_of(name)));
  // Three axes of 2^32 - 1 overflow the element count itself.
  EXPECT_THROW(Stream::create({name, {0xFFFFFFFFu, 0xFFFFFFFFu, 0xFFFFFFFFu}, DataType::u8}), Error);
}

TEST_F(StreamTest, OpenRefusesMetadataWhoseBytesOverflow) {
  // A small file whose metadata claim 2^31 x 2^30 f64 (2^64 bytes, 0 after wrapping): writes went out of the map.
  const std::string name = unique("wrapped");
  { Stream s = Stream::create({name, {2, 1}, DataType::f64}); }
  const auto file = Stream::path_of(name);
  overwrite_value<std::uint32_t>(file, 116, 2147483648u);
  overwrite_value<std::uint32_t>(file, 120, 1073741824u);
  overwrite_value<std::uint64_t>(file, 128, std::uint64_t{1} << 61);
  const std::string why = error_of([&] { Stream::open(name); });
  EXPECT_NE(why.find("2^62"), std::string::npos) << why;
  EXPECT_NE(why.find(file.string()), std::string::npos) << why;
}

TEST_F(StreamTest, OpenRefusesGarbageSemaphores) {
  // Bytes 392-743 of a 2x1 f32 file are its 10 semaphores and semlog; 0xff there made sem_post abort the process.
  const std::string name = unique("sem");
  { Stream s = Stream::create({name, {2, 1}, DataType::f32}); }
  const auto file = Stream::path_of(name);
  overwrite(file, 392, 744 - 392, 0xff);
  const std::string why = error_of([&] { Stream::open(name); });
  EXPECT_NE(why.find("semaphore 0"), std::string::npos) << why;
  std::string try_why;
  EXPECT_FALSE(Stream::try_open(name, &try_why).has_value());
}

TEST_F(StreamTest, SemaphoresOverwrittenAfterTheOpenAreSkippedNotPosted) {
  // Another program scribbles over the semaphores of an open stream: writes still complete and count, and a reader
  // polls cnt0 instead of waiting on the broken semaphore.
  const std::string name = unique("scribble");
  Stream writer = Stream::create({name, {2, 1}, DataType::f32});
  Stream reader = Stream::open(name);
  reader.flush_semaphore();
  const StreamLayout& l = writer.layout();
  overwrite(Stream::path_of(name), l.semaphores, l.sem_read_pid - l.semaphores, 0xff);
  writer.write(std::vector<double>{1.0, 2.0});
  EXPECT_EQ(writer.cnt0(), 1u);
  EXPECT_EQ(reader.wait_for_update(1, 30ms), WaitStatus::timeout);
  std::thread t([&] {
    std::this_thread::sleep_for(20ms);
    writer.write(std::vector<double>{3.0, 4.0});
  });
  EXPECT_EQ(reader.wait_for_update(1, 2s), WaitStatus::updated);
  t.join();
  std::vector<double> out(2);
  ASSERT_TRUE(reader.read(out).ok);
  EXPECT_EQ(out[1], 4.0);
}

TEST_F(StreamTest, OpenRefusesAFileLargerThanItsLayout) {
  // An upstream DAO_COMPAT build writes a 4496-byte metadata block under the same version string: its data would be
  // read from the wrong offset, so any size other than the computed layout's is refused, as upstream does.
  const std::string name = unique("dao");
  { Stream s = Stream::create({name, {2, 1}, DataType::f32}); }
  const auto file = Stream::path_of(name);
  std::filesystem::resize_file(file, 1544 + 4496 - 384);
  const std::string why = error_of([&] { Stream::open(name); });
  EXPECT_NE(why.find("another layout"), std::string::npos) << why;
  EXPECT_NE(why.find("1544"), std::string::npos) << why;
}

TEST_F(StreamTest, NamesCannotReachOutsideTheStreamFolder) {
  const std::string victim = "victim" + std::to_string(::getpid());
  const auto outside = dir_.parent_path() / (victim + ".im.shm");
  { std::ofstream(outside) << "not a stream"; }
  EXPECT_THROW(Stream::open("../" + victim), Error);
  EXPECT_FALSE(Stream::try_open("../" + victim).has_value());
  EXPECT_THROW(Stream::remove("../" + victim), Error);
  EXPECT_THROW(Stream::create({"../" + victim, {2}, DataType::f32}), Error);
  EXPECT_TRUE(std::filesystem::exists(outside));
  std::filesystem::remove(outside);
}

TEST_F(StreamTest, SaturatedValuesAreCounted) {
  Stream s = Stream::create({unique("u8"), {4}, DataType::u8});
  s.write(std::vector<double>{1.0, 300.0, std::nan(""), 254.6});
  EXPECT_EQ(s.saturated_values(), 2u);
  std::vector<double> out(4);
  ASSERT_TRUE(s.read(out).ok);
  EXPECT_EQ(out[1], 255.0);
  EXPECT_EQ(out[2], 0.0);
  EXPECT_EQ(out[3], 255.0);
  Stream f = Stream::create({unique("f32"), {2}, DataType::f32});
  f.write(std::vector<double>{1e300, 0.5});
  EXPECT_EQ(f.saturated_values(), 1u);
  ASSERT_TRUE(f.read(out).ok);
  EXPECT_EQ(out[0], static_cast<double>(std::numeric_limits<float>::max()));
}

TEST_F(StreamTest, AGarbageVersionIsShownEscaped) {
  const std::string name = unique("ver");
  { Stream s = Stream::create({name, {2}, DataType::f32}); }
  overwrite(Stream::path_of(name), 0, 4, 0xfe);
  const std::string why = error_of([&] { Stream::open(name); });
  EXPECT_NE(why.find("\\xfe\\xfe\\xfe\\xfe"), std::string::npos) << why;
  EXPECT_EQ(why.find('\xfe'), std::string::npos) << why;
}

}  // namespace
}  // namespace aorl::lab
