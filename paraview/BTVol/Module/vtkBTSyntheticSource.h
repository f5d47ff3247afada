/**
 * @class   vtkBTSyntheticSource
 * @brief   btvol's embedded volumes as image data (the plugin's default input)
 *
 * Produces btvol's synthetic volumes (btv_volume_new_synthetic): the C60 "bucky"
 * electron density (values 0..255, the demo's default with iso 50) or the
 * Marschner-Lobb function (values 0..1), Size^3 float samples with spacing 1 and origin 0,
 * as a float point-data array "density" or "marschner-lobb". It produces any requested
 * sub-extent, so distributed pipelines (and ghost-layer requests) get their pieces.
 */
#ifndef vtkBTSyntheticSource_h
#define vtkBTSyntheticSource_h

#include "vtkBTIsosurfaceModule.h" // For export macro
#include "vtkImageAlgorithm.h"

#include <vector> // For the cached samples

class VTKBTISOSURFACE_EXPORT vtkBTSyntheticSource : public vtkImageAlgorithm
{
public:
  static vtkBTSyntheticSource* New();
  vtkTypeMacro(vtkBTSyntheticSource, vtkImageAlgorithm);
  void PrintSelf(ostream& os, vtkIndent indent) override;

  /**
   * The volumes; the values are btvol's btv_synthetic.
   */
  enum Kinds
  {
    BUCKY = 0,
    MARSCHNER_LOBB = 1
  };

  ///@{
  /**
   * Which volume (default BUCKY).
   */
  vtkSetClampMacro(Kind, int, BUCKY, MARSCHNER_LOBB);
  vtkGetMacro(Kind, int);
  ///@}

  ///@{
  /**
   * Samples per axis, 2..512 (default 64).
   */
  vtkSetClampMacro(Size, int, 2, 512);
  vtkGetMacro(Size, int);
  ///@}

protected:
  vtkBTSyntheticSource();
  ~vtkBTSyntheticSource() override = default;

  int RequestInformation(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;
  int RequestData(vtkInformation*, vtkInformationVector**, vtkInformationVector*) override;

  int Kind;
  int Size;

private:
  vtkBTSyntheticSource(const vtkBTSyntheticSource&) = delete;
  void operator=(const vtkBTSyntheticSource&) = delete;

  // The whole volume of the last update, so that pieces do not rebuild it.
  std::vector<float> Samples;
  int SamplesKind = -1;
  int SamplesSize = 0;
};

#endif
