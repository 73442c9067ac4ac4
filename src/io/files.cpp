#include "aorl/io/files.hpp"

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <limits>
#include <memory>
#include <string_view>
#include <system_error>

#include <fitsio.h>
#include <fmt/format.h>
#include <unistd.h>

#include "aorl/core/error.hpp"

namespace aorl::io {
namespace {

namespace fs = std::filesystem;

void create_parent(const fs::path& file) {
  const fs::path parent = file.parent_path();
  if (parent.empty()) return;
  std::error_code ec;
  fs::create_directories(parent, ec);
  if (ec) fail("cannot create the directory {} for {}: {}", parent.string(), file.string(), ec.message());
}

// cfitsio's text for a status code and the top of its error-message stack.
std::string fits_message(int status) {
  char text[FLEN_STATUS] = {};
  fits_get_errstatus(status, text);
  std::string message = text;
  char detail[FLEN_ERRMSG] = {};
  if (fits_read_errmsg(detail) && detail[0] != '\0') message += fmt::format(" ({})", detail);
  fits_clear_errmsg();
  return message;
}

// Closes a FITS file when it goes out of scope (after an error, too).
struct FitsCloser {
  void operator()(fitsfile* file) const {
    int status = 0;
    fits_close_file(file, &status);
  }
};
using FitsFile = std::unique_ptr<fitsfile, FitsCloser>;

// The null value handed to cfitsio's readers. For floating-point data 0 disables null checking, which also keeps
// every bit (cfitsio's checks would turn infinities into nulls and -0 and subnormals into +0); integer data map their
// TNULL/BLANK value to NaN.
double null_for(bool floating_point) { return floating_point ? 0.0 : std::numeric_limits<double>::quiet_NaN(); }

void check_fits(int status, const fs::path& file, std::string_view what) {
  if (status != 0) fail("{}: cannot {}: {}", file.string(), what, fits_message(status));
}

// A temporary name beside `file` (same filesystem, so the rename is atomic), unique per process and call, ending in
// the file's own name so that suffixes such as ".gz" keep their meaning to cfitsio.
fs::path temporary_beside(const fs::path& file) {
  static std::atomic<unsigned> counter{0};
  return file.parent_path() /
         fmt::format(".tmp{}.{}.{}", static_cast<long>(::getpid()), counter.fetch_add(1), file.filename().string());
}

// Renames a finished temporary over `file`; removes it and throws on failure.
void move_into_place(const fs::path& tmp, const fs::path& file) {
  std::error_code ec;
  fs::rename(tmp, file, ec);
  if (ec) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    fail("{}: cannot rename {} into place: {}", file.string(), tmp.string(), ec.message());
  }
}

// Writes `file` through `write(tmp)` on a temporary, then renames it into place: a run killed mid-write leaves the
// previous file (or none), never a cut one. The temporary is removed if `write` throws.
template <typename Write>
void write_atomically(const fs::path& file, Write&& write) {
  const fs::path tmp = temporary_beside(file);
  try {
    write(tmp);
  } catch (...) {
    std::error_code ignored;
    fs::remove(tmp, ignored);
    throw;
  }
  move_into_place(tmp, file);
}

// The CSV text of write_csv() into `tmp`; errors name `file`.
void write_csv_to(const fs::path& tmp, const fs::path& file, const std::vector<std::string>& columns,
                  const Eigen::Ref<const Eigen::MatrixXd>& data) {
  std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
  if (!out) fail("{}: cannot open {} for writing: {}", file.string(), tmp.string(), std::strerror(errno));

  fmt::memory_buffer buffer;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    if (c > 0) buffer.push_back(',');
    buffer.append(columns[c]);
  }
  buffer.push_back('\n');
  for (Eigen::Index r = 0; r < data.rows(); ++r) {
    for (Eigen::Index c = 0; c < data.cols(); ++c) {
      if (c > 0) buffer.push_back(',');
      char text[32];
      const int length = std::snprintf(text, sizeof text, "%.17g", data(r, c));
      buffer.append(text, text + length);
    }
    buffer.push_back('\n');
    if (buffer.size() > (1u << 20)) {
      out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
      buffer.clear();
    }
  }
  out.write(buffer.data(), static_cast<std::streamsize>(buffer.size()));
  out.flush();
  if (!out) fail("{}: writing {} failed", file.string(), tmp.string());
}

// A new FITS file at `tmp` (replacing one there); errors name `file`.
FitsFile create_fits(const fs::path& tmp, const fs::path& file) {
  int status = 0;
  fitsfile* raw = nullptr;
  // The leading '!' makes cfitsio replace an existing file.
  std::string name = "!";
  name += tmp.string();
  fits_create_file(&raw, name.c_str(), &status);
  check_fits(status, file, "create the FITS file");
  return FitsFile(raw);
}

