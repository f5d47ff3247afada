// vtkBTIsosurface on a distance field |p - c| sampled with anisotropic spacing, an
// origin and an extent that does not start at 0, in several scalar types: every output
// point lies on the right sphere in world space, normals point towards lower values,
// triangles turn counter-clockwise around them, several iso values give all their
// surfaces, and the BT Volume is reused when only the iso values change. Pieces (as in
// distributed runs) add up to the serial surface.
#include "btvol.h"
#include "vtkBTIsosurface.h"

#include <vtkCallbackCommand.h>
#include <vtkCellArray.h>
#include <vtkCommand.h>
#include <vtkCellArrayIterator.h>
#include <vtkDataArray.h>
#include <vtkDoubleArray.h>
#include <vtkFloatArray.h>
#include <vtkImageData.h>
#include <vtkIntArray.h>
#include <vtkMath.h>
#include <vtkFlyingEdges3D.h>
#include <vtkMatrix3x3.h>
#include <vtkRTAnalyticSource.h>
#include <vtkStaticPointLocator.h>
#include <vtkTrivialProducer.h>
#include <vtkNew.h>
#include <vtkPointData.h>
#include <vtkPolyData.h>
#include <vtkShortArray.h>
#include <vtkSmartPointer.h>
#include <vtkUnsignedCharArray.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <set>
#include <vector>

