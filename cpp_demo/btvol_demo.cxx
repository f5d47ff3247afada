// btvol_demo: vtkMarchingCubes / vtkFlyingEdges3D next to btvol's exact BT isosurface on
// the same volume and iso value, rendered with the same camera into one side-by-side
// PNG, with timings and, where the truth is known (the embedded default, --field),
// each surface's distance to the true isosurface. Both surfaces are coloured by that
// distance on one scale (for a file: by the distance between them), with a colour bar
// and zoomed insets (layout.h).
//
//   btvol_demo                          the embedded default (C60 "bucky", 64^3, iso 50)
//   btvol_demo head.nii.gz --iso 80     a volume read by VTK (.vti .mhd .mha .nrrd .nhdr
//                                       .vtk .nii .nii.gz, or .raw with --dims/--type) or,
//                                       where VTK has no reader, by btvol (.npy .npz .dx
//                                       .inv3, DICOM series)
//   btvol_demo --field torus --check    an analytic field; fail unless BT beats MC
//
// Run `btvol_demo --help` for every option. Rendering needs an X display (Debian's VTK
// 9.1 renders through GLX only): run it under `xvfb-run -a` on a headless machine.
#include "btvol.h"
#include "deviation.h"
#include "fields.h"
#include "layout.h"
#include "vtkBTIsosurface.h"

#include <vtkActor.h>
#include <vtkActor2D.h>
#include <vtkAlgorithm.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkCoordinate.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkFloatArray.h>
#include <vtkGenericCell.h>
#include <vtkImageActor.h>
#include <vtkImageData.h>
#include <vtkImageReader2.h>
#include <vtkLookupTable.h>
#include <vtkMarchingCubes.h>
#include <vtkMatrix3x3.h>
#include <vtkMatrix4x4.h>
#include <vtkMetaImageReader.h>
#include <vtkMetaImageWriter.h>
#include <vtkNIFTIImageReader.h>
#include <vtkNIFTIImageWriter.h>
#include <vtkNew.h>
#include <vtkNrrdReader.h>
#include <vtkPNGWriter.h>
#include <vtkPointData.h>
#include <vtkPoints.h>
#include <vtkPolyData.h>
#include <vtkPolyDataMapper.h>
#include <vtkPolyDataMapper2D.h>
#include <vtkProperty.h>
#include <vtkProperty2D.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkScalarBarActor.h>
#include <vtkSmartPointer.h>
#include <vtkStaticCellLocator.h>
#include <vtkStructuredPointsReader.h>
#include <vtkStructuredPointsWriter.h>
#include <vtkTextActor.h>
#include <vtkTextProperty.h>
#include <vtkUnsignedCharArray.h>
#include <vtkWindowToImageFilter.h>
#include <vtkXMLImageDataReader.h>
#include <vtkXMLImageDataWriter.h>

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <thread>
#include <unordered_map>
#include <filesystem>
#include <vector>

namespace {

const char* kUsage = R"(usage: btvol_demo [INPUT] [options]

INPUT is read by extension: .vti .mhd .mha .nrrd .nhdr .vtk .nii .nii.gz (VTK's readers),
.npy .npz .dx .inv3 and DICOM series (a directory, or a .dcm file of the series: btvol's,
through btv_volume_read), or .raw
(with --dims and --type). Without INPUT (and without --field) the embedded default is
used: the synthetic C60 "bucky" density, 64^3, iso 50 (atoms and bonds; 100: atoms),
whose true field (btv_synthetic_field) gives each surface's deviation as for --field.

  --iso V             iso value (default: 50 for bucky, the field's for --field,
                      mid-range for a file)
  --output PNG        side-by-side image (default btvol_demo.png)
  --dims NX,NY,NZ     .raw: samples per axis
  --type T            .raw: u8 | u16 | i16 | f32 (little-endian, x fastest)
  --spacing SX,SY,SZ  .raw: voxel spacing (default 1,1,1)
  --origin OX,OY,OZ   .raw: position of the first sample (default 0,0,0)
  --field F           analytic field on [-1,1]^3: sphere (32^3) | torus (48^3) |
                      marschner-lobb (41^3); prints each surface's deviation. With an
                      INPUT: the true field of that file (e.g. one --save-volume wrote)
  --n N               samples per axis of --field
  --kernel K          prefiltered-bspline (default: btvol's, as every kernel option's) |
                      catmull-rom | bspline | tent | box |
                      mitchell | gaussian | lanczos
  --sigma S --radius R   gaussian sigma / support, lanczos lobes (default 1, 3)
  --fit F             kernel fit: interpolate (default) | least-squares
  --boundary B        convolution boundary: clamp (default) | zero | mirror
  --refinement R      BT cubes per voxel edge, 1..4 (default 1)
  --subdivisions S    BT mesh: 0 (default) error-driven, about MC's triangles refined
                      to btvol's mesh tolerance; 1..8 uniform, S cells per cube edge
                      (about 3 S^2 x MC's triangles); the BT half of the image is ray
                      traced, not meshed
  --size WxH          size of each half (default 800x600)
  --view X,Y,Z        view direction (default -1,-0.65,-0.5); up is +z
  --perspective       perspective camera (default orthographic)
  --samples N         points per surface for the deviation, uniform by area (default 20000)
  --color C           distance (default): both surfaces coloured by their distance to
                      the true surface (one scale, colour bar below), or, for a file,
                      to each other; with a zoomed inset where MC is furthest off;
                      surface: one colour (the default with --gpu or --no-deviation)
  --no-render         skip rendering (no X display needed)
  --no-deviation      skip the deviation from the true surface (about 10 s on the
                      embedded default, 20-45 s on Marschner-Lobb)
  --gpu               render the BT half with the wgpu renderer (btv_gpu_render; Mesa
                      lavapipe counts as an adapter) and report its difference from
                      the CPU image; without an adapter: a message, then the CPU
  --check             exit 1 unless BT mean deviation <= R times MC's, BT max < MC max and
                      the BT means seeded from meshes of s and s+1 subdivisions
                      (s = max(3, --subdivisions)) agree within 2%;
                      with --gpu also unless the GPU image is within the CPU parity
                      bound (mean <= 1/255 per channel, >= 99.5% of pixels within 2/255)
  --check-mean-ratio R  the R of --check, 0 < R <= 1 (default 0.25)
  --check-exact-ratio Q  --check also fails unless BT's mean deviation is at most Q
                      times the exact kernel reconstruction's (Q >= 1; default: not
                      checked): what the BT construction adds to the kernel's own error
  --save-volume FILE  also write the volume (.vti .mhd .mha .nii .nii.gz .vtk .nrrd .raw)
)";

using Clock = std::chrono::steady_clock;
double Ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

// btvol's defaults (btv_get_defaults): what the CLI, the viewer, the VTK filter and the
// ParaView plugin start from too.
const btv_defaults& Defaults() {
  static const btv_defaults d = [] {
    btv_defaults x{};
    btv_get_defaults(&x);
    return x;
  }();
  return d;
}

// Kernel names of --kernel, indexed by btv_kernel_type (= vtkBTIsosurface::KernelTypes).
const char* const kKernelNames[] = {"box", "tent", "bspline", "prefiltered-bspline", "catmull-rom", "mitchell",
                                    "gaussian", "lanczos"};
// --fit and --boundary names, indexed by btv_fit_mode and btv_boundary.
const char* const kFitNames[] = {"least-squares", "interpolate"};
const char* const kBoundaryNames[] = {"clamp", "zero", "mirror"};

struct Options {
  // The kernel options start from btvol's defaults (Parse).
  std::string input, output = "btvol_demo.png", rawType, field, kernel;
  std::string saveVolume, fit, boundary, color;
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1}, origin{0, 0, 0};
  std::array<double, 3> view{-1.0, -0.65, -0.5};
  bool haveIso = false, render = true, deviation = true, check = false, perspective = false, gpu = false;
  double iso = 0, sigma = 0, checkMeanRatio = 0.25, checkExactRatio = 0;
  int radius = 0, refinement = 0, subdivisions = 0, n = 0, width = 800, height = 600;
  size_t samples = 20000;
};

bool EndsWith(const std::string& s, const std::string& suffix) {
  if (s.size() < suffix.size()) return false;
  std::string tail = s.substr(s.size() - suffix.size());
  std::transform(tail.begin(), tail.end(), tail.begin(), [](unsigned char c) { return std::tolower(c); });
  return tail == suffix;
}

template <class T, size_t N>
std::array<T, N> ParseList(const std::string& s, char sep = ',') {
  std::array<T, N> out{};
  std::stringstream ss(s);
  std::string item;
  for (size_t i = 0; i < N; i++) {
    if (!std::getline(ss, item, sep)) throw std::runtime_error("expected " + std::to_string(N) + " values in '" + s + "'");
    std::stringstream is(item);
    if (!(is >> out[i])) throw std::runtime_error("bad number '" + item + "' in '" + s + "'");
  }
  return out;
}

