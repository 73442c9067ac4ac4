#include "aorl/report/report.hpp"

#include <sys/wait.h>

#include <algorithm>
#include <cmath>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <sstream>

#include <fmt/format.h>
#include <nlohmann/json.hpp>

#include "aorl/core/error.hpp"
#include "aorl/io/files.hpp"

namespace aorl::report {
namespace {

namespace fs = std::filesystem;

// The header and the data rows of a CSV, read as text (values stay in the file; gnuplot reads them).
struct CsvInfo {
  std::vector<std::string> columns;
  std::vector<double> first_column;  // parsed, for counting points in a range
};

CsvInfo read_info(const fs::path& file) {
  std::ifstream in(file);
  if (!in) fail("{}: cannot read", file.string());
  CsvInfo info;
  std::string line;
  bool header = true;
  while (std::getline(in, line)) {
    if (line.empty() || line[0] == '#') continue;
    if (header) {
      std::stringstream ss(line);
      for (std::string c; std::getline(ss, c, ',');) info.columns.push_back(c);
      header = false;
    } else {
      info.first_column.push_back(std::strtod(line.c_str(), nullptr));
    }
  }
  return info;
}

// read_info() of a file that must hold data: a header alone (a run cut before its first frame) is an error naming the
// file, rather than a gnuplot failure.
CsvInfo read_data_info(const fs::path& file) {
  CsvInfo info = read_info(file);
  if (info.first_column.empty()) {
    fail("{}: no data rows under the header (a run stopped before it wrote a frame?); rerun it or remove the file",
         file.string());
  }
  return info;
}

bool has_column(const CsvInfo& info, const std::string& name) {
  return std::find(info.columns.begin(), info.columns.end(), name) != info.columns.end();
}

// Display names and a fixed order for the controllers that runs write.
const std::vector<std::pair<std::string, std::string>>& known_series() {
  static const std::vector<std::pair<std::string, std::string>> series{
      {"open_loop", "open loop"}, {"integrator", "optimal integrator"}, {"lqg", "LQG"},
      {"predictive", "predictive"}, {"rl", "learned policy"}, {"bound", "bound (optimal prediction)"}};
  return series;
}

// Files <prefix>_<name>.csv in dir, known controllers first, as (file, legend) pairs; plus <prefix>.csv alone.
std::vector<std::pair<fs::path, std::string>> series_files(const fs::path& dir, const std::string& prefix,
                                                           const std::string& single) {
  std::vector<std::pair<fs::path, std::string>> out;
  std::vector<std::string> seen;
  for (const auto& [key, label] : known_series()) {
    const fs::path f = dir / (prefix + "_" + key + ".csv");
    if (fs::exists(f)) {
      out.emplace_back(f, label);
      seen.push_back(f.filename().string());
    }
  }
  std::vector<fs::path> others;
  for (const auto& entry : fs::directory_iterator(dir)) {
    const std::string name = entry.path().filename().string();
    if (name.rfind(prefix + "_", 0) == 0 && entry.path().extension() == ".csv" &&
        std::find(seen.begin(), seen.end(), name) == seen.end()) {
      others.push_back(entry.path());
    }
  }
  std::sort(others.begin(), others.end());
  for (const auto& f : others) out.emplace_back(f, f.stem().string().substr(prefix.size() + 1));
  if (out.empty() && fs::exists(dir / single)) out.emplace_back(dir / single, "residual");
  return out;
}

std::string gp_quote(const fs::path& p) {
  std::string s = p.string();
  std::string out = "'";
  for (char c : s) out += (c == '\'') ? std::string("''") : std::string(1, c);
  return out + "'";
}

const char* kPreamble =
    "set terminal pngcairo size 1000,620 enhanced font 'DejaVu Sans,12' linewidth 1.5\n"
    "set datafile separator ','\n"
    "set grid\n"
    "set key top right box opaque\n";

void run_gnuplot(const fs::path& script) {
  const std::string command = "gnuplot " + gp_quote(script) + " 2> " + gp_quote(script.string() + ".log");
  const int status = std::system(command.c_str());
  // The shell's 127: no gnuplot on the PATH.
  if (status != 0 && WIFEXITED(status) && WEXITSTATUS(status) == 127) {
    fail("gnuplot not found for {} (scripts/install-deps installs it)", script.string());
  }
  if (status != 0) {
    std::ifstream log(script.string() + ".log");
    std::stringstream text;
    text << log.rdbuf();
    fail("gnuplot failed on {}: {}", script.string(), text.str());
  }
}

Figure render_script(const fs::path& figures, const std::string& stem, const std::string& title,
                     const std::string& body) {
  const fs::path png = figures / (stem + ".png");
  const fs::path script = figures / (stem + ".gp");
  {
    std::ofstream out(script);
    if (!out) fail("{}: cannot write", script.string());
    out << kPreamble << "set output " << gp_quote(png) << "\n" << "set title " << gp_quote(title) << "\n" << body;
  }
  run_gnuplot(script);
  Figure f;
  f.file = png;
  f.title = title;
  return f;
}

// The first number under one of `keys` in DIR/summary.json or DIR/evaluate/summary.json.
std::optional<double> summary_number(const fs::path& dir, std::initializer_list<const char*> keys) {
  for (const fs::path& file : {dir / "summary.json", dir / "evaluate" / "summary.json"}) {
    if (!fs::exists(file)) continue;
    std::ifstream in(file);
    const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
    if (j.is_discarded()) continue;
    for (const char* key : keys) {
      if (j.contains(key) && j[key].is_number()) return j[key].get<double>();
    }
  }
  return std::nullopt;
}

std::optional<Figure> training_curve(const fs::path& dir, const fs::path& figures) {
  const fs::path log = dir / "train_log.csv";
  if (!fs::exists(log)) return std::nullopt;
  const CsvInfo info = read_info(log);
  if (!has_column(info, "iterations") || !has_column(info, "rms_lambda_d") || info.first_column.empty()) {
    return std::nullopt;
  }
  std::string body =
      "set xlabel 'Iterations (frames collected)'\nset ylabel 'Episode residual RMS ({/Symbol l}/D)'\n"
      "set logscale y\n";
  std::string plot = "plot " + gp_quote(log) +
                     " using 'iterations':'rms_lambda_d' with linespoints pt 7 ps 0.5 lc rgb '#1f77b4' "
                     "title 'learned policy, training episodes (with exploration)'";
  Figure f;
  f.series.push_back("learned policy, training episodes");
  if (has_column(info, "eval_rms_lambda_d")) {
    plot += ", " + gp_quote(log) +
            " using 'iterations':(column('eval_rms_lambda_d') > 0 ? column('eval_rms_lambda_d') : 1/0) "
            "with points pt 9 ps 1.2 lc rgb '#d62728' "
            "title 'learned policy, evaluation or validation (no exploration)'";
    f.series.push_back("learned policy, evaluation");
  }
  if (has_column(info, "eval_settled_rms_lambda_d")) {
    plot += ", " + gp_quote(log) +
            " using 'iterations':(column('eval_settled_rms_lambda_d') > 0 ? column('eval_settled_rms_lambda_d') : "
            "1/0) with points pt 6 ps 1.2 lc rgb '#9467bd' "
            "title 'learned policy, evaluation after the start-up (settled)'";
    f.series.push_back("learned policy, evaluation, settled");
  }
  if (const auto rms = summary_number(dir, {"integrator_rms", "rms_integrator"})) {
    plot += fmt::format(", {} with lines dt 2 lw 2 lc rgb '#2ca02c' title 'optimal integrator ({:.3f})'", *rms, *rms);
    f.series.push_back("optimal integrator");
  }
  if (const auto rms = summary_number(dir, {"rms_integrator_settled"})) {
    plot += fmt::format(", {} with lines dt 3 lw 2 lc rgb '#8c564b' title 'optimal integrator, settled ({:.3f})'",
                        *rms, *rms);
    f.series.push_back("optimal integrator, settled");
  }
  Figure rendered = render_script(figures, "training_curve", "Training curve", body + plot + "\n");
  rendered.series = f.series;
  rendered.points = info.first_column.size();
  return rendered;
}

std::optional<Figure> psd(const fs::path& dir, const fs::path& figures) {
  const auto files = series_files(dir, "psd", "residual_psd.csv");
  if (files.empty()) return std::nullopt;
  std::string plot;
  Figure f;
  for (const auto& [file, label] : files) {
    const CsvInfo info = read_data_info(file);
    if (!has_column(info, "psd_x")) continue;
    // The bound (aorl compare) as a dashed black line under the measured ones.
    const std::string style = file.stem() == "psd_bound" ? " dt 2 lw 2 lc rgb 'black'" : "";
    plot += (plot.empty() ? "plot " : ", ") + gp_quote(file) +
            " using ($1 > 0 ? $1 : 1/0):'psd_x' with lines" + style + " title " + gp_quote(label);
    f.series.push_back(label);
    f.points += info.first_column.size() - 1;  // the 0 Hz bin is not drawn
  }
  if (plot.empty()) return std::nullopt;
  const std::string body =
      "set logscale xy\nset format y '10^{%T}'\nset xlabel 'Frequency (Hz)'\nset xrange [*:*] noextend\n"
      "set key outside right top box\n"
      "set ylabel 'PSD of the x residual (({/Symbol l}/D)^2/Hz)'\n";
  Figure rendered = render_script(figures, "psd", "Residual temporal PSD, x (Welch)", body + plot + "\n");
  rendered.series = f.series;
  rendered.points = f.points;
  return rendered;
}

std::optional<Figure> timeseries(const fs::path& dir, const fs::path& figures) {
  const auto files = series_files(dir, "telemetry", "telemetry.csv");
  if (files.empty()) return std::nullopt;
  std::string plot;
  Figure f;
  for (const auto& [file, label] : files) {
    const CsvInfo info = read_data_info(file);
    if (!has_column(info, "res_x") || !has_column(info, "t_s")) continue;
    plot += (plot.empty() ? "plot " : ", ") + gp_quote(file) +
            " using (column('t_s') <= 0.5 ? 1000*column('t_s') : 1/0):'res_x' with lines title " + gp_quote(label);
    f.series.push_back(label);
    f.points += static_cast<std::size_t>(
        std::count_if(info.first_column.begin(), info.first_column.end(), [](double t) { return t <= 0.5; }));
  }
  if (plot.empty()) return std::nullopt;
  const std::string body = "set xlabel 'Time (ms)'\nset ylabel 'x residual ({/Symbol l}/D)'\nset xrange [0:500]\n";
  Figure rendered = render_script(figures, "timeseries", "Residuals along x, first 500 ms", body + plot + "\n");
  rendered.series = f.series;
  rendered.points = f.points;
  return rendered;
}

std::optional<Figure> rms_vs_frequency(const fs::path& dir, const fs::path& figures) {
  const fs::path file = dir / "rms_vs_frequency.csv";
  if (!fs::exists(file)) return std::nullopt;
  const CsvInfo info = read_data_info(file);
  std::string plot;
  Figure f;
  for (const std::string& column : info.columns) {
    if (column.rfind("rms_", 0) != 0) continue;
    const std::string key = column.substr(4);
    std::string label = key;
    for (const auto& [k, l] : known_series()) {
      if (k == key) label = l;
    }
    // The sweep's integrator has a fixed gain (the paper's 0.6), not the optimal one.
    if (key == "integrator") {
      const auto gain = summary_number(dir, {"gain"});
      label = gain ? fmt::format("integrator (g = {:.3g})", *gain) : "integrator";
    }
    plot += (plot.empty() ? "plot " : ", ") + gp_quote(file) + " using 'frequency_hz':'" + column +
            "' with linespoints pt 7 title " + gp_quote(label);
    f.series.push_back(label);
    f.points += info.first_column.size();
  }
  if (plot.empty()) return std::nullopt;
  const std::string body = "set xlabel 'Vibration frequency (Hz)'\nset ylabel 'Residual RMS ({/Symbol l}/D)'\n";
  Figure rendered =
      render_script(figures, "rms_vs_frequency", "Residual RMS vs vibration frequency", body + plot + "\n");
  rendered.series = f.series;
  rendered.points = f.points;
  return rendered;
}

// The high-order loop's figures (docs/highorder.md, "Runs"): the contrast curves, the long-exposure PSF, the residual
// phase map and the modal PSDs.

// render_script() of a figure whose series and points `lines` has counted.
Figure render_lines(const fs::path& figures, const std::string& stem, const std::string& title,
                    const std::string& body, const Figure& lines) {
  Figure rendered = render_script(figures, stem, title, body);
  rendered.series = lines.series;
  rendered.points = lines.points;
  return rendered;
}

// A contrast.csv column's legend: `contrast` (one run) or a controller's key.
std::string contrast_label(const std::string& column) {
  if (column == "contrast") return "raw contrast";
  if (column == "open_loop") return "open loop";
  if (column == "modal_gains") return "per-mode gains";
  if (column == "predictive") return "per-mode predictive";
  return column;
}

std::optional<Figure> contrast_curves(const fs::path& dir, const fs::path& figures) {
  const fs::path file = dir / "contrast.csv";
  if (!fs::exists(file)) return std::nullopt;
  const CsvInfo info = read_data_info(file);
  if (!has_column(info, "separation_lambda_d")) return std::nullopt;
  std::string plot;
  Figure f;
  for (const std::string& column : info.columns) {
    if (column == "separation_lambda_d") continue;
    plot += (plot.empty() ? "plot " : ", ") + gp_quote(file) + " using 'separation_lambda_d':'" + column +
            "' with linespoints pt 7 ps 0.6 title " + gp_quote(contrast_label(column));
    f.series.push_back(contrast_label(column));
    f.points += info.first_column.size();
  }
  if (plot.empty()) return std::nullopt;
  const std::string body =
      "set logscale y\nset format y '10^{%T}'\nset xlabel 'Separation ({/Symbol l}/D)'\n"
      "set ylabel 'Raw contrast (perfect coronagraph, long exposure)'\nset xrange [0:*]\n";
  return render_lines(figures, "contrast", "Raw contrast curve", body + plot + "\n", f);
}

// An image figure of DIR/<stem>.fits, if it is there with the pixel size `pixel_key` in summary.json: the image as
// gnuplot's matrix text in figures/<stem>.dat (NaN kept: gnuplot leaves those pixels blank), centred on its middle,
// with `settings` (colour scale and labels; `range(peak)` of the largest finite |value|) and the colour `value`.
std::optional<Figure> image_figure(const fs::path& dir, const fs::path& figures, const std::string& stem,
                                   const char* pixel_key, const std::string& title,
                                   const std::function<std::string(double)>& settings, const std::string& value) {
  const fs::path fits = dir / (stem + ".fits");
  const auto pixel = summary_number(dir, {pixel_key});
  if (!fs::exists(fits) || !pixel) return std::nullopt;
  const io::CsvTable image = io::read_fits(fits);
  if (!image.image || image.data.size() == 0) fail("{}: no image in the file", fits.string());
  const fs::path dat = figures / (stem + ".dat");
  std::ofstream out(dat);
  if (!out) fail("{}: cannot write", dat.string());
  double peak = 0.0;
  for (Eigen::Index r = 0; r < image.data.rows(); ++r) {
    for (Eigen::Index c = 0; c < image.data.cols(); ++c) {
      const double v = image.data(r, c);
      if (std::isfinite(v)) peak = std::max(peak, std::abs(v));
      out << (c ? " " : "") << (std::isfinite(v) ? fmt::format("{:.6g}", v) : std::string("NaN"));
    }
    out << "\n";
  }
  out.close();
  const double x0 = -0.5 * static_cast<double>(image.data.cols() - 1) * *pixel;
  const double y0 = -0.5 * static_cast<double>(image.data.rows() - 1) * *pixel;
  const std::string body = "set terminal pngcairo size 760,680 enhanced font 'DejaVu Sans,12'\nset output " +
                           gp_quote(figures / (stem + ".png")) + "\nunset grid\nunset key\nset size ratio -1\n" +
                           settings(peak) +
                           fmt::format(
                               "set datafile separator whitespace\nset datafile missing 'NaN'\n"
                               "plot {} matrix using ({} + $1 * {}):({} + $2 * {}):({}) with image\n",
                               gp_quote(dat), x0, *pixel, y0, *pixel, value);
  Figure f = render_script(figures, stem, title, body);
  f.series.push_back(stem);
  f.points = static_cast<std::size_t>(image.data.size());
  return f;
}

std::optional<Figure> psf_image(const fs::path& dir, const fs::path& figures) {
  const auto settings = [](double) {
    return "set logscale cb\nset cbrange [1e-6:1]\nset format cb '10^{%T}'\nset palette rgb 34,35,36\n"
           "set xlabel 'x ({/Symbol l}/D)'\nset ylabel 'y ({/Symbol l}/D)'\n"
           "set cblabel 'Intensity / unaberrated peak'\n";
  };
  return image_figure(dir, figures, "psf", "focal_pixel_lambda_d", "Long-exposure PSF (log scale)", settings,
                      "$3 > 1e-6 ? $3 : 1e-6");
}

std::optional<Figure> phase_map(const fs::path& dir, const fs::path& figures) {
  const auto settings = [](double peak) {  // a colour range symmetric about 0
    return fmt::format("set cbrange [{}:{}]\n", -std::max(peak, 1e-9), std::max(peak, 1e-9)) +
           "set palette defined (0 '#2166ac', 0.5 'white', 1 '#b2182b')\n"
           "set xlabel 'x (m)'\nset ylabel 'y (m)'\nset cblabel 'Residual optical path (nm)'\n";
  };
  return image_figure(dir, figures, "residual_phase", "pupil_pixel_m",
                      "Residual wavefront, last frame (piston removed)", settings, "$3");
}

std::optional<Figure> modal_psd(const fs::path& dir, const fs::path& figures) {
  const fs::path file = dir / "modal_psd.csv";
  if (!fs::exists(file)) return std::nullopt;
  const CsvInfo info = read_data_info(file);
  const int modes = static_cast<int>(info.columns.size()) - 1;
  std::string plot;
  Figure f;
  // A few modes from the strongest (low order) to the weakest the basis keeps.
  for (int mode : {1, 10, 50, 100, modes}) {
    const std::string column = fmt::format("mode_{}", mode);
    if (mode > modes || !has_column(info, column) ||
        std::find(f.series.begin(), f.series.end(), column) != f.series.end()) {
      continue;
    }
    plot += (plot.empty() ? "plot " : ", ") + gp_quote(file) + " using ($1 > 0 ? $1 : 1/0):'" + column +
            "' with lines title " + gp_quote(fmt::format("mode {}", mode));
    f.series.push_back(column);
    f.points += info.first_column.size() - 1;
  }
  if (plot.empty()) return std::nullopt;
  const std::string body =
      "set logscale xy\nset format y '10^{%T}'\nset xlabel 'Frequency (Hz)'\nset xrange [*:*] noextend\n"
      "set ylabel 'PSD of the modal residual ({/Symbol m}m^2/Hz)'\n";
  return render_lines(figures, "modal_psd", "Residual PSDs of the modes (Welch)", body + plot + "\n", f);
}

std::string html_escape(const std::string& s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<': out += "&lt;"; break;
      case '>': out += "&gt;"; break;
      case '&': out += "&amp;"; break;
      default: out += c;
    }
  }
  return out;
}

