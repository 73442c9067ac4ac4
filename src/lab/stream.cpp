// ImageStreamIO v2.00 streams: the file layout, creation, opening, the writer's and the reader's protocols.

#include "aorl/lab/stream.hpp"

#include <fcntl.h>
#include <semaphore.h>
#include <signal.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <cmath>
#include <cstddef>
#include <cstring>
#include <limits>
#include <mutex>
#include <set>
#include <thread>
#include <utility>

#include <fmt/format.h>

#include "aorl/core/error.hpp"

namespace aorl::lab {
namespace {

// struct timespec of 64-bit Linux.
struct Timespec {
  std::int64_t sec;
  std::int64_t nsec;
};

// IMAGE_METADATA of ImageStreamIO 2.00, field by field with its padding; the offsets are checked below.
struct Metadata {
  char version[32];
  char name[80];
  std::uint8_t naxis;
  std::uint8_t pad0[3];
  std::uint32_t size[3];
  std::uint64_t nelement;
  std::uint8_t datatype;
  std::uint8_t pad1[7];
  std::uint64_t imagetype;
  Timespec creation_time;
  Timespec last_access_time;
  Timespec atime;
  Timespec write_time;
  std::int32_t creator_pid;
  std::int32_t owner_pid;
  std::uint8_t shared;
  std::uint8_t pad2[7];
  std::uint64_t inode;
  std::int8_t location;
  std::uint8_t status;
  std::uint8_t pad3[6];
  std::uint64_t flag;
  std::uint8_t logflag;
  std::uint8_t pad4;
  std::uint16_t sem;
  std::uint16_t nb_proctrace;
  std::uint8_t pad5[2];
  std::uint64_t cnt0;
  std::uint64_t cnt1;
  std::uint64_t cnt2;
  std::uint8_t write;
  std::uint8_t pad6;
  std::uint16_t nbkw;
  std::uint32_t cb_size;
  std::uint32_t cb_index;
  std::uint8_t pad7[4];
  std::uint64_t cb_cycle;
  std::uint64_t imdatamemsize;
  char cuda_mem_handle[64];
};
static_assert(sizeof(Metadata) == kMetadataBytes);
static_assert(offsetof(Metadata, name) == 32 && offsetof(Metadata, naxis) == 112 && offsetof(Metadata, size) == 116);
static_assert(offsetof(Metadata, nelement) == 128 && offsetof(Metadata, datatype) == 136);
static_assert(offsetof(Metadata, imagetype) == 144 && offsetof(Metadata, creation_time) == 152);
static_assert(offsetof(Metadata, last_access_time) == 168 && offsetof(Metadata, atime) == 184);
static_assert(offsetof(Metadata, write_time) == 200 && offsetof(Metadata, creator_pid) == 216);
static_assert(offsetof(Metadata, owner_pid) == 220 && offsetof(Metadata, shared) == 224);
static_assert(offsetof(Metadata, inode) == 232 && offsetof(Metadata, location) == 240);
static_assert(offsetof(Metadata, status) == 241 && offsetof(Metadata, flag) == 248);
static_assert(offsetof(Metadata, logflag) == 256 && offsetof(Metadata, sem) == 258);
static_assert(offsetof(Metadata, nb_proctrace) == 260 && offsetof(Metadata, cnt0) == 264);
static_assert(offsetof(Metadata, cnt1) == 272 && offsetof(Metadata, cnt2) == 280 && offsetof(Metadata, write) == 288);
static_assert(offsetof(Metadata, nbkw) == 290 && offsetof(Metadata, cb_size) == 292);
static_assert(offsetof(Metadata, cb_index) == 296 && offsetof(Metadata, cb_cycle) == 304);
static_assert(offsetof(Metadata, imdatamemsize) == 312 && offsetof(Metadata, cuda_mem_handle) == 320);

// IMAGE_KEYWORD.
struct Keyword {
  char name[16];
  char type;
  std::uint8_t pad[7];
  union {
    std::int64_t numl;
    double numf;
    char valstr[16];
  } value;
  std::uint64_t cnt;
  char comment[80];
};
static_assert(sizeof(Keyword) == kKeywordBytes && offsetof(Keyword, value) == 24 && offsetof(Keyword, cnt) == 40);

// STREAM_PROC_TRACE.
struct ProcTrace {
  std::int32_t trigger_mode;
  std::int32_t procwrite_pid;
  std::uint64_t trigger_inode;
  Timespec ts_procstart;
  Timespec ts_streamupdate;
  std::int32_t trigsemindex;
  std::int32_t triggerstatus;
  std::uint64_t cnt0;
};
static_assert(sizeof(ProcTrace) == kProcTraceBytes);

// CBFRAMEMD: one fast circular-buffer frame record.
struct CbFrame {
  std::uint64_t cnt0;
  std::uint64_t cnt1;
  Timespec atime;
  Timespec write_time;
};
static_assert(sizeof(CbFrame) == kCbFrameBytes);
static_assert(sizeof(sem_t) == kSemaphoreBytes, "ImageStreamIO files hold 32-byte sem_t (64-bit glibc)");

constexpr const char* kVersion = "2.00";
constexpr std::uint32_t kStatusConnected = 0x1;
constexpr std::uint32_t kStatusSemwait = 0x2;
constexpr std::uint32_t kStatusTimeout = 0x8;

constexpr std::size_t round8(std::size_t n) { return (n + 7) / 8 * 8; }

// Sizes past this are refused: every offset of the layout, and the file size as an off_t, then fit without overflow.
constexpr std::uint64_t kMaxLayoutBytes = std::uint64_t{1} << 62;

// a * b, or kMaxLayoutBytes + 1 if that exceeds kMaxLayoutBytes (so that the sum of a few such terms cannot wrap).
std::uint64_t bounded_product(std::uint64_t a, std::uint64_t b) {
  std::uint64_t p = 0;
  if (__builtin_mul_overflow(a, b, &p) || p > kMaxLayoutBytes) return kMaxLayoutBytes + 1;
  return p;
}

// The checks every stream name passes before it becomes a file name: no '/', so that no name reaches outside the
// stream folder.
void check_name(const std::string& name) {
  if (name.empty() || name.size() > 79 || name.find('/') != std::string::npos || name == "." || name == "..") {
    fail("stream name '{}' must be 1 to 79 characters without '/'", name);
  }
}

// Text from a file field, with bytes that are not printable ASCII shown as \xNN.
std::string printable(const std::string& text) {
  std::string out;
  for (const char c : text) {
    const auto u = static_cast<unsigned char>(c);
    out += u >= 0x20 && u < 0x7f ? std::string(1, c) : fmt::format("\\x{:02x}", u);
  }
  return out;
}

// glibc's sem_t on 64-bit Linux: the value (low 32 bits) and waiter count (high 32 bits), then the futex flag,
// 0 for a process-shared semaphore and 128 (FUTEX_PRIVATE_FLAG) for a private one. sem_post and sem_wait abort the
// process on a futex error, which a garbage flag causes: a semaphore is used only when these fields are sane.
struct SemaphoreWords {
  std::uint64_t data;
  std::int32_t futex_flag;
  std::int32_t pad;
};
static_assert(sizeof(SemaphoreWords) == 16);

bool semaphore_sane(const std::uint8_t* bytes) {
  SemaphoreWords w;
  std::memcpy(&w, bytes, sizeof w);
  const std::uint64_t value = w.data & 0xffffffffu;
  return (w.futex_flag == 0 || w.futex_flag == 128) && value <= static_cast<std::uint64_t>(SEM_VALUE_MAX);
}

bool temporal_ring(std::uint64_t imagetype) {
  return (imagetype & 0xF000FULL) == (kCircularBuffer | kZAxisTemporal);
}

// ImageStreamIO's CLOCK_ISIO: CLOCK_TAI where it exists.
#ifdef CLOCK_TAI
constexpr clockid_t kStreamClock = CLOCK_TAI;
#else
constexpr clockid_t kStreamClock = CLOCK_REALTIME;
#endif

Timespec now_stream_clock() {
  timespec ts{};
  clock_gettime(kStreamClock, &ts);
  return {ts.tv_sec, ts.tv_nsec};
}

Timespec from_seconds(double s) {
  const double whole = std::floor(s);
  auto nsec = static_cast<std::int64_t>(std::llround((s - whole) * 1e9));
  auto sec = static_cast<std::int64_t>(whole);
  if (nsec >= 1000000000) {
    nsec -= 1000000000;
    ++sec;
  }
  return {sec, nsec};
}

double to_seconds(const Timespec& t) { return static_cast<double>(t.sec) + 1e-9 * static_cast<double>(t.nsec); }

// Semaphores claimed by Stream objects of this process: (inode, index). A process may read one stream through several
// objects; each needs its own semaphore.
std::mutex& claims_mutex() {
  static std::mutex m;
  return m;
}
std::set<std::pair<std::uint64_t, int>>& claims() {
  static std::set<std::pair<std::uint64_t, int>> c;
  return c;
}

bool process_alive(std::int32_t pid) { return pid > 0 && (kill(pid, 0) == 0 || errno == EPERM); }

template <typename T>
T saturate(double v) {
  if (!std::isfinite(v)) {
    return v > 0 ? std::numeric_limits<T>::max() : (v < 0 ? std::numeric_limits<T>::lowest() : T{});
  }
  if constexpr (std::is_floating_point_v<T>) {
    if (v > static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
    if (v < static_cast<double>(std::numeric_limits<T>::lowest())) return std::numeric_limits<T>::lowest();
    return static_cast<T>(v);
  } else {
    const double r = std::nearbyint(v);
    if (r <= static_cast<double>(std::numeric_limits<T>::lowest())) return std::numeric_limits<T>::lowest();
    if (r >= static_cast<double>(std::numeric_limits<T>::max())) return std::numeric_limits<T>::max();
    return static_cast<T>(r);
  }
}

// True when v does not fit T: not finite, or outside T's range after rounding.
template <typename T>
bool out_of_range(double v) {
  if (!std::isfinite(v)) return true;
  const double r = std::is_floating_point_v<T> ? v : std::nearbyint(v);
  return r < static_cast<double>(std::numeric_limits<T>::lowest()) ||
         r > static_cast<double>(std::numeric_limits<T>::max());
}

// Stores n values (missing ones 0) converted to T; returns how many were saturated or, NaN into an integer, set to 0.
template <typename T>
std::uint64_t store_values(std::uint8_t* dest, std::span<const double> values, std::size_t n) {
  std::uint64_t saturated = 0;
  for (std::size_t i = 0; i < n; ++i) {
    const T v = i < values.size() ? saturate<T>(std::isnan(values[i]) && !std::is_floating_point_v<T> ? 0.0 : values[i])
                                  : T{};
    if (i < values.size() && out_of_range<T>(values[i])) ++saturated;
    std::memcpy(dest + i * sizeof(T), &v, sizeof(T));
  }
  return saturated;
}

template <typename T>
void load_values(const std::uint8_t* src, std::span<double> out, std::size_t n) {
  const std::size_t m = std::min(n, out.size());
  for (std::size_t i = 0; i < m; ++i) {
    T v;
    std::memcpy(&v, src + i * sizeof(T), sizeof(T));
    out[i] = static_cast<double>(v);
  }
}

std::uint64_t store(DataType type, std::uint8_t* dest, std::span<const double> values, std::size_t n) {
  switch (type) {
    case DataType::u8: return store_values<std::uint8_t>(dest, values, n);
    case DataType::i8: return store_values<std::int8_t>(dest, values, n);
    case DataType::u16: return store_values<std::uint16_t>(dest, values, n);
    case DataType::i16: return store_values<std::int16_t>(dest, values, n);
    case DataType::u32: return store_values<std::uint32_t>(dest, values, n);
    case DataType::i32: return store_values<std::int32_t>(dest, values, n);
    case DataType::u64: return store_values<std::uint64_t>(dest, values, n);
    case DataType::i64: return store_values<std::int64_t>(dest, values, n);
    case DataType::f32: return store_values<float>(dest, values, n);
    case DataType::f64: return store_values<double>(dest, values, n);
  }
  return 0;
}

void load(DataType type, const std::uint8_t* src, std::span<double> out, std::size_t n) {
  switch (type) {
    case DataType::u8: load_values<std::uint8_t>(src, out, n); break;
    case DataType::i8: load_values<std::int8_t>(src, out, n); break;
    case DataType::u16: load_values<std::uint16_t>(src, out, n); break;
    case DataType::i16: load_values<std::int16_t>(src, out, n); break;
    case DataType::u32: load_values<std::uint32_t>(src, out, n); break;
    case DataType::i32: load_values<std::int32_t>(src, out, n); break;
    case DataType::u64: load_values<std::uint64_t>(src, out, n); break;
    case DataType::i64: load_values<std::int64_t>(src, out, n); break;
    case DataType::f32: load_values<float>(src, out, n); break;
    case DataType::f64: load_values<double>(src, out, n); break;
  }
}

bool valid_type(std::uint8_t code) { return code >= 1 && code <= 10; }

void copy_text(char* dest, std::size_t capacity, const std::string& text) {
  std::memset(dest, 0, capacity);
  std::memcpy(dest, text.data(), std::min(text.size(), capacity - 1));
}

std::string read_text(const char* src, std::size_t capacity) { return std::string(src, strnlen(src, capacity)); }

}  // namespace

double stream_clock_s() { return to_seconds(now_stream_clock()); }

// ---------------------------------------------------------------------------------------------------------------
// Types and layout.

std::size_t type_size(DataType type) {
  switch (type) {
    case DataType::u8:
    case DataType::i8: return 1;
    case DataType::u16:
    case DataType::i16: return 2;
    case DataType::u32:
    case DataType::i32:
    case DataType::f32: return 4;
    case DataType::u64:
    case DataType::i64:
    case DataType::f64: return 8;
  }
  return 0;
}

std::string type_name(DataType type) {
  switch (type) {
    case DataType::u8: return "u8";
    case DataType::i8: return "i8";
    case DataType::u16: return "u16";
    case DataType::i16: return "i16";
    case DataType::u32: return "u32";
    case DataType::i32: return "i32";
    case DataType::u64: return "u64";
    case DataType::i64: return "i64";
    case DataType::f32: return "f32";
    case DataType::f64: return "f64";
  }
  return "?";
}

DataType parse_type(const std::string& name) {
  std::string n;
  for (char c : name) n += static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  static const std::vector<std::pair<std::vector<std::string>, DataType>> table{
      {{"u8", "uint8", "ui8"}, DataType::u8},         {{"i8", "int8", "si8"}, DataType::i8},
      {{"u16", "uint16", "ui16"}, DataType::u16},     {{"i16", "int16", "si16"}, DataType::i16},
      {{"u32", "uint32", "ui32"}, DataType::u32},     {{"i32", "int32", "si32"}, DataType::i32},
      {{"u64", "uint64", "ui64"}, DataType::u64},     {{"i64", "int64", "si64"}, DataType::i64},
      {{"f32", "float", "float32", "flt32", "flt"}, DataType::f32},
      {{"f64", "double", "float64", "flt64", "dbl"}, DataType::f64}};
  for (const auto& [names, type] : table) {
    if (std::find(names.begin(), names.end(), n) != names.end()) return type;
  }
  fail("unknown stream type '{}' (types: u8 i8 u16 i16 u32 i32 u64 i64 f32 f64)", name);
}

StreamLayout stream_layout(std::uint64_t data_bytes, int keywords, int semaphores, std::uint64_t imagetype,
                           std::uint32_t slices, std::uint32_t cb_frames) {
  // Every block size is bounded by kMaxLayoutBytes + 1 and every sum saturates there, so no offset wraps: a layout
  // too large for any file has total > kMaxLayoutBytes.
  const auto nsem = static_cast<std::uint64_t>(std::max(semaphores, 0));
  StreamLayout l;
  std::uint64_t at = round8(kMetadataBytes);
  auto advance = [&at](std::uint64_t bytes) {
    at = std::min(at + std::min(bytes, kMaxLayoutBytes + 1), kMaxLayoutBytes + 1);
    at = at > kMaxLayoutBytes ? at : round8(at);
  };
  l.data = at;
  advance(data_bytes);
  l.keywords = at;
  advance(kKeywordBytes * static_cast<std::uint64_t>(std::max(keywords, 0)));
  l.semaphores = at;
  advance(kSemaphoreBytes * nsem);
  l.semlog = at;
  advance(kSemaphoreBytes);
  l.sem_read_pid = at;
  advance(sizeof(std::int32_t) * nsem);
  l.sem_write_pid = at;
  advance(sizeof(std::int32_t) * nsem);
  l.sem_ctrl = at;
  advance(sizeof(std::uint32_t) * nsem);
  l.sem_status = at;
  advance(sizeof(std::uint32_t) * nsem);
  l.proc_trace = at;
  advance(kProcTraceBytes * kProcTraceEntries);
  l.atime_array = l.writetime_array = l.cnt_array = at;
  if (temporal_ring(imagetype)) {
    l.atime_array = at;
    advance(sizeof(Timespec) * std::uint64_t{slices});
    l.writetime_array = at;
    advance(sizeof(Timespec) * std::uint64_t{slices});
    l.cnt_array = at;
    advance(sizeof(std::uint64_t) * std::uint64_t{slices});
  }
  l.cb_frames = at;
  advance(kCbFrameBytes * std::uint64_t{cb_frames});
  l.cb_data = at;
  if (cb_frames > 0) advance(bounded_product(data_bytes, cb_frames));
  l.total = at;
  return l;
}

// ---------------------------------------------------------------------------------------------------------------
// Files.

std::filesystem::path Stream::directory() {
  namespace fs = std::filesystem;
  std::error_code ec;
  if (const char* env = std::getenv("MILK_SHM_DIR"); env && *env && fs::is_directory(env, ec)) return fs::path(env);
  if (fs::is_directory("/milk/shm", ec)) return "/milk/shm";
  return "/tmp";
}

std::filesystem::path Stream::path_of(const std::string& name) { return directory() / (name + ".im.shm"); }

bool Stream::remove(const std::string& name) {
  check_name(name);
  return ::unlink(path_of(name).c_str()) == 0;
}

Stream Stream::create(const StreamSpec& spec) {
  // Check the request.
  check_name(spec.name);
  if (spec.shape.empty() || spec.shape.size() > 3) {
    fail("stream {}: {} axes given; a stream has 1 to 3", spec.name, spec.shape.size());
  }
  std::uint64_t nelement = 1;
  for (std::size_t i = 0; i < spec.shape.size(); ++i) {
    if (spec.shape[i] < 1) fail("stream {}: axis {} has size 0", spec.name, i);
    nelement = bounded_product(nelement, spec.shape[i]);
  }
  if (spec.circular_buffer && spec.shape.size() != 3) {
    fail("stream {}: a temporal circular buffer needs 3 axes (x, y, slices)", spec.name);
  }
  if (spec.semaphores < 0 || spec.semaphores > 1000) {
    fail("stream {}: {} semaphores (0 to 1000)", spec.name, spec.semaphores);
  }
  if (spec.keywords < 0 || spec.keywords > 65535) fail("stream {}: {} keywords (0 to 65535)", spec.name, spec.keywords);

  const std::uint64_t imagetype = spec.circular_buffer ? (kCircularBuffer | kZAxisTemporal) : kMathData;
  const std::uint64_t data_bytes = bounded_product(nelement, type_size(spec.type));
  const std::uint32_t slices = spec.shape.size() == 3 ? spec.shape[2] : 1;
  const StreamLayout layout =
      stream_layout(data_bytes, spec.keywords, spec.semaphores, imagetype, slices, spec.cb_frames);
  if (layout.total > kMaxLayoutBytes) {
    std::string shape;
    for (const std::uint32_t n : spec.shape) shape += (shape.empty() ? "" : "x") + std::to_string(n);
    fail("stream {}: shape {} of {} with {} fast-buffer frames needs more than 2^62 bytes", spec.name, shape,
         type_name(spec.type), spec.cb_frames);
  }

  // Build the new file under a temporary name beside the final one.
  const std::filesystem::path final_path = path_of(spec.name);
  const std::filesystem::path temp_path =
      final_path.parent_path() / fmt::format(".{}.im.shm.{}.tmp", spec.name, static_cast<long>(::getpid()));
  ::unlink(temp_path.c_str());
  const int fd = ::open(temp_path.c_str(), O_RDWR | O_CREAT | O_EXCL, 0666);
  if (fd < 0) fail("stream {}: cannot create {}: {}", spec.name, temp_path.string(), std::strerror(errno));
  ::fchmod(fd, 0666);
  if (::ftruncate(fd, static_cast<off_t>(layout.total)) != 0) {
    const int e = errno;
    ::close(fd);
    ::unlink(temp_path.c_str());
    fail("stream {}: cannot size {} to {} bytes: {}", spec.name, temp_path.string(), layout.total, std::strerror(e));
  }
  struct stat st {};
  ::fstat(fd, &st);

  Stream s;
  s.name_ = spec.name;
  s.file_ = final_path;
  try {
    s.map_file(fd, layout.total);
  } catch (...) {
    ::close(fd);
    ::unlink(temp_path.c_str());
    throw;
  }
  ::close(fd);

  // Metadata (the file is zero-filled, so every field not set here is 0).
  auto* md = reinterpret_cast<Metadata*>(s.base_);
  copy_text(md->name, sizeof(md->name), spec.name);
  md->naxis = static_cast<std::uint8_t>(spec.shape.size());
  for (std::size_t i = 0; i < spec.shape.size(); ++i) md->size[i] = spec.shape[i];
  md->nelement = nelement;
  md->datatype = static_cast<std::uint8_t>(spec.type);
  md->imagetype = imagetype;
  md->creation_time = md->last_access_time = now_stream_clock();
  md->creator_pid = static_cast<std::int32_t>(::getpid());
  md->owner_pid = 0;
  md->shared = 1;
  md->inode = static_cast<std::uint64_t>(st.st_ino);
  md->location = -1;
  md->sem = static_cast<std::uint16_t>(spec.semaphores);
  md->nb_proctrace = kProcTraceEntries;
  md->nbkw = static_cast<std::uint16_t>(spec.keywords);
  md->cb_size = spec.cb_frames;
  md->imdatamemsize = data_bytes;

  // Keywords unused, semaphores at 0, no readers or writers yet, empty process traces.
  for (int k = 0; k < spec.keywords; ++k) {
    reinterpret_cast<Keyword*>(s.at(layout.keywords))[k].type = 'N';
  }
  for (int i = 0; i <= spec.semaphores; ++i) {
    sem_t* sem = reinterpret_cast<sem_t*>(s.at(i < spec.semaphores ? layout.semaphores + kSemaphoreBytes * i
                                                                   : layout.semlog));
    sem_init(sem, 1, 0);
  }
  for (int i = 0; i < spec.semaphores; ++i) {
    reinterpret_cast<std::int32_t*>(s.at(layout.sem_read_pid))[i] = -1;
    reinterpret_cast<std::int32_t*>(s.at(layout.sem_write_pid))[i] = -1;
  }
  for (int i = 0; i < kProcTraceEntries; ++i) {
    reinterpret_cast<ProcTrace*>(s.at(layout.proc_trace))[i].trigsemindex = -1;
  }

  // The version last: a stream is valid once it carries it. Then publish the file under its name.
  copy_text(md->version, sizeof(md->version), kVersion);
  msync(s.base_, layout.total, MS_ASYNC);
  if (::rename(temp_path.c_str(), final_path.c_str()) != 0) {
    const int e = errno;
    ::unlink(temp_path.c_str());
    fail("stream {}: cannot rename {} to {}: {}", spec.name, temp_path.string(), final_path.string(), std::strerror(e));
  }
  s.load_layout("created");
  return s;
}

Stream Stream::open(const std::string& name) {
  check_name(name);
  const std::filesystem::path path = path_of(name);
  const int fd = ::open(path.c_str(), O_RDWR);
  if (fd < 0) {
    fail("stream {}: cannot open {}: {} (streams are looked for in $MILK_SHM_DIR, /milk/shm, /tmp)", name,
         path.string(), std::strerror(errno));
  }
  struct stat st {};
  ::fstat(fd, &st);
  if (static_cast<std::size_t>(st.st_size) < kMetadataBytes) {
    ::close(fd);
    fail("stream {}: {} has {} bytes, less than the {}-byte metadata", name, path.string(), st.st_size, kMetadataBytes);
  }
  Stream s;
  s.name_ = name;
  s.file_ = path;
  try {
    s.map_file(fd, static_cast<std::size_t>(st.st_size));
  } catch (...) {
    ::close(fd);
    throw;
  }
  ::close(fd);
  s.inode_ = static_cast<std::uint64_t>(st.st_ino);
  s.load_layout("opened");
  return s;
}

std::optional<Stream> Stream::try_open(const std::string& name, std::string* why) {
  try {
    check_name(name);
  } catch (const Error& e) {
    if (why) *why = e.what();
    return std::nullopt;
  }
  std::error_code ec;
  if (!std::filesystem::exists(path_of(name), ec)) {
    if (why) *why = fmt::format("{} does not exist", path_of(name).string());
    return std::nullopt;
  }
  try {
    return open(name);
  } catch (const Error& e) {
    if (why) *why = e.what();
    return std::nullopt;
  }
}

void Stream::map_file(int fd, std::size_t bytes) {
  void* p = ::mmap(nullptr, bytes, PROT_READ | PROT_WRITE, MAP_SHARED, fd, 0);
  if (p == MAP_FAILED) {
    fail("stream {}: cannot map {} bytes of {}: {}", name_, bytes, file_.string(), std::strerror(errno));
  }
  base_ = static_cast<std::uint8_t*>(p);
  mapped_bytes_ = bytes;
}

void Stream::load_layout(const std::string& origin) {
  const auto* md = reinterpret_cast<const Metadata*>(base_);
  const std::string version = read_text(md->version, sizeof(md->version));
  auto bad = [&](const std::string& why) {
    const std::string message = fmt::format("stream {} ({}, {}): {}", name_, file_.string(), origin, why);
    release();
    throw Error(message);
  };
  if (version != kVersion) {
    bad(fmt::format("version '{}', this reader knows ImageStreamIO {}", printable(version), kVersion));
  }
  if (md->location != -1) bad(fmt::format("the data are on GPU {} (only CPU streams are supported)", md->location));
  if (md->naxis < 1 || md->naxis > 3) bad(fmt::format("naxis = {}", md->naxis));
  if (!valid_type(md->datatype)) bad(fmt::format("unsupported datatype code {}", md->datatype));
  shape_.assign(md->size, md->size + md->naxis);
  std::uint64_t n = 1;
  for (std::uint32_t s : shape_) {
    if (s < 1) bad("an axis has size 0");
    n = bounded_product(n, s);
  }
  if (n > kMaxLayoutBytes) bad(fmt::format("the axes {}x{}x{} are too large", md->size[0], md->size[1], md->size[2]));
  if (n != md->nelement) bad(fmt::format("nelement = {} but the axes give {}", md->nelement, n));
  type_ = static_cast<DataType>(md->datatype);
  elements_ = n;
  circular_ = temporal_ring(md->imagetype) && md->naxis == 3;
  frame_elements_ = circular_ ? n / shape_[2] : n;
  semaphores_ = md->sem;
  keywords_ = md->nbkw;
  cb_frames_ = md->cb_size;
  layout_ = stream_layout(bounded_product(n, type_size(type_)), keywords_, semaphores_, md->imagetype,
                          md->naxis == 3 ? md->size[2] : 1, cb_frames_);
  if (layout_.total > kMaxLayoutBytes) bad("its metadata describe a layout of more than 2^62 bytes");
  // Upstream refuses any size mismatch: a larger file is another layout (e.g. a DAO_COMPAT build's metadata), whose
  // blocks this reader would look for in the wrong places.
  if (layout_.total != mapped_bytes_) {
    bad(fmt::format("the file has {} bytes but its metadata give an ImageStreamIO {} layout of {} ({})", mapped_bytes_,
                    kVersion, layout_.total, layout_.total > mapped_bytes_ ? "truncated" : "another layout"));
  }
  for (int i = 0; i <= semaphores_; ++i) {
    if (!semaphore_sane(at(i < semaphores_ ? layout_.semaphores + kSemaphoreBytes * i : layout_.semlog))) {
      bad(fmt::format("semaphore {} is not an initialised POSIX semaphore (garbage bytes at offset {})",
                      i < semaphores_ ? std::to_string(i) : std::string("semlog"),
                      i < semaphores_ ? layout_.semaphores + kSemaphoreBytes * i : layout_.semlog));
    }
  }
  if (inode_ == 0) inode_ = md->inode;
}

void Stream::release() {
  if (semaphore_ >= 0 && base_) {
    auto* pids = reinterpret_cast<std::int32_t*>(at(layout_.sem_read_pid));
    std::atomic_ref<std::int32_t> pid(pids[semaphore_]);
    std::int32_t mine = static_cast<std::int32_t>(::getpid());
    pid.compare_exchange_strong(mine, -1);
    reinterpret_cast<std::uint32_t*>(at(layout_.sem_status))[semaphore_] = 0;
    const std::lock_guard lock(claims_mutex());
    claims().erase({inode_, semaphore_});
  }
  semaphore_ = -1;
  if (base_) ::munmap(base_, mapped_bytes_);
  base_ = nullptr;
  mapped_bytes_ = 0;
}

Stream::Stream(Stream&& other) noexcept { *this = std::move(other); }

Stream& Stream::operator=(Stream&& other) noexcept {
  if (this != &other) {
    release();
    name_ = std::move(other.name_);
    file_ = std::move(other.file_);
    base_ = std::exchange(other.base_, nullptr);
    mapped_bytes_ = std::exchange(other.mapped_bytes_, 0);
    inode_ = other.inode_;
    type_ = other.type_;
    shape_ = std::move(other.shape_);
    elements_ = other.elements_;
    frame_elements_ = other.frame_elements_;
    circular_ = other.circular_;
    cb_frames_ = other.cb_frames_;
    semaphores_ = other.semaphores_;
    keywords_ = other.keywords_;
    layout_ = other.layout_;
    semaphore_ = std::exchange(other.semaphore_, -1);
    claim_tried_ = other.claim_tried_;
    saturated_ = other.saturated_;
  }
  return *this;
}

Stream::~Stream() { release(); }

bool Stream::replaced() const {
  struct stat st {};
  if (::stat(file_.c_str(), &st) != 0) return true;
  return static_cast<std::uint64_t>(st.st_ino) != inode_;
}

// ---------------------------------------------------------------------------------------------------------------
// Metadata.

std::uint64_t Stream::cnt0() const {
  auto* md = reinterpret_cast<Metadata*>(base_);
  return std::atomic_ref<std::uint64_t>(md->cnt0).load(std::memory_order_acquire);
}

StreamInfo Stream::info() const {
  const auto* md = reinterpret_cast<const Metadata*>(base_);
  StreamInfo i;
  i.name = read_text(md->name, sizeof(md->name));
  i.version = read_text(md->version, sizeof(md->version));
  i.file = file_;
  i.file_bytes = mapped_bytes_;
  i.shape = shape_;
  i.type = type_;
  i.elements = elements_;
  i.imagetype = md->imagetype;
  i.cnt0 = cnt0();
  i.cnt1 = md->cnt1;
  i.cnt2 = md->cnt2;
  i.writing = md->write != 0;
  i.semaphores = semaphores_;
  i.keywords = keywords_;
  i.cb_frames = cb_frames_;
  i.creator_pid = md->creator_pid;
  i.owner_pid = md->owner_pid;
  i.inode = md->inode;
  i.creation_time_s = to_seconds(md->creation_time);
  i.write_time_s = to_seconds(md->write_time);
  i.acquisition_time_s = to_seconds(md->atime);
  const auto* read_pids = reinterpret_cast<const std::int32_t*>(at(layout_.sem_read_pid));
  const auto* write_pids = reinterpret_cast<const std::int32_t*>(at(layout_.sem_write_pid));
  i.read_pids.assign(read_pids, read_pids + semaphores_);
  i.write_pids.assign(write_pids, write_pids + semaphores_);
  const auto* kw = reinterpret_cast<const Keyword*>(at(layout_.keywords));
  for (int k = 0; k < keywords_; ++k) {
    if (kw[k].type != 'L' && kw[k].type != 'D' && kw[k].type != 'S') continue;
    StreamKeyword out;
    out.name = read_text(kw[k].name, sizeof(kw[k].name));
    out.type = kw[k].type;
    if (out.type == 'L') out.integer = kw[k].value.numl;
    if (out.type == 'D') out.number = kw[k].value.numf;
    if (out.type == 'S') out.text = read_text(kw[k].value.valstr, sizeof(kw[k].value.valstr));
    out.comment = read_text(kw[k].comment, sizeof(kw[k].comment));
    i.keyword_list.push_back(out);
  }
  return i;
}

std::string keyword_value_text(const StreamKeyword& keyword) {
  if (keyword.type == 'L') return fmt::format("{}", keyword.integer);
  if (keyword.type == 'D') return fmt::format("{:.10g}", keyword.number);
  return "'" + keyword.text + "'";
}

void Stream::set_keyword(int index, const StreamKeyword& keyword) {
  if (index < 0 || index >= keywords_) fail("stream {}: keyword slot {} of {}", name_, index, keywords_);
  if (keyword.name.size() > 15) fail("stream {}: keyword name '{}' is longer than 15 characters", name_, keyword.name);
  if (keyword.type != 'L' && keyword.type != 'D' && keyword.type != 'S') {
    fail("stream {}: keyword {} type '{}' is not L, D or S", name_, keyword.name, keyword.type);
  }
  if (keyword.type == 'S' && keyword.text.size() > 15) {
    fail("stream {}: keyword {} value '{}' is longer than 15 characters", name_, keyword.name, keyword.text);
  }
  auto& kw = reinterpret_cast<Keyword*>(at(layout_.keywords))[index];
  copy_text(kw.name, sizeof(kw.name), keyword.name);
  kw.type = keyword.type;
  std::memset(&kw.value, 0, sizeof(kw.value));
  if (keyword.type == 'L') kw.value.numl = keyword.integer;
  if (keyword.type == 'D') kw.value.numf = keyword.number;
  if (keyword.type == 'S') copy_text(kw.value.valstr, sizeof(kw.value.valstr), keyword.text);
  copy_text(kw.comment, sizeof(kw.comment), keyword.comment);
  ++kw.cnt;
}

void Stream::set_owner(std::int32_t pid) { reinterpret_cast<Metadata*>(base_)->owner_pid = pid; }

// ---------------------------------------------------------------------------------------------------------------
// Writer.

void Stream::write(std::span<const double> values, double acquisition_time_s) {
  publish(nullptr, 0, values, acquisition_time_s);
}

void Stream::write_bytes(std::span<const std::byte> bytes, double acquisition_time_s) {
  publish(bytes.data(), bytes.size(), {}, acquisition_time_s);
}

void Stream::publish(const std::byte* raw, std::size_t raw_bytes, std::span<const double> values,
                     double acquisition_time_s) {
  auto* md = reinterpret_cast<Metadata*>(base_);
  std::atomic_ref<std::uint8_t> writing(md->write);
  std::atomic_ref<std::uint64_t> counter(md->cnt0);

  // write = 1, then copy the frame (into the next slice of a temporal circular buffer).
  writing.store(1, std::memory_order_seq_cst);
  const std::uint64_t cnt0 = counter.load(std::memory_order_relaxed);
  std::size_t slice = 0;
  if (circular_) slice = cnt0 == 0 ? 0 : static_cast<std::size_t>((md->cnt1 + 1) % shape_[2]);
  const std::size_t frame_bytes = frame_elements_ * type_size(type_);
  std::uint8_t* dest = at(layout_.data + slice * frame_bytes);
  if (raw) {
    const std::size_t n = std::min(raw_bytes, frame_bytes);
    std::memcpy(dest, raw, n);
    std::memset(dest + n, 0, frame_bytes - n);
  } else {
    saturated_ += store(type_, dest, values, frame_elements_);
  }
  std::atomic_thread_fence(std::memory_order_release);

  // Times, cnt1 and the per-slice arrays, the fast circular buffer.
  const Timespec now = now_stream_clock();
  const Timespec acquired = acquisition_time_s >= 0.0 ? from_seconds(acquisition_time_s) : now;
  md->write_time = now;
  md->atime = acquired;
  md->cnt1 = slice;
  if (circular_) {
    reinterpret_cast<Timespec*>(at(layout_.atime_array))[slice] = acquired;
    reinterpret_cast<Timespec*>(at(layout_.writetime_array))[slice] = now;
    reinterpret_cast<std::uint64_t*>(at(layout_.cnt_array))[slice] = cnt0 + 1;
  }
  if (cb_frames_ > 0) {
    std::uint32_t index = md->cb_index + 1;
    if (index >= cb_frames_) {
      index = 0;
      ++md->cb_cycle;
    }
    const std::size_t data_bytes = elements_ * type_size(type_);
    std::memcpy(at(layout_.cb_data + index * data_bytes), at(layout_.data), data_bytes);
    reinterpret_cast<CbFrame*>(at(layout_.cb_frames))[index] = CbFrame{cnt0 + 1, md->cnt1, acquired, now};
    md->cb_index = index;
  }

  // cnt0 += 1, write = 0, then wake the readers (each semaphore, and semlog, up to the value 10).
  counter.fetch_add(1, std::memory_order_release);
  writing.store(0, std::memory_order_release);
  const auto pid = static_cast<std::int32_t>(::getpid());
  auto* write_pids = reinterpret_cast<std::int32_t*>(at(layout_.sem_write_pid));
  for (int i = 0; i <= semaphores_; ++i) {
    sem_t* sem =
        reinterpret_cast<sem_t*>(at(i < semaphores_ ? layout_.semaphores + kSemaphoreBytes * i : layout_.semlog));
    // Bytes another program overwrote since the open would make sem_post abort the process: skip them.
    if (!semaphore_sane(reinterpret_cast<const std::uint8_t*>(sem))) continue;
    int value = 0;
    sem_getvalue(sem, &value);
    if (value < kSemaphoreMaxValue) {
      sem_post(sem);
      if (i < semaphores_) write_pids[i] = pid;
    }
  }
}

// ---------------------------------------------------------------------------------------------------------------
// Reader.

ReadResult Stream::read(std::span<double> out, int max_retries) const {
  return fetch(nullptr, 0, out, max_retries);
}

ReadResult Stream::read_bytes(std::span<std::byte> out, int max_retries) const {
  return fetch(out.data(), out.size(), {}, max_retries);
}

ReadResult Stream::fetch(std::byte* raw, std::size_t raw_bytes, std::span<double> values, int max_retries) const {
  auto* md = reinterpret_cast<Metadata*>(base_);
  std::atomic_ref<std::uint8_t> writing(md->write);
  std::atomic_ref<std::uint64_t> counter(md->cnt0);
  const std::size_t frame_bytes = frame_elements_ * type_size(type_);
  ReadResult r;
  for (int attempt = 0; attempt <= max_retries; ++attempt) {
    const std::uint64_t before = counter.load(std::memory_order_acquire);
    if (writing.load(std::memory_order_acquire) != 0) {
      ++r.retries;
      if (attempt > 8) std::this_thread::yield();
      continue;
    }
    const std::size_t slice = circular_ ? static_cast<std::size_t>(md->cnt1 % shape_[2]) : 0;
    const Timespec acquired = md->atime;
    const std::uint8_t* src = at(layout_.data + slice * frame_bytes);
    if (raw) {
      std::memcpy(raw, src, std::min(raw_bytes, frame_bytes));
    } else {
      load(type_, src, values, frame_elements_);
    }
    std::atomic_thread_fence(std::memory_order_acquire);
    // Accept the copy only if no write started or completed around it.
    if (writing.load(std::memory_order_acquire) == 0 && counter.load(std::memory_order_acquire) == before) {
      r.ok = true;
      r.cnt0 = before;
      r.acquisition_time_s = to_seconds(acquired);
      return r;
    }
    ++r.retries;
  }
  return r;
}

bool Stream::claim_semaphore() {
  claim_tried_ = true;
  const auto mine = static_cast<std::int32_t>(::getpid());
  auto* pids = reinterpret_cast<std::int32_t*>(at(layout_.sem_read_pid));
  const std::lock_guard lock(claims_mutex());
  // First a slot this process already holds but no object of it uses, then a free one or one of a dead process.
  for (int pass = 0; pass < 2; ++pass) {
    for (int i = 0; i < semaphores_; ++i) {
      if (claims().count({inode_, i})) continue;
      std::atomic_ref<std::int32_t> pid(pids[i]);
      std::int32_t current = pid.load();
      const bool usable = pass == 0 ? current == mine : (current <= 0 || (current != mine && !process_alive(current)));
      if (!usable) continue;
      if (pass == 1 && !pid.compare_exchange_strong(current, mine)) continue;
      claims().insert({inode_, i});
      semaphore_ = i;
      reinterpret_cast<std::uint32_t*>(at(layout_.sem_status))[i] = kStatusConnected;
      return true;
    }
  }
  return false;
}

void Stream::flush_semaphore() {
  if (!claim_tried_) claim_semaphore();
  if (semaphore_ < 0) return;
  sem_t* sem = reinterpret_cast<sem_t*>(at(layout_.semaphores + kSemaphoreBytes * semaphore_));
  while (semaphore_sane(reinterpret_cast<const std::uint8_t*>(sem)) && sem_trywait(sem) == 0) {
  }
}

WaitStatus Stream::wait_for_update(std::uint64_t seen_cnt0, std::chrono::nanoseconds timeout) {
  if (cnt0() != seen_cnt0) return WaitStatus::updated;
  if (!claim_tried_) claim_semaphore();

  timespec deadline{};
  clock_gettime(CLOCK_MONOTONIC, &deadline);
  const auto ns = std::max<std::int64_t>(0, timeout.count());
  deadline.tv_sec += static_cast<time_t>(ns / 1000000000);
  deadline.tv_nsec += static_cast<long>(ns % 1000000000);
  if (deadline.tv_nsec >= 1000000000) {
    deadline.tv_nsec -= 1000000000;
    ++deadline.tv_sec;
  }
  auto past_deadline = [&] {
    timespec now{};
    clock_gettime(CLOCK_MONOTONIC, &now);
    return now.tv_sec > deadline.tv_sec || (now.tv_sec == deadline.tv_sec && now.tv_nsec >= deadline.tv_nsec);
  };

  if (semaphore_ < 0) {
    // Every semaphore is taken: poll.
    while (!past_deadline()) {
      if (cnt0() != seen_cnt0) return WaitStatus::updated;
      std::this_thread::sleep_for(std::chrono::microseconds(100));
    }
    return cnt0() != seen_cnt0 ? WaitStatus::updated : WaitStatus::timeout;
  }

  sem_t* sem = reinterpret_cast<sem_t*>(at(layout_.semaphores + kSemaphoreBytes * semaphore_));
  auto* status = reinterpret_cast<std::uint32_t*>(at(layout_.sem_status)) + semaphore_;
  *status = kStatusConnected | kStatusSemwait;
  WaitStatus result = WaitStatus::timeout;
  while (true) {
    // A post may be stale (an earlier write this reader already saw): re-check cnt0 after every wake-up.
    if (cnt0() != seen_cnt0) {
      result = WaitStatus::updated;
      break;
    }
    if (!semaphore_sane(reinterpret_cast<const std::uint8_t*>(sem))) {
      // Overwritten since the open: poll cnt0 instead, as when no semaphore is free.
      while (!past_deadline() && cnt0() == seen_cnt0) std::this_thread::sleep_for(std::chrono::microseconds(100));
      result = cnt0() != seen_cnt0 ? WaitStatus::updated : WaitStatus::timeout;
      break;
    }
    if (sem_clockwait(sem, CLOCK_MONOTONIC, &deadline) == 0) continue;
    if (errno == EINTR) continue;
    result = cnt0() != seen_cnt0 ? WaitStatus::updated : WaitStatus::timeout;
    break;
  }
  *status = kStatusConnected | (result == WaitStatus::timeout ? kStatusTimeout : 0);
  return result;
}

}  // namespace aorl::lab