Options Parse(int argc, char** argv) {
  Options o;
  const btv_defaults& d = Defaults();
  o.kernel = kKernelNames[d.kernel.kind];
  o.sigma = d.kernel.sigma;
  o.radius = int(d.kernel.radius);
  o.fit = kFitNames[d.kernel.fit];
  o.boundary = kBoundaryNames[d.boundary];
  o.refinement = int(d.kernel.refinement);
  o.subdivisions = int(d.mesh_subdivisions);
  for (int i = 1; i < argc; i++) {
    std::string a = argv[i];
    auto next = [&]() -> std::string {
      if (i + 1 >= argc) throw std::runtime_error(a + " needs a value");
      return argv[++i];
    };
    if (a == "-h" || a == "--help") {
      std::fputs(kUsage, stdout);
      std::exit(0);
    } else if (a == "--iso") {
      o.iso = std::stod(next());
      o.haveIso = true;
    } else if (a == "--output") {
      o.output = next();
    } else if (a == "--dims") {
      o.dims = ParseList<int, 3>(next());
    } else if (a == "--type") {
      o.rawType = next();
    } else if (a == "--spacing") {
      o.spacing = ParseList<double, 3>(next());
    } else if (a == "--origin") {
      o.origin = ParseList<double, 3>(next());
    } else if (a == "--field") {
      o.field = next();
    } else if (a == "--n") {
      o.n = std::stoi(next());
    } else if (a == "--kernel") {
      o.kernel = next();
    } else if (a == "--sigma") {
      o.sigma = std::stod(next());
    } else if (a == "--radius") {
      o.radius = std::stoi(next());
    } else if (a == "--fit") {
      o.fit = next();
    } else if (a == "--boundary") {
      o.boundary = next();
    } else if (a == "--refinement") {
      o.refinement = std::stoi(next());
    } else if (a == "--subdivisions") {
      o.subdivisions = std::stoi(next());
    } else if (a == "--size") {
      auto wh = ParseList<int, 2>(next(), 'x');
      o.width = wh[0];
      o.height = wh[1];
    } else if (a == "--view") {
      o.view = ParseList<double, 3>(next());
    } else if (a == "--perspective") {
      o.perspective = true;
    } else if (a == "--samples") {
      o.samples = static_cast<size_t>(std::stoul(next()));
    } else if (a == "--no-render") {
      o.render = false;
    } else if (a == "--check") {
      o.check = true;
    } else if (a == "--check-mean-ratio") {
      o.checkMeanRatio = std::stod(next());
      if (!(o.checkMeanRatio > 0 && o.checkMeanRatio <= 1))
        throw std::runtime_error("--check-mean-ratio must be in (0, 1]");
    } else if (a == "--check-exact-ratio") {
      o.checkExactRatio = std::stod(next());
      if (!(o.checkExactRatio >= 1 && std::isfinite(o.checkExactRatio)))
        throw std::runtime_error("--check-exact-ratio must be >= 1");
    } else if (a == "--no-deviation") {
      o.deviation = false;
    } else if (a == "--color") {
      o.color = next();
      if (o.color != "distance" && o.color != "surface")
        throw std::runtime_error("--color must be distance or surface");
    } else if (a == "--gpu") {
      o.gpu = true;
    } else if (a == "--save-volume") {
      o.saveVolume = next();
    } else if (!a.empty() && a[0] == '-') {
      throw std::runtime_error("unknown option " + a + " (see --help)");
    } else if (o.input.empty()) {
      o.input = a;
    } else {
      throw std::runtime_error("more than one input: " + o.input + ", " + a);
    }
  }
  if (o.width < 16 || o.height < 16) throw std::runtime_error("--size must be at least 16x16");
  if (o.gpu && !o.render) throw std::runtime_error("--gpu renders the BT half: it cannot go with --no-render");
  if (o.gpu && o.color == "distance")
    throw std::runtime_error("--color distance is drawn by the CPU renderer: it cannot go with --gpu");
  if (o.color.empty()) o.color = (o.gpu || !o.deviation) ? "surface" : "distance";
  return o;
}

void Check(btv_status s, const char* what) {
  if (s != BTV_STATUS_OK)
    throw std::runtime_error(std::string(what) + ": " + btv_status_name(s) + ": " + btv_last_error_message());
}

// The BT half rendered on the GPU: the context, the uploaded volume and the frame.
// Returns false (after a message) where no adapter exists (or the library has no GPU
// support) and BTVOL_REQUIRE_GPU is unset.
struct GpuFrame {
  std::string adapter;
  double ms = 0;
  uint32_t drawnTets = 0;
};
bool RenderGpu(const btv_bt* btv, const btv_camera& cam, const btv_iso_level& level, const btv_render_options& ro,
               std::vector<uint8_t>& rgba, GpuFrame& out) {
  btv_gpu_context* ctx = nullptr;
  btv_status s = btv_gpu_context_new(&ctx);
  if ((s == BTV_STATUS_NO_ADAPTER || s == BTV_STATUS_UNSUPPORTED) && !std::getenv("BTVOL_REQUIRE_GPU")) {
    std::printf("--gpu: no GPU adapter (%s); the BT half is rendered on the CPU\n", btv_last_error_message());
    return false;
  }
  Check(s, "btv_gpu_context_new");
  std::unique_ptr<btv_gpu_context, decltype(&btv_gpu_context_free)> ctxOwner(ctx, btv_gpu_context_free);
  char name[256];
  Check(btv_gpu_context_adapter_name(ctx, name, sizeof name), "btv_gpu_context_adapter_name");
  out.adapter = name;
  btv_gpu_renderer* r = nullptr;
  Check(btv_gpu_renderer_new(ctx, btv, &r), "btv_gpu_renderer_new");
  std::unique_ptr<btv_gpu_renderer, decltype(&btv_gpu_renderer_free)> rOwner(r, btv_gpu_renderer_free);
  const auto t0 = Clock::now();
  Check(btv_gpu_render(r, &cam, &level, 1, &ro, rgba.data(), rgba.size(), nullptr, 0), "btv_gpu_render");
  out.ms = Ms(t0);
  Check(btv_gpu_renderer_drawn_tets(r, &out.drawnTets), "btv_gpu_renderer_drawn_tets");
  return true;
}

int KernelType(const std::string& k) {
  for (int i = 0; i < 8; i++)
    if (k == kKernelNames[i]) return i;
  throw std::runtime_error("unknown kernel " + k + " (see --help)");
}

std::unique_ptr<fields::Field> MakeField(const std::string& name) {
  if (name == "sphere") return std::make_unique<fields::Sphere>();
  if (name == "torus") return std::make_unique<fields::Torus>();
  if (name == "marschner-lobb" || name == "ml") return std::make_unique<fields::MarschnerLobb>();
  throw std::runtime_error("unknown field " + name + " (sphere | torus | marschner-lobb)");
}

// The continuous field a btvol synthetic volume samples (btv_synthetic_field): the
// truth of the embedded default, in the volume's world.
struct SyntheticField : fields::Field {
  btv_synthetic_field* f = nullptr;
  SyntheticField(btv_synthetic kind, size_t n, const std::string& label, double level) {
    Check(btv_synthetic_field_new(uint32_t(kind), n, &f), "btv_synthetic_field_new");
    name = label;
    iso = level;
  }
  SyntheticField(const SyntheticField&) = delete;
  SyntheticField& operator=(const SyntheticField&) = delete;
  ~SyntheticField() override { btv_synthetic_field_free(f); }
  double value(const fields::Vec3& p) const override {
    double v = 0;
    Check(btv_synthetic_field_value_gradient(f, p.data(), &v, nullptr), "btv_synthetic_field_value_gradient");
    return v;
  }
  fields::Vec3 gradient(const fields::Vec3& p) const override {
    double v = 0;
    fields::Vec3 g{};
    Check(btv_synthetic_field_value_gradient(f, p.data(), &v, g.data()), "btv_synthetic_field_value_gradient");
    return g;
  }
};

// ---- volumes ---------------------------------------------------------------------------

// The embedded default: btvol's synthetic bucky volume copied into a vtkImageData.
vtkSmartPointer<vtkImageData> Bucky(size_t n) {
  btv_volume* v = nullptr;
  Check(btv_volume_new_synthetic(BTV_SYNTHETIC_BUCKY, n, &v), "btv_volume_new_synthetic");
  vtkNew<vtkFloatArray> a;
  a->SetName("density");
  a->SetNumberOfTuples(static_cast<vtkIdType>(n * n * n));
  btv_status s = btv_volume_copy_samples(v, a->GetPointer(0), n * n * n);
  btv_volume_free(v);
  Check(s, "btv_volume_copy_samples");
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetDimensions(static_cast<int>(n), static_cast<int>(n), static_cast<int>(n));
  img->GetPointData()->SetScalars(a);
  return img;
}

// An analytic field sampled on n^3 points spanning [-1, 1]^3.
vtkSmartPointer<vtkImageData> Sample(const fields::Field& f, int n) {
  const double h = 2.0 / (n - 1);
  vtkNew<vtkDoubleArray> a;
  a->SetName(f.name.c_str());
  a->SetNumberOfTuples(vtkIdType(n) * n * n);
  double* d = a->GetPointer(0);
  for (int k = 0; k < n; k++)
    for (int j = 0; j < n; j++)
      for (int i = 0; i < n; i++) *d++ = f.value({-1 + h * i, -1 + h * j, -1 + h * k});
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetDimensions(n, n, n);
  img->SetSpacing(h, h, h);
  img->SetOrigin(-1, -1, -1);
  img->GetPointData()->SetScalars(a);
  return img;
}

// A volume VTK has no reader for (.npy .npz .dx .inv3), read by btvol
// (btv_volume_read, with the placement the file gives) into a vtkImageData.
vtkSmartPointer<vtkImageData> ReadWithBtvol(const std::string& f) {
  btv_volume* v = nullptr;
  auto fail = [&](const char* what, btv_status s) {
    btv_volume_free(v);
    throw std::runtime_error(std::string(what) + ": " + btv_status_name(s) + ": " +
                             btv_last_error_message());
  };
  btv_status s = btv_volume_read(f.c_str(), nullptr, &v);
  if (s != BTV_STATUS_OK) fail("btv_volume_read", s);
  size_t dims[3];
  double spacing[3], origin[3];
  if ((s = btv_volume_info(v, dims, nullptr)) != BTV_STATUS_OK) fail("btv_volume_info", s);
  if ((s = btv_volume_get_transform(v, spacing, origin)) != BTV_STATUS_OK)
    fail("btv_volume_get_transform", s);
  double direction[9];
  if ((s = btv_volume_get_direction(v, direction)) != BTV_STATUS_OK) fail("btv_volume_get_direction", s);
  vtkNew<vtkFloatArray> a;
  a->SetName("samples");
  a->SetNumberOfTuples(vtkIdType(dims[0] * dims[1] * dims[2]));
  s = btv_volume_copy_samples(v, a->GetPointer(0), dims[0] * dims[1] * dims[2]);
  if (s != BTV_STATUS_OK) fail("btv_volume_copy_samples", s);
  btv_volume_free(v);
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetDimensions(int(dims[0]), int(dims[1]), int(dims[2]));
  img->SetSpacing(spacing);
  img->SetOrigin(origin);
  // An oblique series keeps its direction matrix: VTK 9's contour filters and the BT
  // filter both place their surfaces in world space with it.
  img->SetDirectionMatrix(direction);
  img->GetPointData()->SetScalars(a);
  return img;
}

