// btvol: exact isosurface rendering with BT Volumes. Header-only C++17 wrapper of btvol.h.
//
// A thin RAII layer: each class owns one C handle (move-only), each method is one C
// call, and a failed call throws btvol::Error with its btv_status and message.
//
//   auto vol = btvol::Volume::synthetic(BTV_SYNTHETIC_BUCKY, 64);
//   auto filter = btvol::Filter(btvol::kernel(BTV_KERNEL_TYPE_CATMULL_ROM));
//   auto bt = btvol::BtVolume::convolve(vol, filter);
//   auto mesh = btvol::Mesh::extract(bt, 100.0);
//   std::vector<double> p = mesh.positions();
#ifndef BTVOL_HPP
#define BTVOL_HPP

#include "btvol.h"

#include <array>
#include <cstddef>
#include <cstdint>
#include <exception>
#include <limits>
#include <memory>
#include <stdexcept>
#include <string>
#include <type_traits>
#include <utility>
#include <vector>

namespace btvol {

/// A failed btvol call: the status and btv_last_error_message() of the call.
class Error : public std::runtime_error {
 public:
  Error(btv_status status, const std::string& message)
      : std::runtime_error(std::string(btv_status_name(status)) + ": " + message),
        status_(status),
        message_(message) {}
  /// The status the C function returned.
  btv_status status() const noexcept { return status_; }
  /// btv_last_error_message() at the time of the failure.
  const std::string& message() const noexcept { return message_; }

 private:
  btv_status status_;
  std::string message_;
};

/// Throws btvol::Error unless `s` is BTV_STATUS_OK.
inline void check(btv_status s) {
  if (s != BTV_STATUS_OK) throw Error(s, btv_last_error_message());
}

/// The library version, e.g. "0.1.0".
inline std::string version() { return btv_version(); }

/// btvol's defaults (kernel, fit, refinement, mesh subdivisions, colours): what its CLI,
/// viewer, VTK filter and ParaView plugin start from.
inline btv_defaults defaults() {
  btv_defaults d{};
  check(btv_get_defaults(&d));
  return d;
}

/// Most bytes one btvol call may allocate (process-wide); 0 restores the default (the
/// machine's memory). Larger requests throw Error with BTV_STATUS_TOO_LARGE.
inline void set_memory_limit(size_t bytes) { check(btv_set_memory_limit(bytes)); }

/// The memory limit in effect, in bytes.
inline size_t memory_limit() {
  size_t n = 0;
  check(btv_get_memory_limit(&n));
  return n;
}

/// While it lives, reports the progress of the long calls this thread makes
/// (convolve, fits, filters, meshes, CPU renders) to `report(fraction)`, on this
/// thread; a call stops with Error(BTV_STATUS_CANCELLED) once `report` returns false.
/// An exception from `report` cancels the call too (it cannot cross into btvol).
///
///   std::atomic<bool> stop{false};
///   btvol::ProgressScope scope([&](double f) { bar.set(f); return !stop; });
///   auto bt = btvol::BtVolume::convolve(vol, filter);  // throws if stopped
class ProgressScope {
 public:
  template <class F>
  explicit ProgressScope(F report) : report_(new Holder<F>(std::move(report))) {
    check(btv_set_progress_callback(&ProgressScope::call, report_.get()));
  }
  ~ProgressScope() { btv_set_progress_callback(nullptr, nullptr); }
  ProgressScope(const ProgressScope&) = delete;
  ProgressScope& operator=(const ProgressScope&) = delete;

