// Checks a side-by-side demo PNG: both halves show a surface, i.e. each half has enough
// pixels that differ from its background (its bottom-left pixel), below the label area;
// and, as both halves use the same camera, their silhouettes overlap (intersection over
// union of the two masks at least MIN_OVERLAP).
//   btvol_png_check IMAGE.png [MIN_FRACTION (default 0.02) [MIN_OVERLAP (default 0.9)]]
#include <vtkImageData.h>
#include <vtkNew.h>
#include <vtkPNGReader.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <string>
#include <vector>

int main(int argc, char** argv) {
  if (argc < 2) {
    std::fprintf(stderr, "usage: %s IMAGE.png [MIN_FRACTION [MIN_OVERLAP]]\n", argv[0]);
    return 2;
  }
  const double minFraction = argc > 2 ? std::atof(argv[2]) : 0.02;
  const double minOverlap = argc > 3 ? std::atof(argv[3]) : 0.9;
  vtkNew<vtkPNGReader> reader;
  if (!reader->CanReadFile(argv[1])) {
    std::fprintf(stderr, "%s: not a readable PNG\n", argv[1]);
    return 1;
  }
  reader->SetFileName(argv[1]);
  reader->Update();
  vtkImageData* img = reader->GetOutput();
  int d[3];
  img->GetDimensions(d);
  const int comps = img->GetNumberOfScalarComponents();
  if (d[0] < 32 || d[1] < 16 || d[0] % 2 != 0 || comps < 3 || img->GetScalarType() != VTK_UNSIGNED_CHAR) {
    std::fprintf(stderr, "%s: unexpected image %dx%d with %d components\n", argv[1], d[0], d[1], comps);
    return 1;
  }
  const auto* px = static_cast<const unsigned char*>(img->GetScalarPointer());
  auto at = [&](int x, int y, int c) { return int(px[(size_t(y) * d[0] + x) * comps + c]); };
  const int half = d[0] / 2, top = d[1] - d[1] / 5;  // VTK rows go bottom-up; labels sit at the top
  bool ok = true;
  std::vector<char> mask[2];
  for (int side = 0; side < 2; side++) {
    const int x0 = side * half;
    size_t differ = 0, total = 0;
    mask[side].assign(size_t(half) * top, 0);
    for (int y = 0; y < top; y++)
      for (int x = x0; x < x0 + half; x++) {
        int diff = 0;
        for (int c = 0; c < 3; c++) diff = std::max(diff, std::abs(at(x, y, c) - at(x0, 0, c)));
        const bool fg = diff > 24;
        mask[side][size_t(y) * half + (x - x0)] = fg;
        differ += fg ? 1 : 0;
        total++;
      }
    const double f = double(differ) / double(total);
    std::printf("%s half: %zu of %zu pixels show the surface (%.1f%%)\n", side ? "right (BT)" : "left (MC)", differ,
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
  std::printf("%s\n", ok ? "both halves show the surface, seen by the same camera"
                         : "FAILED: a half shows no surface, or the halves do not overlap");
  return ok ? 0 : 1;
}