vtkSmartPointer<vtkImageData> Read(const Options& o) {
  const std::string& f = o.input;
  vtkSmartPointer<vtkAlgorithm> reader;
  // btvol's readers where VTK has none, and for DICOM series: vtkDICOMImageReader
  // ignores Image Orientation (Patient) and Rescale Slope per slice; btvol sorts the
  // slices by position and places them (LPS).
  if (EndsWith(f, ".npy") || EndsWith(f, ".npz") || EndsWith(f, ".dx") || EndsWith(f, ".inv3") ||
      EndsWith(f, ".dcm") || std::filesystem::is_directory(f)) {
    return ReadWithBtvol(f);
  }
  if (EndsWith(f, ".vti")) {
    reader = vtkSmartPointer<vtkXMLImageDataReader>::New();
    static_cast<vtkXMLImageDataReader*>(reader.Get())->SetFileName(f.c_str());
  } else if (EndsWith(f, ".vtk")) {
    reader = vtkSmartPointer<vtkStructuredPointsReader>::New();
    static_cast<vtkStructuredPointsReader*>(reader.Get())->SetFileName(f.c_str());
  } else {
    vtkSmartPointer<vtkImageReader2> r;
    if (EndsWith(f, ".mhd") || EndsWith(f, ".mha")) {
      r = vtkSmartPointer<vtkMetaImageReader>::New();
    } else if (EndsWith(f, ".nrrd") || EndsWith(f, ".nhdr")) {
      r = vtkSmartPointer<vtkNrrdReader>::New();
    } else if (EndsWith(f, ".nii") || EndsWith(f, ".nii.gz")) {
      r = vtkSmartPointer<vtkNIFTIImageReader>::New();
    } else if (EndsWith(f, ".raw")) {
      if (o.dims[0] < 1 || o.dims[1] < 1 || o.dims[2] < 1 || o.rawType.empty())
        throw std::runtime_error(".raw needs --dims NX,NY,NZ and --type u8|u16|i16|f32");
      r = vtkSmartPointer<vtkImageReader2>::New();
      if (o.rawType == "u8") r->SetDataScalarTypeToUnsignedChar();
      else if (o.rawType == "u16") r->SetDataScalarTypeToUnsignedShort();
      else if (o.rawType == "i16") r->SetDataScalarTypeToShort();
      else if (o.rawType == "f32") r->SetDataScalarTypeToFloat();
      else throw std::runtime_error("--type must be u8, u16, i16 or f32");
      r->SetFileDimensionality(3);
      r->SetDataExtent(0, o.dims[0] - 1, 0, o.dims[1] - 1, 0, o.dims[2] - 1);
      r->SetDataSpacing(o.spacing[0], o.spacing[1], o.spacing[2]);
      r->SetDataOrigin(o.origin[0], o.origin[1], o.origin[2]);
      r->SetDataByteOrderToLittleEndian();
      r->SetNumberOfScalarComponents(1);
      r->FileLowerLeftOn();
    } else {
      throw std::runtime_error("unknown volume extension: " + f + " (see --help)");
    }
    r->SetFileName(f.c_str());
    reader = r;
  }
  { std::ifstream probe(f, std::ios::binary);
    if (!probe) throw std::runtime_error("cannot open " + f); }
  reader->Update();
  vtkSmartPointer<vtkImageData> img = vtkImageData::SafeDownCast(reader->GetOutputDataObject(0));
  if (!img || !img->GetPointData()->GetScalars() || img->GetNumberOfPoints() == 0)
    throw std::runtime_error("no point scalars read from " + f);
  if (auto* nifti = vtkNIFTIImageReader::SafeDownCast(reader)) {
    // NIfTI keeps the position in the sform/qform matrix, not in the image origin. Take its
    // translation; VTK's reader leaves a rotation out of the image (btvol's own reader,
    // `btvol render file.nii`, keeps it as the direction matrix).
    vtkMatrix4x4* m = nifti->GetSFormMatrix() ? nifti->GetSFormMatrix() : nifti->GetQFormMatrix();
    if (m) {
      bool rotated = false;
      for (int r = 0; r < 3; r++)
        for (int c = 0; c < 3; c++) rotated = rotated || std::fabs(m->GetElement(r, c) - (r == c)) > 1e-6;
      if (rotated) std::printf("note: %s: the orientation in its s/qform matrix is ignored\n", f.c_str());
      double org[3];
      img->GetOrigin(org);
      img->SetOrigin(org[0] + m->GetElement(0, 3), org[1] + m->GetElement(1, 3), org[2] + m->GetElement(2, 3));
    }
  }
  return img;
}

void Save(vtkImageData* img, const std::string& f) {
  if (EndsWith(f, ".vti")) {
    vtkNew<vtkXMLImageDataWriter> w;
    w->SetInputData(img);
    w->SetFileName(f.c_str());
    w->Write();
  } else if (EndsWith(f, ".mhd") || EndsWith(f, ".mha")) {
    vtkNew<vtkMetaImageWriter> w;
    w->SetInputData(img);
    w->SetFileName(f.c_str());
    w->SetCompression(false);
    w->Write();
  } else if (EndsWith(f, ".nii") || EndsWith(f, ".nii.gz")) {
    vtkNew<vtkNIFTIImageWriter> w;
    w->SetInputData(img);
    w->SetFileName(f.c_str());
    w->Write();
  } else if (EndsWith(f, ".vtk")) {
    vtkNew<vtkStructuredPointsWriter> w;
    w->SetInputData(img);
    w->SetFileName(f.c_str());
    w->SetFileTypeToBinary();
    w->Write();
  } else if (EndsWith(f, ".nrrd") || EndsWith(f, ".raw")) {
    // Little-endian f32, x fastest; .nrrd with an attached header (no VTK writer exists).
    int d[3];
    double sp[3], org[3];
    img->GetDimensions(d);
    img->GetSpacing(sp);
    img->GetOrigin(org);
    vtkDataArray* s = img->GetPointData()->GetScalars();
    std::vector<float> v(static_cast<size_t>(s->GetNumberOfTuples()));
    for (size_t i = 0; i < v.size(); i++) v[i] = static_cast<float>(s->GetComponent(vtkIdType(i), 0));
    std::ofstream out(f, std::ios::binary);
    if (EndsWith(f, ".nrrd")) {
      // Index axis a runs along column a of the direction matrix, one spacing per step.
      const double* dm = img->GetDirectionMatrix()->GetData();
      out.precision(17);
      out << "NRRD0004\ntype: float\ndimension: 3\nspace dimension: 3\nsizes: " << d[0] << " " << d[1] << " "
          << d[2] << "\nspace directions:";
      for (int a = 0; a < 3; a++)
        out << " (" << dm[a] * sp[a] << "," << dm[3 + a] * sp[a] << "," << dm[6 + a] * sp[a] << ")";
      out << "\nspace origin: (" << org[0] << "," << org[1] << "," << org[2]
          << ")\nendian: little\nencoding: raw\n\n";
    }
    out.write(reinterpret_cast<const char*>(v.data()), std::streamsize(v.size() * sizeof(float)));
    if (!out) throw std::runtime_error("cannot write " + f);
  } else {
    throw std::runtime_error("unknown extension for --save-volume: " + f);
  }
  std::printf("wrote %s\n", f.c_str());
}

// ---- deviation ---------------------------------------------------------------------------

