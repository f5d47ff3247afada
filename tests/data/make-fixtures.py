#!/usr/bin/env python3
"""Writes the tiny volume fixtures of tests/io.rs into this folder (committed, so CI
needs no Python). Standard library only: every byte is laid out here by hand,
independently of btvol's writers.

Every fixture holds the same 4 x 3 x 2 grid (nx, ny, nz) with the value
    v(x, y, z) = x + 10 y + 100 z
transformed per file as noted (tests/io.rs checks every voxel).
"""
import gzip
import io
import os
import struct
import tarfile
import zipfile
import zlib

NX, NY, NZ = 4, 3, 2
OUT = os.path.dirname(os.path.abspath(__file__))


def v(x, y, z):
    return x + 10 * y + 100 * z


def x_fastest(f):
    return [f(v(x, y, z)) for z in range(NZ) for y in range(NY) for x in range(NX)]


def z_fastest(f):
    return [f(v(x, y, z)) for x in range(NX) for y in range(NY) for z in range(NZ)]


def pack(fmt, vals):
    return struct.pack(fmt[0] + fmt[1] * len(vals), *vals)


def write(name, data, mode="wb"):
    with open(os.path.join(OUT, name), mode) as f:
        f.write(data)


def gz(data):
    # mtime 0 keeps the fixtures reproducible.
    buf = io.BytesIO()
    with gzip.GzipFile(fileobj=buf, mode="wb", mtime=0) as g:
        g.write(data)
    return buf.getvalue()


def nrrd():
    # Attached, raw, big-endian int16, value v - 50.
    hdr = (
        "NRRD0004\n"
        "# a comment\n"
        "type: short\n"
        "dimension: 3\n"
        "space: left-posterior-superior\n"
        f"sizes: {NX} {NY} {NZ}\n"
        "space directions: (0.5,0,0) (0,0.75,0) (0,0,2)\n"
        "space origin: (1,2,3)\n"
        "kinds: space space space\n"
        "endian: big\n"
        "encoding: raw\n"
        "creator:=make-fixtures.py\n"
        "\n"
    )
    write("tiny.nrrd", hdr.encode() + pack(">h", x_fastest(lambda a: a - 50)))
    # Detached, gzip, little-endian float, value v / 2, with spacings.
    hdr = (
        "NRRD0005\n"
        "type: float\n"
        "dimension: 3\n"
        f"sizes: {NX} {NY} {NZ}\n"
        "spacings: 1 2 3\n"
        "endian: little\n"
        "encoding: gzip\n"
        "data file: tiny_gzip.raw.gz\n"
    )
    write("tiny_gzip.nhdr", hdr.encode())
    write("tiny_gzip.raw.gz", gz(pack("<f", x_fastest(lambda a: a / 2))))
    # Attached ascii uchar, value v.
    hdr = "NRRD0004\ntype: uchar\ndimension: 3\nsizes: 4 3 2\nencoding: ascii\n\n"
    body = "\n".join(" ".join(str(a) for a in x_fastest(int)[i : i + 4]) for i in range(0, 24, 4))
    write("tiny_ascii.nrrd", (hdr + body + "\n").encode())


def metaimage():
    # Attached, big-endian uint16, value v + 1000.
    hdr = (
        "ObjectType = Image\n"
        "NDims = 3\n"
        "BinaryData = True\n"
        "BinaryDataByteOrderMSB = True\n"
        "CompressedData = False\n"
        "TransformMatrix = 1 0 0 0 1 0 0 0 1\n"
        "Offset = -1 -2.5 4\n"
        "ElementSpacing = 0.25 0.5 1.5\n"
        f"DimSize = {NX} {NY} {NZ}\n"
        "ElementType = MET_USHORT\n"
        "ElementDataFile = LOCAL\n"
    )
    write("tiny.mha", hdr.encode() + pack(">H", x_fastest(lambda a: a + 1000)))
    # Detached, zlib, little-endian double, value -v.
    data = zlib.compress(pack("<d", x_fastest(lambda a: -float(a))))
    hdr = (
        "ObjectType = Image\n"
        "NDims = 3\n"
        f"DimSize = {NX} {NY} {NZ}\n"
        "ElementType = MET_DOUBLE\n"
        "ElementSpacing = 1 1 1\n"
        "BinaryData = True\n"
        "BinaryDataByteOrderMSB = False\n"
        "CompressedData = True\n"
        f"CompressedDataSize = {len(data)}\n"
        "ElementDataFile = tiny_zlib.zraw\n"
    )
    write("tiny_zlib.mhd", hdr.encode())
    write("tiny_zlib.zraw", data)


