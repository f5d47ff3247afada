// btvol_demo: vtkMarchingCubes / vtkFlyingEdges3D next to btvol's exact BT isosurface on
// the same volume and iso value, rendered with the same camera into one side-by-side
// PNG, with timings and, for the analytic test fields, each surface's distance to the
// true isosurface.
//
//   btvol_demo                          the embedded default (C60 "bucky", 64^3, iso 50)
//   btvol_demo head.nii.gz --iso 80     a volume read by VTK (.vti .mhd .mha .nrrd .nhdr
//                                       .vtk .nii .nii.gz, or .raw with --dims/--type) or,
//                                       where VTK has no reader, by btvol (.npy .npz .dx
//                                       .inv3)
//   btvol_demo --field torus --check    an analytic field; fail unless BT beats MC
//
// Run `btvol_demo --help` for every option. Rendering needs an X display (Debian's VTK
// 9.1 renders through GLX only): run it under `xvfb-run -a` on a headless machine.
#include "btvol.h"
#include "deviation.h"
#include "fields.h"
#include "vtkBTIsosurface.h"

#include <vtkActor.h>
#include <vtkAlgorithm.h>
#include <vtkCamera.h>
#include <vtkCellArray.h>
#include <vtkCellArrayIterator.h>
#include <vtkCoordinate.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFlyingEdges3D.h>
#include <vtkFloatArray.h>
#include <vtkImageActor.h>
#include <vtkImageData.h>
#include <vtkImageReader2.h>
#include <vtkMarchingCubes.h>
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
#include <vtkProperty.h>
#include <vtkRenderWindow.h>
#include <vtkRenderer.h>
#include <vtkSmartPointer.h>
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
#include <memory>
#include <optional>
#include <sstream>
#include <stdexcept>
#include <string>
#include <vector>