// The FITS table of write_fits_table() into `tmp`; errors name `file`.
void write_fits_table_to(const fs::path& tmp, const fs::path& file, const std::vector<std::string>& columns,
                         const Eigen::Ref<const Eigen::MatrixXd>& data) {
  int status = 0;
  FitsFile fits = create_fits(tmp, file);

  std::vector<std::string> forms(columns.size(), "1D");
  std::vector<char*> ttype;
  std::vector<char*> tform;
  for (std::size_t c = 0; c < columns.size(); ++c) {
    ttype.push_back(const_cast<char*>(columns[c].c_str()));
    tform.push_back(forms[c].data());
  }
  char extname[] = "DATA";
  fits_create_tbl(fits.get(), BINARY_TBL, static_cast<LONGLONG>(data.rows()), static_cast<int>(columns.size()),
                  ttype.data(), tform.data(), nullptr, extname, &status);
  check_fits(status, file, "create the binary table");

  std::vector<double> column(static_cast<std::size_t>(data.rows()));
  for (Eigen::Index c = 0; c < data.cols() && data.rows() > 0; ++c) {
    Eigen::Map<Eigen::VectorXd>(column.data(), data.rows()) = data.col(c);
    fits_write_col(fits.get(), TDOUBLE, static_cast<int>(c + 1), 1, 1, static_cast<LONGLONG>(data.rows()),
                   column.data(), &status);
    check_fits(status, file, fmt::format("write the column '{}'", columns[static_cast<std::size_t>(c)]));
  }
  fits_close_file(fits.release(), &status);
  check_fits(status, file, "close the FITS file");
}

// The FITS image of write_fits_image() into `tmp`; errors name `file`.
void write_fits_image_to(const fs::path& tmp, const fs::path& file, const Eigen::Ref<const Eigen::MatrixXd>& image,
                         const std::string& unit) {
  int status = 0;
  FitsFile fits = create_fits(tmp, file);
  // FITS axis 1 (x) varies fastest: the row-major order of the matrix.
  long axes[2] = {static_cast<long>(image.cols()), static_cast<long>(image.rows())};
  fits_create_img(fits.get(), DOUBLE_IMG, 2, axes, &status);
  check_fits(status, file, "create the image");
  if (!unit.empty()) {
    fits_write_key(fits.get(), TSTRING, "BUNIT", const_cast<char*>(unit.c_str()), nullptr, &status);
    check_fits(status, file, "write BUNIT");
  }
  const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor> rows = image;
  if (rows.size() > 0) {
    fits_write_img(fits.get(), TDOUBLE, 1, static_cast<LONGLONG>(rows.size()), const_cast<double*>(rows.data()),
                   &status);
    check_fits(status, file, "write the image");
  }
  fits_close_file(fits.release(), &status);
  check_fits(status, file, "close the FITS file");
}

// Most values read_fits() takes from one HDU (2 GiB of doubles): a sanity bound against headers that declare more.
constexpr double kMaxFitsValues = double(1u << 28);

// Refuses an HDU whose header declares `values` values of `bytes_each` bytes (doubles, to avoid overflow) that cannot
// be there: negative, above kMaxFitsValues, or, in a file that is not compressed, more bytes than the file holds.
void check_fits_size(const fs::path& file, std::string_view what, double values, double bytes_each) {
  std::error_code ec;
  const auto file_bytes = static_cast<double>(fs::file_size(file, ec));
  char magic[6] = {};
  std::ifstream(file, std::ios::binary).read(magic, sizeof magic);
  const bool plain = std::string_view(magic, sizeof magic) == "SIMPLE";
  if (values < 0 || values > kMaxFitsValues || (plain && !ec && values * bytes_each > file_bytes)) {
    fail("{}: the header declares {} of {:.0f} values, {}", file.string(), what, values,
         values < 0 || values > kMaxFitsValues ? "which no recording has"
                                                : fmt::format("more than the file's {:.0f} bytes hold", file_bytes));
  }
}

}  // namespace

std::string_view trim(std::string_view text) {
  const auto first = text.find_first_not_of(" \t\r");
  if (first == std::string_view::npos) return {};
  const auto last = text.find_last_not_of(" \t\r");
  return text.substr(first, last - first + 1);
}

std::vector<std::string_view> split_fields(std::string_view line) {
  std::vector<std::string_view> fields;
  std::size_t start = 0;
  while (true) {
    const auto comma = line.find(',', start);
    fields.push_back(
        trim(line.substr(start, comma == std::string_view::npos ? std::string_view::npos : comma - start)));
    if (comma == std::string_view::npos) break;
    start = comma + 1;
  }
  return fields;
}

