#include "server/study/svg_plot.h"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <sstream>

namespace needlerl::server {
namespace {

// The plot area inside the document, in pixels.
struct Frame {
  double left = 70, top = 40, right = 0, bottom = 0;  // right/bottom set from the size
  double x_min = 0, x_max = 1, y_min = 0, y_max = 1;
  double X(double x) const { return left + (x - x_min) / (x_max - x_min) * (right - left); }
  double Y(double y) const {
    const double clipped = std::clamp(y, y_min, y_max);
    return bottom - (clipped - y_min) / (y_max - y_min) * (bottom - top);
  }
};

// A tick spacing of 1, 2 or 5 times a power of ten giving about `target` ticks over `range`.
double NiceStep(double range, int target) {
  const double raw = range / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double norm = raw / magnitude;
  return (norm < 1.5 ? 1 : norm < 3 ? 2 : norm < 7 ? 5 : 10) * magnitude;
}

std::string Number(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.1f", v);
  return buf;
}

std::string TickLabel(double v, bool steps) {
  char buf[32];
  if (steps && std::fabs(v) >= 1e6) {
    std::snprintf(buf, sizeof buf, "%gM", v / 1e6);
  } else if (steps && std::fabs(v) >= 1e3) {
    std::snprintf(buf, sizeof buf, "%gk", v / 1e3);
  } else {
    std::snprintf(buf, sizeof buf, "%g", std::fabs(v) < 1e-12 ? 0.0 : v);
  }
  return buf;
}

void Axes(std::ostringstream& svg, const Frame& f, const PlotOptions& o) {
  svg << "<g class=\"axes\" stroke=\"#444\" stroke-width=\"1\">\n";
  svg << "<line x1=\"" << Number(f.left) << "\" y1=\"" << Number(f.bottom) << "\" x2=\""
      << Number(f.right) << "\" y2=\"" << Number(f.bottom) << "\"/>\n";
  svg << "<line x1=\"" << Number(f.left) << "\" y1=\"" << Number(f.top) << "\" x2=\""
      << Number(f.left) << "\" y2=\"" << Number(f.bottom) << "\"/>\n";
  svg << "</g>\n<g class=\"ticks\" fill=\"#444\">\n";
  const double xs = NiceStep(f.x_max - f.x_min, 6);
  for (double x = std::ceil(f.x_min / xs) * xs; x <= f.x_max + 1e-9 * xs; x += xs) {
    svg << "<line x1=\"" << Number(f.X(x)) << "\" y1=\"" << Number(f.bottom) << "\" x2=\""
        << Number(f.X(x)) << "\" y2=\"" << Number(f.bottom + 5) << "\" stroke=\"#444\"/>\n";
    svg << "<text x=\"" << Number(f.X(x)) << "\" y=\"" << Number(f.bottom + 18)
        << "\" text-anchor=\"middle\">" << TickLabel(x, o.x_in_steps) << "</text>\n";
  }
  const double ys = NiceStep(f.y_max - f.y_min, 5);
  for (double y = std::ceil(f.y_min / ys) * ys; y <= f.y_max + 1e-9 * ys; y += ys) {
    svg << "<line x1=\"" << Number(f.left - 5) << "\" y1=\"" << Number(f.Y(y)) << "\" x2=\""
        << Number(f.right) << "\" y2=\"" << Number(f.Y(y)) << "\" stroke=\"#ddd\"/>\n";
    svg << "<text x=\"" << Number(f.left - 8) << "\" y=\"" << Number(f.Y(y) + 4)
        << "\" text-anchor=\"end\">" << TickLabel(y, false) << "</text>\n";
  }
  svg << "</g>\n";
  svg << "<text class=\"x-label\" x=\"" << Number((f.left + f.right) / 2) << "\" y=\""
      << Number(f.bottom + 38) << "\" text-anchor=\"middle\">" << XmlEscape(o.x_label)
      << "</text>\n";
  svg << "<text class=\"y-label\" transform=\"translate(18 " << Number((f.top + f.bottom) / 2)
      << ") rotate(-90)\" text-anchor=\"middle\">" << XmlEscape(o.y_label) << "</text>\n";
  svg << "<text class=\"title\" x=\"" << Number((f.left + f.right) / 2)
      << "\" y=\"22\" text-anchor=\"middle\" font-size=\"14\">" << XmlEscape(o.title)
      << "</text>\n";
}

// The frame's data ranges: x over every series, y from the options or the data.
Frame FrameFor(const PlotOptions& o, const std::vector<PlotSeries>& series) {
  Frame f;
  f.right = o.width - 200;
  f.bottom = o.height - 55;
  bool any = false;
  double top = 0;
  for (const PlotSeries& s : series) {
    for (double x : s.x) {
      f.x_min = any ? std::min(f.x_min, x) : x;
      f.x_max = any ? std::max(f.x_max, x) : x;
      any = true;
    }
    for (double y : s.y) top = std::max(top, y);
    for (double y : s.high) top = std::max(top, y);
  }
  if (!any || f.x_max <= f.x_min) f.x_max = f.x_min + 1;
  f.x_min = std::min(f.x_min, 0.0);
  f.y_min = o.y_min;
  f.y_max = o.y_max > o.y_min ? o.y_max : std::max(top * 1.05, o.y_min + 1);
  return f;
}

}  // namespace

std::string XmlEscape(const std::string& text) {
  std::string out;
  for (char c : text) {
    switch (c) {
      case '&':
        out += "&amp;";
        break;
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '"':
        out += "&quot;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

std::string RenderSvgPlot(const PlotOptions& o, const std::vector<PlotSeries>& series) {
  const Frame f = FrameFor(o, series);
  std::ostringstream svg;
  svg << "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" << o.width << "\" height=\""
      << o.height << "\" viewBox=\"0 0 " << o.width << " " << o.height
      << "\" font-family=\"sans-serif\" font-size=\"12\">\n";
  svg << "<title>" << XmlEscape(o.title) << "</title>\n";
  svg << "<rect width=\"100%\" height=\"100%\" fill=\"white\"/>\n";
  Axes(svg, f, o);
  // Bands first, so that every line stays visible: upper edge forward, lower edge back.
  for (const PlotSeries& s : series) {
    if (s.low.size() != s.x.size() || s.high.size() != s.x.size() || s.x.empty()) continue;
    svg << "<polygon class=\"band\" data-series=\"" << XmlEscape(s.label) << "\" fill=\""
        << XmlEscape(s.color) << "\" fill-opacity=\"0.18\" stroke=\"none\" points=\"";
    for (size_t i = 0; i < s.x.size(); ++i) {
      svg << Number(f.X(s.x[i])) << "," << Number(f.Y(s.high[i])) << " ";
    }
    for (size_t i = s.x.size(); i-- > 0;) {
      svg << Number(f.X(s.x[i])) << "," << Number(f.Y(s.low[i])) << (i ? " " : "");
    }
    svg << "\"/>\n";
  }
  for (const PlotSeries& s : series) {
    if (s.x.empty()) continue;
    svg << "<path class=\"series\" data-series=\"" << XmlEscape(s.label) << "\" fill=\"none\" "
        << "stroke=\"" << XmlEscape(s.color) << "\" stroke-width=\"2\""
        << (s.dashed ? " stroke-dasharray=\"6 4\"" : "") << " d=\"";
    for (size_t i = 0; i < s.x.size(); ++i) {
      svg << (i ? " L" : "M") << Number(f.X(s.x[i])) << " " << Number(f.Y(s.y[i]));
    }
    svg << "\"/>\n";
  }
  // The legend, right of the plot area.
  svg << "<g class=\"legend\">\n";
  double y = f.top + 10;
  for (const PlotSeries& s : series) {
    if (s.x.empty()) continue;
    svg << "<line x1=\"" << Number(f.right + 15) << "\" y1=\"" << Number(y) << "\" x2=\""
        << Number(f.right + 40) << "\" y2=\"" << Number(y) << "\" stroke=\"" << XmlEscape(s.color)
        << "\" stroke-width=\"2\"" << (s.dashed ? " stroke-dasharray=\"6 4\"" : "") << "/>\n";
    svg << "<text x=\"" << Number(f.right + 46) << "\" y=\"" << Number(y + 4) << "\">"
        << XmlEscape(s.label) << "</text>\n";
    y += 20;
  }
  svg << "</g>\n</svg>\n";
  return svg.str();
}

}  // namespace needlerl::server
