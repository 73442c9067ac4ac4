// aorl stream: create, inspect, read, write and remove ImageStreamIO (milk/cacao) shared-memory streams, as milk's
// own tools do.

#include <signal.h>

#include <cerrno>
#include <csignal>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <span>
#include <sstream>
#include <thread>

#include <fmt/format.h>

#include "aorl/core/error.hpp"
#include "aorl/lab/stream.hpp"
#include "commands.hpp"

namespace aorl::cli {
namespace {

// "2x1", "4x4x8", "16" -> axis sizes.
std::vector<std::uint32_t> parse_shape(const std::string& text) {
  std::vector<std::uint32_t> shape;
  std::stringstream ss(text);
  for (std::string part; std::getline(ss, part, 'x');) {
    try {
      std::size_t used = 0;
      const unsigned long v = std::stoul(part, &used);
      if (used != part.size() || v == 0 || v > 0xFFFFFFFFul) throw std::invalid_argument(part);
      shape.push_back(static_cast<std::uint32_t>(v));
    } catch (const std::exception&) {
      fail("--shape '{}': expected sizes such as 2x1 or 4x4x8, each at least 1", text);
    }
  }
  if (shape.empty() || shape.size() > 3) fail("--shape '{}': a stream has 1 to 3 axes", text);
  return shape;
}

std::string format_time(double unix_s) {
  if (unix_s <= 0.0) return "never";
  const auto seconds = static_cast<std::time_t>(unix_s);
  std::tm tm{};
  gmtime_r(&seconds, &tm);
  char text[64];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S", &tm);
  return fmt::format("{}.{:06d} TAI", text, static_cast<int>((unix_s - static_cast<double>(seconds)) * 1e6));
}

std::string shape_text(const std::vector<std::uint32_t>& shape) { return fmt::format("{}", fmt::join(shape, "x")); }

// One frame as text: 64-bit integers from their bytes (a double holds only 53 bits), other types through double.
std::string frame_text(const lab::Stream& s, lab::ReadResult& r) {
  std::string line;
  if (s.type() == lab::DataType::u64 || s.type() == lab::DataType::i64) {
    std::vector<std::byte> raw(s.frame_elements() * 8);
    r = s.read_bytes(raw);
    for (std::size_t i = 0; i < s.frame_elements(); ++i) {
      std::uint64_t u = 0;
      std::memcpy(&u, raw.data() + 8 * i, 8);
      line += (i ? " " : "") + (s.type() == lab::DataType::u64 ? fmt::format("{}", u)
                                                                : fmt::format("{}", static_cast<std::int64_t>(u)));
    }
    return line;
  }
  std::vector<double> values(s.frame_elements());
  r = s.read(values);
  for (std::size_t i = 0; i < values.size(); ++i) line += (i ? " " : "") + fmt::format("{:.9g}", values[i]);
  return line;
}

void print_values(const lab::Stream& s, bool with_counter) {
  lab::ReadResult r;
  const std::string line = frame_text(s, r);
  if (!r.ok) fail("stream {}: no consistent frame after {} tries (a writer is busy)", s.name(), r.retries);
  if (with_counter) {
    std::printf("%llu %s\n", static_cast<unsigned long long>(r.cnt0), line.c_str());
  } else {
    std::printf("%s\n", line.c_str());
  }
  std::fflush(stdout);
}

// Values as numbers (NaN and inf included); throws naming the stream and the text that is not one.
std::vector<double> parse_values(const lab::Stream& s, const std::vector<std::string>& texts) {
  std::vector<double> values;
  for (const std::string& t : texts) {
    char* end = nullptr;
    const double v = std::strtod(t.c_str(), &end);
    if (t.empty() || *end != '\0') fail("stream {}: value '{}' is not a number", s.name(), t);
    values.push_back(v);
  }
  return values;
}

// Writes the values of a 64-bit integer stream exactly, as integers (through a double they would keep 53 bits);
// false when the stream is of another type or a value is not an integer of its range (written as numbers then).
bool write_integers(lab::Stream& s, const std::vector<std::string>& texts) {
  const bool is_signed = s.type() == lab::DataType::i64;
  if (!is_signed && s.type() != lab::DataType::u64) return false;
  std::vector<std::uint64_t> words(s.frame_elements(), 0);
  for (std::size_t i = 0; i < texts.size(); ++i) {
    const std::string& t = texts[i];
    if (t.empty() || (!is_signed && t[0] == '-')) return false;
    char* end = nullptr;
    errno = 0;
    words[i] = is_signed ? static_cast<std::uint64_t>(std::strtoll(t.c_str(), &end, 10))
                         : std::strtoull(t.c_str(), &end, 10);
    if (*end != '\0' || errno == ERANGE) return false;
  }
  s.write_bytes(std::as_bytes(std::span(words)));
  return true;
}

volatile std::sig_atomic_t g_interrupted = 0;
void on_interrupt(int) { g_interrupted = 1; }

}  // namespace

void add_stream(CLI::App& app) {
  CLI::App* cmd = app.add_subcommand(
      "stream", "ImageStreamIO (milk/cacao) shared-memory streams: create, info, read, write, rm");
  cmd->require_subcommand(1);
  cmd->footer("Streams are files NAME.im.shm in $MILK_SHM_DIR, else /milk/shm, else /tmp (now: " +
                lab::Stream::directory().string() + ").");

  // create
  struct CreateOptions {
    std::string name;
    std::string shape = "2x1";
    std::string type = "f32";
    int semaphores = lab::kDefaultSemaphores;
    int keywords = 0;
    bool circular = false;
    std::uint32_t cb_frames = 0;
  };
  auto create = std::make_shared<CreateOptions>();
  CLI::App* c = cmd->add_subcommand("create", "Create (or replace) a stream");
  c->add_option("name", create->name, "Stream name")->required();
  c->add_option("--shape", create->shape, "Axis sizes, x first: 2x1, 64x64, 4x4x8")->capture_default_str();
  c->add_option("--type", create->type, "u8 i8 u16 i16 u32 i32 u64 i64 f32 f64")->capture_default_str();
  c->add_option("--semaphores", create->semaphores, "Semaphores (readers that can wait at once)")
      ->capture_default_str();
  c->add_option("--keywords", create->keywords, "Keyword slots")->capture_default_str();
  c->add_flag("--circular-buffer", create->circular, "3-D stream whose z slices are a time ring");
  c->add_option("--cb-frames", create->cb_frames, "Fast circular buffer: copies of the last frames kept")
      ->capture_default_str();
  c->callback([create] {
    lab::StreamSpec spec{create->name, parse_shape(create->shape), lab::parse_type(create->type), create->semaphores,
                         create->keywords, create->circular, create->cb_frames};
    const lab::Stream s = lab::Stream::create(spec);
    std::printf("%s: %s %s, %zu bytes\n", s.file().c_str(), shape_text(s.shape()).c_str(),
                lab::type_name(s.type()).c_str(), s.layout().total);
  });

  // info
  auto info_name = std::make_shared<std::string>();
  CLI::App* i = cmd->add_subcommand("info", "Print a stream's metadata");
  i->add_option("name", *info_name, "Stream name")->required();
  i->callback([info_name] {
    const lab::Stream s = lab::Stream::open(*info_name);
    const lab::StreamInfo in = s.info();
    std::printf("name          %s\n", in.name.c_str());
    std::printf("file          %s (%zu bytes, inode %llu)\n", in.file.c_str(), in.file_bytes,
                static_cast<unsigned long long>(in.inode));
    std::printf("version       %s\n", in.version.c_str());
    std::printf("shape         %s (%llu elements)\n", shape_text(in.shape).c_str(),
                static_cast<unsigned long long>(in.elements));
    std::printf("type          %s\n", lab::type_name(in.type).c_str());
    std::printf("imagetype     0x%llx%s\n", static_cast<unsigned long long>(in.imagetype),
                s.circular_buffer() ? " (temporal circular buffer)" : "");
    std::printf("cnt0 cnt1     %llu %llu%s\n", static_cast<unsigned long long>(in.cnt0),
                static_cast<unsigned long long>(in.cnt1), in.writing ? "  (being written)" : "");
    std::printf("created       %s by PID %d (owner %d)\n", format_time(in.creation_time_s).c_str(), in.creator_pid,
                in.owner_pid);
    std::printf("written       %s (data of %s)\n", format_time(in.write_time_s).c_str(),
                format_time(in.acquisition_time_s).c_str());
    std::string readers;
    for (std::size_t k = 0; k < in.read_pids.size(); ++k) {
      // A reader that died without releasing its semaphore keeps its PID there: say so.
      const std::int32_t pid = in.read_pids[k];
      const bool alive = pid > 0 && (::kill(pid, 0) == 0 || errno == EPERM);
      if (pid > 0) readers += fmt::format(" {}:{}{}", k, pid, alive ? "" : " (exited)");
    }
    std::printf("semaphores    %d, readers%s\n", in.semaphores, readers.empty() ? " none" : readers.c_str());
    if (in.cb_frames > 0) std::printf("fast buffer   %u frames\n", in.cb_frames);
    for (const lab::StreamKeyword& k : in.keyword_list) {
      std::printf("keyword       %-16s = %s  / %s\n", k.name.c_str(), lab::keyword_value_text(k).c_str(),
                  k.comment.c_str());
    }
  });

  // read
  struct ReadOptions {
    std::string name;
    bool follow = false;
    int count = 0;
    double timeout_s = 10.0;
  };
  auto read = std::make_shared<ReadOptions>();
  CLI::App* r = cmd->add_subcommand("read", "Print the latest frame (x fastest, one line); --follow for every new one");
  r->add_option("name", read->name, "Stream name")->required();
  r->add_flag("--follow,-f", read->follow, "Wait for each new frame and print it with its cnt0, until Ctrl-C");
  r->add_option("--count,-n", read->count, "With --follow: stop after this many frames (0 = no limit)");
  r->add_option("--timeout", read->timeout_s, "With --follow: give up after this long without a frame, s")
      ->capture_default_str();
  r->callback([read] {
    lab::Stream s = lab::Stream::open(read->name);
    if (!read->follow) {
      print_values(s, false);
      return;
    }
    std::signal(SIGINT, on_interrupt);
    std::uint64_t seen = s.cnt0();
    s.flush_semaphore();
    for (int n = 0; (read->count == 0 || n < read->count) && !g_interrupted;) {
      const auto timeout = std::chrono::nanoseconds(static_cast<std::int64_t>(read->timeout_s * 1e9));
      if (s.wait_for_update(seen, timeout) != lab::WaitStatus::updated) {
        fail("stream {}: no new frame within {} s (cnt0 stays at {})", s.name(), read->timeout_s, seen);
      }
      seen = s.cnt0();
      print_values(s, true);
      ++n;
    }
  });

  // write
  struct WriteOptions {
    std::string name;
    std::vector<std::string> values;
  };
  auto write = std::make_shared<WriteOptions>();
  CLI::App* w = cmd->add_subcommand("write", "Write one frame (x fastest); missing values are 0; wakes the readers");
  w->add_option("name", write->name, "Stream name")->required();
  w->add_option("values", write->values, "Values, converted to the stream's type")->required();
  w->callback([write] {
    lab::Stream s = lab::Stream::open(write->name);
    if (write->values.size() > s.frame_elements()) {
      fail("stream {}: {} values given, a frame has {}", s.name(), write->values.size(), s.frame_elements());
    }
    if (!write_integers(s, write->values)) s.write(parse_values(s, write->values));
    if (s.saturated_values() > 0) {
      std::fprintf(stderr,
                   "warning: stream %s: %llu of %zu values do not fit %s and were stored saturated (NaN as 0)\n",
                   s.name().c_str(), static_cast<unsigned long long>(s.saturated_values()), write->values.size(),
                   lab::type_name(s.type()).c_str());
    }
    std::printf("%s: cnt0 %llu\n", s.name().c_str(), static_cast<unsigned long long>(s.cnt0()));
  });

  // rm
  auto rm_names = std::make_shared<std::vector<std::string>>();
  CLI::App* d = cmd->add_subcommand("rm", "Remove streams (their files)");
  d->add_option("names", *rm_names, "Stream names")->required();
  d->callback([rm_names] {
    for (const auto& n : *rm_names) {
      if (!lab::Stream::remove(n)) fail("stream {}: no file {}", n, lab::Stream::path_of(n).string());
    }
  });
}

}  // namespace aorl::cli