def nifti_header(endian, datatype, bitpix, pixdim, slope, inter, srow_t):
    e = endian
    h = bytearray(348)
    struct.pack_into(e + "i", h, 0, 348)
    struct.pack_into(e + "8h", h, 40, 3, NX, NY, NZ, 1, 1, 1, 1)
    struct.pack_into(e + "hh", h, 70, datatype, bitpix)
    struct.pack_into(e + "8f", h, 76, 1.0, *pixdim, 1.0, 1.0, 1.0, 1.0)
    struct.pack_into(e + "fff", h, 108, 352.0, slope, inter)
    struct.pack_into(e + "B", h, 123, 2)  # mm
    h[148:148 + 22] = b"btvol test fixture   "[:22]
    struct.pack_into(e + "hh", h, 252, 0, 1)  # qform 0, sform 1 (scanner)
    struct.pack_into(e + "4f", h, 280, pixdim[0], 0, 0, srow_t[0])
    struct.pack_into(e + "4f", h, 296, 0, pixdim[1], 0, srow_t[1])
    struct.pack_into(e + "4f", h, 312, 0, 0, pixdim[2], srow_t[2])
    h[344:348] = b"n+1\0"
    return bytes(h) + b"\0\0\0\0"


def nifti():
    # Little-endian int16, stored v, scl_slope 2, scl_inter -1: value 2 v - 1.
    h = nifti_header("<", 4, 16, (0.5, 0.75, 2.0), 2.0, -1.0, (1.0, 2.0, 3.0))
    write("tiny.nii", h + pack("<h", x_fastest(int)))
    # Big-endian float32, gzip, value v / 4, no scaling (slope 0).
    h = nifti_header(">", 16, 32, (1.0, 1.0, 1.0), 0.0, 0.0, (-10.0, 0.0, 5.0))
    write("tiny.nii.gz", gz(h + pack(">f", x_fastest(lambda a: a / 4))))


def npy_bytes(descr, fortran, data):
    d = "{'descr': '%s', 'fortran_order': %s, 'shape': (%d, %d, %d), }" % (
        descr, "True" if fortran else "False", NZ, NY, NX)
    pad = 64 - (10 + len(d) + 1) % 64
    header = (d + " " * pad + "\n").encode()
    return b"\x93NUMPY\x01\x00" + struct.pack("<H", len(header)) + header + data


def npy():
    # C order little f32, value v - 0.5.
    write("tiny_c.npy", npy_bytes("<f4", False, pack("<f", x_fastest(lambda a: a - 0.5))))
    # Fortran order little int16 (x slowest in memory), value -v.
    write("tiny_f.npy", npy_bytes("<i2", True, pack("<h", z_fastest(lambda a: -a))))
    # C order big-endian uint16, value 3 v.
    write("tiny_be.npy", npy_bytes(">u2", False, pack(">H", x_fastest(lambda a: 3 * a))))
    # .npz: 'first' (uint8 v, stored), 'second' (f8 v + 0.25, deflated).
    buf = io.BytesIO()
    with zipfile.ZipFile(buf, "w") as z:
        info = zipfile.ZipInfo("first.npy", date_time=(2020, 1, 1, 0, 0, 0))
        z.writestr(info, npy_bytes("|u1", False, bytes(x_fastest(int))), zipfile.ZIP_STORED)
        info = zipfile.ZipInfo("second.npy", date_time=(2020, 1, 1, 0, 0, 0))
        z.writestr(info, npy_bytes("<f8", False, pack("<d", x_fastest(lambda a: a + 0.25))),
                   zipfile.ZIP_DEFLATED)
    write("tiny.npz", buf.getvalue())


