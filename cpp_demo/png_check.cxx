// Checks a side-by-side demo PNG (layout.h): both halves show a surface, i.e. each half
// has enough pixels that differ from its background (its bottom-left pixel), outside
// the captions, the inset and the legend strip; and, as both halves use the same
// camera, their silhouettes overlap (intersection over union of the two masks at least
// MIN_OVERLAP). With --colorbar, the legend's colour bar must show the distance colour
// map (its first and last colours and a ramp between); with --inset, each half's inset
// must have its white frame and show a surface.
//   btvol_png_check IMAGE.png [--colorbar] [--inset] [MIN_FRACTION (default 0.02)
//                   [MIN_OVERLAP (default 0.9)]]
#include "layout.h"

#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <set>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  std::vector<std::string> numbers;
  std::string path;
  bool wantBar = false, wantInset = false;
  for (int i = 1; i < argc; i++) {
    const std::string a = argv[i];
    if (a == "--colorbar") wantBar = true;
    else if (a == "--inset") wantInset = true;
    else if (path.empty()) path = a;
    else numbers.push_back(a);
  }
  if (path.empty()) {
    std::fprintf(stderr, "usage: %s IMAGE.png [--colorbar] [--inset] [MIN_FRACTION [MIN_OVERLAP]]\n", argv[0]);
    return 2;
  }
  const double minFraction = numbers.size() > 0 ? std::atof(numbers[0].c_str()) : 0.02;
  const double minOverlap = numbers.size() > 1 ? std::atof(numbers[1].c_str()) : 0.9;
  vtkNew<vtkPNGReader> reader;
  if (!reader->CanReadFile(path.c_str())) {
    std::fprintf(stderr, "%s: not a readable PNG\n", path.c_str());
    return 1;
  }
  reader->SetFileName(path.c_str());
  reader->Update();
  vtkImageData* img = reader->GetOutput();
  int d[3];
  img->GetDimensions(d);
  const int comps = img->GetNumberOfScalarComponents();
  // The halves' height h: the window is 2w x (h + LegendHeight(h)).
  int h = d[1];
  while (h > 0 && h + layout::LegendHeight(h) != d[1]) h--;
  if (d[0] < 32 || h < 16 || d[0] % 2 != 0 || comps < 3 || img->GetScalarType() != VTK_UNSIGNED_CHAR) {
    std::fprintf(stderr, "%s: unexpected image %dx%d with %d components\n", path.c_str(), d[0], d[1], comps);
    return 1;
  }
  const int w = d[0] / 2, H = d[1];
  const auto* px = static_cast<const unsigned char*>(img->GetScalarPointer());
  // (x, y) with y from the top row (VTK's rows go bottom-up).
  auto at = [&](int x, int y, int c) { return int(px[(size_t(H - 1 - y) * d[0] + x) * comps + c]); };
  auto differs = [&](int x, int y, int bx, int by, int by_more) {
    int diff = 0;
    for (int c = 0; c < 3; c++) diff = std::max(diff, std::abs(at(x, y, c) - at(bx, by, c)));
    return diff > by_more;
  };
  bool ok = true;

  // The surfaces, outside the captions (top fifth) and the insets.
  std::vector<char> mask[2];
  for (int side = 0; side < 2; side++) {
    const int x0 = side * w;
    const layout::Rect inset = layout::Inset(w, h, side);
    size_t fg = 0, total = 0;
    mask[side].assign(size_t(w) * h, 0);
    for (int y = h / 5; y < h; y++)
      for (int x = x0; x < x0 + w; x++) {
        if (inset.Contains(x, y)) continue;
        const bool f = differs(x, y, x0, h - 1, 24);
        mask[side][size_t(y) * w + (x - x0)] = f;
        fg += f;
        total++;
      }
    const double f = double(fg) / double(total);
    std::printf("%s half: %zu of %zu pixels show the surface (%.1f%%)\n", side ? "right (BT)" : "left (MC)", fg,
                total, 100 * f);
    ok = ok && f >= minFraction;
  }
  size_t both = 0, either = 0;
  for (size_t i = 0; i < mask[0].size(); i++) {
    both += (mask[0][i] && mask[1][i]) ? 1 : 0;
    either += (mask[0][i] || mask[1][i]) ? 1 : 0;
  }
  const double iou = either ? double(both) / double(either) : 0.0;
  std::printf("silhouette overlap of the halves (same camera): %.3f\n", iou);
  ok = ok && iou >= minOverlap;

  if (wantBar) {
    // The bar holds the map's first and last colours, and a ramp of many between.
    const std::vector<float> table = layout::ColorTable();
    auto near = [&](int x, int y, int entry) {
      for (int c = 0; c < 3; c++)
        if (std::abs(at(x, y, c) - int(255 * table[size_t(3 * entry + c)] + 0.5)) > 6) return false;
      return true;
    };
    const layout::Rect b = layout::ColorBar(w, h);
    size_t first = 0, last = 0;
    std::set<int> ramp;
    for (int y = b.y0; y < b.y1; y++)
      for (int x = b.x0; x < b.x1; x++) {
        first += near(x, y, 0);
        last += near(x, y, layout::kColors - 1);
        for (int e = 0; e < layout::kColors; e += 8)
          if (near(x, y, e)) ramp.insert(e);
      }
    const bool barOk = first >= 50 && last >= 50 && ramp.size() >= 24;
    std::printf("colour bar: %zu pixels of its first colour, %zu of its last, %zu of 32 ramp colours: %s\n", first,
                last, ramp.size(), barOk ? "present" : "MISSING");
    ok = ok && barOk;
  }
  if (wantInset) {
    for (int side = 0; side < 2; side++) {
      const layout::Rect r = layout::Inset(w, h, side);
      size_t white = 0, edge = 0, fg = 0, inner = 0;
      for (int x = r.x0; x < r.x1; x++)
        for (int y : {r.y0, r.y1 - 1}) {
          edge++;
          white += at(x, y, 0) > 200 && at(x, y, 1) > 200 && at(x, y, 2) > 200;
        }
      for (int y = r.y0 + 4; y < r.y1 - 4; y++)
        for (int x = r.x0 + 4; x < r.x1 - 4; x++) {
          inner++;
          fg += differs(x, y, side * w, h - 1, 24);
        }
      const bool insetOk = white >= edge * 9 / 10 && fg >= inner / 5;
      std::printf("%s inset: frame %zu of %zu pixels white, %.1f%% of it shows a surface: %s\n",
                  side ? "BT" : "MC", white, edge, 100.0 * double(fg) / double(inner), insetOk ? "present" : "MISSING");
      ok = ok && insetOk;
    }
  }
  std::printf("%s\n", ok ? "both halves show the surface, seen by the same camera; the legend and insets as asked"
                         : "FAILED: a half shows no surface, the halves do not overlap, or a legend or inset is missing");
  return ok ? 0 : 1;
}
