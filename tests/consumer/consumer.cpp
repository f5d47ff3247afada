// The C++ wrapper from an installed btvol: the same mesh as consumer.c through
// btvol.hpp, and an error surfacing as btvol::Error with btvol's message.
#include <btvol.hpp>

#include <cmath>
#include <cstdio>
#include <cstring>

int main(int argc, char** argv) {
  if (argc > 1 && std::strcmp(argv[1], btv_version()) != 0) {
    std::fprintf(stderr, "consumer: linked btvol %s, expected %s\n", btv_version(), argv[1]);
    return 1;
  }
  const btv_defaults d = btvol::defaults();
  auto volume = btvol::Volume::synthetic(BTV_SYNTHETIC_BUCKY, 24);
  auto bt = btvol::BtVolume::convolve(volume, btvol::Filter(d.kernel));
  auto mesh = btvol::Mesh::extract(bt, 50.0);
  auto p = mesh.positions();
  double worst = 0.0;
  for (size_t i = 0; i < mesh.vertex_count(); i += 7)
    worst = std::fmax(worst, std::fabs(bt.value({p[3 * i], p[3 * i + 1], p[3 * i + 2]}) - 50.0));
  bool threw = false;
  try {
    btvol::Mesh::extract(bt, std::nan(""));
  } catch (const btvol::Error& e) {
    threw = std::strlen(e.what()) > 0;
  }
  std::printf("consumer (C++): %zu triangles, worst |f - iso| %.3g, NaN iso %s\n",
              mesh.triangle_count(), worst, threw ? "refused" : "NOT refused");
  return mesh.triangle_count() > 1000 && worst < 1e-3 && threw ? 0 : 1;
}