 private:
  struct Base {
    virtual ~Base() = default;
    virtual bool go_on(double fraction) = 0;
  };
  template <class F>
  struct Holder : Base {
    explicit Holder(F f) : f_(std::move(f)) {}
    bool go_on(double fraction) override { return static_cast<bool>(f_(fraction)); }
    F f_;
  };
  static int call(double fraction, void* user) {
    try {
      return static_cast<Base*>(user)->go_on(fraction) ? 0 : 1;
    } catch (...) {
      return 1;
    }
  }
  std::unique_ptr<Base> report_;
};

/// A kernel description with the usual defaults (B = C = 1/3, sigma 1, radius 2,
/// interpolation fit, refinement 1).
inline btv_kernel_desc kernel(btv_kernel_type kind, uint32_t refinement = 1,
                              btv_fit_mode fit = BTV_FIT_MODE_INTERPOLATE) {
  btv_kernel_desc d{};
  d.kind = static_cast<uint32_t>(kind);
  d.b = 1.0 / 3.0;
  d.c = 1.0 / 3.0;
  d.sigma = 1.0;
  d.radius = 2;
  d.fit = static_cast<uint32_t>(fit);
  d.refinement = refinement;
  return d;
}

/// An RGBA8 image (top row first) and its depths.
struct Image {
  uint32_t width = 0, height = 0;
  std::vector<uint8_t> rgba;
  std::vector<float> depth;
};

namespace detail {
template <class T, void (*Free)(T*)>
struct Deleter {
  void operator()(T* p) const noexcept { Free(p); }
};
template <class T, void (*Free)(T*)>
using Owned = std::unique_ptr<T, Deleter<T, Free>>;

template <class T> constexpr btv_dtype dtype_of();
template <> constexpr btv_dtype dtype_of<uint8_t>() { return BTV_DTYPE_U8; }
template <> constexpr btv_dtype dtype_of<uint16_t>() { return BTV_DTYPE_U16; }
template <> constexpr btv_dtype dtype_of<int16_t>() { return BTV_DTYPE_I16; }
template <> constexpr btv_dtype dtype_of<float>() { return BTV_DTYPE_F32; }
template <> constexpr btv_dtype dtype_of<double>() { return BTV_DTYPE_F64; }

// An image of the camera's size; `render(rgba, rgba_len, depth, depth_len)` fills it.
template <class Render>
Image render_image(const btv_camera& camera, bool with_depth, Render render) {
  Image img;
  img.width = camera.width;
  img.height = camera.height;
  const size_t n = size_t(camera.width) * camera.height;
  img.rgba.resize(4 * n);
  if (with_depth) img.depth.resize(n);
  check(render(img.rgba.data(), img.rgba.size(), with_depth ? img.depth.data() : nullptr,
               img.depth.size()));
  return img;
}

// Calls a C++ callable from the C callback; exceptions must not cross into Rust, so
// one becomes NaN, which btvol reports as INVALID_ARGUMENT.
template <class F>
double trampoline(void* user, double x, double y, double z) {
  try {
    return (*static_cast<const F*>(user))(x, y, z);
  } catch (...) {
    return std::numeric_limits<double>::quiet_NaN();
  }
}
}  // namespace detail

/// A sampled input volume (a copy of the caller's samples).
class Volume {
 public:
  /// Copies `count = nx * ny * nz` samples of `dtype` (x fastest); spacing and origin
  /// are 3 doubles each or NULL for (1,1,1) and (0,0,0).
  static Volume from_buffer(btv_dtype dtype, const void* data, size_t count, size_t nx, size_t ny,
                            size_t nz, const double* spacing = nullptr,
                            const double* origin = nullptr) {
    btv_volume* v = nullptr;
    check(btv_volume_new(static_cast<uint32_t>(dtype), data, count, nx, ny, nz, spacing, origin,
                         &v));
    return Volume(v);
  }
  /// Copies a vector of u8, u16, i16, float or double samples.
  template <class T>
  static Volume from_samples(const std::vector<T>& samples, std::array<size_t, 3> dims,
                             std::array<double, 3> spacing = {1, 1, 1},
                             std::array<double, 3> origin = {0, 0, 0}) {
    return from_buffer(detail::dtype_of<T>(), samples.data(), samples.size(), dims[0], dims[1],
                       dims[2], spacing.data(), origin.data());
  }
  /// A built-in synthetic volume of n^3 samples.
  static Volume synthetic(btv_synthetic kind, size_t n) {
    btv_volume* v = nullptr;
    check(btv_volume_new_synthetic(static_cast<uint32_t>(kind), n, &v));
    return Volume(v);
  }
  /// Reads a volume file (.nrrd .nhdr .mha .mhd .nii .nii.gz .npy .npz .dx .inv3 .vtk)
  /// with the command line's readers and limits; `allow_outside_dir` lets a detached
  /// header name a data file outside its folder.
  static Volume read(const std::string& path, bool allow_outside_dir = false) {
    btv_read_options o{};
    o.allow_outside_dir = allow_outside_dir ? 1 : 0;
    btv_volume* v = nullptr;
    check(btv_volume_read(path.c_str(), &o, &v));
    return Volume(v);
  }
  /// Direction matrix, row-major (column a: the world direction of index axis a);
  /// the identity for axis-aligned grids.
  std::array<double, 9> direction() const {
    std::array<double, 9> d{};
    check(btv_volume_get_direction(get(), d.data()));
    return d;
  }
  /// Sets the direction matrix (orthonormal to 1e-4; made exact). Throws on a sheared,
  /// singular or non-finite matrix, leaving the volume unchanged.
  void set_direction(const std::array<double, 9>& d) {
    check(btv_volume_set_direction(p_.get(), d.data()));
  }
  /// Spacing per axis; sample (i, j, k) lies at origin() + D * (spacing() * (i, j, k)),
  /// D = direction().
  std::array<double, 3> spacing() const {
    std::array<double, 3> s{};
    check(btv_volume_get_transform(get(), s.data(), nullptr));
    return s;
  }
  /// World position of sample (0, 0, 0).
  std::array<double, 3> origin() const {
    std::array<double, 3> o{};
    check(btv_volume_get_transform(get(), nullptr, o.data()));
    return o;
  }
  /// Samples per axis.
  std::array<size_t, 3> dims() const {
    std::array<size_t, 3> d{};
    check(btv_volume_info(get(), d.data(), nullptr));
    return d;
  }
  /// Smallest and largest sample.
  std::array<double, 2> range() const {
    std::array<double, 2> r{};
    check(btv_volume_info(get(), nullptr, r.data()));
    return r;
  }
  /// The samples as floats, x fastest.
  std::vector<float> samples() const {
    auto d = dims();
    std::vector<float> out(d[0] * d[1] * d[2]);
    check(btv_volume_copy_samples(get(), out.data(), out.size()));
    return out;
  }
  const btv_volume* get() const noexcept { return p_.get(); }
  explicit Volume(btv_volume* owned) noexcept : p_(owned) {}
  /// Gives up the handle (the caller frees it); the Volume is empty afterwards.
  btv_volume* release() noexcept { return p_.release(); }