// `n` points uniform by area on the isosurface `iso` of `bt` (or, with `rec`, of that
// kernel reconstruction), seeded from a BT mesh of `subdivisions`.
std::vector<fields::Vec3> SurfaceSamples(const btv_bt* bt, const btv_reconstruction* rec, double iso,
                                         int subdivisions, size_t n) {
  btv_mesh* m = nullptr;
  Check(btv_mesh_extract(bt, iso, uint32_t(subdivisions), &m), "btv_mesh_extract");
  std::vector<double> p(3 * n);
  btv_status s = btv_mesh_sample_surface(bt, m, iso, rec, n, 1, p.data(), p.size(), nullptr, 0);
  btv_mesh_free(m);
  Check(s, "btv_mesh_sample_surface");
  std::vector<fields::Vec3> out(n);
  for (size_t i = 0; i < n; i++) out[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
  return out;
}

// The exact reconstruction of `image` with the kernel and boundary of `filter`'s BT
// Volume (NULL, with a message, for kernels that have none: the box).
btv_reconstruction* Reconstruct(vtkImageData* image, vtkBTIsosurface* filter) {
  int d[3];
  double sp[3], org[3];
  image->GetDimensions(d);
  image->GetSpacing(sp);
  image->GetOrigin(org);
  const int* e = image->GetExtent();
  // The first sample's world position, and the direction the filter's BT Volume has
  // (the reconstruction must lie where the BT Volume does).
  double dir[9], placed[9];
  std::copy_n(image->GetDirectionMatrix()->GetData(), 9, dir);
  double bt_dir[9] = {1, 0, 0, 0, 1, 0, 0, 0, 1};
  if (filter->GetBTVolume() && btv_bt_get_direction(filter->GetBTVolume(), placed) == BTV_STATUS_OK)
    std::copy_n(placed, 9, bt_dir);
  const bool rotated = !std::equal(bt_dir, bt_dir + 9, std::array<double, 9>{1, 0, 0, 0, 1, 0, 0, 0, 1}.begin());
  double first[3];
  for (int a = 0; a < 3; a++) {
    first[a] = org[a];
    for (int b = 0; b < 3; b++) first[a] += (rotated ? dir[3 * a + b] : double(a == b)) * sp[b] * e[2 * b];
  }
  vtkDataArray* scalars = image->GetPointData()->GetScalars();
  std::vector<double> values(static_cast<size_t>(scalars->GetNumberOfTuples()));
  for (size_t i = 0; i < values.size(); i++) values[i] = scalars->GetComponent(vtkIdType(i), 0);
  btv_volume* vol = nullptr;
  Check(btv_volume_new(BTV_DTYPE_F64, values.data(), values.size(), size_t(d[0]), size_t(d[1]), size_t(d[2]), sp,
                       first, &vol),
        "btv_volume_new");
  if (rotated) Check(btv_volume_set_direction(vol, dir), "btv_volume_set_direction");
  btv_kernel_desc desc{};
  desc.kind = uint32_t(filter->GetKernelType());
  desc.b = filter->GetB();
  desc.c = filter->GetC();
  desc.sigma = filter->GetSigma();
  desc.radius = uint32_t(filter->GetRadius());
  desc.fit = uint32_t(filter->GetFitMode());
  desc.refinement = uint32_t(filter->GetRefinement());
  btv_filter* f = nullptr;
  btv_status s = btv_filter_new(&desc, &f);
  btv_reconstruction* rec = nullptr;
  if (s == BTV_STATUS_OK) s = btv_reconstruction_new(vol, f, uint32_t(filter->GetBoundaryMode()), &rec);
  btv_filter_free(f);
  btv_volume_free(vol);
  if (s != BTV_STATUS_OK) {
    std::printf("  (no exact reconstruction: %s)\n", btv_last_error_message());
    return nullptr;
  }
  return rec;
}

// ---- rendering -------------------------------------------------------------------------

// The surface and background colours: btvol's defaults.
const float* const kSurface = Defaults().surface_color;
const float* const kBackground = Defaults().background;
// The inset shows this many voxels from top to bottom.
constexpr double kInsetVoxels = 10;

void SetCamera(vtkCamera* c, const btv_camera& cam) {
  c->SetPosition(cam.eye[0], cam.eye[1], cam.eye[2]);
  c->SetFocalPoint(cam.target[0], cam.target[1], cam.target[2]);
  c->SetViewUp(cam.up[0], cam.up[1], cam.up[2]);
  if (cam.projection == BTV_PROJECTION_ORTHOGRAPHIC) {
    c->ParallelProjectionOn();
    c->SetParallelScale(0.5 * cam.ortho_height);
  } else {
    c->ParallelProjectionOff();
    c->SetViewAngle(cam.fov_y_degrees);
  }
}

vtkSmartPointer<vtkTextActor> Label(const std::string& big, const std::string& small, int height) {
  auto t = vtkSmartPointer<vtkTextActor>::New();
  t->SetInput((big + "\n" + small).c_str());
  t->GetTextProperty()->SetFontSize(std::max(12, height / 34));
  t->GetTextProperty()->SetColor(1, 1, 1);
  t->GetTextProperty()->SetVerticalJustificationToTop();
  t->GetPositionCoordinate()->SetCoordinateSystemToViewport();  // not the whole window
  t->GetPositionCoordinate()->SetValue(14, height - 12);
  return t;
}

// The camera's view basis (btvol's: forward, right, up) and where a world point lands
// in its image: pixel (x, y) from the top left, and the distance along its ray as
// btvol's depth measures it. False behind the eye.
struct View {
  fields::Vec3 f, r, u;
  explicit View(const btv_camera& c) {
    auto norm = [](fields::Vec3 v) {
      const double n = std::sqrt(deviation::Dot(v, v));
      return fields::Vec3{v[0] / n, v[1] / n, v[2] / n};
    };
    auto cross = [](const fields::Vec3& a, const fields::Vec3& b) {
      return fields::Vec3{a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]};
    };
    f = norm({c.target[0] - c.eye[0], c.target[1] - c.eye[1], c.target[2] - c.eye[2]});
    r = norm(cross(f, {c.up[0], c.up[1], c.up[2]}));
    u = cross(r, f);
  }
  bool Project(const btv_camera& c, const fields::Vec3& p, double* x, double* y, double* depth) const {
    const fields::Vec3 v{p[0] - c.eye[0], p[1] - c.eye[1], p[2] - c.eye[2]};
    const double z = deviation::Dot(v, f), aspect = double(c.width) / double(c.height);
    double s = 0.5 * c.ortho_height, nx, ny;
    if (c.projection == BTV_PROJECTION_ORTHOGRAPHIC) {
      nx = deviation::Dot(v, r) / (s * aspect);
      ny = deviation::Dot(v, u) / s;
      *depth = z;
    } else {
      if (z <= 0) return false;
      s = std::tan(0.5 * c.fov_y_degrees * M_PI / 180);
      nx = deviation::Dot(v, r) / (z * s * aspect);
      ny = deviation::Dot(v, u) / (z * s);
      *depth = std::sqrt(deviation::Dot(v, v));
    }
    *x = 0.5 * (nx + 1) * c.width;
    *y = 0.5 * (1 - ny) * c.height;
    return true;
  }
  // World size of one pixel at distance `depth`.
  double PixelSize(const btv_camera& c, double depth) const {
    if (c.projection == BTV_PROJECTION_ORTHOGRAPHIC) return c.ortho_height / c.height;
    return 2 * depth * std::tan(0.5 * c.fov_y_degrees * M_PI / 180) / c.height;
  }
};

// The camera of a half's inset: the same direction, `kInsetVoxels` voxels high
// around `focus`, the inset's size.
btv_camera InsetCamera(const btv_camera& cam, const fields::Vec3& focus, double voxel, int w, int h) {
  btv_camera c = cam;
  const View v(cam);
  const double height = kInsetVoxels * voxel;
  const double back = cam.projection == BTV_PROJECTION_ORTHOGRAPHIC
                          ? std::sqrt((cam.eye[0] - cam.target[0]) * (cam.eye[0] - cam.target[0]) +
                                      (cam.eye[1] - cam.target[1]) * (cam.eye[1] - cam.target[1]) +
                                      (cam.eye[2] - cam.target[2]) * (cam.eye[2] - cam.target[2]))
                          : 0.5 * height / std::tan(0.5 * cam.fov_y_degrees * M_PI / 180);
  for (int a = 0; a < 3; a++) {
    c.target[a] = focus[size_t(a)];
    c.eye[a] = focus[size_t(a)] - back * v.f[size_t(a)];
  }
  c.ortho_height = height;
  c.width = uint32_t(w);
  c.height = uint32_t(h);
  return c;
}

// What the image colours by distance: the shared scale, VTK's lookup table of btvol's
// colour table, the MC surface with its distances (voxels) as point scalars, the BT
// hits' distance, and the inset's focus.
struct DistanceColors {
  std::string title;
  double voxel = 1, top = 1;
  std::vector<float> table = layout::ColorTable();
  vtkSmartPointer<vtkLookupTable> lut;
  vtkSmartPointer<vtkPolyData> mc;
  int subdivisions = 0;  // linear subdivisions of the MC triangles the distances are at
  std::function<std::vector<double>(const std::vector<fields::Vec3>&)> btDistance;  // voxels
  std::string error;  // set by the hit scalar when btDistance throws
  double hitMs = 0;   // time spent in btDistance during renders
};

// The distance of each BT hit (btv_render_cpu_colored's scalar), in voxels.
int HitDistance(const double* p, size_t n, double* v, void* user) {
  auto* dc = static_cast<DistanceColors*>(user);
  try {
    const auto t0 = Clock::now();
    std::vector<fields::Vec3> pts(n);
    for (size_t i = 0; i < n; i++) pts[i] = {p[3 * i], p[3 * i + 1], p[3 * i + 2]};
    const std::vector<double> d = dc->btDistance(pts);
    std::copy(d.begin(), d.end(), v);
    dc->hitMs += Ms(t0);  // one call at a time (btv_render_cpu_colored)
    return 0;
  } catch (const std::exception& e) {
    dc->error = e.what();
    return 1;
  }
}

// 1, 2, 2.5 or 5 times a power of ten, at least x.
double NiceCeil(double x) {
  if (!(x > 0)) return 1;
  const double p = std::pow(10.0, std::floor(std::log10(x)));
  for (double m : {1.0, 2.0, 2.5, 5.0, 10.0})
    if (m * p >= x * (1 - 1e-12)) return m * p;
  return 10 * p;
}

// `pd`'s triangles each split into 4 by their edge midpoints, `levels` times (flat:
// the same surface), the point normals interpolated. Unlike vtkLinearSubdivisionFilter
// it takes non-manifold meshes (marching cubes makes some on real data).
vtkSmartPointer<vtkPolyData> SplitTriangles(vtkPolyData* pd, int levels) {
  auto out = vtkSmartPointer<vtkPolyData>::New();
  out->DeepCopy(pd);
  for (int level = 0; level < levels; level++) {
    vtkPoints* pts = out->GetPoints();
    vtkDataArray* normals = out->GetPointData()->GetNormals();
    vtkNew<vtkPoints> newPts;
    newPts->SetDataTypeToDouble();
    newPts->DeepCopy(pts);
    vtkNew<vtkFloatArray> newNormals;
    newNormals->SetNumberOfComponents(3);
    newNormals->SetName(normals ? normals->GetName() : "Normals");
    if (normals) newNormals->DeepCopy(normals);
    std::unordered_map<uint64_t, vtkIdType> midpoints;
    auto midpoint = [&](vtkIdType a, vtkIdType b) {
      const uint64_t key = (uint64_t(std::min(a, b)) << 32) | uint64_t(std::max(a, b));
      auto [it, fresh] = midpoints.emplace(key, 0);
      if (fresh) {
        double pa[3], pb[3];
        pts->GetPoint(a, pa);
        pts->GetPoint(b, pb);
        it->second = newPts->InsertNextPoint(0.5 * (pa[0] + pb[0]), 0.5 * (pa[1] + pb[1]), 0.5 * (pa[2] + pb[2]));
        if (normals) {
          double na[3], nb[3], n[3];
          normals->GetTuple(a, na);
          normals->GetTuple(b, nb);
          for (int c = 0; c < 3; c++) n[c] = na[c] + nb[c];
          const double len = std::sqrt(n[0] * n[0] + n[1] * n[1] + n[2] * n[2]);
          for (double& c : n) c = len > 0 ? c / len : 0;
          newNormals->InsertNextTuple(n);
        }
      }
      return it->second;
    };
    vtkNew<vtkCellArray> tris;
    auto it = vtk::TakeSmartPointer(out->GetPolys()->NewIterator());
    for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
      vtkIdType n;
      const vtkIdType* v;
      it->GetCurrentCell(n, v);
      if (n != 3) continue;
      const vtkIdType a = v[0], b = v[1], c = v[2];
      const vtkIdType ab = midpoint(a, b), bc = midpoint(b, c), ca = midpoint(c, a);
      for (const std::array<vtkIdType, 3>& t :
           {std::array<vtkIdType, 3>{a, ab, ca}, {ab, b, bc}, {ca, bc, c}, {ab, bc, ca}})
        tris->InsertNextCell(3, t.data());
    }
    auto next = vtkSmartPointer<vtkPolyData>::New();
    next->SetPoints(newPts);
    next->SetPolys(tris);
    if (normals) next->GetPointData()->SetNormals(newNormals);
    out = next;
  }
  return out;
}

