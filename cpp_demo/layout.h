// Where btvol_demo puts things in its side-by-side image, and the colour map of its
// distance colouring: shared by the demo (which draws them) and btvol_png_check
// (which checks they are there).
//
// The window is 2w x (h + legend): the MC half (left) and the BT half (right), each
// w x h with its caption at the top left and a zoomed inset at the bottom right; below
// both, a legend strip with the shared colour bar, centred on the divide.
#ifndef BTVOL_DEMO_LAYOUT_H
#define BTVOL_DEMO_LAYOUT_H

#include <algorithm>
#include <array>
#include <vector>

namespace layout {

/// A pixel rectangle [x0, x1) x [y0, y1) of the window, y from the top row.
struct Rect {
  int x0, y0, x1, y1;
  bool Contains(int x, int y) const { return x >= x0 && x < x1 && y >= y0 && y < y1; }
};

/// Height of the legend strip under the halves.
inline int LegendHeight(int h) { return std::max(80, h / 7); }

/// The colour bar's box (bar and labels) in the legend strip, centred on the divide
/// between the halves, under the title's line.
inline Rect ColorBar(int w, int h) {
  const int lh = LegendHeight(h);
  return {w - w / 2, h + lh / 3, w + w / 2, h + lh - 2};
}

/// The zoomed inset of half `side` (0: MC, 1: BT), frame included.
inline Rect Inset(int w, int h, int side) {
  const int iw = (3 * w) / 8, ih = (3 * h) / 8, margin = 10;
  const int x1 = side * w + w - margin, y1 = h - margin;
  return {x1 - iw, y1 - ih, x1, y1};
}

/// Entries of the distance colour map.
constexpr int kColors = 256;

/// Stops of the distance colour map, from 0 to the top of the scale: a light neutral
/// where a surface is right (so its shading reads), through yellow and orange to dark
/// red where it is furthest off.
constexpr std::array<std::array<float, 3>, 5> kStops{{{0.90f, 0.92f, 0.95f},
                                                      {0.99f, 0.90f, 0.45f},
                                                      {0.99f, 0.62f, 0.22f},
                                                      {0.88f, 0.28f, 0.12f},
                                                      {0.62f, 0.04f, 0.12f}}};

/// The map's kColors RGB entries (x3 floats), linear between evenly spread stops, as
/// btvol's ColorMap::from_stops makes them.
inline std::vector<float> ColorTable() {
  std::vector<float> t(3 * kColors);
  const double last = double(kStops.size() - 1);
  for (int i = 0; i < kColors; i++) {
    const double s = double(i) / double(kColors - 1) * last;
    const size_t k = std::min(size_t(s), kStops.size() - 2);
    const double f = s - double(k);
    for (int c = 0; c < 3; c++)
      t[size_t(3 * i + c)] = float((1 - f) * kStops[k][size_t(c)] + f * kStops[k + 1][size_t(c)]);
  }
  return t;
}

}  // namespace layout

#endif  // BTVOL_DEMO_LAYOUT_H