bool parse_double(std::string_view text, double& value) {
  if (!text.empty() && text.front() == '+') text.remove_prefix(1);
  if (text.empty()) return false;
  const auto [end, ec] = std::from_chars(text.data(), text.data() + text.size(), value);
  return ec == std::errc() && end == text.data() + text.size();
}

std::string unquote(std::string_view name) {
  if (name.size() >= 2 && name.front() == '"' && name.back() == '"') name = name.substr(1, name.size() - 2);
  return std::string(name);
}

void write_json(const fs::path& file, const nlohmann::json& value) {
  create_parent(file);
  write_atomically(file, [&](const fs::path& tmp) {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) fail("{}: cannot open {} for writing: {}", file.string(), tmp.string(), std::strerror(errno));
    out << value.dump(2) << '\n';
    out.flush();
    if (!out) fail("{}: writing {} failed", file.string(), tmp.string());
  });
}

nlohmann::json read_json(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("{}: cannot open for reading: {}", file.string(), std::strerror(errno));
  try {
    return nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    fail("{}: invalid JSON: {}", file.string(), e.what());
  }
}

void write_csv(const fs::path& file, const std::vector<std::string>& columns,
               const Eigen::Ref<const Eigen::MatrixXd>& data) {
  if (static_cast<Eigen::Index>(columns.size()) != data.cols()) {
    fail("{}: {} column names for {} data columns", file.string(), columns.size(), data.cols());
  }
  for (const auto& name : columns) {
    if (name.find_first_of(",\n\r") != std::string::npos) {
      fail("{}: the column name '{}' contains a comma or a line break", file.string(), name);
    }
  }
  create_parent(file);
  write_atomically(file, [&](const fs::path& tmp) { write_csv_to(tmp, file, columns, data); });
}

int CsvTable::column(const std::string& name) const {
  const auto it = std::find(columns.begin(), columns.end(), name);
  return it == columns.end() ? -1 : static_cast<int>(it - columns.begin());
}

CsvTable read_csv(const fs::path& file) {
  std::ifstream in(file, std::ios::binary);
  if (!in) fail("{}: cannot open for reading: {}", file.string(), std::strerror(errno));

  CsvTable table;
  std::vector<double> values;  // row-major
  bool have_header = false;
  std::string line;
  std::size_t line_number = 0;
  while (std::getline(in, line)) {
    ++line_number;
    const std::string_view text = trim(line);
    if (text.empty() || text.front() == '#') continue;
    const auto fields = split_fields(text);
    if (!have_header) {
      for (auto field : fields) table.columns.push_back(unquote(field));
      have_header = true;
      continue;
    }
    if (fields.size() != table.columns.size()) {
      fail("{}:{}: {} fields, but the header has {} columns: '{}'", file.string(), line_number, fields.size(),
           table.columns.size(), text);
    }
    for (std::size_t c = 0; c < fields.size(); ++c) {
      double value = 0.0;
      if (!parse_double(fields[c], value)) {
        fail("{}:{}: column {} ('{}'): cannot read '{}' as a number", file.string(), line_number, c + 1,
             table.columns[c], fields[c]);
      }
      values.push_back(value);
    }
  }
  if (in.bad()) fail("{}: reading failed", file.string());
  if (!have_header) fail("{}: no header line", file.string());

  const auto n_cols = static_cast<Eigen::Index>(table.columns.size());
  const auto n_rows = static_cast<Eigen::Index>(values.size()) / n_cols;
  table.data = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      values.data(), n_rows, n_cols);
  return table;
}

void write_fits_table(const fs::path& file, const std::vector<std::string>& columns,
                      const Eigen::Ref<const Eigen::MatrixXd>& data) {
  if (static_cast<Eigen::Index>(columns.size()) != data.cols()) {
    fail("{}: {} column names for {} data columns", file.string(), columns.size(), data.cols());
  }
  create_parent(file);
  write_atomically(file, [&](const fs::path& tmp) { write_fits_table_to(tmp, file, columns, data); });
}


void write_fits_image(const fs::path& file, const Eigen::Ref<const Eigen::MatrixXd>& image, const std::string& unit) {
  create_parent(file);
  write_atomically(file, [&](const fs::path& tmp) { write_fits_image_to(tmp, file, image, unit); });
}

