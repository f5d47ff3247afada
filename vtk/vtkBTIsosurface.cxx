#include "vtkBTIsosurface.h"

#include "btvol.h"

#include "vtkCellArray.h"
#include "vtkContourValues.h"
#include "vtkDataArray.h"
#include "vtkDataSetAttributes.h"
#include "vtkDoubleArray.h"
#include "vtkExtentTranslator.h"
#include "vtkFloatArray.h"
#include "vtkIdTypeArray.h"
#include "vtkImageData.h"
#include "vtkInformation.h"
#include "vtkInformationIntegerRequestKey.h"
#include "vtkInformationVector.h"
#include "vtkMatrix3x3.h"
#include "vtkNew.h"
#include "vtkObjectFactory.h"
#include "vtkPointData.h"
#include "vtkPoints.h"
#include "vtkPolyData.h"
#include "vtkStreamingDemandDrivenPipeline.h"
#include "vtkUnsignedCharArray.h"

#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <memory>
#include <vector>

vtkStandardNewMacro(vtkBTIsosurface);

// What the cached BT Volume was built from: rebuilt when any of it changes. Not the
// dataset's MTime: ParaView advances it on every update (an iso change included) while
// the array, its geometry and the kernel stay the same.
struct vtkBTIsosurface::Key
{
  vtkDataArray* Array = nullptr;
  vtkMTimeType ArrayMTime = 0;
  int Component = 0;
  std::array<int, 6> Extent{};
  std::array<double, 3> Spacing{};
  std::array<double, 3> Origin{};
  std::array<double, 9> Direction{};
  std::array<double, 4> KernelParams{}; // sigma, b, c, radius
  std::array<int, 4> Modes{};           // kernel, fit, refinement, boundary

  bool operator==(const Key& o) const
  {
    return this->Array == o.Array && this->ArrayMTime == o.ArrayMTime &&
      this->Component == o.Component && this->Extent == o.Extent &&
      this->Spacing == o.Spacing && this->Origin == o.Origin && this->Direction == o.Direction &&
      this->KernelParams == o.KernelParams && this->Modes == o.Modes;
  }
};

namespace
{
double Seconds(std::chrono::steady_clock::time_point since)
{
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - since).count();
}

// Whether btvol takes the direction matrix `d` (row-major) itself: a rotation, possibly
// with a reflection, other than the identity (btv_volume_set_direction accepts it to
// 1e-4). Sheared or scaled matrices are applied to the mesh by the filter.
bool BtvolPlaces(const double d[9])
{
  bool identity = true, orthonormal = true;
  for (int a = 0; a < 3; a++)
  {
    for (int b = 0; b < 3; b++)
    {
      const double want = a == b ? 1.0 : 0.0;
      identity = identity && d[3 * a + b] == want;
      const double dot = d[a] * d[b] + d[3 + a] * d[3 + b] + d[6 + a] * d[6 + b];
      orthonormal = orthonormal && std::abs(dot - want) <= 1e-5;
    }
  }
  return !identity && orthonormal;
}

// Owns a btvol handle for the scope of RequestData.
template <class T, void (*Free)(T*)>
struct Owned
{
  T* P = nullptr;
  Owned() = default;
  Owned(const Owned&) = delete;
  Owned& operator=(const Owned&) = delete;
  ~Owned() { Free(this->P); }
};

// The btvol dtype of a single-component array whose memory can be passed as is, or -1.
int DirectDType(vtkDataArray* a)
{
  if (a->GetNumberOfComponents() != 1 || !a->HasStandardMemoryLayout())
  {
    return -1;
  }
  switch (a->GetDataType())
  {
    case VTK_UNSIGNED_CHAR:
      return BTV_DTYPE_U8;
    case VTK_UNSIGNED_SHORT:
      return BTV_DTYPE_U16;
    case VTK_SHORT:
      return BTV_DTYPE_I16;
    case VTK_FLOAT:
      return BTV_DTYPE_F32;
    case VTK_DOUBLE:
      return BTV_DTYPE_F64;
    default:
      return -1;
  }
}
} // namespace