 private:
  detail::Owned<btv_volume, btv_volume_free> p_;
};

/// Approximation error of a filter against its kernel.
struct FilterError {
  double max_abs, rms, peak;
};

/// A reconstruction kernel fitted as a BT Volume filter.
class Filter {
 public:
  explicit Filter(const btv_kernel_desc& desc) {
    btv_filter* f = nullptr;
    check(btv_filter_new(&desc, &f));
    p_.reset(f);
  }
  /// A caller kernel f(user, x, y, z) of voxel offsets (thread-safe).
  static Filter custom(btv_function f, void* user, uint32_t radius,
                       btv_fit_mode fit = BTV_FIT_MODE_INTERPOLATE, uint32_t refinement = 1) {
    btv_filter* out = nullptr;
    check(btv_filter_new_custom(f, user, radius, static_cast<uint32_t>(fit), refinement, &out));
    return Filter(out);
  }
  /// A caller kernel as a callable `double(double x, double y, double z)`, used only
  /// during this call (called from several threads at once).
  template <class F, class = std::enable_if_t<!std::is_pointer_v<std::decay_t<F>>>>
  static Filter custom(const F& f, uint32_t radius, btv_fit_mode fit = BTV_FIT_MODE_INTERPOLATE,
                       uint32_t refinement = 1) {
    return custom(&detail::trampoline<F>, const_cast<void*>(static_cast<const void*>(&f)), radius,
                  fit, refinement);
  }
  FilterError error() const {
    FilterError e{};
    check(btv_filter_error(get(), &e.max_abs, &e.rms, &e.peak));
    return e;
  }
  const btv_filter* get() const noexcept { return p_.get(); }
  explicit Filter(btv_filter* owned) noexcept : p_(owned) {}

