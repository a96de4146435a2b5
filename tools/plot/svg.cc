#include "tools/plot/svg.h"

#include <algorithm>
#include <cmath>
#include <cstdio>

namespace kinematch::tools::svg {

std::string Escape(const std::string& text) {
  std::string out;
  out.reserve(text.size());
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
      case '\'':
        out += "&apos;";
        break;
      default:
        // Control characters are not allowed in XML 1.0.
        if (static_cast<unsigned char>(c) >= 0x20 || c == '\t' || c == '\n') {
          out += c;
        }
    }
  }
  return out;
}

std::string Num(double v, int decimals) {
  if (!std::isfinite(v)) return "0";
  char buf[64];
  std::snprintf(buf, sizeof(buf), "%.*f", decimals, v);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (!s.empty() && s.back() == '0') s.pop_back();
    if (!s.empty() && s.back() == '.') s.pop_back();
  }
  if (s == "-0") s = "0";
  return s;
}

std::string Attr(const std::string& name, const std::string& value) {
  return " " + name + "=\"" + Escape(value) + "\"";
}

std::string Attr(const std::string& name, double value) {
  return " " + name + "=\"" + Num(value) + "\"";
}

std::string Rgb(double r, double g, double b) {
  auto c = [](double v) {
    return static_cast<int>(std::lround(255 * std::clamp(v, 0.0, 1.0)));
  };
  char buf[8];
  std::snprintf(buf, sizeof(buf), "#%02x%02x%02x", c(r), c(g), c(b));
  return buf;
}

const char* Palette(int i) {
  static const char* kColors[] = {"#4e79a7", "#f28e2b", "#e15759", "#76b7b2",
                                  "#59a14f", "#edc948", "#b07aa1", "#ff9da7",
                                  "#9c755f", "#bab0ac"};
  return kColors[((i % 10) + 10) % 10];
}

Document::Document(double width, double height)
    : width_(width), height_(height) {}

void Document::Raw(const std::string& markup) { body_ += markup; }

void Document::Rect(double x, double y, double w, double h,
                    const std::string& attrs, const std::string& title) {
  body_ += "<rect x=\"" + Num(x) + "\" y=\"" + Num(y) + "\" width=\"" +
           Num(std::max(0.0, w)) + "\" height=\"" + Num(std::max(0.0, h)) +
           "\"" + attrs;
  if (title.empty()) {
    body_ += "/>\n";
  } else {
    body_ += "><title>" + Escape(title) + "</title></rect>\n";
  }
}

void Document::Line(double x1, double y1, double x2, double y2,
                    const std::string& attrs) {
  body_ += "<line x1=\"" + Num(x1) + "\" y1=\"" + Num(y1) + "\" x2=\"" +
           Num(x2) + "\" y2=\"" + Num(y2) + "\"" + attrs + "/>\n";
}

void Document::Polyline(const Points& points, const std::string& attrs) {
  body_ += "<polyline points=\"";
  for (size_t i = 0; i < points.size(); ++i) {
    if (i > 0) body_ += ' ';
    body_ += Num(points[i].first) + "," + Num(points[i].second);
  }
  body_ += "\"" + attrs + "/>\n";
}

void Document::Circle(double cx, double cy, double r, const std::string& attrs,
                      const std::string& title) {
  body_ += "<circle cx=\"" + Num(cx) + "\" cy=\"" + Num(cy) + "\" r=\"" +
           Num(r) + "\"" + attrs;
  if (title.empty()) {
    body_ += "/>\n";
  } else {
    body_ += "><title>" + Escape(title) + "</title></circle>\n";
  }
}

void Document::Text(double x, double y, const std::string& text,
                    const std::string& attrs) {
  body_ += "<text x=\"" + Num(x) + "\" y=\"" + Num(y) + "\"" + attrs + ">" +
           Escape(text) + "</text>\n";
}

void Document::Open(const std::string& tag, const std::string& attrs) {
  body_ += "<" + tag + attrs + ">\n";
}

void Document::Close(const std::string& tag) { body_ += "</" + tag + ">\n"; }