//------------------------------------------------------------------------------
vtkBTIsosurface::vtkBTIsosurface()
  : ContourValues(vtkContourValues::New())
  , PrefilterGhostLevels(12)
  , ArrayComponent(0)
  , ComputeNormals(1)
  , ComputeScalars(1)
  , ConvolveTime(0.0)
  , MeshTime(0.0)
  , BT(nullptr)
  , BTKey(new Key)
{
  // btvol's defaults, shared with its CLI, viewer and demo.
  btv_defaults d{};
  btv_get_defaults(&d);
  this->KernelType = static_cast<int>(d.kernel.kind);
  this->Sigma = d.kernel.sigma;
  this->Radius = static_cast<int>(d.kernel.radius);
  this->B = d.kernel.b;
  this->C = d.kernel.c;
  this->FitMode = static_cast<int>(d.kernel.fit);
  this->Refinement = static_cast<int>(d.kernel.refinement);
  this->MeshSubdivisions = static_cast<int>(d.mesh_subdivisions);
  this->MeshTolerance = d.mesh_tolerance;
  this->BoundaryMode = static_cast<int>(d.boundary);
  // By default process the active point scalars.
  this->SetInputArrayToProcess(
    0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, vtkDataSetAttributes::SCALARS);
}

//------------------------------------------------------------------------------
vtkBTIsosurface::~vtkBTIsosurface()
{
  this->ContourValues->Delete();
  btv_bt_free(this->BT);
  delete this->BTKey;
}

//------------------------------------------------------------------------------
void vtkBTIsosurface::SetValue(int i, double value)
{
  this->ContourValues->SetValue(i, value);
}
double vtkBTIsosurface::GetValue(int i)
{
  return this->ContourValues->GetValue(i);
}
double* vtkBTIsosurface::GetValues()
{
  return this->ContourValues->GetValues();
}
void vtkBTIsosurface::GetValues(double* contourValues)
{
  this->ContourValues->GetValues(contourValues);
}
void vtkBTIsosurface::SetNumberOfContours(int number)
{
  this->ContourValues->SetNumberOfContours(number);
}
vtkIdType vtkBTIsosurface::GetNumberOfContours()
{
  return this->ContourValues->GetNumberOfContours();
}
void vtkBTIsosurface::GenerateValues(int numContours, double range[2])
{
  this->ContourValues->GenerateValues(numContours, range);
}
void vtkBTIsosurface::GenerateValues(int numContours, double rangeStart, double rangeEnd)
{
  this->ContourValues->GenerateValues(numContours, rangeStart, rangeEnd);
}

//------------------------------------------------------------------------------
vtkMTimeType vtkBTIsosurface::GetMTime()
{
  vtkMTimeType mTime = this->Superclass::GetMTime();
  vtkMTimeType mTime2 = this->ContourValues->GetMTime();
  return mTime2 > mTime ? mTime2 : mTime;
}

//------------------------------------------------------------------------------
int vtkBTIsosurface::FillInputPortInformation(int, vtkInformation* info)
{
  info->Set(vtkAlgorithm::INPUT_REQUIRED_DATA_TYPE(), "vtkImageData");
  return 1;
}

//------------------------------------------------------------------------------
int vtkBTIsosurface::GetGhostLevelsNeeded()
{
  int radius = 2; // the cubic kernels
  switch (this->KernelType)
  {
    case BOX:
    case TENT:
      radius = 1;
      break;
    case GAUSSIAN:
    case LANCZOS:
      radius = this->Radius;
      break;
    default:
      break;
  }
  const int kernel = radius + (this->KernelType == PREFILTERED_BSPLINE ? this->PrefilterGhostLevels : 0);
  // btvol's default smooth shading normals (SMOOTH_SHADING_KERNEL in src/convolve.rs, a
  // Gaussian of radius 3) read the raw samples 3 voxels out.
  return kernel > 3 ? kernel : 3;
}

