// A line chart as a standalone SVG document, written by hand (no plotting dependency): axes with
// ticks and labels, one <path class="series"> per series, one <polygon class="band"> per series
// that has a band (drawn beneath the lines, clipped to the y range), and a legend. For the study
// report's figures (server/study/study_export.h).
//
// The dashboard has a plotter of its own (web/js/chart_export.js), on purpose: it draws the chart
// the user is looking at (its zoom, the series shown, the wall-time axis, the line names as the
// page placed them) from the browser's chart state, which the daemon never has; this one draws a
// report's fixed figures from stored results where there is no browser (`needlerl report`,
// `needlerl export-study`). Neither can draw the other's input.
//
// Thread safety: pure functions.
#ifndef NEEDLERL_SERVER_SVG_PLOT_H_
#define NEEDLERL_SERVER_SVG_PLOT_H_

#include <string>
#include <vector>

namespace needlerl::server {

struct PlotSeries {
  std::string label;
  std::string color;              // any SVG colour, e.g. "#d62728"
  std::vector<double> x, y;       // the line, x ascending
  std::vector<double> low, high;  // the band at each x (both empty: no band)
  bool dashed = false;
};

struct PlotOptions {
  std::string title, x_label, y_label;
  // The y range; bands and lines are clipped to it. With y_max <= y_min, [0, the data's top].
  double y_min = 0, y_max = 1;
  bool x_in_steps = true;  // x tick labels as 50k, 1.5M
  int width = 720, height = 400;
};

std::string RenderSvgPlot(const PlotOptions& options, const std::vector<PlotSeries>& series);

// Text escaped for XML character data and attribute values.
std::string XmlEscape(const std::string& text);

}  // namespace needlerl::server

#endif  // NEEDLERL_SERVER_SVG_PLOT_H_