// The distance colouring: `mcDistance` gives the distance (world units) of points on
// MC's triangles, `btDistance` of BT hits. MC's triangles are split linearly (flat,
// so still MC's surface) at most twice while they stay under `maxTriangles`, so the
// colour follows the error inside each facet; the scale tops at MC's 99th
// percentile, rounded up.
DistanceColors MakeDistanceColors(vtkPolyData* mc, double voxel, const std::string& title, long long maxTriangles,
                                  const std::function<std::vector<double>(const std::vector<fields::Vec3>&)>& mcDistance,
                                  std::function<std::vector<double>(const std::vector<fields::Vec3>&)> btDistance) {
  DistanceColors dc;
  dc.title = title;
  dc.voxel = voxel;
  long long tris = mc->GetNumberOfPolys();
  while (dc.subdivisions < 2 && tris * 4 <= maxTriangles) {
    tris *= 4;
    dc.subdivisions++;
  }
  dc.mc = SplitTriangles(mc, dc.subdivisions);
  std::vector<fields::Vec3> pts(size_t(dc.mc->GetNumberOfPoints()));
  for (size_t i = 0; i < pts.size(); i++) dc.mc->GetPoint(vtkIdType(i), pts[i].data());
  std::vector<double> d = mcDistance(pts);
  vtkNew<vtkFloatArray> a;
  a->SetName("distance (voxels)");
  a->SetNumberOfTuples(vtkIdType(d.size()));
  for (size_t i = 0; i < d.size(); i++) a->SetValue(vtkIdType(i), float(d[i] / voxel));
  dc.mc->GetPointData()->SetScalars(a);
  std::sort(d.begin(), d.end());
  dc.top = NiceCeil(d.empty() ? voxel : d[size_t(0.99 * double(d.size() - 1))] / voxel);
  dc.btDistance = [f = std::move(btDistance), voxel](const std::vector<fields::Vec3>& p) {
    std::vector<double> v = f(p);
    for (double& x : v) x /= voxel;
    return v;
  };
  dc.lut = vtkSmartPointer<vtkLookupTable>::New();
  dc.lut->SetNumberOfTableValues(layout::kColors);
  for (int i = 0; i < layout::kColors; i++)
    dc.lut->SetTableValue(i, dc.table[size_t(3 * i)], dc.table[size_t(3 * i + 1)], dc.table[size_t(3 * i + 2)], 1.0);
  dc.lut->SetTableRange(0, dc.top);
  dc.lut->SetNanColor(0.5, 0.5, 0.5, 1);
  return dc;
}

// The inset's focus: among the visible points of MC's (split) surface in its worst
// tenth by distance, the one nearest the image centre (the single worst point tends to
// sit on a thin rim of real data); away from the captions, the inset itself and the
// volume's faces (where the surfaces part only because of the boundary rule). False
// where none is visible.
bool InsetFocus(const DistanceColors& dc, const btv_camera& cam, const std::vector<float>& depth,
                const double* volumeBounds, fields::Vec3* focus) {
  vtkDataArray* d = dc.mc->GetPointData()->GetScalars();
  std::vector<vtkIdType> order(size_t(dc.mc->GetNumberOfPoints()));
  for (size_t i = 0; i < order.size(); i++) order[i] = vtkIdType(i);
  const size_t worst = std::max<size_t>(1, order.size() / 10);
  std::partial_sort(order.begin(), order.begin() + std::ptrdiff_t(worst), order.end(),
                    [&](vtkIdType a, vtkIdType b) { return d->GetTuple1(a) > d->GetTuple1(b); });
  const View view(cam);
  const int w = int(cam.width), h = int(cam.height);
  const layout::Rect inset = layout::Inset(w, h, 0);
  double best = INFINITY;
  for (size_t k = 0; k < worst; k++) {
    fields::Vec3 p;
    dc.mc->GetPoint(order[k], p.data());
    bool nearFace = false;
    for (int a = 0; a < 3; a++)
      nearFace = nearFace || p[size_t(a)] < volumeBounds[2 * a] + 2 * dc.voxel ||
                 p[size_t(a)] > volumeBounds[2 * a + 1] - 2 * dc.voxel;
    if (nearFace) continue;
    double x = 0, y = 0, t = 0;
    if (!view.Project(cam, p, &x, &y, &t)) continue;
    const double half = 0.5 * kInsetVoxels * dc.voxel / view.PixelSize(cam, t);  // the marked square
    if (x < half || y < h / 5 + half || x >= w - half || y >= h - half) continue;
    if (x + half >= inset.x0 - 4 && y + half >= inset.y0 - 4) continue;
    const float seen = depth[size_t(int(y)) * size_t(w) + size_t(int(x))];
    const double centre = std::hypot(x - 0.5 * w, y - 0.5 * h);
    if (std::isfinite(seen) && t <= seen + 0.5 * dc.voxel && centre < best) {
      best = centre;
      *focus = p;
    }
  }
  return std::isfinite(best);
}

// A white rectangle outline in window pixels (y from the top), for the overlay.
vtkSmartPointer<vtkActor2D> Frame(const layout::Rect& r, int windowHeight, double width = 2) {
  vtkNew<vtkPoints> pts;
  const double y0 = windowHeight - r.y0 - 0.5, y1 = windowHeight - r.y1 + 0.5;
  const double x0 = r.x0 + 0.5, x1 = r.x1 - 0.5;
  pts->InsertNextPoint(x0, y0, 0);
  pts->InsertNextPoint(x1, y0, 0);
  pts->InsertNextPoint(x1, y1, 0);
  pts->InsertNextPoint(x0, y1, 0);
  vtkNew<vtkCellArray> line;
  const vtkIdType ids[5] = {0, 1, 2, 3, 0};
  line->InsertNextCell(5, ids);
  vtkNew<vtkPolyData> pd;
  pd->SetPoints(pts);
  pd->SetLines(line);
  vtkNew<vtkPolyDataMapper2D> m;
  m->SetInputData(pd);
  auto a = vtkSmartPointer<vtkActor2D>::New();
  a->SetMapper(m);
  a->GetProperty()->SetColor(1, 1, 1);
  a->GetProperty()->SetLineWidth(float(width));
  return a;
}

// An RGBA image (top row first) as a VTK image actor (VTK's rows go bottom-up).
vtkSmartPointer<vtkImageActor> ImageActor(const std::vector<uint8_t>& rgba, int w, int h) {
  vtkNew<vtkUnsignedCharArray> px;
  px->SetNumberOfComponents(3);
  px->SetNumberOfTuples(vtkIdType(w) * h);
  uint8_t* dst = px->GetPointer(0);
  for (int y = 0; y < h; y++)
    for (int x = 0; x < w; x++)
      for (int c = 0; c < 3; c++) dst[3 * (size_t(y) * w + x) + c] = rgba[4 * (size_t(h - 1 - y) * w + x) + c];
  vtkNew<vtkImageData> img;
  img->SetDimensions(w, h, 1);
  img->GetPointData()->SetScalars(px);
  auto a = vtkSmartPointer<vtkImageActor>::New();
  a->SetInputData(img);
  a->InterpolateOff();
  return a;
}

// A renderer that shows a w x h image pixel for pixel.
vtkSmartPointer<vtkRenderer> ImageRenderer(const std::vector<uint8_t>& rgba, int w, int h) {
  auto r = vtkSmartPointer<vtkRenderer>::New();
  r->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
  r->AddActor(ImageActor(rgba, w, h));
  vtkCamera* c = r->GetActiveCamera();
  c->ParallelProjectionOn();
  c->SetFocalPoint(0.5 * w - 0.5, 0.5 * h - 0.5, 0);
  c->SetPosition(0.5 * w - 0.5, 0.5 * h - 0.5, 10);
  c->SetViewUp(0, 1, 0);
  c->SetParallelScale(0.5 * h);
  r->ResetCameraClippingRange();
  return r;
}

// Normalised viewport of a window rectangle (y from the top).
void SetViewport(vtkRenderer* r, const layout::Rect& px, int W, int H) {
  r->SetViewport(double(px.x0) / W, double(H - px.y1) / H, double(px.x1) / W, double(H - px.y0) / H);
}

// What the side-by-side image shows besides the two surfaces.
struct Picture {
  std::string mcCaption, btCaption;
  const DistanceColors* colors = nullptr;  // null: surfaces in the level colour, no bar
  bool inset = false;
  btv_camera insetCamera{};
  std::vector<uint8_t> btInset;  // the BT inset image (insetCamera's size)
  layout::Rect marked{};         // the region the insets show, in a half's pixels
};

