#pragma once
// Reading the reference CSV files of tests/data: map files (one image row per line, '#' header lines) and tables
// (one header row of column names).

#include <fstream>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

#include <Eigen/Core>

namespace aorl::test {

/// The reference folder of the hcipy high-order data (copied from hcipy v0.7.0 output).
inline std::string highorder_reference(const std::string& file) {
  return std::string(AORL_REFERENCE_DIR) + "/hcipy-highorder/" + file;
}

/// A map CSV as a flat vector, index row * columns + column (rows = y ascending, columns = x ascending).
inline Eigen::VectorXd read_map(const std::string& path, int* columns = nullptr) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  std::vector<double> values;
  int width = 0;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::stringstream ss(line);
    int count = 0;
    for (std::string cell; std::getline(ss, cell, ',');) {
      values.push_back(std::stod(cell));
      ++count;
    }
    width = count;
  }
  if (columns) *columns = width;
  return Eigen::Map<Eigen::VectorXd>(values.data(), static_cast<Eigen::Index>(values.size()));
}

/// A table CSV with a header row.
struct CsvTable {
  std::vector<std::string> names;
  std::vector<std::vector<std::string>> cells;

  std::size_t rows() const { return cells.size(); }
  int index(const std::string& name) const {
    for (std::size_t i = 0; i < names.size(); ++i) {
      if (names[i] == name) return static_cast<int>(i);
    }
    throw std::runtime_error("no column " + name);
  }
  /// A numeric column.
  Eigen::VectorXd column(const std::string& name) const {
    const int c = index(name);
    Eigen::VectorXd v(static_cast<Eigen::Index>(cells.size()));
    for (std::size_t r = 0; r < cells.size(); ++r) v[static_cast<Eigen::Index>(r)] = std::stod(cells[r][c]);
    return v;
  }
  const std::string& text(std::size_t row, const std::string& name) const { return cells[row][index(name)]; }
};

inline CsvTable read_table(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::runtime_error("cannot read " + path);
  CsvTable table;
  bool header = true;
  for (std::string line; std::getline(in, line);) {
    if (line.empty() || line[0] == '#') continue;
    std::vector<std::string> row;
    std::stringstream ss(line);
    for (std::string cell; std::getline(ss, cell, ',');) row.push_back(cell);
    if (header) {
      table.names = row;
      header = false;
    } else {
      table.cells.push_back(row);
    }
  }
  return table;
}

}  // namespace aorl::test
