/**
 * @class   vtkBTIsosurface
 * @brief   exact isosurfaces of image data with BT Volumes (cubic Bezier tetrahedra)
 *
 * vtkBTIsosurface reconstructs the input's point scalars with a cubic (or other)
 * kernel as a BT Volume (btvol: Kloetzli et al., I3D 2008) and extracts the
 * isosurfaces of that reconstruction as triangles whose vertices lie on the exact
 * surface, with point normals from the exact gradient. Unlike vtkMarchingCubes and
 * vtkFlyingEdges3D, which contour the trilinear interpolant, the surface follows the
 * chosen kernel (Catmull-Rom, prefiltered B-spline, Gaussian...).
 *
 * Input: vtkImageData with point scalars of any type (the active scalars, or the
 * array set with SetInputArrayToProcess; component ArrayComponent). Spacing, origin
 * and the direction matrix are respected: the surface is reconstructed on the image's
 * index grid, where the kernel is applied, and lies in world space. A rotation (with
 * or without a mirror) is the BT Volume's own direction matrix (GetBTVolume() renders
 * and meshes in world space); any other matrix (sheared) is applied to the mesh, and
 * GetBTVolume() is then the axis-aligned BT Volume. Output: vtkPolyData with
 * triangles, double-precision points, point normals "Normals" (pointing towards
 * lower values, as in vtkMarchingCubes) and optionally the iso value as point scalars.
 * Several iso values give all their surfaces in one output.
 *
 * The BT Volume of the last update is kept: changing only the iso values or the mesh
 * subdivisions re-extracts the surfaces without convolving again.
 *
 * Distributed runs (pvbatch/pvserver with MPI, or any piece request): the filter asks
 * its input for GetGhostLevelsNeeded() ghost layers, so each piece is convolved with the
 * samples it would see in a serial run, and extracts only the surface inside the cells
 * it owns (the input's cells not marked DUPLICATECELL in vtkGhostType, or else the
 * piece's extent from vtkExtentTranslator). Pieces share boundary planes but not cells,
 * so the union of the pieces' triangles is the serial surface, each triangle once;
 * vertices on shared planes appear in both pieces at the same position.
 *
 * The class depends only on VTK's core modules and the btvol C API, so the same
 * source builds against Debian's VTK 9.1 and ParaView 5.11's VTK 9.2; the export
 * macro comes from vtkBTIsosurfaceModule.h, which a VTK module build generates.
 */

#ifndef vtkBTIsosurface_h
#define vtkBTIsosurface_h

#include "vtkBTIsosurfaceModule.h" // For export macro
#include "vtkPolyDataAlgorithm.h"

class vtkContourValues;
struct btv_bt;

class VTKBTISOSURFACE_EXPORT vtkBTIsosurface : public vtkPolyDataAlgorithm
{
public:
  static vtkBTIsosurface* New();
  vtkTypeMacro(vtkBTIsosurface, vtkPolyDataAlgorithm);
  void PrintSelf(ostream& os, vtkIndent indent) override;

  /**
   * Includes the iso values' modification time.
   */
  vtkMTimeType GetMTime() override;

  ///@{
  /**
   * The iso values (as in vtkFlyingEdges3D). The output holds every surface.
   */
  void SetValue(int i, double value);
  double GetValue(int i);
  double* GetValues();
  void GetValues(double* contourValues);
  void SetNumberOfContours(int number);
  vtkIdType GetNumberOfContours();
  void GenerateValues(int numContours, double range[2]);
  void GenerateValues(int numContours, double rangeStart, double rangeEnd);
  ///@}

  /**
   * Reconstruction kernels; the values are btvol's btv_kernel_type.
   */
  enum KernelTypes
  {
    BOX = 0,
    TENT = 1,
    CUBIC_BSPLINE = 2,
    PREFILTERED_BSPLINE = 3,
    CATMULL_ROM = 4,
    MITCHELL_NETRAVALI = 5,
    GAUSSIAN = 6,
    LANCZOS = 7
  };

  ///@{
  /**
   * The reconstruction kernel (default: btvol's, from btv_get_defaults, like every
   * default of this filter: PREFILTERED_BSPLINE, which interpolates the samples with
   * O(h^4) accuracy; CATMULL_ROM is cheaper to build, CUBIC_BSPLINE smooths).
   */
  vtkSetClampMacro(KernelType, int, BOX, LANCZOS);
  vtkGetMacro(KernelType, int);
  void SetKernelTypeToCatmullRom() { this->SetKernelType(CATMULL_ROM); }
  void SetKernelTypeToPrefilteredBSpline() { this->SetKernelType(PREFILTERED_BSPLINE); }
  void SetKernelTypeToCubicBSpline() { this->SetKernelType(CUBIC_BSPLINE); }
  void SetKernelTypeToGaussian() { this->SetKernelType(GAUSSIAN); }
  void SetKernelTypeToTent() { this->SetKernelType(TENT); }
  ///@}

  ///@{
  /**
   * Gaussian standard deviation in voxels (default 1).
   */
  vtkSetClampMacro(Sigma, double, 1e-3, 16.0);
  vtkGetMacro(Sigma, double);
  ///@}

  ///@{
  /**
   * Gaussian support radius or Lanczos lobes, in voxels, 1..16 (default 3).
   */
  vtkSetClampMacro(Radius, int, 1, 16);
  vtkGetMacro(Radius, int);
  ///@}