// Renders the MC mesh (left) and the BT image (right) in one window, with the insets,
// the marked region and the colour bar, and writes the PNG.
double RenderSideBySide(vtkPolyData* mc, const std::vector<uint8_t>& btRgba, const btv_camera& cam,
                        const Picture& pic, const std::string& path) {
  const int w = int(cam.width), h = int(cam.height), lh = layout::LegendHeight(h);
  const int W = 2 * w, H = h + lh;
  vtkNew<vtkRenderWindow> win;
  win->SetOffScreenRendering(1);
  win->SetMultiSamples(0);  // the BT half has one ray per pixel: no antialiasing on either side
  win->SetSize(W, H);
  win->SetNumberOfLayers(2);

  // Left: VTK's MC mesh, lit like btvol's renderer (Blinn-Phong headlight, same factors),
  // coloured through the lookup table by its distances where the picture has them.
  vtkNew<vtkPolyDataMapper> mapper;
  if (pic.colors) {
    mapper->SetInputData(pic.colors->mc);
    mapper->SetLookupTable(pic.colors->lut);
    mapper->SetScalarRange(0, pic.colors->top);
    mapper->SetColorModeToMapScalars();
    mapper->ScalarVisibilityOn();
    mapper->InterpolateScalarsBeforeMappingOn();
  } else {
    mapper->SetInputData(mc);
    mapper->ScalarVisibilityOff();
  }
  vtkNew<vtkActor> actor;
  actor->SetMapper(mapper);
  vtkProperty* p = actor->GetProperty();
  p->SetColor(kSurface[0], kSurface[1], kSurface[2]);
  p->SetAmbientColor(kSurface[0], kSurface[1], kSurface[2]);
  p->SetAmbient(0.15);
  p->SetDiffuse(0.75);
  p->SetSpecular(0.25);
  p->SetSpecularColor(1, 1, 1);
  p->SetSpecularPower(40);
  p->SetInterpolationToPhong();
  vtkNew<vtkRenderer> left;
  SetViewport(left, {0, 0, w, h}, W, H);
  left->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
  left->AddActor(actor);
  left->AddViewProp(Label("MC", pic.mcCaption, h));
  SetCamera(left->GetActiveCamera(), cam);
  left->ResetCameraClippingRange();
  win->AddRenderer(left);

  // Right: btvol's ray-traced image, pixel for pixel.
  vtkSmartPointer<vtkRenderer> right = ImageRenderer(btRgba, w, h);
  SetViewport(right, {w, 0, W, h}, W, H);
  right->AddViewProp(Label("BT", pic.btCaption, h));
  win->AddRenderer(right);

  // The legend strip, with the colour bar.
  vtkNew<vtkRenderer> legend;
  SetViewport(legend, {0, h, W, H}, W, H);
  legend->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
  vtkNew<vtkScalarBarActor> bar;
  vtkNew<vtkTextActor> title;
  if (pic.colors) {
    const layout::Rect b = layout::ColorBar(w, h);
    bar->SetLookupTable(pic.colors->lut);
    bar->SetOrientationToHorizontal();
    bar->SetNumberOfLabels(6);
    bar->SetLabelFormat("%.3g");
    bar->UnconstrainedFontSizeOn();
    bar->GetLabelTextProperty()->SetFontSize(std::max(10, h / 48));
    vtkTextProperty* labels = bar->GetLabelTextProperty();
    labels->SetColor(1, 1, 1);
    labels->BoldOff();
    labels->ItalicOff();
    labels->ShadowOff();
    // The title on its own line above the bar (the bar's own title shares the labels' row).
    title->SetInput(pic.colors->title.c_str());
    title->GetTextProperty()->SetFontSize(std::max(12, h / 40));
    title->GetTextProperty()->SetColor(1, 1, 1);
    title->GetTextProperty()->SetJustificationToCentered();
    title->GetTextProperty()->SetVerticalJustificationToTop();
    title->GetPositionCoordinate()->SetCoordinateSystemToViewport();
    title->GetPositionCoordinate()->SetValue(w, lh - layout::ColorBar(w, h).y0 + h);  // the bar box's top
    legend->AddViewProp(title);
    bar->GetPositionCoordinate()->SetCoordinateSystemToViewport();
    bar->GetPositionCoordinate()->SetValue(b.x0, H - b.y1);
    bar->GetPosition2Coordinate()->SetCoordinateSystemToViewport();
    bar->GetPosition2Coordinate()->SetValue(b.x1 - b.x0, b.y1 - b.y0);
    bar->SetMaximumWidthInPixels(b.x1 - b.x0);
    bar->SetMaximumHeightInPixels(b.y1 - b.y0);
    legend->AddViewProp(bar);
  }
  win->AddRenderer(legend);

  // The insets (layer 1, cleared to the background) and the overlay with the frames.
  vtkNew<vtkRenderer> overlay;
  overlay->SetLayer(1);
  overlay->SetViewport(0, 0, 1, 1);
  vtkNew<vtkRenderer> mcInset;
  vtkSmartPointer<vtkRenderer> btInset;
  if (pic.inset) {
    const int iw = int(pic.insetCamera.width), ih = int(pic.insetCamera.height);
    for (int side = 0; side < 2; side++) {
      const layout::Rect r = layout::Inset(w, h, side);
      const layout::Rect inner{r.x0 + 2, r.y0 + 2, r.x0 + 2 + iw, r.y0 + 2 + ih};
      vtkRenderer* ren = nullptr;
      if (side == 0) {
        ren = mcInset;
        ren->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
        ren->AddActor(actor);
        SetCamera(ren->GetActiveCamera(), pic.insetCamera);
        ren->ResetCameraClippingRange();
      } else {
        btInset = ImageRenderer(pic.btInset, iw, ih);
        ren = btInset;
      }
      ren->SetLayer(1);
      ren->SetPreserveColorBuffer(0);
      SetViewport(ren, inner, W, H);
      win->AddRenderer(ren);
      overlay->AddViewProp(Frame(r, H));
      layout::Rect m = pic.marked;
      m.x0 += side * w;
      m.x1 += side * w;
      overlay->AddViewProp(Frame(m, H, 1.5));
    }
  }
  win->AddRenderer(overlay);

  auto t0 = Clock::now();
  win->Render();
  const double ms = Ms(t0);
  vtkNew<vtkWindowToImageFilter> grab;
  grab->SetInput(win);
  grab->SetInputBufferTypeToRGB();
  grab->ReadFrontBufferOff();
  grab->Update();
  vtkNew<vtkPNGWriter> png;
  png->SetInputConnection(grab->GetOutputPort());
  png->SetFileName(path.c_str());
  png->Write();
  if (png->GetErrorCode() != 0) throw std::runtime_error("cannot write " + path);
  return ms;
}

// The embedded default's size; its truth is sampled for the deviation on a grid 4x
// finer (bucky(253) is the same molecule at a quarter of the spacing).
constexpr size_t kBuckyN = 64, kBuckyFineN = 4 * (kBuckyN - 1) + 1;

// Each surface's true closest-point distance (deviation.h) at o.samples points uniform
// by area: MC and FlyingEdges on their triangles, BT on its exact surface, the kernel's
// exact reconstruction on its own surface, the BT mesh's flat triangles.
struct DeviationReport {
  std::string field;
  double voxel = 1, seconds = 0;
  long long referencePoints = 0;
  int seed = 3;  // the BT seeds' subdivisions: seed and seed + 1
  deviation::Stats mc, fe, exact, flat;
  std::array<deviation::Stats, 2> bt;
};

// The true surface of `field` around `image` (the embedded default's from its fine
// grid), for the deviation and the distance colouring.
std::unique_ptr<deviation::SurfaceDistance> TrueSurface(const Options& o, const fields::Field& field,
                                                        vtkImageData* image) {
  double h[3], b[6];
  image->GetSpacing(h);
  image->GetBounds(b);
  if (o.input.empty() && o.field.empty()) {
    vtkSmartPointer<vtkImageData> fine = Bucky(kBuckyFineN);
    fine->SetSpacing(0.25, 0.25, 0.25);
    return std::make_unique<deviation::SurfaceDistance>(field, fine, 0.25);
  }
  return std::make_unique<deviation::SurfaceDistance>(field, fields::Vec3{b[0], b[2], b[4]},
                                                      fields::Vec3{b[1], b[3], b[5]}, h[0] / 4);
}

DeviationReport MeasureDeviation(const Options& o, const deviation::SurfaceDistance& truth,
                                 const fields::Field& field, vtkImageData* image, vtkPolyData* mc, vtkPolyData* fe,
                                 vtkPolyData* btMesh, const btv_bt* btv, vtkBTIsosurface* bt, double iso) {
  std::printf("measuring each surface's distance to the true %s surface (--no-deviation skips it)...\n",
              field.name.c_str());
  std::fflush(stdout);
  DeviationReport r;
  r.field = field.name;
  double h[3];
  image->GetSpacing(h);
  r.voxel = h[0];
  const auto t0 = Clock::now();
  auto measure = [&](const std::vector<fields::Vec3>& pts) { return deviation::Summarize(truth.Distances(pts)); };
  r.mc = measure(deviation::SampleTriangles(mc, o.samples, 1));
  r.fe = measure(deviation::SampleTriangles(fe, o.samples, 1));
  // The BT surface seeded from meshes of s and s + 1 subdivisions, s = max(3, the
  // displayed mesh's): a seed must resolve the surface (btvol::sampling), which one
  // subdivision does not where it ripples within a cube. Both seeds sample the same
  // surface, so their figures agree up to sampling noise.
  r.seed = std::max(3, o.subdivisions);
  for (int i = 0; i < 2; i++) r.bt[size_t(i)] = measure(SurfaceSamples(btv, nullptr, iso, r.seed + i, o.samples));
  btv_reconstruction* rec = Reconstruct(image, bt);
  if (rec) r.exact = measure(SurfaceSamples(btv, rec, iso, r.seed, o.samples));
  btv_reconstruction_free(rec);
  r.flat = measure(deviation::SampleTriangles(btMesh, o.samples, 1));
  r.referencePoints = static_cast<long long>(truth.ReferencePoints());
  r.seconds = Ms(t0) / 1000;
  return r;
}

// First-order distance |f - iso| / |grad f| of the BT field at each point (world units),
// on every core.
std::vector<double> FirstOrderDistances(const btv_bt* btv, double iso, const std::vector<fields::Vec3>& p) {
  std::vector<double> out(p.size());
  std::vector<btv_status> status(std::max(1u, std::thread::hardware_concurrency()), BTV_STATUS_OK);
  std::vector<std::thread> pool;
  for (size_t t = 0; t < status.size(); t++)
    pool.emplace_back([&, t]() {
      for (size_t i = t; i < p.size(); i += status.size()) {
        double v = 0, g[3];
        const btv_status s = btv_bt_value_gradient(btv, p[i].data(), &v, g);
        if (s != BTV_STATUS_OK) status[t] = s;
        const double n = std::sqrt(g[0] * g[0] + g[1] * g[1] + g[2] * g[2]);
        out[i] = n > 0 ? std::fabs(v - iso) / n : 0.0;
      }
    });
  for (auto& th : pool) th.join();
  for (btv_status s : status) Check(s, "btv_bt_value_gradient");
  return out;
}