 private:
  detail::Owned<btv_filter, btv_filter_free> p_;
};

/// Defaults of btv_convolve: clamp, lattice, f32 (BTV_METHOD_ON_DEMAND: bricks made
/// where a requested level can be).
inline btv_convolve_options convolve_options(btv_boundary boundary = BTV_BOUNDARY_CLAMP,
                                             btv_method method = BTV_METHOD_LATTICE,
                                             btv_precision precision = BTV_PRECISION_F32) {
  return {static_cast<uint32_t>(boundary), static_cast<uint32_t>(method),
          static_cast<uint32_t>(precision)};
}

/// An iso level with colour and opacity.
inline btv_iso_level iso_level(double value, std::array<float, 3> color = {0.9f, 0.9f, 0.9f},
                               float opacity = 1.0f) {
  return {value, {color[0], color[1], color[2]}, opacity};
}

/// A BT Volume: the exact C0 cubic reconstruction.
class BtVolume {
 public:
  /// Convolves a volume with a filter.
  static BtVolume convolve(const Volume& volume, const Filter& filter,
                           const btv_convolve_options& options = convolve_options()) {
    btv_bt* b = nullptr;
    check(btv_convolve(volume.get(), filter.get(), &options, &b));
    return BtVolume(b);
  }
  /// Convolves a volume given up (`std::move(volume)`, or a temporary): the same BT
  /// Volume in less memory (btv_convolve_consume). `volume` is empty afterwards, also
  /// when this throws.
  static BtVolume convolve(Volume&& volume, const Filter& filter,
                           const btv_convolve_options& options = convolve_options()) {
    btv_volume* v = volume.release();
    btv_bt* b = nullptr;
    const btv_status s = btv_convolve_consume(&v, filter.get(), &options, &b);
    btv_volume_free(v);  // NULL once consumed
    check(s);
    return BtVolume(b);
  }
  /// Fits f(user, x, y, z) (world coordinates, thread-safe) on a box of voxels.
  static BtVolume fit(btv_function f, void* user, std::array<size_t, 3> voxels,
                      std::array<double, 3> spacing = {1, 1, 1},
                      std::array<double, 3> origin = {0, 0, 0},
                      btv_fit_mode mode = BTV_FIT_MODE_LEAST_SQUARES, uint32_t refinement = 1) {
    btv_bt* b = nullptr;
    check(btv_fit_function(f, user, voxels[0], voxels[1], voxels[2], spacing.data(),
                           origin.data(), static_cast<uint32_t>(mode), refinement, &b));
    return BtVolume(b);
  }
  /// Fits a callable `double(double x, double y, double z)` (world coordinates).
  template <class F, class = std::enable_if_t<!std::is_pointer_v<std::decay_t<F>>>>
  static BtVolume fit(const F& f, std::array<size_t, 3> voxels,
                      std::array<double, 3> spacing = {1, 1, 1},
                      std::array<double, 3> origin = {0, 0, 0},
                      btv_fit_mode mode = BTV_FIT_MODE_LEAST_SQUARES, uint32_t refinement = 1) {
    return fit(&detail::trampoline<F>, const_cast<void*>(static_cast<const void*>(&f)), voxels,
               spacing, origin, mode, refinement);
  }
  /// Field value at a world point.
  double value(std::array<double, 3> p) const {
    double v = 0;
    check(btv_bt_value(get(), p.data(), &v));
    return v;
  }
  /// Field value and world gradient at a world point.
  double value_gradient(std::array<double, 3> p, std::array<double, 3>& gradient) const {
    double v = 0;
    check(btv_bt_value_gradient(get(), p.data(), &v, gradient.data()));
    return v;
  }
  btv_bt_info info() const {
    btv_bt_info i{};
    check(btv_bt_get_info(get(), &i));
    return i;
  }
  /// Direction matrix, row-major (that of the volume it was convolved from).
  std::array<double, 9> direction() const {
    std::array<double, 9> d{};
    check(btv_bt_get_direction(get(), d.data()));
    return d;
  }
  /// Sets the brick cache budget of an on-demand BT Volume (BTV_METHOD_ON_DEMAND).
  void set_cache_budget(size_t bytes) const { check(btv_bt_set_cache_budget(get(), bytes)); }
  /// What the brick cache of an on-demand BT Volume holds.
  btv_cache_stats cache_stats() const {
    btv_cache_stats s{};
    check(btv_bt_get_cache_stats(get(), &s));
    return s;
  }
  /// Tetrahedra whose range holds one of the iso values.
  size_t count_active_tets(const std::vector<double>& isos) const {
    size_t n = 0;
    check(btv_bt_count_active_tets(get(), isos.data(), isos.size(), &n));
    return n;
  }
  /// A camera along `view_dir` framing the volume.
  btv_camera camera_frame(std::array<double, 3> view_dir, std::array<double, 3> up,
                          bool perspective, uint32_t width, uint32_t height) const {
    btv_camera c{};
    check(btv_camera_frame(get(), view_dir.data(), up.data(), perspective ? 1 : 0, width, height,
                           &c));
    return c;
  }
  /// Renders with the CPU ray tracer; `options` NULL for the defaults.
  Image render_cpu(const btv_camera& camera, const std::vector<btv_iso_level>& levels,
                   const btv_render_options* options = nullptr, bool with_depth = false) const {
    return detail::render_image(camera, with_depth, [&](uint8_t* rgba, size_t rgba_len,
                                                        float* depth, size_t depth_len) {
      return btv_render_cpu(get(), &camera, levels.data(), levels.size(), options, rgba, rgba_len,
                            depth, depth_len);
    });
  }
  /// Renders like render_cpu with every surface coloured by a scalar at each hit:
  /// `colors` holds 3 floats (RGB in [0, 1]) per entry of a table over `range`, looked up
  /// as vtkLookupTable does; `scalar(points, n, values)` writes values[i] for the world
  /// point (points[3i], points[3i+1], points[3i+2]), i < n. It is called with a batch of
  /// hits at a time, one call at a time, from btvol's worker threads; an exception it
  /// throws stops the render and is rethrown here.
  template <class F>
  Image render_cpu_colored(const btv_camera& camera, const std::vector<btv_iso_level>& levels,
                           const std::vector<float>& colors, std::array<double, 2> range,
                           const F& scalar, const btv_render_options* options = nullptr,
                           bool with_depth = false) const {
    struct Call {
      const F* f;
      std::exception_ptr error;
    } call{&scalar, nullptr};
    auto hit_scalar = [](const double* p, size_t n, double* v, void* user) -> int {
      auto* c = static_cast<Call*>(user);
      try {
        (*c->f)(p, n, v);
        return 0;
      } catch (...) {
        c->error = std::current_exception();
        return 1;
      }
    };
    const btv_color_map map{colors.data(), colors.size() / 3, {range[0], range[1]},
                            {0.5f, 0.5f, 0.5f}};
    try {
      return detail::render_image(camera, with_depth, [&](uint8_t* rgba, size_t rgba_len,
                                                          float* depth, size_t depth_len) {
        return btv_render_cpu_colored(get(), &camera, levels.data(), levels.size(), options, &map,
                                      hit_scalar, &call, rgba, rgba_len, depth, depth_len);
      });
    } catch (const Error&) {
      if (call.error) std::rethrow_exception(call.error);
      throw;
    }
  }
  /// Writes a .btv file atomically; `options` NULL to write it as it is.
  void save(const std::string& path, const btv_save_options* options = nullptr) const {
    check(btv_bt_save(get(), path.c_str(), options));
  }
  /// Loads a .btv file.
  static BtVolume load(const std::string& path) {
    btv_bt* b = nullptr;
    check(btv_bt_load(path.c_str(), &b));
    return BtVolume(b);
  }
  const btv_bt* get() const noexcept { return p_.get(); }
  explicit BtVolume(btv_bt* owned) noexcept : p_(owned) {}

