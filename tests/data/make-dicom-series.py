#!/usr/bin/env python3
"""Writes a CT series with pydicom (an implementation independent of btvol's dicom-rs)
for tests/dicom.rs and the demo's ctest:

    make-dicom-series.py OUT_DIR [--rle] [--flip]

9 slices of 24 x 20 pixels (Pixel Spacing 0.8 \\ 0.6 mm), 2.5 mm apart, written feet
first (Image Position z decreasing with the instance number) under file names that do
not follow the order; signed 16-bit stored values with Rescale Intercept -1024 and
Slope 1, so that the Hounsfield value at world point p (mm, LPS) is hu(p) below.
--rle compresses the pixel data (RLE Lossless); --flip makes rows run along -x and
columns along -y."""

import sys

import numpy as np
import pydicom
from pydicom.dataset import Dataset, FileMetaDataset
from pydicom.uid import CTImageStorage, ExplicitVRLittleEndian, RLELossless, generate_uid


def hu(x, y, z):
    """A ball of bone (1000 HU) in a ramp; rounded to whole HU."""
    d = np.sqrt((x - 6.0) ** 2 + (y - 4.0) ** 2 + (z - 40.0) ** 2)
    return np.round(np.where(d < 4.0, 1000.0, 0.0) + 3.0 * x - 2.0 * y + 4.0 * z)


def main(argv):
    out, rle, flip = argv[0], "--rle" in argv, "--flip" in argv
    rows, cols, n = 20, 24, 9
    row_dir = np.array([-1.0, 0.0, 0.0] if flip else [1.0, 0.0, 0.0])
    col_dir = np.array([0.0, -1.0, 0.0] if flip else [0.0, 1.0, 0.0])
    spacing = (0.8, 0.6)  # between rows, between columns
    first = np.array([10.0, 8.0, 50.0]) if flip else np.array([-5.0, -3.0, 50.0])
    series = generate_uid()
    j, i = np.mgrid[0:rows, 0:cols]
    for k in range(n):
        pos = first + np.array([0.0, 0.0, -2.5 * k])
        world = (pos[:, None, None] + row_dir[:, None, None] * i * spacing[1]
                 + col_dir[:, None, None] * j * spacing[0])
        stored = (hu(*world) + 1024.0).astype(np.int16)
        meta = FileMetaDataset()
        meta.MediaStorageSOPClassUID = CTImageStorage
        meta.MediaStorageSOPInstanceUID = generate_uid()
        meta.TransferSyntaxUID = ExplicitVRLittleEndian
        ds = Dataset()
        ds.file_meta = meta
        ds.is_little_endian, ds.is_implicit_VR = True, False
        ds.SOPClassUID, ds.SOPInstanceUID = CTImageStorage, meta.MediaStorageSOPInstanceUID
        ds.Modality, ds.SeriesInstanceUID, ds.SeriesDescription = "CT", series, "pydicom test"
        ds.InstanceNumber = k + 1
        ds.ImagePositionPatient = [float(v) for v in pos]
        ds.ImageOrientationPatient = [float(v) for v in list(row_dir) + list(col_dir)]
        ds.PixelSpacing = list(spacing)
        ds.Rows, ds.Columns = rows, cols
        ds.SamplesPerPixel, ds.PhotometricInterpretation = 1, "MONOCHROME2"
        ds.BitsAllocated, ds.BitsStored, ds.HighBit, ds.PixelRepresentation = 16, 16, 15, 1
        ds.RescaleIntercept, ds.RescaleSlope = -1024, 1
        ds.PixelData = stored.tobytes()
        if rle:
            ds.compress(RLELossless, stored)
        ds.save_as("%s/slice-%02d.dcm" % (out, (5 * k + 2) % n), write_like_original=False)


if __name__ == "__main__":
    main(sys.argv[1:])