namespace {

const char* kUsage = R"(usage: btvol_demo [INPUT] [options]

INPUT is read by extension: .vti .mhd .mha .nrrd .nhdr .vtk .nii .nii.gz (VTK's readers),
.npy .npz .dx .inv3 (btvol's, through btv_volume_read), or .raw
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
  --kernel K          prefiltered-bspline (default) | catmull-rom | bspline | tent | box |
                      mitchell | gaussian | lanczos
  --sigma S --radius R   gaussian sigma / support, lanczos lobes
  --fit F             kernel fit: interpolate (default) | least-squares
  --boundary B        convolution boundary: clamp (default) | zero | mirror
  --refinement R      BT cubes per voxel edge, 1..4 (default 1)
  --subdivisions S    BT mesh cells per cube edge, 1..8 (default 1: about 3x the
                      triangles of MC; the BT half of the image is ray traced, not meshed)
  --size WxH          size of each half (default 800x600)
  --view X,Y,Z        view direction (default -1,-0.65,-0.5); up is +z
  --perspective       perspective camera (default orthographic)
  --samples N         points per surface for the deviation, uniform by area (default 20000)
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

struct Options {
  std::string input, output = "btvol_demo.png", rawType, field, kernel = "prefiltered-bspline";
  std::string saveVolume, fit = "interpolate", boundary = "clamp";
  std::array<int, 3> dims{0, 0, 0};
  std::array<double, 3> spacing{1, 1, 1}, origin{0, 0, 0};
  std::array<double, 3> view{-1.0, -0.65, -0.5};
  bool haveIso = false, render = true, deviation = true, check = false, perspective = false, gpu = false;
  double iso = 0, sigma = 1.0, checkMeanRatio = 0.25, checkExactRatio = 0;
  int radius = 2, refinement = 1, subdivisions = 1, n = 0, width = 800, height = 600;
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
  if (k == "box") return vtkBTIsosurface::BOX;
  if (k == "tent") return vtkBTIsosurface::TENT;
  if (k == "bspline") return vtkBTIsosurface::CUBIC_BSPLINE;
  if (k == "prefiltered-bspline") return vtkBTIsosurface::PREFILTERED_BSPLINE;
  if (k == "catmull-rom") return vtkBTIsosurface::CATMULL_ROM;
  if (k == "mitchell") return vtkBTIsosurface::MITCHELL_NETRAVALI;
  if (k == "gaussian") return vtkBTIsosurface::GAUSSIAN;
  if (k == "lanczos") return vtkBTIsosurface::LANCZOS;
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
  img->GetPointData()->SetScalars(a);
  return img;
}

vtkSmartPointer<vtkImageData> Read(const Options& o) {
  const std::string& f = o.input;
  vtkSmartPointer<vtkAlgorithm> reader;
  if (EndsWith(f, ".npy") || EndsWith(f, ".npz") || EndsWith(f, ".dx") || EndsWith(f, ".inv3")) {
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
    // translation; a rotation is ignored (like the direction matrix of every input).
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
      out.precision(17);
      out << "NRRD0004\ntype: float\ndimension: 3\nspace dimension: 3\nsizes: " << d[0] << " " << d[1] << " "
          << d[2] << "\nspace directions: (" << sp[0] << ",0,0) (0," << sp[1] << ",0) (0,0," << sp[2]
          << ")\nspace origin: (" << org[0] << "," << org[1] << "," << org[2]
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
  for (int a = 0; a < 3; a++) org[a] += sp[a] * e[2 * a];
  vtkDataArray* scalars = image->GetPointData()->GetScalars();
  std::vector<double> values(static_cast<size_t>(scalars->GetNumberOfTuples()));
  for (size_t i = 0; i < values.size(); i++) values[i] = scalars->GetComponent(vtkIdType(i), 0);
  btv_volume* vol = nullptr;
  Check(btv_volume_new(BTV_DTYPE_F64, values.data(), values.size(), size_t(d[0]), size_t(d[1]), size_t(d[2]), sp,
                       org, &vol),
        "btv_volume_new");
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

const double kBackground[3] = {0.09, 0.10, 0.13};
const float kSurface[3] = {0.85f, 0.72f, 0.45f};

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
  t->GetTextProperty()->SetFontSize(22);
  t->GetTextProperty()->SetColor(1, 1, 1);
  t->GetTextProperty()->SetVerticalJustificationToTop();
  t->GetPositionCoordinate()->SetCoordinateSystemToViewport();  // not the whole window
  t->GetPositionCoordinate()->SetValue(14, height - 12);
  return t;
}

// Renders the MC mesh (left) and the BT image (right) in one window and writes the PNG.
double RenderSideBySide(vtkPolyData* mc, const std::vector<uint8_t>& btRgba, const btv_camera& cam,
                        const std::string& mcCaption, const std::string& btCaption, const std::string& path) {
  const int w = int(cam.width), h = int(cam.height);
  vtkNew<vtkRenderWindow> win;
  win->SetOffScreenRendering(1);
  win->SetMultiSamples(0);  // the BT half has one ray per pixel: no antialiasing on either side
  win->SetSize(2 * w, h);

  // Left: VTK's MC mesh, lit like btvol's renderer (Blinn-Phong headlight, same factors).
  vtkNew<vtkPolyDataMapper> mapper;
  mapper->SetInputData(mc);
  mapper->ScalarVisibilityOff();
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
  left->SetViewport(0, 0, 0.5, 1);
  left->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
  left->AddActor(actor);
  left->AddViewProp(Label("MC", mcCaption, h));
  SetCamera(left->GetActiveCamera(), cam);
  left->ResetCameraClippingRange();
  win->AddRenderer(left);

  // Right: btvol's CPU ray-traced image, pixel for pixel (rows flipped: VTK is bottom-up).
  vtkNew<vtkUnsignedCharArray> px;
  px->SetNumberOfComponents(3);
  px->SetNumberOfTuples(vtkIdType(w) * h);
  uint8_t* dst = px->GetPointer(0);
  for (int y = 0; y < h; y++)
    for (int x = 0; x < w; x++)
      for (int c = 0; c < 3; c++) dst[3 * (size_t(y) * w + x) + c] = btRgba[4 * (size_t(h - 1 - y) * w + x) + c];
  vtkNew<vtkImageData> img;
  img->SetDimensions(w, h, 1);
  img->GetPointData()->SetScalars(px);
  vtkNew<vtkImageActor> imageActor;
  imageActor->SetInputData(img);
  imageActor->InterpolateOff();
  vtkNew<vtkRenderer> right;
  right->SetViewport(0.5, 0, 1, 1);
  right->SetBackground(kBackground[0], kBackground[1], kBackground[2]);
  right->AddActor(imageActor);
  right->AddViewProp(Label("BT", btCaption, h));
  vtkCamera* rc = right->GetActiveCamera();
  rc->ParallelProjectionOn();
  rc->SetFocalPoint(0.5 * w - 0.5, 0.5 * h - 0.5, 0);
  rc->SetPosition(0.5 * w - 0.5, 0.5 * h - 0.5, 10);
  rc->SetViewUp(0, 1, 0);
  rc->SetParallelScale(0.5 * h);
  right->ResetCameraClippingRange();
  win->AddRenderer(right);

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

DeviationReport MeasureDeviation(const Options& o, const fields::Field& field, vtkImageData* image, vtkPolyData* mc,
                                 vtkPolyData* fe, vtkPolyData* btMesh, const btv_bt* btv, vtkBTIsosurface* bt,
                                 double iso) {
  std::printf("measuring each surface's distance to the true %s surface (--no-deviation skips it)...\n",
              field.name.c_str());
  std::fflush(stdout);
  DeviationReport r;
  r.field = field.name;
  double h[3], b[6];
  image->GetSpacing(h);
  image->GetBounds(b);
  r.voxel = h[0];
  const auto t0 = Clock::now();
  std::unique_ptr<deviation::SurfaceDistance> truth;
  if (o.input.empty() && o.field.empty()) {
    vtkSmartPointer<vtkImageData> fine = Bucky(kBuckyFineN);
    fine->SetSpacing(0.25, 0.25, 0.25);
    truth = std::make_unique<deviation::SurfaceDistance>(field, fine, 0.25);
  } else {
    truth = std::make_unique<deviation::SurfaceDistance>(field, fields::Vec3{b[0], b[2], b[4]},
                                                         fields::Vec3{b[1], b[3], b[5]}, h[0] / 4);
  }
  auto measure = [&](const std::vector<fields::Vec3>& pts) { return deviation::Summarize(truth->Distances(pts)); };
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
  r.referencePoints = static_cast<long long>(truth->ReferencePoints());
  r.seconds = Ms(t0) / 1000;
  return r;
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
  if (o.fit == "interpolate") bt->SetFitMode(vtkBTIsosurface::INTERPOLATE);
  else if (o.fit == "least-squares") bt->SetFitMode(vtkBTIsosurface::LEAST_SQUARES);
  else throw std::runtime_error("--fit must be interpolate or least-squares");
  if (o.boundary == "clamp") bt->SetBoundaryMode(vtkBTIsosurface::CLAMP);
  else if (o.boundary == "zero") bt->SetBoundaryMode(vtkBTIsosurface::ZERO);
  else if (o.boundary == "mirror") bt->SetBoundaryMode(vtkBTIsosurface::MIRROR);
  else throw std::runtime_error("--boundary must be clamp, zero or mirror");
  bt->SetMeshSubdivisions(o.subdivisions);
  bt->Update();
  const btv_bt* btv = bt->GetBTVolume();
  if (!btv) throw std::runtime_error("vtkBTIsosurface failed (see the error above)");
  vtkPolyData* btMesh = bt->GetOutput();
  const std::string kernelName = o.kernel + ", refinement " + std::to_string(o.refinement);
  std::printf("surfaces: MC %lld triangles, FlyingEdges %lld, BT %lld (%s, %d subdivisions)\n",
              static_cast<long long>(mc->GetOutput()->GetNumberOfPolys()),
              static_cast<long long>(fe->GetOutput()->GetNumberOfPolys()),
              static_cast<long long>(btMesh->GetNumberOfPolys()), kernelName.c_str(), o.subdivisions);
  if (btMesh->GetNumberOfPolys() == 0 || mc->GetOutput()->GetNumberOfPolys() == 0)
    throw std::runtime_error("empty surface: is the iso value inside the data range?");
  if (o.check && !field) throw std::runtime_error("--check needs a known truth: --field or the embedded default");
  if (o.check && !o.deviation) throw std::runtime_error("--check needs the deviation (drop --no-deviation)");
  // Measured before the image, whose captions show the figures.
  std::optional<DeviationReport> dev;
  if (field && o.deviation)
    dev = MeasureDeviation(o, *field, image, mc->GetOutput(), fe->GetOutput(), btMesh, btv, bt, iso);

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
    btv_iso_level level{iso, {kSurface[0], kSurface[1], kSurface[2]}, 1.0f};
    btv_render_options ro{{float(kBackground[0]), float(kBackground[1]), float(kBackground[2]), 1.0f}, 1};
    std::vector<uint8_t> rgba(4 * size_t(o.width) * size_t(o.height));
    t0 = Clock::now();
    Check(btv_render_cpu(btv, &cam, &level, 1, &ro, rgba.data(), rgba.size(), nullptr, 0), "btv_render_cpu");
    msRender = Ms(t0);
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
    label += " (" + kernelName + ")";
    std::string mcLabel = "vtkMarchingCubes (trilinear)";
    if (dev) {
      mcLabel += "\n" + DistanceCaption(dev->mc, dev->voxel);
      label += "\n" + DistanceCaption(dev->bt[0], dev->voxel);
    }
    msVtkRender = RenderSideBySide(mc->GetOutput(), rgba, cam, mcLabel, label, o.output);
    std::printf("image: %s (%dx%d: MC left, BT right)\n", o.output.c_str(), 2 * o.width, o.height);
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
