// The C++ wrapper btvol.hpp: RAII handles (move-only), methods over the whole pipeline
// (.btv files and the GPU renderer included), and btvol::Error (status + message) on
// failure. BTVOL_TEST_NO_GPU=1 leaves the GPU out; without an adapter the GPU part is
// skipped with a message, unless BTVOL_REQUIRE_GPU is set.
#include "btvol.hpp"

#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <optional>
#include <string>
#include <type_traits>

static int g_failures = 0;
#define CHECK(cond)                                                            \
  do {                                                                         \
    if (!(cond)) {                                                             \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__,    \
                   #cond);                                                     \
      g_failures++;                                                            \
    }                                                                          \
  } while (0)

// `expr` throws btvol::Error with status `want` and a non-empty message.
#define CHECK_THROWS(want, expr)                                             \
  do {                                                                         \
    bool thrown_ = false;                                                      \
    try {                                                                      \
      (void)(expr);                                                            \
    } catch (const btvol::Error& e) {                                          \
      thrown_ = true;                                                          \
      CHECK(e.status() == (want));                                           \
      CHECK(!e.message().empty());                                             \
      CHECK(std::string(e.what()).find(btv_status_name(want)) == 0);         \
    }                                                                          \
    CHECK(thrown_);                                                            \
  } while (0)

// Move-only ownership.
static_assert(!std::is_copy_constructible_v<btvol::Volume>);
static_assert(!std::is_copy_assignable_v<btvol::BtVolume>);
static_assert(std::is_nothrow_move_constructible_v<btvol::Filter>);
static_assert(std::is_nothrow_move_assignable_v<btvol::Mesh>);
static_assert(std::is_base_of_v<std::runtime_error, btvol::Error>);
static_assert(!std::is_copy_constructible_v<btvol::GpuRenderer>);
static_assert(std::is_nothrow_move_constructible_v<btvol::GpuContext>);

// The GPU renderer against the CPU image of the same frame: the parity bound of the GPU
// tests (mean <= 1/255 per channel, depth within 1e-3 voxel where both hit) and the
// drawn tetrahedra equal to the CPU count.
static void check_gpu(const btvol::BtVolume& bt, const btv_camera& cam,
                      const std::vector<btv_iso_level>& levels, const btvol::Image& cpu,
                      double voxel) {
  if (std::getenv("BTVOL_TEST_NO_GPU")) {
    std::printf("GPU: skipped (BTVOL_TEST_NO_GPU is set)\n");
    return;
  }
  try {
    btvol::GpuContext ctx;
    btvol::GpuRenderer gpu(ctx, bt);
    auto img = gpu.render(cam, levels, nullptr, true);
    CHECK(img.rgba.size() == cpu.rgba.size() && img.depth.size() == cpu.depth.size());
    double diff = 0, worst_depth = 0;
    for (size_t i = 0; i < img.rgba.size(); i++)
      diff += std::abs(int(img.rgba[i]) - int(cpu.rgba[i]));
    for (size_t i = 0; i < img.depth.size(); i++)
      if (std::isfinite(img.depth[i]) && std::isfinite(cpu.depth[i]))
        worst_depth = std::max(worst_depth, double(std::fabs(img.depth[i] - cpu.depth[i])));
    const double mean = diff / double(img.rgba.size());
    CHECK(mean <= 1.0);
    CHECK(worst_depth <= 1e-3 * voxel);
    std::vector<double> isos;
    for (const auto& l : levels) isos.push_back(l.value);
    CHECK(gpu.drawn_tets() == bt.count_active_tets(isos));
    std::printf("GPU %s: mean diff %.4f/255, worst depth %.2e, %u tets drawn\n",
                ctx.adapter_name().c_str(), mean, worst_depth, gpu.drawn_tets());
  } catch (const btvol::Error& e) {
    const bool absent = e.status() == BTV_STATUS_NO_ADAPTER || e.status() == BTV_STATUS_UNSUPPORTED;
    if (absent && !std::getenv("BTVOL_REQUIRE_GPU")) {
      std::printf("GPU: skipped (%s)\n", e.what());
    } else {
      std::fprintf(stderr, "GPU: %s\n", e.what());
      g_failures++;
    }
  }
}