static int g_failures = 0;
#define CHECK(cond)                                                                    \
  do {                                                                                 \
    if (!(cond)) {                                                                     \
      std::fprintf(stderr, "%s:%d: CHECK failed: %s\n", __FILE__, __LINE__, #cond);    \
      g_failures++;                                                                    \
    }                                                                                  \
  } while (0)

static const double kSpacing[3] = {0.5, 0.25, 1.0};
static const double kOrigin[3] = {-3.0, 1.0, 2.0};
static const int kExtent[6] = {2, 25, -3, 40, 5, 16};  // 24 x 44 x 12 samples

// World centre of the field; the field is the world distance to it, times `scale`.
static void Centre(double c[3]) {
  for (int a = 0; a < 3; a++) c[a] = kOrigin[a] + kSpacing[a] * 0.5 * (kExtent[2 * a] + kExtent[2 * a + 1]);
}

static vtkSmartPointer<vtkImageData> Image(vtkDataArray* a, int comps, double scale, bool round) {
  auto img = vtkSmartPointer<vtkImageData>::New();
  img->SetExtent(const_cast<int*>(kExtent));
  img->SetSpacing(kSpacing[0], kSpacing[1], kSpacing[2]);
  img->SetOrigin(kOrigin[0], kOrigin[1], kOrigin[2]);
  a->SetName("distance");
  a->SetNumberOfComponents(comps);
  a->SetNumberOfTuples(img->GetNumberOfPoints());
  double c[3];
  Centre(c);
  for (vtkIdType i = 0; i < img->GetNumberOfPoints(); i++) {
    double p[3];
    img->GetPoint(i, p);
    const double d = std::sqrt((p[0] - c[0]) * (p[0] - c[0]) + (p[1] - c[1]) * (p[1] - c[1]) +
                               (p[2] - c[2]) * (p[2] - c[2]));
    for (int k = 0; k < comps; k++) a->SetComponent(i, k, k < comps - 1 ? -1.0 : round ? std::round(scale * d) : scale * d);
  }
  img->GetPointData()->SetScalars(a);
  return img;
}

// Checks the surfaces of `f` for iso values `isos` of a field `scale * distance`; `tol`
// (world units) allows for the reconstruction error at 2 voxels radius along z, far
// below what a wrong origin, spacing or extent would give.
static void CheckSurfaces(vtkBTIsosurface* f, const std::set<double>& isos, double scale, double tol) {
  vtkPolyData* out = f->GetOutput();
  CHECK(out->GetNumberOfPolys() > 100);
  CHECK(out->GetPoints()->GetDataType() == VTK_DOUBLE);
  vtkDataArray* n = out->GetPointData()->GetNormals();
  vtkDataArray* s = out->GetPointData()->GetScalars();
  CHECK(n != nullptr && s != nullptr);
  if (!n || !s) return;
  double c[3];
  Centre(c);
  std::set<double> seen;
  int badRadius = 0, badNormal = 0, badWinding = 0;
  double worst = 0;
  for (vtkIdType i = 0; i < out->GetNumberOfPoints(); i++) {
    double p[3], nn[3], v[3];
    out->GetPoint(i, p);
    n->GetTuple(i, nn);
    const double iso = s->GetTuple1(i);
    seen.insert(iso);
    for (int a = 0; a < 3; a++) v[a] = p[a] - c[a];
    const double r = std::sqrt(v[0] * v[0] + v[1] * v[1] + v[2] * v[2]);
    worst = std::max(worst, std::fabs(r - iso / scale));
    if (std::fabs(r - iso / scale) > tol) badRadius++;
    // The field grows outwards, so the normals (towards lower values) point inwards.
    if ((nn[0] * v[0] + nn[1] * v[1] + nn[2] * v[2]) / r > -0.9) badNormal++;
  }
  auto it = vtk::TakeSmartPointer(out->GetPolys()->NewIterator());
  for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
    vtkIdType np;
    const vtkIdType* ids;
    it->GetCurrentCell(np, ids);
    double a[3], b[3], cc[3], nn[3] = {0, 0, 0};
    out->GetPoint(ids[0], a);
    out->GetPoint(ids[1], b);
    out->GetPoint(ids[2], cc);
    for (int k = 0; k < 3; k++) {
      double t[3];
      n->GetTuple(ids[k], t);
      for (int q = 0; q < 3; q++) nn[q] += t[q];
    }
    double u[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, w[3] = {cc[0] - a[0], cc[1] - a[1], cc[2] - a[2]};
    double x[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
    if (np != 3 || x[0] * nn[0] + x[1] * nn[1] + x[2] * nn[2] < 0) badWinding++;
  }
  CHECK(badRadius == 0);
  CHECK(badNormal == 0);
  CHECK(badWinding == 0);
  CHECK(seen == isos);
  if (badRadius || badNormal || badWinding)
    std::fprintf(stderr, "  %d points off the sphere (worst %g), %d bad normals, %d flipped triangles\n", badRadius,
                 worst, badNormal, badWinding);
}

// Piece requests, as pvbatch/pvserver make them under MPI: each piece asks for ghost
// layers, meshes only its own cells, and the pieces' triangles add up to the serial
// surface, their vertices on serial vertices (shared-plane vertices in several pieces).
static void CheckPieces(vtkAlgorithm* producer, int kernel, double iso, int pieces) {
  auto run = [&](int piece, int n) {
    auto f = vtkSmartPointer<vtkBTIsosurface>::New();
    f->SetInputConnection(producer->GetOutputPort());
    f->SetKernelType(kernel);
    f->SetValue(0, iso);
    f->UpdatePiece(piece, n, 0);
    auto out = vtkSmartPointer<vtkPolyData>::New();
    out->ShallowCopy(f->GetOutput());
    return out;
  };
  auto serial = run(0, 1);
  CHECK(serial->GetNumberOfPolys() > 500);
  vtkNew<vtkStaticPointLocator> locator;
  locator->SetDataSet(serial);
  locator->BuildLocator();
  std::vector<char> hit(serial->GetNumberOfPoints(), 0);
  vtkIdType triangles = 0, points = 0;
  double worst = 0.0;
  for (int p = 0; p < pieces; p++) {
    auto part = run(p, pieces);
    triangles += part->GetNumberOfPolys();
    points += part->GetNumberOfPoints();
    for (vtkIdType i = 0; i < part->GetNumberOfPoints(); i++) {
      double x[3], y[3];
      part->GetPoint(i, x);
      const vtkIdType j = locator->FindClosestPoint(x);
      serial->GetPoint(j, y);
      worst = std::max(worst, std::sqrt(vtkMath::Distance2BetweenPoints(x, y)));
      hit[j] = 1;
    }
  }
  CHECK(triangles == serial->GetNumberOfPolys());
  CHECK(points > serial->GetNumberOfPoints());  // shared-plane vertices repeat
  CHECK(worst < 1e-5);
  CHECK(std::count(hit.begin(), hit.end(), 1) == serial->GetNumberOfPoints());
  std::printf("  pieces: kernel %d, %d pieces: %lld triangles (serial %lld), farthest vertex %g\n",
              kernel, pieces, (long long)triangles, (long long)serial->GetNumberOfPolys(), worst);
}

int main() {
  // A new filter starts from btvol's defaults (btv_get_defaults), as the CLI does.
  {
    btv_defaults d{};
    CHECK(btv_get_defaults(&d) == BTV_STATUS_OK);
    vtkNew<vtkBTIsosurface> f;
    CHECK(f->GetKernelType() == int(d.kernel.kind) && f->GetFitMode() == int(d.kernel.fit));
    CHECK(f->GetRefinement() == int(d.kernel.refinement) && f->GetRadius() == int(d.kernel.radius));
    CHECK(f->GetSigma() == d.kernel.sigma && f->GetB() == d.kernel.b && f->GetC() == d.kernel.c);
    CHECK(f->GetMeshSubdivisions() == int(d.mesh_subdivisions) && f->GetBoundaryMode() == int(d.boundary));
    CHECK(f->GetMeshTolerance() == d.mesh_tolerance);
    CHECK(f->GetKernelType() == vtkBTIsosurface::PREFILTERED_BSPLINE);
  }
  // Doubles: two iso values, then reuse of the BT Volume when only they change.
  {
    vtkNew<vtkDoubleArray> a;
    auto img = Image(a, 1, 1.0, false);
    vtkNew<vtkBTIsosurface> f;
    f->SetInputData(img);
    f->SetNumberOfContours(2);
    f->SetValue(0, 2.0);
    f->SetValue(1, 3.0);
    f->Update();
    CHECK(f->GetBTVolume() != nullptr);
    CHECK(f->GetConvolveTime() > 0.0);
    CheckSurfaces(f, {2.0, 3.0}, 1.0, 0.03);
    f->SetNumberOfContours(1);
    f->SetValue(0, 2.5);
    f->SetMeshSubdivisions(1);
    f->Update();
    CHECK(f->GetConvolveTime() == 0.0);  // reused
    CheckSurfaces(f, {2.5}, 1.0, 0.03);
    img->Modified();  // the dataset's MTime only (ParaView advances it every update)
    f->Update();
    CHECK(f->GetConvolveTime() == 0.0);  // still reused
    f->SetKernelTypeToCatmullRom();
    f->Update();
    CHECK(f->GetConvolveTime() > 0.0);  // rebuilt
    CheckSurfaces(f, {2.5}, 1.0, 0.03);
    a->Modified();  // new data in the same array: rebuilt
    f->Update();
    CHECK(f->GetConvolveTime() > 0.0);
  }
  // The array to contour: an empty name (ParaView's Python before the input updated)
  // takes the active point scalars; a name that is not there is an error, no output.
  {
    vtkNew<vtkDoubleArray> a;
    auto img = Image(a, 1, 1.0, false);
    vtkNew<vtkBTIsosurface> f;
    f->SetInputData(img);
    f->SetValue(0, 2.0);
    f->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "");
    f->Update();
    CheckSurfaces(f, {2.0}, 1.0, 0.03);
    f->SetInputArrayToProcess(0, 0, 0, vtkDataObject::FIELD_ASSOCIATION_POINTS, "no-such-array");
    f->GlobalWarningDisplayOff();
    f->Update();
    f->GlobalWarningDisplayOn();
    CHECK(f->GetOutput()->GetNumberOfPoints() == 0);
  }
  // A direction matrix (a rotation about z, and the same mirrored in x): the mesh is
  // in world space on the sphere around the field's world centre, normals point
  // towards lower values (the centre), triangles turn counter-clockwise around them.
  // A rotation is the BT Volume's own (btv_volume_set_direction); a sheared matrix
  // (shear 0.3) is applied to the mesh by the filter: both come out the same way.
  for (double mirror : {1.0, -1.0, 0.0}) {
    auto img = vtkSmartPointer<vtkImageData>::New();
    img->SetExtent(0, 23, -4, 23, 2, 21);
    img->SetSpacing(0.5, 0.4, 0.6);
    img->SetOrigin(3.0, -2.0, 1.0);
    const double co = std::cos(0.5), si = std::sin(0.5);
    if (mirror == 0.0) {
      img->SetDirectionMatrix(1.0, 0.3, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0);
    } else {
      img->SetDirectionMatrix(co * mirror, -si, 0.0, si * mirror, co, 0.0, 0.0, 0.0, 1.0);
    }
    double c[3];
    img->TransformContinuousIndexToPhysicalPoint(11.5, 9.5, 11.5, c);
    vtkNew<vtkDoubleArray> a;
    a->SetName("distance");
    a->SetNumberOfTuples(img->GetNumberOfPoints());
    for (vtkIdType i = 0; i < img->GetNumberOfPoints(); i++) {
      double p[3];
      img->GetPoint(i, p);
      a->SetValue(i, std::sqrt(vtkMath::Distance2BetweenPoints(p, c)));
    }
    img->GetPointData()->SetScalars(a);
    vtkNew<vtkBTIsosurface> f;
    f->SetInputData(img);
    f->SetValue(0, 3.0);
    f->Update();
    vtkPolyData* out = f->GetOutput();
    CHECK(out->GetNumberOfPoints() > 500);
    double worst = 0.0;
    int inward = 0, ccw = 0;
    vtkDataArray* normals = out->GetPointData()->GetNormals();
    for (vtkIdType i = 0; i < out->GetNumberOfPoints(); i++) {
      double p[3], n[3], r[3];
      out->GetPoint(i, p);
      normals->GetTuple(i, n);
      worst = std::max(worst, std::abs(std::sqrt(vtkMath::Distance2BetweenPoints(p, c)) - 3.0));
      vtkMath::Subtract(p, c, r);
      inward += vtkMath::Dot(n, r) < 0.0;
    }
    auto it = vtk::TakeSmartPointer(out->GetPolys()->NewIterator());
    for (it->GoToFirstCell(); !it->IsDoneWithTraversal(); it->GoToNextCell()) {
      const vtkIdType* ids;
      vtkIdType npts;
      it->GetCurrentCell(npts, ids);
      double p0[3], p1[3], p2[3], e1[3], e2[3], g[3], n[3];
      out->GetPoint(ids[0], p0);
      out->GetPoint(ids[1], p1);
      out->GetPoint(ids[2], p2);
      normals->GetTuple(ids[0], n);
      vtkMath::Subtract(p1, p0, e1);
      vtkMath::Subtract(p2, p0, e2);
      vtkMath::Cross(e1, e2, g);
      ccw += vtkMath::Dot(g, n) > 0.0;
    }
    std::printf("direction (mirror %g): worst |r - 3| %.4f, %d of %lld normals inward, %d of %lld ccw\n",
                mirror, worst, inward, static_cast<long long>(out->GetNumberOfPoints()), ccw,
                static_cast<long long>(out->GetNumberOfCells()));
    CHECK(worst < 0.02);
    CHECK(inward == out->GetNumberOfPoints());
    CHECK(ccw >= out->GetNumberOfCells() - 2);
    // vtkFlyingEdges3D on the same image (VTK 9 places it with the direction matrix)
    // puts its surface at the same place: centroids within 0.01 of each other.
    vtkNew<vtkFlyingEdges3D> fe;
    fe->SetInputData(img);
    fe->SetValue(0, 3.0);
    fe->Update();
    double cb[3] = {0, 0, 0}, cf[3] = {0, 0, 0};
    vtkPolyData* feOut = fe->GetOutput();
    for (vtkIdType i = 0; i < out->GetNumberOfPoints(); i++) {
      double p[3];
      out->GetPoint(i, p);
      for (int k = 0; k < 3; k++) cb[k] += p[k] / double(out->GetNumberOfPoints());
    }
    for (vtkIdType i = 0; i < feOut->GetNumberOfPoints(); i++) {
      double p[3];
      feOut->GetPoint(i, p);
      for (int k = 0; k < 3; k++) cf[k] += p[k] / double(feOut->GetNumberOfPoints());
    }
    std::printf("direction (mirror %g): BT centroid (%.4f %.4f %.4f), FlyingEdges (%.4f %.4f %.4f), true (%.4f %.4f %.4f)\n",
                mirror, cb[0], cb[1], cb[2], cf[0], cf[1], cf[2], c[0], c[1], c[2]);
    CHECK(feOut->GetNumberOfPoints() > 500);
    CHECK(std::sqrt(vtkMath::Distance2BetweenPoints(cb, cf)) < 0.01);
    CHECK(std::sqrt(vtkMath::Distance2BetweenPoints(cb, c)) < 0.01);
    // The BT Volume carries a rotation; a sheared matrix stays with the filter.
    double d[9];
    CHECK(btv_bt_get_direction(f->GetBTVolume(), d) == BTV_STATUS_OK);
    const double* m = img->GetDirectionMatrix()->GetData();
    bool same = true;
    for (int i = 0; i < 9; i++) same = same && std::abs(d[i] - m[i]) < 1e-12;
    CHECK(same == (mirror != 0.0));
  }
  // Scalar types passed as they are (u8, i16, f32) and converted (int32), and a
  // component of a 2-component array. Integer samples are rounded: looser tolerance.
  {
    vtkNew<vtkUnsignedCharArray> u8;
    vtkNew<vtkShortArray> i16;
    vtkNew<vtkFloatArray> f32;
    vtkNew<vtkIntArray> i32;
    vtkNew<vtkFloatArray> two;
    struct Case {
      vtkDataArray* array;
      int comps;
    } cases[] = {{u8, 1}, {i16, 1}, {f32, 1}, {i32, 1}, {two, 2}};
    for (const Case& c : cases) {
      auto img = Image(c.array, c.comps, 20.0, true);
      vtkNew<vtkBTIsosurface> f;
      f->SetInputData(img);
      f->SetArrayComponent(c.comps - 1);
      f->SetValue(0, 50.5);
      f->Update();
      CheckSurfaces(f, {50.5}, 20.0, 0.04);
    }
  }
  // Progress and AbortExecute: progress events come from btvol's calls; an abort
  // stops the convolution with an empty output and no error, and the next update
  // (abort cleared) makes the whole surface.
  {
    vtkNew<vtkDoubleArray> a;
    auto img = Image(a, 1, 1.0, false);
    vtkNew<vtkBTIsosurface> f;
    f->SetInputData(img);
    f->SetValue(0, 2.0);
    struct Watch {
      bool Abort = true;
      int Events = 0;
      double Last = 0.0;
    } watch;
    vtkNew<vtkCallbackCommand> cb;
    cb->SetClientData(&watch);
    cb->SetCallback([](vtkObject* caller, unsigned long, void* client, void* data) {
      auto* w = static_cast<Watch*>(client);
      w->Events++;
      w->Last = *static_cast<double*>(data);
      if (w->Abort) static_cast<vtkAlgorithm*>(caller)->SetAbortExecute(1);
    });
    f->AddObserver(vtkCommand::ProgressEvent, cb);
    f->Update();
    CHECK(watch.Events > 0);
    CHECK(f->GetBTVolume() == nullptr);
    CHECK(f->GetOutput()->GetNumberOfPoints() == 0);
    watch.Abort = false;
    watch.Events = 0;
    f->SetAbortExecute(0);
    f->Modified();
    f->Update();
    CHECK(f->GetBTVolume() != nullptr);
    CHECK(watch.Events >= 3);  // the filter, the convolution and the mesh each end at 1
    CHECK(watch.Last >= 0.95);
    CheckSurfaces(f, {2.0}, 1.0, 0.03);
  }
  // No scalars: an error and an empty output, no crash.
  {
    vtkNew<vtkImageData> img;
    img->SetDimensions(4, 4, 4);
    vtkNew<vtkBTIsosurface> f;
    f->SetInputData(img);
    f->SetValue(0, 1.0);
    f->GlobalWarningDisplayOff();
    f->Update();
    CHECK(f->GetOutput()->GetNumberOfPoints() == 0);
    f->GlobalWarningDisplayOn();
  }
  // Pieces. A source that produces the requested sub-extents with ghost layers (and
  // marks them in vtkGhostType) and a whole image on every piece (the filter then finds
  // its cells with vtkExtentTranslator). The prefiltered B-spline asks for 2 + 12 ghost
  // layers: at 49 samples its pieces are truncated and still match.
  {
    CHECK(vtkNew<vtkBTIsosurface>()->GetGhostLevelsNeeded() == 14);
    vtkNew<vtkRTAnalyticSource> rt;
    rt->SetWholeExtent(-24, 24, -16, 16, -20, 20);
    for (int kernel : {vtkBTIsosurface::CATMULL_ROM, vtkBTIsosurface::PREFILTERED_BSPLINE})
      for (int pieces : {2, 3}) CheckPieces(rt, kernel, 160.0, pieces);
    vtkNew<vtkDoubleArray> d;
    vtkNew<vtkTrivialProducer> whole;
    whole->SetOutput(Image(d, 1, 1.0, false));
    CheckPieces(whole, vtkBTIsosurface::CATMULL_ROM, 2.0, 3);
  }
  std::printf("vtkBTIsosurface test: %d failed\n", g_failures);
  return g_failures == 0 ? 0 : 1;
}