std::string summary_table(const fs::path& dir) {
  const fs::path file = dir / "summary.json";
  if (!fs::exists(file)) return "";
  std::ifstream in(file);
  const nlohmann::json j = nlohmann::json::parse(in, nullptr, false);
  if (j.is_discarded() || !j.is_object()) return "";
  std::string rows;
  const auto add_row = [&rows](const std::string& key, const nlohmann::json& value) {
    const std::string shown = value.is_number_float() ? fmt::format("{:.5g}", value.get<double>())
                              : value.is_string()     ? value.get<std::string>()
                                                      : value.dump();
    rows += fmt::format("<tr><td>{}</td><td>{}</td></tr>\n", html_escape(key), html_escape(shown));
  };
  // Scalars, then the scalars of each object one level down (the rows of `aorl compare`, the bench's counters).
  for (const auto& [key, value] : j.items()) {
    if (!value.is_structured()) add_row(key, value);
  }
  for (const auto& [key, value] : j.items()) {
    if (!value.is_object()) continue;
    for (const auto& [sub, v] : value.items()) {
      if (!v.is_structured()) add_row(key + "." + sub, v);
    }
  }
  return "<table>\n<tr><th>quantity</th><th>value</th></tr>\n" + rows + "</table>\n";
}

std::vector<Figure> render_folder(const fs::path& dir) {
  const fs::path figures = dir / "figures";
  std::vector<Figure> out;
  bool created = false;
  for (auto maker :
       {training_curve, psd, timeseries, rms_vs_frequency, contrast_curves, psf_image, phase_map, modal_psd}) {
    if (!created) {
      fs::create_directories(figures);
      created = true;
    }
    if (auto f = maker(dir, figures)) out.push_back(std::move(*f));
  }
  if (out.empty()) fs::remove(figures);
  return out;
}

}  // namespace