int main() {
  try {
    std::printf("btvol %s C++ wrapper test\n", btvol::version().c_str());
    const size_t n = 12;
    std::vector<double> s(n * n * n);
    for (size_t k = 0; k < n; k++)
      for (size_t j = 0; j < n; j++)
        for (size_t i = 0; i < n; i++)
          s[i + n * (j + n * k)] = std::hypot(i - 5.5, j - 5.5, k - 5.5);
    auto vol = btvol::Volume::from_samples(s, {n, n, n}, {0.5, 0.5, 0.5}, {-2.75, -2.75, -2.75});
    CHECK(vol.dims()[2] == n);
    CHECK(vol.range()[1] > 9.0);
    CHECK(vol.samples().size() == n * n * n);

    // The library's defaults make a filter as they are.
    const btv_defaults d = btvol::defaults();
    CHECK(d.kernel.kind == BTV_KERNEL_TYPE_PREFILTERED_BSPLINE && d.mesh_subdivisions == 0);
    CHECK(btvol::Filter(d.kernel).get() != nullptr);

    btvol::Filter cr(btvol::kernel(BTV_KERNEL_TYPE_CATMULL_ROM, 2));
    CHECK(cr.error().rms < 0.01);
    // Moves transfer ownership; the moved-from handle is empty.
    btvol::Filter moved = std::move(cr);
    CHECK(cr.get() == nullptr && moved.get() != nullptr);

    auto bt = btvol::BtVolume::convolve(vol, moved);
    CHECK(bt.info().refinement == 2);
    std::array<double, 3> g{};
    double v = bt.value_gradient({0.0, 0.0, 1.5}, g);  // world: 3 voxels from the centre
    CHECK(std::fabs(v - 3.0) < 0.02);
    CHECK(std::fabs(g[2] - 2.0) < 0.05);  // 1 per voxel = 2 per world unit
    CHECK(bt.count_active_tets({3.0}) > 0);

    auto cam = bt.camera_frame({-1, -1, -1}, {0, 0, 1}, false, 80, 60);
    const std::vector<btv_iso_level> levels{btvol::iso_level(3.0, {0.2f, 0.5f, 0.9f})};
    auto img = bt.render_cpu(cam, levels, nullptr, true);
    size_t hits = 0;
    for (float d : img.depth) hits += std::isfinite(d) ? 1 : 0;
    CHECK(hits > 100 && img.rgba.size() == 4 * 80 * 60);
    check_gpu(bt, cam, levels, img, 0.5);
    // The GPU renderer shares its volume's storage (its first frame uploads the cubes):
    // the volume may be freed before that frame (ASan checks the reads in the sanitize
    // build).
    if (!std::getenv("BTVOL_TEST_NO_GPU")) {
      try {
        btvol::GpuContext ctx;
        std::optional<btvol::GpuRenderer> gpu;
        {
          auto gone = btvol::BtVolume::convolve(vol, moved);
          gpu.emplace(ctx, gone);
        }
        auto late = gpu->render(cam, levels, nullptr, true);
        double diff = 0;
        for (size_t i = 0; i < late.rgba.size(); i++)
          diff += std::abs(int(late.rgba[i]) - int(img.rgba[i]));
        CHECK(late.rgba.size() == img.rgba.size() && diff / double(img.rgba.size()) <= 1.0);
        CHECK(gpu->drawn_tets() == bt.count_active_tets({3.0}));
      } catch (const btvol::Error& e) {
        const bool absent =
            e.status() == BTV_STATUS_NO_ADAPTER || e.status() == BTV_STATUS_UNSUPPORTED;
        if (!absent || std::getenv("BTVOL_REQUIRE_GPU")) {
          std::fprintf(stderr, "GPU after its volume was freed: %s\n", e.what());
          g_failures++;
        }
      }
    }

    // Coloured by a scalar at each hit: a one-entry table in the level's colour is the
    // plain image; a two-entry table splits the surface at z = 0; a throw comes back.
    {
      const std::vector<float> same{0.2f, 0.5f, 0.9f}, split{0.9f, 0.1f, 0.1f, 0.1f, 0.1f, 0.9f};
      size_t asked = 0;
      auto z = [&asked](const double* p, size_t count, double* v) {
        for (size_t i = 0; i < count; i++) v[i] = p[3 * i + 2];
        asked += count;
      };
      auto one = bt.render_cpu_colored(cam, levels, same, {0.0, 1.0}, z, nullptr, true);
      CHECK(one.rgba == img.rgba && one.depth == img.depth);
      CHECK(asked == hits);
      auto two = bt.render_cpu_colored(cam, levels, split, {-1.0, 1.0}, z);
      size_t red = 0, blue = 0;
      for (size_t i = 0; i < two.rgba.size(); i += 4) {
        red += two.rgba[i] > 2 * two.rgba[i + 2] ? 1 : 0;
        blue += two.rgba[i + 2] > 2 * two.rgba[i] && two.rgba[i] < 200 ? 1 : 0;
      }
      CHECK(red > hits / 10 && blue > hits / 10);
      bool rethrown = false;
      try {
        bt.render_cpu_colored(cam, levels, split, {-1.0, 1.0},
                              [](const double*, size_t, double*) { throw std::runtime_error("no scalar"); });
      } catch (const std::runtime_error& e) {
        rethrown = std::string(e.what()) == "no scalar";
      }
      CHECK(rethrown);
    }

    // On demand: the same image; the cache can be inspected and bounded.
    auto opts = btvol::convolve_options(BTV_BOUNDARY_CLAMP, BTV_METHOD_ON_DEMAND);
    auto lazy = btvol::BtVolume::convolve(vol, moved, opts);
    CHECK(lazy.cache_stats().made == 0);
    auto img2 = lazy.render_cpu(cam, levels, nullptr, true);
    CHECK(img2.rgba == img.rgba);
    CHECK(lazy.cache_stats().made > 0);
    // A volume given up (moved in): the same image, the Volume left empty.
    auto copy = btvol::Volume::from_samples(vol.samples(), vol.dims(), vol.spacing(), vol.origin());
    auto given = btvol::BtVolume::convolve(std::move(copy), moved, opts);
    CHECK(copy.get() == nullptr);
    CHECK(given.render_cpu(cam, levels, nullptr, true).rgba == img.rgba);
    lazy.set_cache_budget(size_t(1) << 28);
    bool threw = false;
    try {
      bt.set_cache_budget(size_t(1) << 28);  // a whole lattice has no cache
    } catch (const btvol::Error&) {
      threw = true;
    }
    CHECK(threw);

    // Progress: reported while a scope lives; returning false (or throwing) cancels
    // the call with Error(BTV_STATUS_CANCELLED); after the scope calls go on.
    {
      std::vector<double> seen;
      {
        btvol::ProgressScope scope([&](double f) {
          seen.push_back(f);
          return true;
        });
        auto again = btvol::BtVolume::convolve(vol, moved);
      }
      CHECK(!seen.empty() && seen.front() == 0.0 && seen.back() == 1.0);
      {
        btvol::ProgressScope scope([](double) { return false; });
        CHECK_THROWS(BTV_STATUS_CANCELLED, btvol::BtVolume::convolve(vol, moved));
        CHECK_THROWS(BTV_STATUS_CANCELLED, btvol::Mesh::extract(bt, 3.0));
      }
      {
        btvol::ProgressScope scope([](double) -> bool { throw std::runtime_error("stop"); });
        CHECK_THROWS(BTV_STATUS_CANCELLED, btvol::Mesh::extract(bt, 3.0));
      }
      CHECK(btvol::Mesh::extract(bt, 3.0).triangle_count() > 0);
    }

    // Volume files: NRRD written here, read back through btv_volume_read.
    {
      const std::string path = "/tmp/btvol-wrapper-read-" + std::to_string(::getpid()) + ".nrrd";
      {
        std::FILE* f = std::fopen(path.c_str(), "wb");
        const char head[] =
            "NRRD0004\ntype: uint8\ndimension: 3\nsizes: 3 2 2\n"
            "space directions: (-2,0,0) (0,1,0) (0,0,1)\nspace origin: (4,0,0)\n"
            "encoding: raw\n\n";
        const unsigned char data[12] = {0, 1, 2, 3, 4, 5, 6, 7, 8, 9, 10, 11};
        std::fwrite(head, 1, sizeof head - 1, f);
        std::fwrite(data, 1, sizeof data, f);
        std::fclose(f);
      }
      auto read = btvol::Volume::read(path);
      CHECK((read.dims() == std::array<size_t, 3>{3, 2, 2}));
      // x was flipped: the first sample btvol holds is the file's last along x.
      CHECK(read.samples()[0] == 2.0f);
      // Sample 0 is the file's x = 2, at world 4 - 2 * 2 = 0.
      CHECK((read.origin() == std::array<double, 3>{0.0, 0.0, 0.0}));
      CHECK((read.spacing() == std::array<double, 3>{2.0, 1.0, 1.0}));
      CHECK((read.direction() == std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}));
      // A rotation (about z by 90 degrees, y mirrored) goes through convolve into the
      // BT Volume; a sheared matrix throws and changes nothing.
      const std::array<double, 9> mirror{0, 1, 0, 1, 0, 0, 0, 0, 1};
      read.set_direction(mirror);
      CHECK(read.direction() == mirror);
      CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT,
                   read.set_direction({1, 0.5, 0, 0, 1, 0, 0, 0, 1}));
      CHECK(read.direction() == mirror);
      auto rbt = btvol::BtVolume::convolve(read, btvol::Filter(btvol::kernel(BTV_KERNEL_TYPE_TENT)));
      CHECK(rbt.direction() == mirror);
      std::remove(path.c_str());
      CHECK_THROWS(BTV_STATUS_IO, btvol::Volume::read(path));
    }

    // A samples .btv: the same field, on demand.
    {
      const std::string spath = "btvol_wrapper_samples.btv";
      btvol::save_samples(vol, moved, spath);
      auto sbt = btvol::BtVolume::load(spath);
      std::remove(spath.c_str());
      CHECK(sbt.value({0.0, 0.0, 1.5}) == btvol::BtVolume::convolve(vol, moved).value({0.0, 0.0, 1.5}));
      CHECK_THROWS(BTV_STATUS_IO, btvol::save_samples(vol, moved, "no/such/folder/x.btv"));
    }

    // A .btv round trip gives the same field; a missing file throws IO.
    const std::string path = "btvol_wrapper_test.btv";
    bt.save(path);
    auto loaded = btvol::BtVolume::load(path);
    std::remove(path.c_str());
    CHECK(loaded.info().refinement == 2);
    CHECK(loaded.value({0.0, 0.0, 1.5}) == v);
    CHECK_THROWS(BTV_STATUS_IO, btvol::BtVolume::load("no/such/folder/x.btv"));
    CHECK_THROWS(BTV_STATUS_IO, bt.save("no/such/folder/x.btv"));

    auto mesh = btvol::Mesh::extract(bt, 3.0);
    CHECK(mesh.triangle_count() > 100);
    // A lowered memory limit refuses the same mesh; 0 restores the default.
    btvol::set_memory_limit(4096);
    CHECK(btvol::memory_limit() == 4096);
    CHECK_THROWS(BTV_STATUS_TOO_LARGE, btvol::Mesh::extract(bt, 3.0));
    btvol::set_memory_limit(0);
    CHECK(btvol::memory_limit() > 4096);
    CHECK(mesh.positions().size() == 3 * mesh.vertex_count());
    CHECK(mesh.normals().size() == 3 * mesh.vertex_count());
    CHECK(mesh.triangles().size() == 3 * mesh.triangle_count());
    const btv_bt_info bi = bt.info();
    const size_t mid = bi.cubes[0] / 2;
    auto left = btvol::Mesh::extract_box(bt, 3.0, {0, 0, 0}, {mid, bi.cubes[1], bi.cubes[2]});
    auto right = btvol::Mesh::extract_box(bt, 3.0, {mid, 0, 0}, {bi.cubes[0], bi.cubes[1], bi.cubes[2]});
    CHECK(left.triangle_count() + right.triangle_count() == mesh.triangle_count());
    // The default mesh is the error-driven one at the default tolerance; finer is larger.
    CHECK(btvol::Mesh::extract_tolerance(bt, 3.0, btvol::defaults().mesh_tolerance).triangle_count() == mesh.triangle_count());
    CHECK(btvol::Mesh::extract_tolerance(bt, 3.0, btvol::defaults().mesh_tolerance / 4).triangle_count() > mesh.triangle_count());
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, btvol::Mesh::extract_tolerance(bt, 3.0, -1.0));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT,
                 btvol::Mesh::extract_box(bt, 3.0, {0, 0, 0}, {bi.cubes[0] + 1, 1, 1}));
    std::vector<double> nor;
    auto pts = mesh.sample(bt, 3.0, 50, 1, &nor);
    CHECK(pts.size() == 150 && nor.size() == 150);
    CHECK(std::fabs(bt.value({pts[0], pts[1], pts[2]}) - 3.0) < 1e-4);

    // Callables as a custom kernel and as a fitted function.
    auto tent = [](double x, double y, double z) {
      auto t = [](double a) { return std::fabs(a) < 1 ? 1 - std::fabs(a) : 0.0; };
      return t(x) * t(y) * t(z);
    };
    auto custom = btvol::Filter::custom(tent, 1);
    CHECK(custom.error().peak > 0.5 && custom.error().peak <= 1.0);
    auto plane = btvol::BtVolume::fit([](double x, double, double) { return 3 * x; }, {3, 3, 3});
    CHECK(std::fabs(plane.value({1.25, 1.0, 1.0}) - 3.75) < 1e-4);
    auto synth = btvol::Volume::synthetic(BTV_SYNTHETIC_MARSCHNER_LOBB, 8);
    CHECK(synth.dims()[0] == 8);

    // Errors become btvol::Error with the C status.
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, btvol::Volume::synthetic(BTV_SYNTHETIC_BUCKY, 1));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, btvol::Mesh::extract(bt, std::nan(""), 0));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT,
                 btvol::Volume::from_samples(std::vector<float>{1, 2, 3}, {2, 2, 1}));
    CHECK_THROWS(BTV_STATUS_NULL_POINTER,
                 btvol::Volume::from_buffer(BTV_DTYPE_U8, nullptr, 8, 2, 2, 2));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT,
                 btvol::Filter(btvol::kernel(static_cast<btv_kernel_type>(42))));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, bt.value({0.0, std::nan(""), 0.0}));
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, bt.camera_frame({0, 0, 1}, {0, 0, 1}, false, 8, 8));
    // A throwing callable becomes NaN inside btvol, then INVALID_ARGUMENT.
    auto thrower = [](double, double, double) -> double { throw std::runtime_error("no"); };
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT, btvol::BtVolume::fit(thrower, {2, 2, 2}));
    // A moved-from handle is NULL to the C API.
    btvol::Mesh gone = std::move(mesh);
    CHECK_THROWS(BTV_STATUS_NULL_POINTER, mesh.vertex_count());
    CHECK(gone.vertex_count() > 0);
    CHECK_THROWS(BTV_STATUS_INVALID_ARGUMENT,
                 btvol::Mesh::extract(bt, 1e9).sample(bt, 1e9, 10));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "unexpected exception: %s\n", e.what());
    return EXIT_FAILURE;
  }
  std::printf("%d failed\n", g_failures);
  return g_failures == 0 ? EXIT_SUCCESS : EXIT_FAILURE;
}