 private:
  detail::Owned<btv_bt, btv_bt_free> p_;
};

/// Writes `volume`'s samples and the recipe of its BT Volume (`filter`, `options`) as a
/// samples .btv file (about 4 bytes per voxel); BtVolume::load gives the BT Volume on
/// demand, as BtVolume::convolve of the same arguments with the lattice or on-demand
/// method.
inline void save_samples(const Volume& volume, const Filter& filter, const std::string& path,
                         const btv_convolve_options& options = convolve_options()) {
  check(btv_save_samples(volume.get(), filter.get(), &options, path.c_str()));
}

/// A GPU adapter and device, shared by renderers and reused across frames.
class GpuContext {
 public:
  /// Opens the first adapter (Vulkan, else GL; software ones such as lavapipe count).
  /// Throws Error with BTV_STATUS_NO_ADAPTER where there is none, and with
  /// BTV_STATUS_UNSUPPORTED in a library built without GPU support.
  GpuContext() {
    btv_gpu_context* c = nullptr;
    check(btv_gpu_context_new(&c));
    p_.reset(c);
  }
  /// The adapter's name, e.g. "llvmpipe (LLVM 15.0.6, 256 bits) (Vulkan, Cpu)".
  std::string adapter_name() const {
    std::array<char, 256> buf{};
    check(btv_gpu_context_adapter_name(get(), buf.data(), buf.size()));
    return buf.data();
  }
  const btv_gpu_context* get() const noexcept { return p_.get(); }
  explicit GpuContext(btv_gpu_context* owned) noexcept : p_(owned) {}