def dx():
    # The layout of the brief / most DX writers: positions first, data z fastest.
    vals = z_fastest(lambda a: a / 10)
    lines = [
        "# tiny OpenDX regular grid: value v / 10",
        f"object 1 class gridpositions counts {NX} {NY} {NZ}",
        "origin -1 -3 -2",
        "delta 0.1 0 0",
        "delta 0 0.2 0",
        "delta 0 0 0.5",
        f"object 2 class gridconnections counts {NX} {NY} {NZ}",
        f"object 3 class array type float rank 0 items {NX * NY * NZ} data follows",
    ]
    for i in range(0, len(vals), 3):
        lines.append(" ".join("%g" % a for a in vals[i : i + 3]))
    lines += [
        'attribute "dep" string "positions"',
        'object "tiny" class field',
        'component "positions" value 1',
        'component "connections" value 2',
        'component "data" value 3',
        "end",
    ]
    write("tiny.dx", ("\n".join(lines) + "\n").encode())
    # The layout of watermolecule.dx: data first, no type, no 'value' in components.
    vals = z_fastest(float)
    lines = [f"object 1 class array items {NX * NY * NZ} data follows"]
    for i in range(0, len(vals), 5):
        lines.append("  ".join("%10g" % a for a in vals[i : i + 5]) + " ")
    lines += [
        '  ',
        ' attribute "dep" string "positions"',
        "",
        f"object 2 class gridpositions counts {NX} {NY} {NZ}",
        " origin  0.0  0.0  0.0 ",
        " delta    1.0   0.0   0.0",
        " delta    0.0   1.0   0.0",
        " delta    0.0   0.0   1.0",
        "",
        f"object 3 class gridconnections counts {NX} {NY} {NZ}",
        ' attribute "element type" string "cubes"',
        "",
        'object "density" class field',
        ' component "data" 1',
        ' component "positions" 2',
        ' component "connections" 3',
    ]
    write("tiny_datafirst.dx", ("\n".join(lines) + "\n").encode())


def inv3():
    plist = """<?xml version="1.0" encoding="UTF-8"?>
<!DOCTYPE plist PUBLIC "-//Apple Computer//DTD PLIST 1.0//EN" "http://www.apple.com/DTDs/PropertyList-1.0.dtd">
<plist version="1.0">
<dict>
	<key>format_version</key>
	<integer>1</integer>
	<key>matrix</key>
	<dict>
		<key>dtype</key>
		<string>int16</string>
		<key>filename</key>
		<string>matrix.dat</string>
		<key>shape</key>
		<array>
			<integer>%d</integer>
			<integer>%d</integer>
			<integer>%d</integer>
		</array>
	</dict>
	<key>modality</key>
	<string>CT</string>
	<key>spacing</key>
	<array>
		<real>0.95703119999999997</real>
		<real>0.95703119999999997</real>
		<real>1.5</real>
	</array>
</dict>
</plist>
""" % (NZ, NY, NX)
    buf = io.BytesIO()
    with tarfile.open(fileobj=buf, mode="w", format=tarfile.USTAR_FORMAT) as t:
        for name, data in [
            ("tmpfix/main.plist", plist.encode()),
            ("tmpfix/mask_0.dat", bytes(64)),
            ("tmpfix/matrix.dat", pack("<h", x_fastest(lambda a: a - 1024))),
        ]:
            info = tarfile.TarInfo(name)
            info.size = len(data)
            info.mtime = 0
            t.addfile(info, io.BytesIO(data))
    write("tiny.inv3", gz(buf.getvalue()))


if __name__ == "__main__":
    os.makedirs(OUT, exist_ok=True)
    nrrd()
    metaimage()
    nifti()
    npy()
    dx()
    inv3()