//------------------------------------------------------------------------------
int vtkBTIsosurface::RequestUpdateExtent(
  vtkInformation*, vtkInformationVector** inputVector, vtkInformationVector*)
{
  // The pipeline turns the piece request into the input's update extent grown by these
  // ghost layers (clamped to the whole extent) and marks the added cells DUPLICATECELL.
  // The output has no ghost cells, so downstream ghost requests add nothing here.
  vtkInformation* inInfo = inputVector[0]->GetInformationObject(0);
  if (inInfo)
  {
    inInfo->Set(
      vtkStreamingDemandDrivenPipeline::UPDATE_NUMBER_OF_GHOST_LEVELS(), this->GetGhostLevelsNeeded());
  }
  return 1;
}

namespace
{
// The cells this piece owns, as half-open cell index ranges [lo, hi) per axis relative to
// the input extent `e`: the cells not marked DUPLICATECELL when the input has a ghost
// array, else (a source that ignored the piece request) the piece's own extent from
// vtkExtentTranslator, else all cells. Returns false when the piece owns no cell.
bool OwnedCells(vtkImageData* input, const int e[6], vtkInformation* inInfo,
  vtkInformation* outInfo, int lo[3], int hi[3])
{
  const int n[3] = { e[1] - e[0], e[3] - e[2], e[5] - e[4] }; // cells per axis
  for (int a = 0; a < 3; a++)
  {
    lo[a] = 0;
    hi[a] = n[a];
  }
  vtkUnsignedCharArray* ghosts = input->GetCellGhostArray();
  if (ghosts && ghosts->GetNumberOfTuples() == vtkIdType(n[0]) * n[1] * n[2])
  {
    int box[6] = { n[0], -1, n[1], -1, n[2], -1 };
    const unsigned char* g = ghosts->GetPointer(0);
    vtkIdType id = 0;
    for (int k = 0; k < n[2]; k++)
    {
      for (int j = 0; j < n[1]; j++)
      {
        for (int i = 0; i < n[0]; i++, id++)
        {
          if (!(g[id] & vtkDataSetAttributes::DUPLICATECELL))
          {
            const int c[3] = { i, j, k };
            for (int a = 0; a < 3; a++)
            {
              box[2 * a] = std::min(box[2 * a], c[a]);
              box[2 * a + 1] = std::max(box[2 * a + 1], c[a]);
            }
          }
        }
      }
    }
    for (int a = 0; a < 3; a++)
    {
      lo[a] = box[2 * a];
      hi[a] = box[2 * a + 1] + 1;
    }
    return box[1] >= box[0];
  }
  const int pieces = outInfo->Has(vtkStreamingDemandDrivenPipeline::UPDATE_NUMBER_OF_PIECES())
    ? outInfo->Get(vtkStreamingDemandDrivenPipeline::UPDATE_NUMBER_OF_PIECES())
    : 1;
  int* whole = inInfo->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT());
  if (pieces <= 1 || !whole)
  {
    return true;
  }
  const int piece = outInfo->Get(vtkStreamingDemandDrivenPipeline::UPDATE_PIECE_NUMBER());
  const int mode = inInfo->Has(vtkExtentTranslator::UPDATE_SPLIT_MODE())
    ? inInfo->Get(vtkExtentTranslator::UPDATE_SPLIT_MODE())
    : vtkExtentTranslator::BLOCK_MODE;
  int wholeExtent[6], own[6];
  std::copy_n(whole, 6, wholeExtent);
  vtkNew<vtkExtentTranslator> translator;
  if (!translator->PieceToExtentThreadSafe(piece, pieces, 0, wholeExtent, own, mode, 0))
  {
    return false;
  }
  for (int a = 0; a < 3; a++)
  {
    lo[a] = std::max(0, own[2 * a] - e[2 * a]);
    hi[a] = std::min(n[a], own[2 * a + 1] - e[2 * a]);
    if (lo[a] >= hi[a] && n[a] > 0)
    {
      return false;
    }
  }
  return true;
}

