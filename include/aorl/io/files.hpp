#pragma once
// Result writers: JSON summaries, CSV tables and FITS tables/images. All throw aorl::Error naming the file on failure.

#include <filesystem>
#include <string>
#include <string_view>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace aorl::io {

/// Writes `value` as indented JSON to `file` (atomically: a temporary file next to it renamed into place). Missing
/// parent directories are created, as by every writer here.
void write_json(const std::filesystem::path& file, const nlohmann::json& value);

/// Reads a JSON file.
nlohmann::json read_json(const std::filesystem::path& file);

/// Writes a CSV with a header line of `columns` and one row per matrix row (printf "%.17g": read_csv gives back the
/// same bits). Throws if the number of names differs from the number of columns or a name contains a comma.
void write_csv(const std::filesystem::path& file, const std::vector<std::string>& columns,
               const Eigen::Ref<const Eigen::MatrixXd>& data);

/// A CSV table read back: column names and data (rows x columns). Lines starting with '#' and blank lines are
/// skipped; the first other line is the header; every field must be a number (nan and inf included). Parse errors
/// name the file, the line and the column.
struct CsvTable {
  std::vector<std::string> columns;
  Eigen::MatrixXd data;
  /// True when read_fits read a primary image (columns are then named col1, col2, ...) rather than a table.
  bool image = false;
  /// Index of a column by name, or -1.
  int column(const std::string& name) const;
};
CsvTable read_csv(const std::filesystem::path& file);

/// Writes a FITS binary table (one double column per name, extension DATA after an empty primary HDU) to `file`,
/// replacing it.
void write_fits_table(const std::filesystem::path& file, const std::vector<std::string>& columns,
                      const Eigen::Ref<const Eigen::MatrixXd>& data);

/// Writes `image` as the primary 2-D image of a FITS file (rows = the FITS y axis, columns = x; doubles, NaN kept),
/// with BUNIT = `unit` unless it is empty, replacing `file` atomically.
void write_fits_image(const std::filesystem::path& file, const Eigen::Ref<const Eigen::MatrixXd>& image,
                      const std::string& unit = "");

/// Reads every numeric column of the first table extension of a FITS file, or the primary image (2-D, as rows x
/// columns with the FITS x axis as columns) when there is no table. Only scalar numeric columns are read (string,
/// logical, complex and vector columns are skipped); TSCAL/TZERO are applied and null values become NaN. A 1-D image
/// is one row. Gzip-compressed files (.fits.gz) are read transparently.
CsvTable read_fits(const std::filesystem::path& file);

/// The pieces of a text table's line, shared by every reader of CSV text: `text` without leading and trailing blanks
/// (spaces, tabs, '\r'); the comma-separated fields of `line`, each trimmed; a whole field as a double
/// (locale-independent, an exact round trip of "%.17g", nan and inf accepted, a leading '+' too); a name without the
/// double quotes around it.
std::string_view trim(std::string_view text);
std::vector<std::string_view> split_fields(std::string_view line);
bool parse_double(std::string_view text, double& value);
std::string unquote(std::string_view name);

}  // namespace aorl::io
