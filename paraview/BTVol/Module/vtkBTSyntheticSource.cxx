#include "vtkBTSyntheticSource.h"

#include "btvol.h"

#include <algorithm>

#include "vtkFloatArray.h"
#include "vtkImageData.h"
#include "vtkInformation.h"
#include "vtkInformationVector.h"
#include "vtkNew.h"
#include "vtkObjectFactory.h"
#include "vtkPointData.h"
#include "vtkStreamingDemandDrivenPipeline.h"

vtkStandardNewMacro(vtkBTSyntheticSource);

//------------------------------------------------------------------------------
vtkBTSyntheticSource::vtkBTSyntheticSource()
  : Kind(BUCKY)
  , Size(64)
{
  this->SetNumberOfInputPorts(0);
}

//------------------------------------------------------------------------------
int vtkBTSyntheticSource::RequestInformation(
  vtkInformation*, vtkInformationVector**, vtkInformationVector* outputVector)
{
  vtkInformation* outInfo = outputVector->GetInformationObject(0);
  const int whole[6] = { 0, this->Size - 1, 0, this->Size - 1, 0, this->Size - 1 };
  const double spacing[3] = { 1.0, 1.0, 1.0 }, origin[3] = { 0.0, 0.0, 0.0 };
  outInfo->Set(vtkStreamingDemandDrivenPipeline::WHOLE_EXTENT(), whole, 6);
  outInfo->Set(vtkDataObject::SPACING(), spacing, 3);
  outInfo->Set(vtkDataObject::ORIGIN(), origin, 3);
  outInfo->Set(vtkAlgorithm::CAN_PRODUCE_SUB_EXTENT(), 1);
  vtkDataObject::SetPointDataActiveScalarInfo(outInfo, VTK_FLOAT, 1);
  return 1;
}

//------------------------------------------------------------------------------
int vtkBTSyntheticSource::RequestData(
  vtkInformation*, vtkInformationVector**, vtkInformationVector* outputVector)
{
  vtkInformation* outInfo = outputVector->GetInformationObject(0);
  vtkImageData* output = vtkImageData::GetData(outInfo);
  if (!output)
  {
    return 0;
  }
  const size_t n = static_cast<size_t>(this->Size);
  if (this->SamplesKind != this->Kind || this->SamplesSize != this->Size)
  {
    btv_volume* v = nullptr;
    btv_status s = btv_volume_new_synthetic(static_cast<uint32_t>(this->Kind), n, &v);
    if (s == BTV_STATUS_OK)
    {
      this->Samples.resize(n * n * n);
      s = btv_volume_copy_samples(v, this->Samples.data(), this->Samples.size());
    }
    btv_volume_free(v);
    if (s != BTV_STATUS_OK)
    {
      this->Samples.clear();
      this->SamplesKind = -1;
      vtkErrorMacro(<< "btv_volume_new_synthetic failed: " << btv_status_name(s) << ": "
                    << btv_last_error_message());
      return 0;
    }
    this->SamplesKind = this->Kind;
    this->SamplesSize = this->Size;
  }

  // The requested sub-extent (the whole extent unless the pipeline asks for a piece).
  int e[6];
  outInfo->Get(vtkStreamingDemandDrivenPipeline::UPDATE_EXTENT(), e);
  for (int a = 0; a < 3; a++)
  {
    e[2 * a] = std::max(e[2 * a], 0);
    e[2 * a + 1] = std::min(e[2 * a + 1], this->Size - 1);
  }
  output->SetExtent(e);
  output->SetSpacing(1.0, 1.0, 1.0);
  output->SetOrigin(0.0, 0.0, 0.0);
  vtkNew<vtkFloatArray> a;
  a->SetName(this->Kind == BUCKY ? "density" : "marschner-lobb");
  a->SetNumberOfTuples(output->GetNumberOfPoints());
  float* dst = a->GetPointer(0);
  for (int k = e[4]; k <= e[5]; k++)
  {
    for (int j = e[2]; j <= e[3]; j++)
    {
      const float* row = this->Samples.data() + (static_cast<size_t>(k) * n + j) * n;
      dst = std::copy(row + e[0], row + e[1] + 1, dst);
    }
  }
  output->GetPointData()->SetScalars(a);
  return 1;
}

//------------------------------------------------------------------------------
void vtkBTSyntheticSource::PrintSelf(ostream& os, vtkIndent indent)
{
  this->Superclass::PrintSelf(os, indent);
  os << indent << "Kind: " << this->Kind << "\n";
  os << indent << "Size: " << this->Size << "\n";
}