// The exact distance from each point to a mesh's triangles (world units), on every core.
std::vector<double> DistancesToMesh(vtkStaticCellLocator* cells, const std::vector<fields::Vec3>& p) {
  std::vector<double> out(p.size());
  const size_t threads = std::max(1u, std::thread::hardware_concurrency());
  std::vector<std::thread> pool;
  for (size_t t = 0; t < threads; t++)
    pool.emplace_back([&, t]() {
      vtkNew<vtkGenericCell> cell;
      for (size_t i = t; i < p.size(); i += threads) {
        double closest[3], d2 = 0;
        vtkIdType id;
        int sub;
        cells->FindClosestPoint(p[i].data(), closest, cell, id, sub, d2);
        out[i] = std::sqrt(d2);
      }
    });
  for (auto& th : pool) th.join();
  return out;
}

// "mean M, max X voxel": a surface's figures for the image.
std::string DistanceCaption(const deviation::Stats& d, double voxel) {
  char buf[128];
  std::snprintf(buf, sizeof buf, "distance to the true surface: mean %.3g, max %.3g voxel", d.mean / voxel,
                d.max / voxel);
  return buf;
}

// Prints the report; true when the --check rules hold.
bool PrintDeviation(const DeviationReport& r, const Options& o, const std::string& kernelName) {
  const double h = r.voxel;
  const deviation::Stats &dMC = r.mc, &dExact = r.exact;
  const auto& dBT = r.bt;
  std::printf("deviation from the true %s surface: closest-point distance in voxels (h = %.4g), %zu points "
              "uniform by area on each surface (%lld reference points, %.1f s):\n",
              r.field.c_str(), h, o.samples, r.referencePoints, r.seconds);
  std::printf("  BT and the exact reconstruction: %s\n", kernelName.c_str());
  std::printf("  %-30s %10s %10s %10s %10s\n", "surface", "mean", "RMS", "p95", "max");
  auto row = [&](const std::string& name, const deviation::Stats& d) {
    std::printf("  %-30s %10.4g %10.4g %10.4g %10.4g\n", name.c_str(), d.mean / h, d.rms / h, d.p95 / h, d.max / h);
  };
  row("MC (vtkMarchingCubes)", dMC);
  row("FlyingEdges", r.fe);
  row("BT exact surface", dBT[0]);
  if (dExact.points) row("exact kernel reconstruction", dExact);
  row("BT mesh, flat triangles", r.flat);
  std::printf("  BT/MC: mean %.3f, RMS %.3f, p95 %.3f, max %.3f\n", dBT[0].mean / dMC.mean, dBT[0].rms / dMC.rms,
              dBT[0].p95 / dMC.p95, dBT[0].max / dMC.max);
  if (dExact.points)
    std::printf("  BT/exact reconstruction: mean %.3f, RMS %.3f, max %.3f\n", dBT[0].mean / dExact.mean,
                dBT[0].rms / dExact.rms, dBT[0].max / dExact.max);
  auto spread = [&](double deviation::Stats::*m) {
    double lo = INFINITY, hi = 0;
    for (const auto& d : dBT) {
      lo = std::min(lo, d.*m);
      hi = std::max(hi, d.*m);
    }
    return lo > 0 ? (hi - lo) / lo : 0.0;
  };
  const double spreadMean = spread(&deviation::Stats::mean), spreadRms = spread(&deviation::Stats::rms);
  std::printf("  BT seeded from meshes of %d and %d subdivisions: mean %.4g %.4g (spread %.2f%%), RMS %.4g %.4g "
              "(spread %.2f%%)\n",
              r.seed, r.seed + 1, dBT[0].mean / h, dBT[1].mean / h, 100 * spreadMean, dBT[0].rms / h,
              dBT[1].rms / h, 100 * spreadRms);
  bool ok = dBT[0].mean <= o.checkMeanRatio * dMC.mean && dBT[0].max < dMC.max && spreadMean <= 0.02;
  std::string exactRule;
  if (o.checkExactRatio > 0) {
    ok = ok && dExact.points && dBT[0].mean <= o.checkExactRatio * dExact.mean;
    char buf[96];
    std::snprintf(buf, sizeof buf, ", BT mean <= %g of the exact reconstruction's", o.checkExactRatio);
    exactRule = buf;
  }
  std::printf("  required: BT mean <= %g of MC's, BT max < MC's, the two seeds' means within 2%%%s: %s\n",
              o.checkMeanRatio, exactRule.c_str(), ok ? "met" : "NOT met");
  return ok;
}

