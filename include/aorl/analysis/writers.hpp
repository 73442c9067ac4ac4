#pragma once
// Result writers: JSON summaries, CSV tables and FITS tables/images. All throw aorl::Error naming the file on failure.

#include <filesystem>
#include <string>
#include <vector>

#include <Eigen/Core>
#include <nlohmann/json.hpp>

namespace aorl::analysis {

/// Writes `value` as indented JSON to `file` (atomically: a temporary file renamed into place).
void write_json(const std::filesystem::path& file, const nlohmann::json& value);

/// Reads a JSON file.
nlohmann::json read_json(const std::filesystem::path& file);

/// Writes a CSV with a header line of `columns` and one row per matrix row (full double precision).
void write_csv(const std::filesystem::path& file, const std::vector<std::string>& columns,
               const Eigen::Ref<const Eigen::MatrixXd>& data);

/// A CSV table read back: column names and data (rows x columns). Lines starting with '#' are skipped.
struct CsvTable {
  std::vector<std::string> columns;
  Eigen::MatrixXd data;
  /// Index of a column by name, or -1.
  int column(const std::string& name) const;
};
CsvTable read_csv(const std::filesystem::path& file);

/// Writes a FITS binary table (one double column per name) to `file`, replacing it.
void write_fits_table(const std::filesystem::path& file, const std::vector<std::string>& columns,
                      const Eigen::Ref<const Eigen::MatrixXd>& data);

/// Reads every numeric column of the first table extension of a FITS file, or the primary image (2-D, as rows x
/// columns with the FITS x axis as columns) when there is no table.
CsvTable read_fits(const std::filesystem::path& file);

}  // namespace aorl::analysis
