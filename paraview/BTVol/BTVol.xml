<ServerManagerConfiguration>
  <ProxyGroup name="filters">
    <SourceProxy name="BTIsosurface" class="vtkBTIsosurface" label="BT Isosurface">
      <Documentation
        short_help="Exact isosurfaces of a cubic reconstruction (btvol BT Volumes)."
        long_help="Reconstructs the point scalars of image data with a cubic (or other) kernel as a BT Volume and extracts its isosurfaces exactly.">
        Reconstructs the input's point scalars with a kernel (Catmull-Rom, cubic
        B-spline, prefiltered B-spline, Mitchell-Netravali, Gaussian, Lanczos...) as a BT
        Volume (cubic Bezier tetrahedra, Kloetzli et al. 2008) and extracts its
        isosurfaces as triangles whose vertices lie on the exact surface, with normals
        continuous across the tetrahedra (the gradient of the kernel reconstruction). In parallel each rank asks for ghost layers as wide as
        the kernel and meshes only its own cells, so the ranks' surfaces add up to the
        serial one.
      </Documentation>

      <InputProperty name="Input" command="SetInputConnection">
        <ProxyGroupDomain name="groups">
          <Group name="sources" />
          <Group name="filters" />
        </ProxyGroupDomain>
        <DataTypeDomain name="input_type">
          <DataType value="vtkImageData" />
        </DataTypeDomain>
        <InputArrayDomain name="input_array" attribute_type="point" />
        <Documentation>Image data with point scalars.</Documentation>
      </InputProperty>

      <StringVectorProperty name="SelectInputScalars" label="Contour By"
        command="SetInputArrayToProcess" element_types="0 0 0 0 2" number_of_elements="5"
        animateable="0">
        <ArrayListDomain name="array_list" attribute_type="Scalars" input_domain_name="input_array">
          <RequiredProperties>
            <Property name="Input" function="Input" />
          </RequiredProperties>
        </ArrayListDomain>
        <Documentation>The point array to contour.</Documentation>
      </StringVectorProperty>

      <IntVectorProperty name="ArrayComponent" command="SetArrayComponent"
        number_of_elements="1" default_values="0" panel_visibility="advanced">
        <IntRangeDomain name="range" min="0" />
        <Documentation>Component of the array to contour.</Documentation>
      </IntVectorProperty>

      <DoubleVectorProperty name="ContourValues" label="Isosurfaces" command="SetValue"
        number_of_elements="0" number_of_elements_per_command="1" repeat_command="1"
        set_number_command="SetNumberOfContours" use_index="1" animateable="1">
        <ArrayRangeDomain name="scalar_range">
          <RequiredProperties>
            <Property name="Input" function="Input" />
            <Property name="SelectInputScalars" function="ArraySelection" />
          </RequiredProperties>
        </ArrayRangeDomain>
        <Documentation>The iso values; the output holds every surface.</Documentation>
      </DoubleVectorProperty>

      <IntVectorProperty name="KernelType" label="Kernel" command="SetKernelType"
        number_of_elements="1" default_values="3">
        <EnumerationDomain name="enum">
          <Entry value="0" text="Box" />
          <Entry value="1" text="Tent" />
          <Entry value="2" text="Cubic B-spline" />
          <Entry value="3" text="Prefiltered B-spline" />
          <Entry value="4" text="Catmull-Rom" />
          <Entry value="5" text="Mitchell-Netravali" />
          <Entry value="6" text="Gaussian" />
          <Entry value="7" text="Lanczos" />
        </EnumerationDomain>
        <Documentation>
          The reconstruction kernel. The prefiltered B-spline (btvol's default, as in its
          command line and viewer) interpolates the samples with O(h^4) accuracy; its
          recursive prefilter reaches far: in parallel it asks for 2 +
          PrefilterGhostLevels ghost layers and matches the serial surface to
          (2 - sqrt(3))^PrefilterGhostLevels of the value range. Catmull-Rom also
          interpolates and needs exactly 2 ghost layers.
        </Documentation>
      </IntVectorProperty>

      <DoubleVectorProperty name="Sigma" command="SetSigma" number_of_elements="1"
        default_values="1.0">
        <DoubleRangeDomain name="range" min="0.001" max="16" />
        <Hints>
          <PropertyWidgetDecorator type="GenericDecorator" mode="visibility"
            property="KernelType" value="6" />
        </Hints>
        <Documentation>Gaussian standard deviation in voxels.</Documentation>
      </DoubleVectorProperty>

      <IntVectorProperty name="Radius" command="SetRadius" number_of_elements="1"
        default_values="3">
        <IntRangeDomain name="range" min="1" max="16" />
        <Hints>
          <PropertyWidgetDecorator type="GenericDecorator" mode="visibility"
            property="KernelType" values="6 7" />
        </Hints>
        <Documentation>Gaussian support radius or Lanczos lobes, in voxels.</Documentation>
      </IntVectorProperty>

      <DoubleVectorProperty name="B" command="SetB" number_of_elements="1"
        default_values="0.3333333333333333">
        <Hints>
          <PropertyWidgetDecorator type="GenericDecorator" mode="visibility"
            property="KernelType" value="5" />
        </Hints>
        <Documentation>Mitchell-Netravali B.</Documentation>
      </DoubleVectorProperty>

      <DoubleVectorProperty name="C" command="SetC" number_of_elements="1"
        default_values="0.3333333333333333">
        <Hints>
          <PropertyWidgetDecorator type="GenericDecorator" mode="visibility"
            property="KernelType" value="5" />
        </Hints>
        <Documentation>Mitchell-Netravali C.</Documentation>
      </DoubleVectorProperty>

      <IntVectorProperty name="FitMode" command="SetFitMode" number_of_elements="1"
        default_values="1">
        <EnumerationDomain name="enum">
          <Entry value="0" text="Least squares" />
          <Entry value="1" text="Interpolate" />
        </EnumerationDomain>
        <Documentation>How the kernel becomes a BT filter.</Documentation>
      </IntVectorProperty>

      <IntVectorProperty name="Refinement" command="SetRefinement" number_of_elements="1"
        default_values="1">
        <IntRangeDomain name="range" min="1" max="4" />
        <Documentation>
          Cubes per voxel edge of the BT Volume: higher follows the kernel more closely
          (Catmull-Rom gains most), at 8x the memory per step.
        </Documentation>
      </IntVectorProperty>

      <IntVectorProperty name="MeshSubdivisions" command="SetMeshSubdivisions"
        number_of_elements="1" default_values="0">
        <IntRangeDomain name="range" min="0" max="8" />
        <Documentation>
          0: error-driven meshes (about marching cubes' triangles, refined where they
          leave the exact surface by more than MeshTolerance); 1..8: uniform meshes of
          that many cells per BT cube edge. The vertices lie on the exact surface at
          any setting.
        </Documentation>
      </IntVectorProperty>

      <DoubleVectorProperty name="MeshTolerance" command="SetMeshTolerance"
        number_of_elements="1" default_values="0.05">
        <DoubleRangeDomain name="range" min="0.0001" max="10" />
        <Documentation>
          Error-driven meshes: how far, in voxels, the flat triangles may stay from the
          exact surface; smaller gives more triangles.
        </Documentation>
      </DoubleVectorProperty>

      <IntVectorProperty name="BoundaryMode" command="SetBoundaryMode" number_of_elements="1"
        default_values="0" panel_visibility="advanced">
        <EnumerationDomain name="enum">
          <Entry value="0" text="Clamp" />
          <Entry value="1" text="Zero" />
          <Entry value="2" text="Mirror" />
        </EnumerationDomain>
        <Documentation>Samples outside the image.</Documentation>
      </IntVectorProperty>

      <IntVectorProperty name="PrefilterGhostLevels" command="SetPrefilterGhostLevels"
        number_of_elements="1" default_values="12" panel_visibility="advanced">
        <IntRangeDomain name="range" min="0" max="64" />
        <Hints>
          <PropertyWidgetDecorator type="GenericDecorator" mode="visibility"
            property="KernelType" value="3" />
        </Hints>
        <Documentation>
          Extra ghost layers for the prefiltered B-spline in parallel runs.
        </Documentation>
      </IntVectorProperty>

      <IntVectorProperty name="ComputeNormals" command="SetComputeNormals"
        number_of_elements="1" default_values="1" panel_visibility="advanced">
        <BooleanDomain name="bool" />
        <Documentation>Output point normals "Normals" from the exact gradient.</Documentation>
      </IntVectorProperty>

      <IntVectorProperty name="ComputeScalars" command="SetComputeScalars"
        number_of_elements="1" default_values="1" panel_visibility="advanced">
        <BooleanDomain name="bool" />
        <Documentation>Output the iso value of each point as point scalars.</Documentation>
      </IntVectorProperty>

      <DoubleVectorProperty name="ConvolveTime" command="GetConvolveTime"
        information_only="1" number_of_elements="1" default_values="0">
        <SimpleDoubleInformationHelper />
        <Documentation>Seconds the last update spent building the BT Volume (rank 0).</Documentation>
      </DoubleVectorProperty>
      <DoubleVectorProperty name="MeshTime" command="GetMeshTime"
        information_only="1" number_of_elements="1" default_values="0">
        <SimpleDoubleInformationHelper />
        <Documentation>Seconds the last update spent extracting the meshes (rank 0).</Documentation>
      </DoubleVectorProperty>

      <PropertyGroup label="Kernel">
        <Property name="KernelType" />
        <Property name="Sigma" />
        <Property name="Radius" />
        <Property name="B" />
        <Property name="C" />
        <Property name="FitMode" />
        <Property name="Refinement" />
        <Property name="BoundaryMode" />
        <Property name="PrefilterGhostLevels" />
      </PropertyGroup>
      <PropertyGroup label="Mesh">
        <Property name="MeshSubdivisions" />
        <Property name="MeshTolerance" />
        <Property name="ComputeNormals" />
        <Property name="ComputeScalars" />
      </PropertyGroup>

      <Hints>
        <ShowInMenu category="btvol" icon=":/BTVol/Icons/btvol.svg" />
      </Hints>
    </SourceProxy>
  </ProxyGroup>

  <ProxyGroup name="sources">
    <SourceProxy name="BTSyntheticVolume" class="vtkBTSyntheticSource" label="BT Synthetic Volume">
      <Documentation
        short_help="btvol's embedded volumes (C60 bucky density, Marschner-Lobb)."
        long_help="btvol's synthetic volumes as image data: the C60 bucky density (values 0..255, try iso 50) or Marschner-Lobb (0..1, iso 0.5).">
        btvol's synthetic volumes as image data, Size^3 float samples with unit spacing:
        the C60 "bucky" electron density (values 0..255, the demo's default with iso 50)
        or the Marschner-Lobb function (values 0..1, iso 0.5). Produces any requested
        piece, with ghost layers, for parallel runs.
      </Documentation>
      <IntVectorProperty name="Kind" command="SetKind" number_of_elements="1" default_values="0">
        <EnumerationDomain name="enum">
          <Entry value="0" text="Bucky" />
          <Entry value="1" text="Marschner-Lobb" />
        </EnumerationDomain>
        <Documentation>Which volume.</Documentation>
      </IntVectorProperty>
      <IntVectorProperty name="Size" command="SetSize" number_of_elements="1" default_values="64">
        <IntRangeDomain name="range" min="2" max="512" />
        <Documentation>Samples per axis.</Documentation>
      </IntVectorProperty>
      <Hints>
        <ShowInMenu category="btvol" icon=":/BTVol/Icons/btvol.svg" />
      </Hints>
    </SourceProxy>
  </ProxyGroup>
</ServerManagerConfiguration>