 private:
  detail::Owned<btv_gpu_context, btv_gpu_context_free> p_;
};

/// A BT Volume uploaded to the GPU: changing the camera or iso levels needs no re-upload.
class GpuRenderer {
 public:
  GpuRenderer(const GpuContext& context, const BtVolume& bt) {
    btv_gpu_renderer* r = nullptr;
    check(btv_gpu_renderer_new(context.get(), bt.get(), &r));
    p_.reset(r);
  }
  /// Renders like BtVolume::render_cpu: same arguments, checks and image.
  Image render(const btv_camera& camera, const std::vector<btv_iso_level>& levels,
               const btv_render_options* options = nullptr, bool with_depth = false) const {
    return detail::render_image(camera, with_depth, [&](uint8_t* rgba, size_t rgba_len,
                                                        float* depth, size_t depth_len) {
      return btv_gpu_render(get(), &camera, levels.data(), levels.size(), options, rgba, rgba_len,
                            depth, depth_len);
    });
  }
  /// Tetrahedra the last frame drew (those whose range holds an iso level).
  uint32_t drawn_tets() const {
    uint32_t n = 0;
    check(btv_gpu_renderer_drawn_tets(get(), &n));
    return n;
  }
  const btv_gpu_renderer* get() const noexcept { return p_.get(); }
  explicit GpuRenderer(btv_gpu_renderer* owned) noexcept : p_(owned) {}