Report render(const fs::path& dir) {
  if (!fs::is_directory(dir)) fail("{}: no such run folder", dir.string());
  Report report;
  report.dir = dir;

  std::vector<fs::path> folders{dir};
  std::vector<fs::path> subs;
  for (const auto& entry : fs::directory_iterator(dir)) {
    if (entry.is_directory() && entry.path().filename() != "figures") subs.push_back(entry.path());
  }
  std::sort(subs.begin(), subs.end());
  folders.insert(folders.end(), subs.begin(), subs.end());

  std::string sections;
  for (const fs::path& folder : folders) {
    const std::vector<Figure> figures = render_folder(folder);
    const std::string table = summary_table(folder);
    if (figures.empty() && table.empty()) continue;
    const std::string name = folder == dir ? dir.filename().string() : folder.filename().string();
    sections += fmt::format("<h2>{}</h2>\n{}", html_escape(name), table);
    for (const Figure& f : figures) {
      const std::string rel = fs::relative(f.file, dir).string();
      sections += fmt::format("<figure><img src=\"{}\" alt=\"{}\"><figcaption>{}</figcaption></figure>\n", rel,
                              html_escape(f.title), html_escape(f.title));
    }
    report.figures.insert(report.figures.end(), figures.begin(), figures.end());
  }
  if (sections.empty()) return report;

  report.index = dir / "index.html";
  std::ofstream html(report.index);
  if (!html) fail("{}: cannot write", report.index.string());
  html << "<!doctype html>\n<html><head><meta charset=\"utf-8\"><title>aorl report: " << html_escape(dir.string())
       << "</title>\n<style>body{font-family:sans-serif;max-width:1100px;margin:auto}table{border-collapse:collapse}"
          "td,th{border:1px solid #ccc;padding:2px 8px;text-align:left}img{max-width:100%}</style></head><body>\n"
       << "<h1>aorl report</h1>\n<p>Residuals in &lambda;/D; RMS = sqrt(&lt;x&sup2; + y&sup2;&gt;).</p>\n"
       << sections << "</body></html>\n";
  return report;
}

}  // namespace aorl::report