  ///@{
  /**
   * Mitchell-Netravali parameters (default 1/3, 1/3).
   */
  vtkSetMacro(B, double);
  vtkGetMacro(B, double);
  vtkSetMacro(C, double);
  vtkGetMacro(C, double);
  ///@}

  /**
   * How the kernel becomes a BT filter; the values are btvol's btv_fit_mode.
   */
  enum FitModes
  {
    LEAST_SQUARES = 0,
    INTERPOLATE = 1
  };

  ///@{
  /**
   * Fit mode of the kernel (default INTERPOLATE).
   */
  vtkSetClampMacro(FitMode, int, LEAST_SQUARES, INTERPOLATE);
  vtkGetMacro(FitMode, int);
  ///@}

  ///@{
  /**
   * Cubes per voxel edge of the BT Volume, 1..4 (default 1): higher follows the
   * kernel's reconstruction more closely (Catmull-Rom gains most), at 8x the memory.
   */
  vtkSetClampMacro(Refinement, int, 1, 4);
  vtkGetMacro(Refinement, int);
  ///@}

  ///@{
  /**
   * Meshes: 0 (the default), error-driven: about marching cubes' triangles, refined
   * where the flat triangles leave the exact surface by more than MeshTolerance;
   * 1..8, uniform: marching tetrahedra on that many cells per BT cube edge (about
   * 3 subdivisions^2 times marching cubes' triangles). The vertices lie on the exact
   * surface at any setting.
   */
  vtkSetClampMacro(MeshSubdivisions, int, 0, 8);
  vtkGetMacro(MeshSubdivisions, int);
  ///@}

  ///@{
  /**
   * Error-driven meshes (MeshSubdivisions 0): how far, in voxels, the flat triangles
   * may stay from the exact surface at their edge midpoints and centres (default
   * btvol's, btv_defaults.mesh_tolerance).
   */
  vtkSetClampMacro(MeshTolerance, double, 1e-4, 10.0);
  vtkGetMacro(MeshTolerance, double);
  ///@}

  /**
   * Samples outside the image; the values are btvol's btv_boundary.
   */
  enum BoundaryModes
  {
    CLAMP = 0,
    ZERO = 1,
    MIRROR = 2
  };

  ///@{
  /**
   * Boundary rule of the convolution (default CLAMP).
   */
  vtkSetClampMacro(BoundaryMode, int, CLAMP, MIRROR);
  vtkGetMacro(BoundaryMode, int);
  ///@}

  /**
   * Ghost layers (samples) the convolution needs around a piece for the surface inside
   * it to equal the serial one: the kernel's support radius (1 for BOX and TENT, 2 for
   * the cubic kernels, Radius for GAUSSIAN and LANCZOS), plus PrefilterGhostLevels for
   * PREFILTERED_BSPLINE, whose prefilter is a recursive (infinite) filter: truncating it
   * PrefilterGhostLevels samples away changes the values by at most
   * (2 - sqrt(3))^PrefilterGhostLevels of the value range (1.4e-7 at 12).
   */
  int GetGhostLevelsNeeded();

  ///@{
  /**
   * Extra ghost layers for the B-spline prefilter (default 12, see GetGhostLevelsNeeded).
   */
  vtkSetClampMacro(PrefilterGhostLevels, int, 0, 64);
  vtkGetMacro(PrefilterGhostLevels, int);
  ///@}

  ///@{
  /**
   * Component of the input array to contour (default 0).
   */
  vtkSetMacro(ArrayComponent, int);
  vtkGetMacro(ArrayComponent, int);
  ///@}

  ///@{
  /**
   * Output point normals (default on).
   */
  vtkSetMacro(ComputeNormals, vtkTypeBool);
  vtkGetMacro(ComputeNormals, vtkTypeBool);
  vtkBooleanMacro(ComputeNormals, vtkTypeBool);
  ///@}

  ///@{
  /**
   * Output the iso value of each point as point scalars (default on).
   */
  vtkSetMacro(ComputeScalars, vtkTypeBool);
  vtkGetMacro(ComputeScalars, vtkTypeBool);
  vtkBooleanMacro(ComputeScalars, vtkTypeBool);
  ///@}

  /**
   * The BT Volume of the last update (owned by this filter, valid until the next
   * update or its deletion), or nullptr. Use it with the btvol C API, e.g.
   * btv_render_cpu or btv_mesh_sample.
   */
  const btv_bt* GetBTVolume() const { return this->BT; }

  ///@{
  /**
   * Seconds the last update spent building the BT Volume (0 when it was reused) and
   * extracting the meshes.
   */
  vtkGetMacro(ConvolveTime, double);
  vtkGetMacro(MeshTime, double);
  ///@}

protected:
  vtkBTIsosurface();
  ~vtkBTIsosurface() override;

  int RequestUpdateExtent(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int RequestData(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int FillInputPortInformation(int port, vtkInformation* info) override;

  vtkContourValues* ContourValues;
  int KernelType;
  double Sigma;
  int Radius;
  double B;
  double C;
  int FitMode;
  int Refinement;
  int MeshSubdivisions;
  double MeshTolerance;
  int BoundaryMode;
  int PrefilterGhostLevels;
  int ArrayComponent;
  vtkTypeBool ComputeNormals;
  vtkTypeBool ComputeScalars;
  double ConvolveTime;
  double MeshTime;

private:
  vtkBTIsosurface(const vtkBTIsosurface&) = delete;
  void operator=(const vtkBTIsosurface&) = delete;

  struct Key;
  btv_bt* BT;
  Key* BTKey;
};

#endif