// Reports btvol's progress on this thread as the filter's progress over [Lo, Hi] and
// cancels the running btvol call once the filter's AbortExecute is set.
class ProgressScope
{
public:
  ProgressScope(vtkAlgorithm* filter, double lo, double hi)
    : Filter(filter)
    , Lo(lo)
    , Hi(hi)
  {
    btv_set_progress_callback(&ProgressScope::Report, this);
  }
  ~ProgressScope() { btv_set_progress_callback(nullptr, nullptr); }
  ProgressScope(const ProgressScope&) = delete;
  ProgressScope& operator=(const ProgressScope&) = delete;

private:
  static int Report(double fraction, void* user)
  {
    auto* self = static_cast<ProgressScope*>(user);
    self->Filter->UpdateProgress(self->Lo + fraction * (self->Hi - self->Lo));
    return self->Filter->GetAbortExecute() ? 1 : 0;
  }
  vtkAlgorithm* Filter;
  double Lo, Hi;
};

} // namespace

//------------------------------------------------------------------------------
int vtkBTIsosurface::RequestData(
  vtkInformation*, vtkInformationVector** inputVector, vtkInformationVector* outputVector)
{
  vtkInformation* inInfo = inputVector[0]->GetInformationObject(0);
  vtkInformation* outInfo = outputVector->GetInformationObject(0);
  vtkImageData* input = vtkImageData::GetData(inputVector[0]);
  vtkPolyData* output = vtkPolyData::GetData(outputVector);
  this->ConvolveTime = 0.0;
  this->MeshTime = 0.0;
  if (!input || !output)
  {
    return 0;
  }
  vtkDataArray* scalars = this->GetInputArrayToProcess(0, inputVector);
  // No array chosen (an empty name, as ParaView's Python sets before the input has
  // updated): the active point scalars, as vtkAlgorithm's default selection would take.
  vtkInformation* selected = this->GetInputArrayInformation(0);
  const char* chosen = selected && selected->Has(vtkDataObject::FIELD_NAME())
    ? selected->Get(vtkDataObject::FIELD_NAME())
    : nullptr;
  if (!scalars && (!chosen || !*chosen))
  {
    scalars = input->GetPointData()->GetScalars();
  }
  if (!scalars)
  {
    if (chosen && *chosen)
    {
      vtkErrorMacro(<< "the input has no point array named \"" << chosen << "\" to contour");
    }
    else
    {
      vtkErrorMacro(<< "the input has no active point scalars to contour: choose an array "
                       "(SetInputArrayToProcess, or Contour By in ParaView)");
    }
    return 1;
  }
  const int comp = this->ArrayComponent;
  if (comp < 0 || comp >= scalars->GetNumberOfComponents())
  {
    vtkErrorMacro(<< "ArrayComponent " << comp << " is not a component of array "
                  << (scalars->GetName() ? scalars->GetName() : "(unnamed)"));
    return 1;
  }
  auto fail = [this, output](const char* what, btv_status s) {
    if (s == BTV_STATUS_CANCELLED)
    {
      // AbortExecute: an empty output, no error (as VTK's own filters do).
      output->Initialize();
      return 1;
    }
    vtkErrorMacro(<< what << " failed: " << btv_status_name(s) << ": "
                  << btv_last_error_message());
    return 0;
  };

  // PASS 1: the BT Volume of the input (reused when nothing it depends on changed).
  Key key;
  key.Array = scalars;
  key.ArrayMTime = scalars->GetMTime();
  if (vtkMatrix3x3* d = input->GetDirectionMatrix())
  {
    for (int i = 0; i < 9; ++i)
    {
      key.Direction[i] = d->GetData()[i];
    }
  }
  key.Component = comp;
  input->GetExtent(key.Extent.data());
  input->GetSpacing(key.Spacing.data());
  input->GetOrigin(key.Origin.data());
  key.KernelParams = { this->Sigma, this->B, this->C, static_cast<double>(this->Radius) };
  key.Modes = { this->KernelType, this->FitMode, this->Refinement, this->BoundaryMode };
  if (!this->BT || !(key == *this->BTKey))
  {
    auto start = std::chrono::steady_clock::now();
    btv_bt_free(this->BT);
    this->BT = nullptr;
    const int* e = key.Extent.data();
    const size_t nx = static_cast<size_t>(e[1] - e[0] + 1);
    const size_t ny = static_cast<size_t>(e[3] - e[2] + 1);
    const size_t nz = static_cast<size_t>(e[5] - e[4] + 1);
    const size_t count = nx * ny * nz;
    if (e[1] < e[0] || e[3] < e[2] || e[5] < e[4] ||
      static_cast<size_t>(scalars->GetNumberOfTuples()) != count)
    {
      vtkErrorMacro(<< "the scalars do not match the image extent");
      return 0;
    }
    // World position of sample (i, j, k) = origin + D * (spacing * (extent minimum +
    // (i, j, k))). An orthonormal D goes to btvol (btv_volume_set_direction), which then
    // renders and meshes in world space; any other D is applied to the mesh (below).
    const bool placed = BtvolPlaces(key.Direction.data());
    double origin[3], spacing[3];
    for (int a = 0; a < 3; a++)
    {
      spacing[a] = key.Spacing[a];
    }
    for (int a = 0; a < 3; a++)
    {
      origin[a] = key.Origin[a];
      for (int b = 0; b < 3; b++)
      {
        const double d = placed ? key.Direction[3 * a + b] : (a == b ? 1.0 : 0.0);
        origin[a] += d * spacing[b] * e[2 * b];
      }
    }
    Owned<btv_volume, btv_volume_free> vol;
    btv_status s;
    const int dtype = DirectDType(scalars);
    if (dtype >= 0)
    {
      s = btv_volume_new(static_cast<uint32_t>(dtype), scalars->GetVoidPointer(0), count, nx, ny,
        nz, spacing, origin, &vol.P);
    }
    else
    {
      std::vector<double> values(count);
      for (size_t i = 0; i < count; i++)
      {
        values[i] = scalars->GetComponent(static_cast<vtkIdType>(i), comp);
      }
      s = btv_volume_new(
        BTV_DTYPE_F64, values.data(), count, nx, ny, nz, spacing, origin, &vol.P);
    }
    if (s != BTV_STATUS_OK)
    {
      return fail("btv_volume_new", s);
    }
    if (placed && (s = btv_volume_set_direction(vol.P, key.Direction.data())) != BTV_STATUS_OK)
    {
      return fail("btv_volume_set_direction", s);
    }
    btv_kernel_desc desc{};
    desc.kind = static_cast<uint32_t>(this->KernelType);
    desc.b = this->B;
    desc.c = this->C;
    desc.sigma = this->Sigma;
    desc.radius = static_cast<uint32_t>(this->Radius);
    desc.fit = static_cast<uint32_t>(this->FitMode);
    desc.refinement = static_cast<uint32_t>(this->Refinement);
    Owned<btv_filter, btv_filter_free> filter;
    {
      ProgressScope progress(this, 0.0, 0.05);
      s = btv_filter_new(&desc, &filter.P);
    }
    if (s != BTV_STATUS_OK)
    {
      return fail("btv_filter_new", s);
    }
    btv_convolve_options opts{};
    opts.boundary = static_cast<uint32_t>(this->BoundaryMode);
    // On demand: ordinates only for the bricks a requested level can pass through
    // (the same mesh as the whole lattice); an iso change makes only new bricks.
    opts.method = BTV_METHOD_ON_DEMAND;
    opts.precision = BTV_PRECISION_F32;
    {
      ProgressScope progress(this, 0.05, 0.2);
      // The volume is a copy made for this call: given up, it becomes the padded
      // samples the bricks are made from (the float samples are not held twice).
      s = btv_convolve_consume(&vol.P, filter.P, &opts, &this->BT);
    }
    if (s != BTV_STATUS_OK)
    {
      return fail("btv_convolve_consume", s);
    }
    *this->BTKey = key;
    this->ConvolveTime = Seconds(start);
  }

  // The cells this piece owns (all of them in a serial run), as BT cubes.
  int ownLo[3], ownHi[3];
  const bool owns = OwnedCells(input, key.Extent.data(), inInfo, outInfo, ownLo, ownHi);
  const int* e = key.Extent.data();
  bool whole = owns;
  size_t cubeMin[3], cubeMax[3];
  int* wholeExtent = inInfo->Get(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT());
  const int halo = this->GetGhostLevelsNeeded();
  bool shortHalo = false;
  for (int a = 0; a < 3; a++)
  {
    whole = whole && ownLo[a] == 0 && ownHi[a] == e[2 * a + 1] - e[2 * a];
    cubeMin[a] = static_cast<size_t>(this->Refinement) * static_cast<size_t>(owns ? ownLo[a] : 0);
    cubeMax[a] = static_cast<size_t>(this->Refinement) * static_cast<size_t>(owns ? ownHi[a] : 0);
    // Fewer ghost samples than the kernel needs on a side where the input stops inside
    // the whole extent.
    if (owns && wholeExtent)
    {
      const int below = ownLo[a], above = e[2 * a + 1] - e[2 * a] - ownHi[a];
      shortHalo = shortHalo || (e[2 * a] > wholeExtent[2 * a] && below < halo) ||
        (e[2 * a + 1] < wholeExtent[2 * a + 1] && above < halo);
    }
  }
  if (shortHalo)
  {
    vtkWarningMacro(<< "the input piece has fewer than the " << halo
                    << " ghost layers the kernel needs: the surface near the piece's "
                       "boundary differs from the serial one");
  }

  // PASS 2: one exact mesh per iso value (of the owned cubes only).
  auto start = std::chrono::steady_clock::now();
  struct Surface
  {
    double Iso;
    size_t Vertices, Triangles;
  };
  std::vector<std::unique_ptr<btv_mesh, void (*)(btv_mesh*)>> meshes;
  std::vector<Surface> surfaces;
  size_t totalVertices = 0, totalTriangles = 0;
  const vtkIdType nIsos = this->ContourValues->GetNumberOfContours();
  for (vtkIdType c = 0; c < nIsos; c++)
  {
    const double iso = this->ContourValues->GetValue(static_cast<int>(c));
    btv_mesh* m = nullptr;
    const uint32_t sub = static_cast<uint32_t>(this->MeshSubdivisions);
    btv_status s;
    {
      const double lo = 0.2 + 0.75 * static_cast<double>(c) / static_cast<double>(nIsos);
      ProgressScope progress(this, lo, lo + 0.75 / static_cast<double>(nIsos));
      if (sub == 0)
      {
        s = btv_mesh_extract_tolerance(this->BT, iso, this->MeshTolerance,
          whole ? nullptr : cubeMin, whole ? nullptr : cubeMax, &m);
      }
      else
      {
        s = whole ? btv_mesh_extract(this->BT, iso, sub, &m)
                  : btv_mesh_extract_box(this->BT, iso, sub, cubeMin, cubeMax, &m);
      }
    }
    meshes.emplace_back(m, btv_mesh_free);
    Surface surf{ iso, 0, 0 };
    if (s == BTV_STATUS_OK)
    {
      s = btv_mesh_counts(m, &surf.Vertices, &surf.Triangles);
    }
    if (s != BTV_STATUS_OK)
    {
      return fail("btv_mesh_extract", s);
    }
    surfaces.push_back(surf);
    totalVertices += surf.Vertices;
    totalTriangles += surf.Triangles;
  }

  // PASS 3: copy into the VTK arrays. Normals point towards lower values as in
  // vtkMarchingCubes (btvol's follow the gradient), so the triangles are flipped to
  // stay counter-clockwise around them.
  const vtkIdType nPoints = static_cast<vtkIdType>(totalVertices);
  vtkNew<vtkDoubleArray> pointArray;
  pointArray->SetNumberOfComponents(3);
  pointArray->SetNumberOfTuples(nPoints);
  vtkNew<vtkFloatArray> normalArray;
  normalArray->SetName("Normals");
  normalArray->SetNumberOfComponents(3);
  normalArray->SetNumberOfTuples(this->ComputeNormals ? nPoints : 0);
  vtkNew<vtkDoubleArray> scalarArray;
  scalarArray->SetName(scalars->GetName() ? scalars->GetName() : "IsoValue");
  scalarArray->SetNumberOfTuples(this->ComputeScalars ? nPoints : 0);
  vtkNew<vtkIdTypeArray> conn;
  conn->SetNumberOfTuples(static_cast<vtkIdType>(3 * totalTriangles));
  // The image's direction matrix D (VTK 9: world = origin + D * (spacing * ijk)). An
  // orthonormal D is the BT Volume's own (its mesh is in world space already). Any
  // other (sheared) D: the BT Volume is made on the axis-aligned grid (origin + spacing
  // * ijk), where the kernel's reconstruction is the same function of ijk, and its mesh
  // is mapped to the world: points p -> origin + D (p - origin), normals by D^-T
  // (renormalised), and the winding kept counter-clockwise around them when D mirrors.
  double dir[9] = { 1, 0, 0, 0, 1, 0, 0, 0, 1 };
  if (vtkMatrix3x3* d = input->GetDirectionMatrix())
  {
    std::copy_n(d->GetData(), 9, dir);
  }
  const bool directed = !BtvolPlaces(dir) &&
    !std::equal(dir, dir + 9, std::array<double, 9>{ 1, 0, 0, 0, 1, 0, 0, 0, 1 }.begin());
  double normalMap[9];
  std::copy_n(dir, 9, normalMap);
  const double det = vtkMatrix3x3::Determinant(dir);
  if (directed)
  {
    if (!(std::abs(det) > 1e-12) || !std::isfinite(det))
    {
      vtkErrorMacro(<< "the input's direction matrix is singular (determinant " << det << ")");
      return 1;
    }
    vtkMatrix3x3::Invert(dir, normalMap);
    vtkMatrix3x3::Transpose(normalMap, normalMap);
  }
  const bool mirrored = directed && det < 0.0;
  double imageOrigin[3];
  input->GetOrigin(imageOrigin);
  std::vector<double> normals;
  std::vector<uint32_t> triangles;
  size_t base = 0, cell = 0;
  for (size_t m = 0; m < meshes.size(); m++)
  {
    const Surface& surf = surfaces[m];
    if (surf.Triangles == 0)
    {
      continue;
    }
    normals.resize(3 * surf.Vertices);
    triangles.resize(3 * surf.Triangles);
    btv_status s = btv_mesh_copy(meshes[m].get(), pointArray->GetPointer(3 * base),
      3 * surf.Vertices, normals.data(), normals.size(), triangles.data(), triangles.size());
    if (s != BTV_STATUS_OK)
    {
      return fail("btv_mesh_copy", s);
    }
    if (directed)
    {
      double* p = pointArray->GetPointer(3 * base);
      for (size_t i = 0; i < surf.Vertices; i++, p += 3)
      {
        const double q[3] = { p[0] - imageOrigin[0], p[1] - imageOrigin[1], p[2] - imageOrigin[2] };
        for (int r = 0; r < 3; r++)
        {
          p[r] = imageOrigin[r] + dir[3 * r] * q[0] + dir[3 * r + 1] * q[1] + dir[3 * r + 2] * q[2];
        }
        double* n = normals.data() + 3 * i;
        double m[3];
        for (int r = 0; r < 3; r++)
        {
          m[r] = normalMap[3 * r] * n[0] + normalMap[3 * r + 1] * n[1] + normalMap[3 * r + 2] * n[2];
        }
        const double len = std::sqrt(m[0] * m[0] + m[1] * m[1] + m[2] * m[2]);
        for (int r = 0; r < 3; r++)
        {
          n[r] = len > 0.0 ? m[r] / len : 0.0;
        }
      }
    }
    // btvol's triangles turn counter-clockwise around its normals (towards higher
    // values); VTK's normals point the other way, so the winding flips, unless D mirrors.
    const int second = mirrored ? 1 : 2, third = mirrored ? 2 : 1;
    vtkIdType* dst = conn->GetPointer(3 * cell);
    for (size_t t = 0; t < surf.Triangles; t++)
    {
      dst[3 * t] = static_cast<vtkIdType>(base + triangles[3 * t]);
      dst[3 * t + 1] = static_cast<vtkIdType>(base + triangles[3 * t + second]);
      dst[3 * t + 2] = static_cast<vtkIdType>(base + triangles[3 * t + third]);
    }
    if (this->ComputeNormals)
    {
      float* n = normalArray->GetPointer(3 * base);
      for (size_t i = 0; i < normals.size(); i++)
      {
        n[i] = static_cast<float>(-normals[i]);
      }
    }
    if (this->ComputeScalars)
    {
      std::fill_n(scalarArray->GetPointer(base), surf.Vertices, surf.Iso);
    }
    base += surf.Vertices;
    cell += surf.Triangles;
  }
  vtkNew<vtkPoints> points;
  points->SetData(pointArray);
  output->SetPoints(points);
  vtkNew<vtkCellArray> polys;
  polys->SetData(3, conn);
  output->SetPolys(polys);
  if (this->ComputeNormals)
  {
    output->GetPointData()->SetNormals(normalArray);
  }
  if (this->ComputeScalars)
  {
    output->GetPointData()->SetScalars(scalarArray);
  }
  this->MeshTime = Seconds(start);
  return 1;
}

