#pragma once
// ImageStreamIO (milk / cacao) version 2.00 shared-memory streams, written from the file layout so that aorl talks to
// AO lab software without linking it. A stream is the file <dir>/<name>.im.shm, dir = $MILK_SHM_DIR if that folder
// exists, else /milk/shm if it exists, else /tmp. The file holds, each block rounded up to 8 bytes:
//
//   IMAGE_METADATA (384 bytes) | data (x fastest) | NBkw keywords (128 bytes each) | `sem` unnamed process-shared
//   POSIX semaphores (32 bytes each) | semlog (32) | semReadPID[sem] | semWritePID[sem] | semctrl u32[sem] |
//   semstatus u32[sem] | 10 proc-trace entries (64 bytes each) | for a temporal circular buffer (imagetype
//   CIRCULAR_BUFFER | ZAXIS_TEMPORAL): atime[size2], writetime[size2] (16 bytes each), cnt u64[size2] |
//   fast circular buffer: CBsize frame records (48 bytes each), then CBsize copies of the data.
//
// Writer: write = 1, copy the frame, set the write and acquisition times (and cnt1 / the per-slice arrays of a circular
// buffer), cnt0 += 1, write = 0, then post every semaphore whose value is below 10 (and semlog).
// Reader: claims one semaphore (its PID in semReadPID), waits on it with a timeout, copies the frame and accepts it
// only if cnt0 did not change and `write` was clear around the copy.
//
// Set-up (create, open) throws aorl::Error naming the stream and file. read(), write() and wait_for_update() are the
// real-time path: they neither allocate nor throw.

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <span>
#include <string>
#include <vector>