std::string Document::Finish() const {
  const std::string w = Num(width_), h = Num(height_);
  std::string out =
      "<?xml version=\"1.0\" encoding=\"UTF-8\"?>\n"
      "<svg xmlns=\"http://www.w3.org/2000/svg\" width=\"" +
      w + "\" height=\"" + h + "\" viewBox=\"0 0 " + w + " " + h +
      "\" font-family=\"Helvetica, Arial, sans-serif\" font-size=\"12\">\n"
      "<rect x=\"0\" y=\"0\" width=\"" +
      w + "\" height=\"" + h + "\" fill=\"#ffffff\"/>\n";
  out += body_;
  out += "</svg>\n";
  return out;
}

void CellBatch::Add(double x, double y, double w, double h,
                    const std::string& fill) {
  if (w <= 0 || h <= 0) return;
  std::string& d = paths_[fill];
  d += "M" + Num(x, 1) + " " + Num(y, 1) + "h" + Num(w, 1) + "v" + Num(h, 1) +
       "h-" + Num(w, 1) + "z";
}

void CellBatch::Emit(Document* doc, const std::string& attrs) const {
  for (const auto& [fill, d] : paths_) {
    doc->Raw("<path fill=\"" + fill + "\"" + attrs + " d=\"" + d + "\"/>\n");
  }
}

std::vector<double> NiceTicks(double lo, double hi, int target) {
  std::vector<double> ticks;
  if (!(hi > lo) || !std::isfinite(lo) || !std::isfinite(hi)) {
    ticks.push_back(lo);
    return ticks;
  }
  const double raw = (hi - lo) / std::max(1, target);
  const double mag = std::pow(10.0, std::floor(std::log10(raw)));
  double step = mag;
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0}) {
    step = m * mag;
    if (step >= raw) break;
  }
  const double first = std::ceil(lo / step - 1e-9) * step;
  for (double t = first; t <= hi + step * 1e-9; t += step) {
    ticks.push_back(std::abs(t) < step * 1e-9 ? 0.0 : t);
  }
  return ticks;
}

std::vector<double> LogTicks(double lo, double hi) {
  std::vector<double> ticks;
  if (!(lo > 0) || !(hi >= lo)) return ticks;
  const int d0 = static_cast<int>(std::floor(std::log10(lo) + 1e-9));
  const int d1 = static_cast<int>(std::ceil(std::log10(hi) - 1e-9));
  const bool fine = std::log10(hi) - std::log10(lo) <= 2.6;
  for (int d = d0; d <= d1; ++d) {
    for (double m :
         fine ? std::vector<double>{1, 2, 5} : std::vector<double>{1}) {
      const double t = m * std::pow(10.0, d);
      if (t >= lo * (1 - 1e-9) && t <= hi * (1 + 1e-9)) ticks.push_back(t);
    }
  }
  return ticks;
}

std::vector<double> LogMinorTicks(double lo, double hi) {
  std::vector<double> ticks;
  if (!(lo > 0) || !(hi >= lo)) return ticks;
  const int d0 = static_cast<int>(std::floor(std::log10(lo)));
  const int d1 = static_cast<int>(std::ceil(std::log10(hi)));
  for (int d = d0; d <= d1; ++d) {
    for (int m = 1; m <= 9; ++m) {
      const double t = m * std::pow(10.0, d);
      if (t >= lo && t <= hi) ticks.push_back(t);
    }
  }
  return ticks;
}

std::string TickLabel(double v) {
  const double a = std::abs(v);
  if (a == 0) return "0";
  if (a >= 1e6 && a < 1e12) {
    return Num(v / 1e6, a >= 1e7 ? 0 : 1) + "M";
  }
  if (a >= 1e4 && a < 1e6) return Num(v / 1e3, a >= 1e5 ? 0 : 1) + "k";
  if (a >= 1e-3 && a < 1e4) return Num(v, a >= 100 ? 0 : (a >= 1 ? 2 : 4));
  char buf[32];
  std::snprintf(buf, sizeof(buf), "%.3g", v);
  return buf;
}

}  // namespace kinematch::tools::svg
