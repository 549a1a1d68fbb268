"""Writes the HDF5 test fixtures of crates/a4t_io/tests/fixtures/hdf5 with h5py itself.

Run once (the files are committed; the tests need no Python):

    python3 -m venv /tmp/h5 && /tmp/h5/bin/pip install h5py numpy
    /tmp/h5/bin/python scripts/make_hdf5_fixtures.py

Values follow a formula that the Rust tests recompute independently
(crates/a4t_io/tests/hdf5_h5py.rs): element i in C order is ((37 i) mod 101) / 8 - 6,
exact in float32. `cleargrasp_normals_000000080_256x144.h5` is the depth2depth reference
fixture's normals, written exactly as ClearGrasp's api/depth_completion_api.py does.
"""
import os
import sys

import h5py
import numpy as np

OUT = os.path.join(os.path.dirname(__file__), "..", "crates", "a4t_io", "tests", "fixtures", "hdf5")
SHARED = os.path.join(os.path.dirname(__file__), "..", "..", "shared", "data", "depth2depth-reference")


def values(shape, dtype=np.float32):
    n = int(np.prod(shape))
    i = np.arange(n, dtype=np.int64)
    return (((37 * i) % 101) / 8.0 - 6.0).reshape(shape).astype(dtype)


def main():
    os.makedirs(OUT, exist_ok=True)
    shape = (3, 13, 17)
    a = values(shape)
    p = lambda name: os.path.join(OUT, name)
    # ClearGrasp's own call: contiguous float32, h5py defaults (superblock 0).
    with h5py.File(p("default_f32.h5"), "w") as f:
        f.create_dataset("/result", data=a)
    with h5py.File(p("chunked_gzip_shuffle_fletcher.h5"), "w") as f:
        f.create_dataset("/result", data=a, chunks=(1, 5, 8), compression="gzip",
                         compression_opts=6, shuffle=True, fletcher32=True)
    with h5py.File(p("chunked_plain.h5"), "w") as f:
        f.create_dataset("/result", data=a, chunks=(2, 4, 4))
    with h5py.File(p("latest_f32.h5"), "w", libver="latest") as f:
        f.create_dataset("/result", data=a)
    with h5py.File(p("latest_chunked_gzip.h5"), "w", libver="latest") as f:
        f.create_dataset("/result", data=a, chunks=(1, 5, 8), compression="gzip")
    with h5py.File(p("f64_big_endian.h5"), "w") as f:
        f.create_dataset("/result", data=values(shape, ">f8"))
    with h5py.File(p("int16.h5"), "w") as f:
        f.create_dataset("/result", data=(np.arange(7 * 5) % 200 - 100).astype("<i2").reshape(7, 5))
    with h5py.File(p("lzf.h5"), "w") as f:
        f.create_dataset("/result", data=a, chunks=(1, 5, 8), compression="lzf")
    # A group with many members (a B-tree of several symbol table nodes) and a nested path.
    with h5py.File(p("many_members.h5"), "w") as f:
        for k in range(60):
            f.create_dataset(f"d{k:02}", data=np.full((2,), k, dtype=np.float32))
        f.create_dataset("/nested/deeper/result", data=a)
    # Compact layout (data inside the object header), through the low-level API.
    with h5py.File(p("compact.h5"), "w") as f:
        dcpl = h5py.h5p.create(h5py.h5p.DATASET_CREATE)
        dcpl.set_layout(h5py.h5d.COMPACT)
        small = values((4, 6))
        space = h5py.h5s.create_simple(small.shape)
        ds = h5py.h5d.create(f.id, b"result", h5py.h5t.IEEE_F32LE, space, dcpl=dcpl)
        ds.write(h5py.h5s.ALL, h5py.h5s.ALL, small)
    with h5py.File(p("group_only.h5"), "w") as f:
        f.create_group("result")
    normals = np.load(os.path.join(SHARED, "000000080_256x144", "normals-cleargrasp-convention.npy"))
    if normals.shape[-1] == 3:
        normals = normals.transpose(2, 0, 1)  # ClearGrasp hands depth2depth (3, H, W)
    with h5py.File(p("cleargrasp_normals_000000080_256x144.h5"), "w") as f:
        f.create_dataset("/result", data=np.ascontiguousarray(normals, dtype=np.float32))
    print("h5py", h5py.__version__, "HDF5", h5py.version.hdf5_version, file=sys.stderr)


if __name__ == "__main__":
    main()