namespace aorl::lab {

/// The clock that stream times are stamped with, in seconds since 1970: CLOCK_TAI, as ImageStreamIO uses where the
/// system has it (it equals UTC plus the kernel's TAI offset: 37 s once a time daemon sets it, else 0).
double stream_clock_s();

/// Element types, with the ImageStreamIO codes.
enum class DataType : std::uint8_t {
  u8 = 1, i8 = 2, u16 = 3, i16 = 4, u32 = 5, i32 = 6, u64 = 7, i64 = 8, f32 = 9, f64 = 10
};

/// Bytes per element.
std::size_t type_size(DataType type);

/// Short name: "u8", "i16", "f32", ...
std::string type_name(DataType type);

/// Parses a type name: u8 i8 u16 i16 u32 i32 u64 i64 f32 f64 (also uint8, int16, float, double, FLT32, ...);
/// throws aorl::Error listing the names otherwise.
DataType parse_type(const std::string& name);

/// imagetype bits.
inline constexpr std::uint64_t kCircularBuffer = 0x1;  ///< Slices along z are a time ring (with ZAXIS_TEMPORAL).
inline constexpr std::uint64_t kMathData = 0x2;        ///< A vector or matrix (upstream's default for new streams).
inline constexpr std::uint64_t kZAxisTemporal = 0x20000;

/// Fixed sizes of the format.
inline constexpr std::size_t kMetadataBytes = 384;
inline constexpr std::size_t kKeywordBytes = 128;
inline constexpr std::size_t kSemaphoreBytes = 32;
inline constexpr std::size_t kProcTraceBytes = 64;
inline constexpr std::size_t kCbFrameBytes = 48;
inline constexpr int kDefaultSemaphores = 10;
inline constexpr int kProcTraceEntries = 10;
inline constexpr int kSemaphoreMaxValue = 10;

/// Byte offsets of each block in a stream file, and its total size.
struct StreamLayout {
  std::size_t data = 0;
  std::size_t keywords = 0;
  std::size_t semaphores = 0;
  std::size_t semlog = 0;
  std::size_t sem_read_pid = 0;
  std::size_t sem_write_pid = 0;
  std::size_t sem_ctrl = 0;
  std::size_t sem_status = 0;
  std::size_t proc_trace = 0;
  std::size_t atime_array = 0;      ///< Temporal circular buffers only (else = the next block's offset).
  std::size_t writetime_array = 0;
  std::size_t cnt_array = 0;
  std::size_t cb_frames = 0;        ///< Fast circular buffer frame records.
  std::size_t cb_data = 0;
  std::size_t total = 0;            ///< File size, bytes.
};

/// The layout of a stream with `data_bytes` of data, `keywords` keywords, `semaphores` semaphores, the given imagetype
/// and number of slices (size[2], used by temporal circular buffers) and `cb_frames` fast circular-buffer frames.
StreamLayout stream_layout(std::uint64_t data_bytes, int keywords, int semaphores, std::uint64_t imagetype,
                           std::uint32_t slices, std::uint32_t cb_frames);

/// What a new stream looks like.
struct StreamSpec {
  std::string name;                    ///< Stream name (file <name>.im.shm), at most 79 characters, no '/'.
  std::vector<std::uint32_t> shape;    ///< 1 to 3 axis sizes, x first (fastest), each >= 1.
  DataType type = DataType::f32;
  int semaphores = kDefaultSemaphores; ///< Readers that can wait at once (one semaphore each).
  int keywords = 0;                    ///< Keyword slots.
  bool circular_buffer = false;        ///< 3-D temporal ring: each write fills one z slice (needs 3 axes).
  std::uint32_t cb_frames = 0;         ///< Fast circular buffer: copies of the last frames kept (0 = none).
};

/// A keyword: name (up to 15 characters) and a long ('L'), double ('D') or string ('S', up to 15 characters) value.
struct StreamKeyword {
  std::string name;
  char type = 'N';
  std::int64_t integer = 0;
  double number = 0.0;
  std::string text;
  std::string comment;
};

/// A keyword's value as text: the integer, the number (10 significant digits) or the quoted string.
std::string keyword_value_text(const StreamKeyword& keyword);

/// A copy of a stream's metadata, for display and checks.
struct StreamInfo {
  std::string name;
  std::string version;
  std::filesystem::path file;
  std::size_t file_bytes = 0;
  std::vector<std::uint32_t> shape;
  DataType type = DataType::f32;
  std::uint64_t elements = 0;
  std::uint64_t imagetype = 0;
  std::uint64_t cnt0 = 0, cnt1 = 0, cnt2 = 0;
  bool writing = false;
  int semaphores = 0;
  int keywords = 0;
  std::uint32_t cb_frames = 0;
  std::int32_t creator_pid = 0;
  std::int32_t owner_pid = 0;
  std::uint64_t inode = 0;
  double creation_time_s = 0.0;     ///< On stream_clock_s() (TAI), s.
  double write_time_s = 0.0;        ///< Time of the last write on stream_clock_s(), s.
  double acquisition_time_s = 0.0;  ///< Time of the data of the last write on stream_clock_s(), s.
  std::vector<std::int32_t> read_pids;   ///< semReadPID (-1 or 0: free).
  std::vector<std::int32_t> write_pids;  ///< semWritePID.
  std::vector<StreamKeyword> keyword_list;
};

/// The outcome of one read.
struct ReadResult {
  bool ok = false;                 ///< A consistent frame was copied.
  std::uint64_t cnt0 = 0;          ///< The stream's cnt0 of that frame.
  double acquisition_time_s = 0.0; ///< Its acquisition time (stream_clock_s(), s).
  int retries = 0;                 ///< Copies discarded because a write overlapped them.
};

/// How a wait ended.
enum class WaitStatus {
  updated,   ///< cnt0 moved past the value given.
  timeout,   ///< Nothing new within the timeout.
};

/// A mapped stream: the owner of one mapping; movable, not copyable.
class Stream {
 public:
  /// The folder of stream files: $MILK_SHM_DIR if it is an existing folder, else /milk/shm if it exists, else /tmp.
  static std::filesystem::path directory();

  /// <directory()>/<name>.im.shm.
  static std::filesystem::path path_of(const std::string& name);

  /// Creates (or replaces) the stream: the new file is built beside the old one and renamed over it, so readers never
  /// see a half-made stream, and readers of the old file keep a valid mapping and see replaced() become true.
  static Stream create(const StreamSpec& spec);

  /// Opens an existing stream; throws aorl::Error if the name has a '/', or the file is missing, not version 2.00, on
  /// a GPU, not exactly the size its metadata give, or holds a semaphore that is not an initialised one.
  static Stream open(const std::string& name);

  /// Opens the stream if its file exists and is valid; std::nullopt otherwise (the reason in *why if given).
  static std::optional<Stream> try_open(const std::string& name, std::string* why = nullptr);

  /// Removes the stream's file; false if there was none. Throws aorl::Error for a name with a '/'.
  static bool remove(const std::string& name);

  Stream(Stream&& other) noexcept;
  Stream& operator=(Stream&& other) noexcept;
  Stream(const Stream&) = delete;
  Stream& operator=(const Stream&) = delete;
  ~Stream();