 private:
  detail::Owned<btv_gpu_renderer, btv_gpu_renderer_free> p_;
};

/// A triangle mesh of an exact isosurface.
class Mesh {
 public:
  /// Extracts the isosurface `iso`; `subdivisions` 0 for the default (error-driven),
  /// 1..8 for a uniform mesh.
  static Mesh extract(const BtVolume& bt, double iso, uint32_t subdivisions = 0) {
    btv_mesh* m = nullptr;
    check(btv_mesh_extract(bt.get(), iso, subdivisions, &m));
    return Mesh(m);
  }
  /// The part of the isosurface in the cubes `cube_min <= c < cube_max` (per axis).
  static Mesh extract_box(const BtVolume& bt, double iso, std::array<size_t, 3> cube_min,
                          std::array<size_t, 3> cube_max, uint32_t subdivisions = 0) {
    btv_mesh* m = nullptr;
    check(btv_mesh_extract_box(bt.get(), iso, subdivisions, cube_min.data(), cube_max.data(), &m));
    return Mesh(m);
  }
  /// An error-driven mesh whose flat triangles stay within `tolerance` voxels of the
  /// exact surface (the default mesh is this at `defaults().mesh_tolerance`).
  static Mesh extract_tolerance(const BtVolume& bt, double iso, double tolerance) {
    btv_mesh* m = nullptr;
    check(btv_mesh_extract_tolerance(bt.get(), iso, tolerance, nullptr, nullptr, &m));
    return Mesh(m);
  }
  size_t vertex_count() const {
    size_t n = 0;
    check(btv_mesh_counts(get(), &n, nullptr));
    return n;
  }
  size_t triangle_count() const {
    size_t n = 0;
    check(btv_mesh_counts(get(), nullptr, &n));
    return n;
  }
  /// Copies into caller arrays (normals and triangles may be NULL), lengths in elements.
  void copy(double* positions, size_t positions_len, double* normals, size_t normals_len,
            uint32_t* triangles, size_t triangles_len) const {
    check(btv_mesh_copy(get(), positions, positions_len, normals, normals_len, triangles,
                        triangles_len));
  }
  /// 3 doubles per vertex.
  std::vector<double> positions() const {
    std::vector<double> p(3 * vertex_count());
    copy(p.data(), p.size(), nullptr, 0, nullptr, 0);
    return p;
  }
  /// 3 doubles per vertex (unit gradient directions).
  std::vector<double> normals() const {
    std::vector<double> p(3 * vertex_count()), n(p.size());
    copy(p.data(), p.size(), n.data(), n.size(), nullptr, 0);
    return n;
  }
  /// 3 vertex indices per triangle.
  std::vector<uint32_t> triangles() const {
    std::vector<double> p(3 * vertex_count());
    std::vector<uint32_t> t(3 * triangle_count());
    copy(p.data(), p.size(), nullptr, 0, t.data(), t.size());
    return t;
  }
  /// `n` points (3 doubles each) on the exact surface, spread over this mesh by area.
  std::vector<double> sample(const BtVolume& bt, double iso, size_t n, uint64_t seed = 0,
                             std::vector<double>* normals = nullptr) const {
    std::vector<double> p(3 * n);
    if (normals) normals->resize(3 * n);
    check(btv_mesh_sample(bt.get(), get(), iso, n, seed, p.data(), p.size(),
                          normals ? normals->data() : nullptr, normals ? normals->size() : 0));
    return p;
  }
  const btv_mesh* get() const noexcept { return p_.get(); }
  explicit Mesh(btv_mesh* owned) noexcept : p_(owned) {}

 private:
  detail::Owned<btv_mesh, btv_mesh_free> p_;
};

}  // namespace btvol

#endif  // BTVOL_HPP