int Run(const Options& o) {
  // ---- the volume
  std::unique_ptr<fields::Field> field;
  vtkSmartPointer<vtkImageData> image;
  std::string what;
  double iso = o.iso;
  if (!o.field.empty()) field = MakeField(o.field);
  if (field && o.input.empty()) {
    int n = o.n > 0 ? o.n : (field->name == "sphere" ? 32 : field->name == "torus" ? 48 : 41);
    image = Sample(*field, n);
    if (!o.haveIso) iso = field->iso;
    what = field->name + " " + std::to_string(n) + "^3";
  } else if (o.input.empty()) {
    image = Bucky(kBuckyN);
    if (!o.haveIso) iso = 50.0;
    what = "bucky 64^3 (embedded default)";
    field = std::make_unique<SyntheticField>(BTV_SYNTHETIC_BUCKY, kBuckyN, "bucky", iso);
  } else {
    image = Read(o);
    double r[2];
    image->GetPointData()->GetScalars()->GetRange(r, 0);
    if (!o.haveIso) iso = field ? field->iso : 0.5 * (r[0] + r[1]);
    int d[3];
    image->GetDimensions(d);
    double sp[3], org[3];
    image->GetSpacing(sp);
    image->GetOrigin(org);
    char buf[512];
    std::snprintf(buf, sizeof buf, "%s %dx%dx%d %s, range [%g, %g], spacing (%g, %g, %g), origin (%g, %g, %g)",
                  o.input.c_str(), d[0], d[1], d[2], image->GetPointData()->GetScalars()->GetDataTypeAsString(), r[0],
                  r[1], sp[0], sp[1], sp[2], org[0], org[1], org[2]);
    what = buf;
  }
  if (!o.saveVolume.empty()) Save(image, o.saveVolume);
  std::printf("volume: %s, iso %g\n", what.c_str(), iso);

  // ---- the three isosurface extractions
  vtkNew<vtkMarchingCubes> mc;
  mc->SetInputData(image);
  mc->SetValue(0, iso);
  mc->ComputeNormalsOn();
  mc->ComputeScalarsOff();
  auto t0 = Clock::now();
  mc->Update();
  const double msMC = Ms(t0);

  vtkNew<vtkFlyingEdges3D> fe;
  fe->SetInputData(image);
  fe->SetValue(0, iso);
  fe->ComputeNormalsOn();
  fe->ComputeScalarsOff();
  t0 = Clock::now();
  fe->Update();
  const double msFE = Ms(t0);

  vtkNew<vtkBTIsosurface> bt;
  bt->SetInputData(image);
  bt->SetValue(0, iso);
  bt->SetKernelType(KernelType(o.kernel));
  bt->SetSigma(o.sigma);
  bt->SetRadius(o.radius);
  bt->SetRefinement(o.refinement);
  auto index = [](const std::string& name, const char* const* names, int n, const char* what) {
    for (int i = 0; i < n; i++)
      if (name == names[i]) return i;
    throw std::runtime_error(std::string(what));
  };
  bt->SetFitMode(index(o.fit, kFitNames, 2, "--fit must be interpolate or least-squares"));
  bt->SetBoundaryMode(index(o.boundary, kBoundaryNames, 3, "--boundary must be clamp, zero or mirror"));
  bt->SetMeshSubdivisions(o.subdivisions);
  bt->Update();
  const btv_bt* btv = bt->GetBTVolume();
  if (!btv) throw std::runtime_error("vtkBTIsosurface failed (see the error above)");
  vtkPolyData* btMesh = bt->GetOutput();
  const std::string kernelName = o.kernel + ", refinement " + std::to_string(o.refinement);
  const std::string meshing = o.subdivisions == 0
    ? "error-driven, tolerance " + std::to_string(bt->GetMeshTolerance()) + " voxel"
    : std::to_string(o.subdivisions) + " subdivisions";
  std::printf("surfaces: MC %lld triangles, FlyingEdges %lld, BT %lld (%s, %s)\n",
              static_cast<long long>(mc->GetOutput()->GetNumberOfPolys()),
              static_cast<long long>(fe->GetOutput()->GetNumberOfPolys()),
              static_cast<long long>(btMesh->GetNumberOfPolys()), kernelName.c_str(), meshing.c_str());
  if (btMesh->GetNumberOfPolys() == 0 || mc->GetOutput()->GetNumberOfPolys() == 0)
    throw std::runtime_error("empty surface: is the iso value inside the data range?");
  if (o.check && !field) throw std::runtime_error("--check needs a known truth: --field or the embedded default");
  if (o.check && !o.deviation) throw std::runtime_error("--check needs the deviation (drop --no-deviation)");
  // The true surface, where one is known: for the deviation and the colours.
  const bool colorByDistance = o.render && o.color == "distance";
  std::unique_ptr<deviation::SurfaceDistance> truth;
  if (field && (o.deviation || colorByDistance)) {
    const auto t1 = Clock::now();
    truth = TrueSurface(o, *field, image);
    std::printf("true %s surface: %lld reference points (%.1f s)\n", field->name.c_str(),
                static_cast<long long>(truth->ReferencePoints()), Ms(t1) / 1000);
  }
  // Measured before the image, whose captions show the figures.
  std::optional<DeviationReport> dev;
  if (truth && o.deviation)
    dev = MeasureDeviation(o, *truth, *field, image, mc->GetOutput(), fe->GetOutput(), btMesh, btv, bt, iso);

  // ---- the side-by-side image
  double msRender = 0, msVtkRender = 0;
  bool gpuOk = true;  // the GPU image is within the parity bound (or was not made)
  std::string renderedOn = "CPU";
  if (o.render) {
    if (!std::getenv("DISPLAY"))
      throw std::runtime_error(
          "no X display: Debian's VTK renders through X only; run under `xvfb-run -a` (or pass --no-render)");
    btv_camera cam;
    const double up[3] = {0, 0, 1};
    Check(btv_camera_frame(btv, o.view.data(), up, o.perspective ? 1 : 0, uint32_t(o.width), uint32_t(o.height),
                           &cam),
          "btv_camera_frame");
    // Zoom onto the surface: btv_camera_frame frames the whole volume box.
    double vb[6], sb[6];
    image->GetBounds(vb);
    mc->GetOutput()->GetBounds(sb);
    auto radius = [](const double* b) {
      return 0.5 * std::sqrt((b[1] - b[0]) * (b[1] - b[0]) + (b[3] - b[2]) * (b[3] - b[2]) + (b[5] - b[4]) * (b[5] - b[4]));
    };
    const double zoom = std::min(1.0, 0.8 * radius(sb) / radius(vb));
    for (int a = 0; a < 3; a++) {
      const double c = 0.5 * (sb[2 * a] + sb[2 * a + 1]);
      cam.eye[a] += c - cam.target[a];
      cam.target[a] = c;
    }
    if (cam.projection == BTV_PROJECTION_ORTHOGRAPHIC) {
      cam.ortho_height *= zoom;
    } else {
      for (int a = 0; a < 3; a++) cam.eye[a] = cam.target[a] + zoom * (cam.eye[a] - cam.target[a]);
    }
    double spacing[3];
    image->GetSpacing(spacing);
    const double voxel = spacing[0];

    // The colours: each surface's distance to the truth; with no truth, to the other
    // surface (MC's points: first-order distance |f - iso| / |grad f| of the BT field;
    // BT's hits: the exact distance to MC's triangles).
    std::optional<DistanceColors> colors;
    vtkNew<vtkStaticCellLocator> mcCells;
    const auto tColors = Clock::now();
    if (colorByDistance) {
      std::printf("colouring both surfaces by their distance to the %s surface (--color surface skips it)...\n",
                  truth ? "true" : "other");
      std::fflush(stdout);
    }
    if (colorByDistance && truth) {
      auto d = [&](const std::vector<fields::Vec3>& p) { return truth->Distances(p); };
      colors = MakeDistanceColors(mc->GetOutput(), voxel, "distance to the true surface (voxels)", 1500000, d, d);
    } else if (colorByDistance) {
      mcCells->SetDataSet(mc->GetOutput());
      mcCells->BuildLocator();
      auto toBt = [&](const std::vector<fields::Vec3>& p) { return FirstOrderDistances(btv, iso, p); };
      auto toMc = [&](const std::vector<fields::Vec3>& p) { return DistancesToMesh(mcCells, p); };
      colors = MakeDistanceColors(mc->GetOutput(), voxel,
                                  "distance between the MC and BT surfaces (voxels): no true surface is known",
                                  3000000, toBt, toMc);
    }
    const double msMcColors = Ms(tColors);

    btv_iso_level level{iso, {kSurface[0], kSurface[1], kSurface[2]}, 1.0f};
    btv_render_options ro{{float(kBackground[0]), float(kBackground[1]), float(kBackground[2]), 1.0f}, 1};
    std::vector<uint8_t> rgba(4 * size_t(o.width) * size_t(o.height));
    std::vector<float> depth(size_t(o.width) * size_t(o.height));
    auto renderBt = [&](const btv_camera& c, std::vector<uint8_t>& px, std::vector<float>* dp) {
      if (colors) {
        btv_color_map map{colors->table.data(), size_t(layout::kColors), {0.0, colors->top}, {0.5f, 0.5f, 0.5f}};
        const btv_status st =
            btv_render_cpu_colored(btv, &c, &level, 1, &ro, &map, HitDistance, &*colors, px.data(), px.size(),
                                   dp ? dp->data() : nullptr, dp ? dp->size() : 0);
        if (!colors->error.empty()) throw std::runtime_error("distance of the BT hits: " + colors->error);
        Check(st, "btv_render_cpu_colored");
      } else {
        Check(btv_render_cpu(btv, &c, &level, 1, &ro, px.data(), px.size(), dp ? dp->data() : nullptr,
                             dp ? dp->size() : 0),
              "btv_render_cpu");
      }
    };
    t0 = Clock::now();
    renderBt(cam, rgba, &depth);
    msRender = Ms(t0);
    // The renderer's own time: without the distances the colours ask for.
    const double msColorHits = colors ? colors->hitMs : 0;
    msRender -= msColorHits;
    std::string label = "btvol exact isosurface";
    if (o.gpu) {
      std::vector<uint8_t> gpu(rgba.size());
      GpuFrame g;
      if (RenderGpu(btv, cam, level, ro, gpu, g)) {
        size_t within = 0;
        double sum = 0;
        for (size_t i = 0; i < gpu.size(); i += 4) {
          int worst = 0;
          for (int k = 0; k < 3; k++) {
            const int d = std::abs(int(gpu[i + k]) - int(rgba[i + k]));
            sum += d;
            worst = std::max(worst, d);
          }
          within += worst <= 2;
        }
        const double mean = sum / (3.0 * double(gpu.size() / 4));
        const double frac = double(within) / double(gpu.size() / 4);
        gpuOk = mean <= 1.0 && frac >= 0.995;
        std::printf("GPU (%s): %.1f ms, %u tetrahedra drawn; vs CPU (%.1f ms): mean diff %.4f/255, %.3f%% of pixels "
                    "within 2/255: %s\n",
                    g.adapter.c_str(), g.ms, g.drawnTets, msRender, mean, 100 * frac,
                    gpuOk ? "within the parity bound" : "OUTSIDE the parity bound");
        rgba.swap(gpu);
        msRender = g.ms;
        renderedOn = "GPU";
        label += " on the GPU";
      }
    }

    // The zoomed inset: the same view around the visible point where MC is furthest off.
    Picture pic;
    pic.colors = colors ? &*colors : nullptr;
    fields::Vec3 focus;
    if (colors && InsetFocus(*colors, cam, depth, vb, &focus)) {
      const layout::Rect r = layout::Inset(o.width, o.height, 0);
      pic.insetCamera = InsetCamera(cam, focus, voxel, r.x1 - r.x0 - 4, r.y1 - r.y0 - 4);
      pic.btInset.resize(4 * size_t(pic.insetCamera.width) * pic.insetCamera.height);
      renderBt(pic.insetCamera, pic.btInset, nullptr);
      const View view(cam);
      double x = 0, y = 0, t = 0;
      view.Project(cam, focus, &x, &y, &t);
      const double hh = 0.5 * kInsetVoxels * voxel / view.PixelSize(cam, t);
      const double hw = hh * double(pic.insetCamera.width) / double(pic.insetCamera.height);
      pic.marked = {int(std::lround(x - hw)), int(std::lround(y - hh)), int(std::lround(x + hw)),
                    int(std::lround(y + hh))};
      pic.inset = true;
      std::printf("inset: %g voxels high around (%.4g, %.4g, %.4g), where MC is among its furthest tenth from the %s "
                  "surface\n",
                  kInsetVoxels, focus[0], focus[1], focus[2], truth ? "true" : "BT");
    }
    if (colors)
      std::printf("colours: %s, 0 to %g; MC at its points after %d linear subdivisions (%lld points), BT at "
                  "each hit; %.1f s (%.1f s of it for the BT hits, inset included)\n",
                  colors->title.c_str(), colors->top, colors->subdivisions,
                  static_cast<long long>(colors->mc->GetNumberOfPoints()), (msMcColors + colors->hitMs) / 1000,
                  colors->hitMs / 1000);

    char buf[256];
    std::snprintf(buf, sizeof buf, "vtkMarchingCubes (trilinear): %lld triangles in %.0f ms",
                  static_cast<long long>(mc->GetOutput()->GetNumberOfPolys()), msMC);
    pic.mcCaption = buf;
    std::snprintf(buf, sizeof buf, " (%s)\nconvolve %.0f ms, exact ray-cubic roots %.0f ms (%s), no mesh",
                  kernelName.c_str(), 1000 * bt->GetConvolveTime(), msRender, renderedOn.c_str());
    pic.btCaption = label + buf;
    if (dev) {
      pic.mcCaption += "\n" + DistanceCaption(dev->mc, dev->voxel);
      pic.btCaption += "\n" + DistanceCaption(dev->bt[0], dev->voxel);
    }
    msVtkRender = RenderSideBySide(mc->GetOutput(), rgba, cam, pic, o.output);
    std::printf("image: %s (%dx%d: MC left, BT right, legend below)\n", o.output.c_str(), 2 * o.width,
                o.height + layout::LegendHeight(o.height));
  }

  std::printf("timings (ms): MC %.1f, FlyingEdges %.1f, BT convolve %.1f, BT mesh %.1f", msMC, msFE,
              1000 * bt->GetConvolveTime(), 1000 * bt->GetMeshTime());
  if (o.render)
    std::printf(", BT render %.1f (%dx%d, %s), VTK render %.1f", msRender, o.width, o.height, renderedOn.c_str(),
                msVtkRender);
  std::printf("\n");

  // ---- deviation from the true surface
  if (!dev) return 0;
  if (o.check && !gpuOk) {
    std::printf("the GPU image is outside the CPU parity bound\n");
    return 1;
  }
  const bool ok = PrintDeviation(*dev, o, kernelName);
  return (o.check && !ok) ? 1 : 0;
}

}  // namespace

int main(int argc, char** argv) {
  try {
    return Run(Parse(argc, argv));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "btvol_demo: %s\n", e.what());
    return 2;
  }
}