  const std::string& name() const { return name_; }
  const std::filesystem::path& file() const { return file_; }
  DataType type() const { return type_; }
  const std::vector<std::uint32_t>& shape() const { return shape_; }
  /// Elements of the whole data array.
  std::size_t elements() const { return elements_; }
  /// Elements of one frame: the whole array, or one z slice of a temporal circular buffer.
  std::size_t frame_elements() const { return frame_elements_; }
  bool circular_buffer() const { return circular_; }
  const StreamLayout& layout() const { return layout_; }

  /// The update counter, incremented by every write.
  std::uint64_t cnt0() const;

  /// Copies the metadata, PIDs and keywords.
  StreamInfo info() const;

  /// Writes one frame: frame_elements() values converted to the stream type (integers rounded and saturated). For a
  /// temporal circular buffer the frame goes to the slice after the last one written. `acquisition_time_s` (stream_clock_s()
  /// seconds) is stored as the data's time, the write time if negative. Extra values are ignored; missing ones are 0.
  void write(std::span<const double> values, double acquisition_time_s = -1.0);

  /// Values write() could not store as given since this object was made: NaN or infinite, or outside the type's
  /// range after rounding (stored saturated, NaN into an integer type as 0). A caller can tell its user once.
  std::uint64_t saturated_values() const { return saturated_; }

  /// Writes one frame of raw bytes in the stream's type, unconverted (frame_elements() * type_size bytes; fewer are
  /// zero-filled, more ignored).
  void write_bytes(std::span<const std::byte> bytes, double acquisition_time_s = -1.0);

  /// Copies the latest frame into `out` (up to frame_elements() values, converted to double), retrying while a writer
  /// is active; gives up after `max_retries` overlapping writes (ok = false).
  ReadResult read(std::span<double> out, int max_retries = 1000) const;

  /// Copies the latest frame's raw bytes (up to frame_elements() * type_size bytes), like read().
  ReadResult read_bytes(std::span<std::byte> out, int max_retries = 1000) const;

  /// Waits until cnt0 differs from `seen_cnt0`, on this reader's semaphore (claimed at the first call), for at most
  /// `timeout`. Returns at once if cnt0 already differs. When every semaphore is held by another live reader it polls
  /// cnt0 every 100 us instead.
  WaitStatus wait_for_update(std::uint64_t seen_cnt0, std::chrono::nanoseconds timeout);

  /// Consumes the pending posts of this reader's semaphore (claims one if needed).
  void flush_semaphore();

  /// The semaphore index this reader waits on, or -1 before the first wait / when none was free.
  int semaphore_index() const { return semaphore_; }

  /// True when the file at path_of(name) is gone or is another file (the stream was removed or re-created): this
  /// mapping then no longer receives updates and the stream should be reopened.
  bool replaced() const;

  /// Sets a keyword slot (index < keywords); throws aorl::Error if out of range or the name is too long.
  void set_keyword(int index, const StreamKeyword& keyword);

  /// Sets the owner PID field (ownerPID), e.g. to mark the process that serves the stream.
  void set_owner(std::int32_t pid);

 private:
  Stream() = default;
  void map_file(int fd, std::size_t bytes);
  void load_layout(const std::string& origin);
  void release();
  bool claim_semaphore();
  void publish(const std::byte* raw, std::size_t raw_bytes, std::span<const double> values, double acquisition_time_s);
  ReadResult fetch(std::byte* raw, std::size_t raw_bytes, std::span<double> values, int max_retries) const;
  std::uint8_t* at(std::size_t offset) const { return base_ + offset; }

  std::string name_;
  std::filesystem::path file_;
  std::uint8_t* base_ = nullptr;
  std::size_t mapped_bytes_ = 0;
  std::uint64_t inode_ = 0;
  DataType type_ = DataType::f32;
  std::vector<std::uint32_t> shape_;
  std::size_t elements_ = 0;
  std::size_t frame_elements_ = 0;
  bool circular_ = false;
  std::uint32_t cb_frames_ = 0;
  int semaphores_ = 0;
  int keywords_ = 0;
  StreamLayout layout_;
  int semaphore_ = -1;       // claimed semaphore index
  bool claim_tried_ = false; // claim attempted (and failed if semaphore_ < 0)
  std::uint64_t saturated_ = 0;
};

}  // namespace aorl::lab
