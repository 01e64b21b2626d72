#include "kf/reports/plot.hpp"

#include <fcntl.h>
#include <spawn.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <limits>
#include <sstream>

#include "kf/io/output.hpp"

extern char** environ;

namespace kf::reports {
namespace fs = std::filesystem;
namespace {

/// A private folder beside the figure (inside the output's staging folder, so a killed run leaves nothing that
/// the next one does not sweep), removed with everything in it.
class TempDir {
 public:
  explicit TempDir(const fs::path& beside) {
    std::error_code ec;
    fs::create_directories(beside, ec);
    std::string pattern = (beside / ".kfsim-plot-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr)
      throw PlotError("cannot create a temporary folder from " + pattern + ": " + std::strerror(errno));
    path_ = pattern;
  }
  ~TempDir() {
    std::error_code ec;
    fs::remove_all(path_, ec);
  }
  TempDir(const TempDir&) = delete;
  TempDir& operator=(const TempDir&) = delete;
  const fs::path& path() const { return path_; }

 private:
  fs::path path_;
};

// a gnuplot single-quoted string: '' stands for ', line breaks become spaces
std::string quoted(const std::string& text) {
  std::string out = "'";
  for (char c : text) {
    if (c == '\'')
      out += "''";
    else if (c == '\n' || c == '\r')
      out += ' ';
    else
      out += c;
  }
  return out + "'";
}

bool is_color(const std::string& c) {
  return c.size() == 7 && c[0] == '#' && c.find_first_not_of("0123456789abcdefABCDEF", 1) == std::string::npos;
}

void check_panel(const Panel& p, const char* what) {
  for (std::size_t i = 0; i < p.series.size(); ++i) {
    const Series& s = p.series[i];
    if (s.x.size() != s.y.size())
      throw PlotError(std::string(what) + ": series '" + s.name + "' has " + std::to_string(s.x.size()) +
                      " x values and " + std::to_string(s.y.size()) + " y values");
    const bool bars = !s.y_low.empty() || !s.y_high.empty();
    if (bars && (s.y_low.size() != s.y.size() || s.y_high.size() != s.y.size()))
      throw PlotError(std::string(what) + ": series '" + s.name + "' needs as many error bar bounds as y values");
    if (!s.color.empty() && !is_color(s.color))
      throw PlotError(std::string(what) + ": series '" + s.name + "' colour '" + s.color + "' is not #rrggbb");
  }
}

// whether @p s has a point to draw (gnuplot drops a data block without points from the index count, so such a
// series gets no block and no plot clause: the others keep their data and colours)
bool has_point(const Panel& p, const Series& s) {
  for (std::size_t i = 0; i < s.x.size(); ++i)
    if (std::isfinite(s.x[i]) && std::isfinite(s.y[i]) && (!p.log_y || s.y[i] > 0.0)) return true;
  return false;
}

// the panel's data: one block per series with a point (index: its rank among those), a blank line where y is not
// finite; false when no point is
std::string panel_data(const Panel& p, bool* any_point, double* x_min, double* x_max) {
  std::string out;
  char line[96];
  *any_point = false;
  for (const Series& s : p.series) {
    if (!has_point(p, s)) continue;
    out += "# " + s.name + "\n";
    bool broken = false;
    for (std::size_t i = 0; i < s.x.size(); ++i) {
      if (!std::isfinite(s.x[i])) continue;
      if (!std::isfinite(s.y[i]) || (p.log_y && !(s.y[i] > 0.0))) {
        if (!broken) out += "\n";
        broken = true;
        continue;
      }
      broken = false;
      if (s.y_low.empty()) {
        std::snprintf(line, sizeof(line), "%.10g %.10g\n", s.x[i], s.y[i]);
      } else {
        // a bar without finite bounds collapses onto the point
        const double lo = std::isfinite(s.y_low[i]) ? s.y_low[i] : s.y[i];
        const double hi = std::isfinite(s.y_high[i]) ? s.y_high[i] : s.y[i];
        std::snprintf(line, sizeof(line), "%.10g %.10g %.10g %.10g\n", s.x[i], s.y[i], lo, hi);
      }
      out += line;
      *any_point = true;
      *x_min = std::min(*x_min, s.x[i]);
      *x_max = std::max(*x_max, s.x[i]);
    }
    out += "\n\n";  // next index
  }
  return out;
}

// a panel whose legend does not fit inside it: more than five series
bool crowded(const Panel& p) { return p.series.size() > 5; }

// the commands that draw one panel from @p data_file
std::string panel_script(const Panel& p, const std::string& data_file, bool any_point, bool key, bool xy,
                         double x_min, double x_max) {
  std::string s;
  s += "unset object\nunset label\nunset logscale\nset autoscale\nset size noratio\n";
  s += "set title " + quoted(p.title) + "\n";
  s += "set xlabel " + quoted(p.xlabel) + "\n";
  s += "set ylabel " + quoted(p.ylabel) + "\n";
  // a top view keeps its legend beside it, off the tracks (the square plot leaves room on a wide figure); so
  // does a panel of many series, in one column in the right margin (draw widens it), not over the lines
  s += !key                ? "unset key\n"
       : xy                ? "set key outside right top box\n"
       : crowded(p)        ? "set key outside right top vertical maxcols 1 spacing 0.85 font ',9' box\n"
                           : "set key top right opaque box\n";
  if (p.log_y) s += "set logscale y\n";
  char buf[256];
  if (xy) {
    // equal scale in a square window around the tracks (at least 2 m wide), so a short or straight drive is
    // not drawn as a sliver
    double lo[2] = {INFINITY, INFINITY}, hi[2] = {-INFINITY, -INFINITY};
    for (const Series& ser : p.series)
      for (std::size_t i = 0; i < std::min(ser.x.size(), ser.y.size()); ++i) {
        if (!(std::isfinite(ser.x[i]) && std::isfinite(ser.y[i]))) continue;
        lo[0] = std::min(lo[0], ser.x[i]);
        hi[0] = std::max(hi[0], ser.x[i]);
        lo[1] = std::min(lo[1], ser.y[i]);
        hi[1] = std::max(hi[1], ser.y[i]);
      }
    s += "set size ratio -1\n";
    if (lo[0] <= hi[0]) {
      const double half = 0.55 * std::max({hi[0] - lo[0], hi[1] - lo[1], 2.0});
      const double cx = 0.5 * (lo[0] + hi[0]), cy = 0.5 * (lo[1] + hi[1]);
      std::snprintf(buf, sizeof(buf), "set xrange [%.10g:%.10g]\nset yrange [%.10g:%.10g]\n", cx - half, cx + half,
                    cy - half, cy + half);
      s += buf;
    }
  }
  if (p.xtics.empty()) {
    s += "set xtics autofreq\n";
  } else {
    s += "set xtics (";
    for (std::size_t i = 0; i < p.xtics.size(); ++i) {
      std::snprintf(buf, sizeof(buf), "%s%s %.10g", i ? ", " : "", quoted(p.xtics[i].second).c_str(), p.xtics[i].first);
      s += buf;
    }
    s += ")\n";
  }
  // error bars at the ends of the range get a margin, so they are not cut in half
  const bool bars = std::any_of(p.series.begin(), p.series.end(), [](const Series& ser) { return !ser.y_low.empty(); });
  if (x_min < x_max && !xy) {
    const double margin = bars ? 0.05 * (x_max - x_min) : 0.0;
    std::snprintf(buf, sizeof(buf), "set xrange [%.10g:%.10g]\n", x_min - margin, x_max + margin);
    s += buf;
  }
  // shaded stretches behind the lines
  int object = 1;
  for (const Interval& iv : p.shaded) {
    if (!(std::isfinite(iv.begin) && std::isfinite(iv.end) && iv.end > iv.begin)) continue;
    std::snprintf(buf, sizeof(buf),
                  "set object %d rect from %.10g, graph 0 to %.10g, graph 1 behind fillcolor rgb '#f2d0d0' "
                  "fillstyle solid 1.0 noborder\n",
                  object++, iv.begin, iv.end);
    s += buf;
  }
  if (!any_point) {
    s += "unset logscale\nset label 1 'no data' at graph 0.5, graph 0.5 center\nunset key\n";
    s += "plot [0:1] [0:1] -1 notitle\n";
    return s;
  }
  s += "plot ";
  for (std::size_t i = 0, index = 0; i < p.series.size(); ++i) {
    const Series& ser = p.series[i];
    if (!has_point(p, ser)) continue;
    const std::string color = ser.color.empty() ? palette_color(i) : ser.color;
    if (index > 0) s += ", \\\n     ";
    const std::string style = !ser.y_low.empty() ? " using 1:2:3:4 with yerrorlines lw 2 pt 7 ps 0.6"
                              : ser.points      ? " using 1:2 with linespoints lw 2 pt 7 ps 0.6"
                                                : " using 1:2 with lines lw 2";
    // past the palette's 8 colours the lines repeat them dashed, so that no two series look alike
    const std::string dash = i >= 8 ? " dt " + std::to_string(2 + (i / 8 - 1) % 4) : "";
    s += quoted(data_file) + " index " + std::to_string(index++) + style + dash + " lc rgb " + quoted(color) +
         " title " + quoted(ser.name);
  }
  return s + "\n";
}

// runs gnuplot on @p script inside @p dir; throws PlotError with gnuplot's messages
void run_gnuplot(const std::string& program, const TempDir& dir, const std::string& script) {
  const fs::path script_file = dir.path() / "plot.gp", log_file = dir.path() / "gnuplot.log";
  io::write_file(script_file, script);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, STDOUT_FILENO, log_file.c_str(), O_WRONLY | O_CREAT | O_TRUNC, 0644);
  posix_spawn_file_actions_adddup2(&actions, STDOUT_FILENO, STDERR_FILENO);
  posix_spawn_file_actions_addopen(&actions, STDIN_FILENO, "/dev/null", O_RDONLY, 0);
  std::string arg0 = program, arg1 = script_file.string();
  char* argv[] = {arg0.data(), arg1.data(), nullptr};
  pid_t pid = 0;
  const int rc = posix_spawnp(&pid, program.c_str(), &actions, nullptr, argv, environ);
  posix_spawn_file_actions_destroy(&actions);
  if (rc != 0)
    throw PlotError("cannot run '" + program + "' (" + std::strerror(rc) +
                    "): plots need gnuplot; install the Debian package gnuplot-nox");
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0)
    if (errno != EINTR) throw PlotError("waiting for gnuplot: " + std::string(std::strerror(errno)));
  if (WIFEXITED(status) && WEXITSTATUS(status) == 0) return;
  std::ifstream in(log_file);
  std::stringstream log;
  log << in.rdbuf();
  if (WIFEXITED(status) && WEXITSTATUS(status) == 127)
    throw PlotError("cannot run '" + program + "': plots need gnuplot; install the Debian package gnuplot-nox");
  throw PlotError("gnuplot failed (" +
                  (WIFEXITED(status) ? "exit " + std::to_string(WEXITSTATUS(status))
                                     : "signal " + std::to_string(WTERMSIG(status))) +
                  "): " + log.str());
}

std::string terminal(const PlotOptions& o, const fs::path& out) {
  if (o.width < 64 || o.height < 64 || o.width > 8192 || o.height > 8192)
    throw PlotError("plot size " + std::to_string(o.width) + "x" + std::to_string(o.height) +
                    " is outside 64..8192 px");
  return "set terminal pngcairo size " + std::to_string(o.width) + "," + std::to_string(o.height) + " font " +
         quoted(o.font) + " noenhanced\nset output " + quoted(out.string()) +
         "\nset grid xtics ytics linetype 1 linecolor rgb '#dcdcdc' linewidth 1\n"
         "set border lc rgb '#404040'\nset tics nomirror\n";
}

// draws @p panels (one, or rows of a multiplot) and copies the PNG to @p png
void draw(const fs::path& png, const std::vector<Panel>& panels, const PlotOptions& o, bool xy) {
  for (const Panel& p : panels) check_panel(p, png.string().c_str());
  TempDir dir(fs::absolute(png).parent_path());
  const fs::path out = dir.path() / "figure.png";
  // data files first, and the x range all rows share
  std::vector<bool> any(panels.size());
  double x_min = std::numeric_limits<double>::infinity(), x_max = -x_min;
  for (std::size_t k = 0; k < panels.size(); ++k) {
    bool a = false;
    io::write_file(dir.path() / ("panel_" + std::to_string(k) + ".dat"), panel_data(panels[k], &a, &x_min, &x_max));
    any[k] = a;
  }
  std::string script = terminal(o, out);
  const bool multi = panels.size() > 1;
  if (multi) {
    // rows with the same margins, so their x axes line up
    if (o.columns < 1 || o.columns > 16)
      throw PlotError(png.string() + ": columns " + std::to_string(o.columns) + " is outside 1..16");
    const std::size_t columns = static_cast<std::size_t>(o.columns);
    const std::size_t rows = (panels.size() + columns - 1) / columns;
    script += "set multiplot layout " + std::to_string(rows) + "," + std::to_string(std::min(columns, panels.size())) +
              " rowsfirst title " + quoted(o.title) + "\n";
    // the right margin holds the first panel's legend when it is crowded
    script += std::string("set lmargin 11\nset rmargin ") + (!xy && crowded(panels[0]) ? "24" : "3") + "\n";
  }
  for (std::size_t k = 0; k < panels.size(); ++k) {
    Panel p = panels[k];
    if (!multi && p.title.empty()) p.title = o.title;
    script += panel_script(p, (dir.path() / ("panel_" + std::to_string(k) + ".dat")).string(), any[k], k == 0, xy,
                           multi ? x_min : 0.0, multi ? x_max : 0.0);
  }
  if (multi) script += "unset multiplot\n";
  script += "set output\n";
  run_gnuplot(o.gnuplot, dir, script);

  // the finished PNG, copied to the target only now
  std::ifstream in(out, std::ios::binary);
  std::stringstream bytes;
  bytes << in.rdbuf();
  const std::string data = bytes.str();
  if (data.size() < 8 || data.compare(0, 8, "\x89PNG\r\n\x1a\n", 8) != 0)
    throw PlotError("gnuplot wrote no PNG for " + png.string());
  io::write_file(png, data);
}

}  // namespace

std::string palette_color(std::size_t i) {
  // Okabe & Ito's colour-blind-safe palette, black last
  static const char* kColors[] = {"#0072B2", "#D55E00", "#009E73", "#CC79A7", "#E69F00", "#56B4E9", "#F0E442",
                                  "#000000"};
  return kColors[i % (sizeof(kColors) / sizeof(kColors[0]))];
}

void plot_lines(const fs::path& png, const Panel& panel, const PlotOptions& options) {
  draw(png, {panel}, options, false);
}

void plot_panels(const fs::path& png, const std::vector<Panel>& panels, const PlotOptions& options) {
  if (panels.empty()) throw PlotError(png.string() + ": no panels to plot");
  draw(png, panels, options, false);
}

void plot_xy(const fs::path& png, const Panel& panel, const PlotOptions& options) {
  draw(png, {panel}, options, true);
}

}  // namespace kf::reports