//------------------------------------------------------------------------------
void vtkBTIsosurface::PrintSelf(ostream& os, vtkIndent indent)
{
  this->Superclass::PrintSelf(os, indent);
  this->ContourValues->PrintSelf(os, indent.GetNextIndent());
  os << indent << "KernelType: " << this->KernelType << "\n";
  os << indent << "Sigma: " << this->Sigma << "\n";
  os << indent << "Radius: " << this->Radius << "\n";
  os << indent << "B: " << this->B << "\n";
  os << indent << "C: " << this->C << "\n";
  os << indent << "FitMode: " << this->FitMode << "\n";
  os << indent << "Refinement: " << this->Refinement << "\n";
  os << indent << "MeshSubdivisions: " << this->MeshSubdivisions << "\n";
  os << indent << "MeshTolerance: " << this->MeshTolerance << "\n";
  os << indent << "BoundaryMode: " << this->BoundaryMode << "\n";
  os << indent << "PrefilterGhostLevels: " << this->PrefilterGhostLevels << "\n";
  os << indent << "ArrayComponent: " << this->ArrayComponent << "\n";
  os << indent << "ComputeNormals: " << (this->ComputeNormals ? "On" : "Off") << "\n";
  os << indent << "ComputeScalars: " << (this->ComputeScalars ? "On" : "Off") << "\n";
  os << indent << "BTVolume: " << (this->BT ? "built" : "none") << "\n";
}