CsvTable read_fits(const fs::path& file) {
  int status = 0;
  fitsfile* raw = nullptr;
  fits_open_file(&raw, file.c_str(), READONLY, &status);
  check_fits(status, file, "open the FITS file");
  FitsFile fits(raw);

  int n_hdus = 0;
  fits_get_num_hdus(fits.get(), &n_hdus, &status);
  check_fits(status, file, "count the HDUs");

  CsvTable table;
  for (int hdu = 2; hdu <= n_hdus; ++hdu) {
    int type = 0;
    fits_movabs_hdu(fits.get(), hdu, &type, &status);
    check_fits(status, file, fmt::format("move to HDU {}", hdu));
    if (type != BINARY_TBL && type != ASCII_TBL) continue;

    long n_rows = 0;
    int n_cols = 0;
    fits_get_num_rows(fits.get(), &n_rows, &status);
    fits_get_num_cols(fits.get(), &n_cols, &status);
    check_fits(status, file, fmt::format("read the size of the table in HDU {}", hdu));
    long row_bytes = 0;
    fits_read_key(fits.get(), TLONG, "NAXIS1", &row_bytes, nullptr, &status);
    check_fits(status, file, fmt::format("read NAXIS1 of the table in HDU {}", hdu));
    check_fits_size(file, fmt::format("a table (HDU {})", hdu), static_cast<double>(n_rows) * n_cols,
                    n_cols > 0 ? static_cast<double>(row_bytes) / n_cols : 0.0);

    std::vector<std::vector<double>> data;
    for (int c = 1; c <= n_cols; ++c) {
      int typecode = 0;
      long repeat = 0;
      long width = 0;
      fits_get_coltype(fits.get(), c, &typecode, &repeat, &width, &status);
      check_fits(status, file, fmt::format("read the type of column {}", c));
      // Scalar numeric columns only (strings, logicals, bits, complex and vector cells are skipped).
      const bool numeric = typecode == TBYTE || typecode == TSBYTE || typecode == TSHORT || typecode == TUSHORT ||
                           typecode == TINT || typecode == TUINT || typecode == TLONG || typecode == TULONG ||
                           typecode == TLONGLONG || typecode == TFLOAT || typecode == TDOUBLE;
      if (!numeric || repeat != 1) continue;

      char keyword[FLEN_KEYWORD] = {};
      char name[FLEN_VALUE] = {};
      fits_make_keyn("TTYPE", c, keyword, &status);
      fits_read_key(fits.get(), TSTRING, keyword, name, nullptr, &status);
      if (status == KEY_NO_EXIST) {
        status = 0;
        fits_clear_errmsg();
        std::snprintf(name, sizeof name, "col%d", c);
      }
      check_fits(status, file, fmt::format("read the name of column {}", c));

      std::vector<double> values(static_cast<std::size_t>(n_rows));
      double null_value = null_for(typecode == TFLOAT || typecode == TDOUBLE);
      int any_null = 0;
      if (n_rows > 0) {
        fits_read_col(fits.get(), TDOUBLE, c, 1, 1, n_rows, &null_value, values.data(), &any_null, &status);
        check_fits(status, file, fmt::format("read column '{}'", name));
      }
      table.columns.emplace_back(name);
      data.push_back(std::move(values));
    }
    table.data.resize(n_rows, static_cast<Eigen::Index>(data.size()));
    for (std::size_t c = 0; c < data.size(); ++c) {
      table.data.col(static_cast<Eigen::Index>(c)) = Eigen::Map<const Eigen::VectorXd>(data[c].data(), n_rows);
    }
    return table;
  }

  // No table: the primary image, NAXIS2 rows of NAXIS1 columns.
  int type = 0;
  fits_movabs_hdu(fits.get(), 1, &type, &status);
  int n_axes = 0;
  long size[2] = {0, 0};
  int bitpix = 0;
  fits_get_img_param(fits.get(), 2, &bitpix, &n_axes, size, &status);
  check_fits(status, file, "read the primary image's size");
  if (n_axes < 1 || n_axes > 2) {
    fail("{}: no table extension, and the primary image has {} axes (expected 1 or 2)", file.string(), n_axes);
  }
  const long columns = size[0];
  const long rows = n_axes == 2 ? size[1] : 1;
  check_fits_size(file, "a primary image", static_cast<double>(columns) * static_cast<double>(rows),
                  std::abs(bitpix) / 8.0);
  std::vector<double> pixels(static_cast<std::size_t>(columns * rows));
  double null_value = null_for(bitpix == FLOAT_IMG || bitpix == DOUBLE_IMG);
  int any_null = 0;
  if (!pixels.empty()) {
    fits_read_img(fits.get(), TDOUBLE, 1, static_cast<LONGLONG>(pixels.size()), &null_value, pixels.data(),
                  &any_null, &status);
    check_fits(status, file, "read the primary image");
  }
  table.image = true;
  for (long c = 0; c < columns; ++c) table.columns.push_back(fmt::format("col{}", c + 1));
  table.data = Eigen::Map<const Eigen::Matrix<double, Eigen::Dynamic, Eigen::Dynamic, Eigen::RowMajor>>(
      pixels.data(), rows, columns);
  return table;
}

}  // namespace aorl::io
