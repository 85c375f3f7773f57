#!/usr/bin/env python3
"""Golden PLY fixtures for foresee-io, written by the reference tool `plyfile`.

    pip install plyfile numpy
    python3 scripts/make_ply_fixtures.py            # (re)writes crates/io/tests/data/ply/
    python3 scripts/make_ply_fixtures.py --check DIR

`--check DIR` is the other direction: it reads, with plyfile, the files that our writer
produced in DIR (`cargo run --release -p foresee-io --example ply_write_samples -- DIR`)
and checks that they hold exactly the values below.

The values are literals, repeated as literals in crates/io/tests/ply_golden.rs.
"""

import argparse
import pathlib
import sys

import numpy as np
from plyfile import PlyData, PlyElement

FORMATS = {"ascii": dict(text=True), "le": dict(text=False, byte_order="<"), "be": dict(text=False, byte_order=">")}

SCALARS = [
    ("c", "i1", "char", "int8", [-128, 0, 127]),
    ("uc", "u1", "uchar", "uint8", [0, 128, 255]),
    ("s", "i2", "short", "int16", [-32768, 1, 32767]),
    ("us", "u2", "ushort", "uint16", [0, 1000, 65535]),
    ("i", "i4", "int", "int32", [-2147483648, 7, 2147483647]),
    ("ui", "u4", "uint", "uint32", [0, 123456789, 4294967295]),
    ("f", "f4", "float", "float32", [-1.5, 0.1, 3.4028234663852886e38]),
    ("d", "f8", "double", "float64", [-2.5, 0.1, 1e300]),
]

MESH_VERTICES = [(0.0, 0.0, 0.0), (1.0, 0.0, 0.0), (1.0, 1.0, 0.0), (0.0, 1.0, 0.5)]
MESH_FACES = [([0, 1, 2], 255), ([0, 2, 3], 0), ([1, 2, 3, 0], 10)]

FRAME = {
    "x": [1.0, -2.5, 0.25, 10.0, 0.1],
    "y": [0.0, 3.75, -0.5, 20.0, 0.2],
    "z": [-1.0, 0.5, 0.125, 0.0, 0.3],
    "intensity": [0.0, 12.0, 255.0, 7.5, 1.0],
    "ring": [0, 5, 31, 15, 1],
    "time": [0.0, 0.001, 0.05, 0.099, 0.1],
}
FRAME_TYPES = {"x": "f4", "y": "f4", "z": "f4", "intensity": "f4", "ring": "i4", "time": "f4"}

TRAJECTORY = {
    "pos_x": [0.0, 1.5, 3.0],
    "pos_y": [0.0, -0.25, -0.5],
    "pos_z": [0.0, 0.0, 0.01],
    "rot_x": [0.0, 0.0, 0.0],
    "rot_y": [0.0, 0.0, 0.0],
    "rot_z": [0.0, 0.3826834323650898, 0.7071067811865476],
    "rot_w": [1.0, 0.9238795325112867, 0.7071067811865476],
    "time": [1638806400.123456, 1638806400.223456, 1638806400.323456],
}

COMMENTS = ["golden fixture written by plyfile", "second comment"]
OBJ_INFO = ["foresee test"]


def scalar_element():
    arr = np.array(list(zip(*[v for *_, v in SCALARS])), dtype=[(n, t) for n, t, *_ in SCALARS])
    return PlyElement.describe(arr, "scalars")


def mesh_elements():
    vertex = np.array(MESH_VERTICES, dtype=[("x", "f4"), ("y", "f4"), ("z", "f4")])
    face = np.empty(len(MESH_FACES), dtype=[("vertex_indices", "O"), ("red", "u1")])
    for k, (idx, red) in enumerate(MESH_FACES):
        face[k] = (np.array(idx, dtype="i4"), red)
    return [
        PlyElement.describe(vertex, "vertex"),
        PlyElement.describe(face, "face", len_types={"vertex_indices": "u1"}, val_types={"vertex_indices": "i4"}),
    ]


def table_element(name, columns, types):
    arr = np.array(list(zip(*columns.values())), dtype=[(k, types[k]) for k in columns])
    return PlyElement.describe(arr, name)


def files():
    """(name, elements, comments, obj_info) of every fixture, without the format suffix."""
    return [
        ("scalars", [scalar_element()], COMMENTS, OBJ_INFO),
        ("mesh", mesh_elements(), ["mesh with a list property"], []),
        ("frame", [table_element("vertex", FRAME, FRAME_TYPES)], [], []),
        ("loc_pose", [table_element("trajectory", TRAJECTORY, {k: "f8" for k in TRAJECTORY})], [], []),
    ]


def to_aliases(path_in, path_out):
    """Copies a file, renaming the header's classic type names to the sized aliases."""
    data = path_in.read_bytes()
    end = data.index(b"end_header\n") + len(b"end_header\n")
    lines = data[:end].decode().split("\n")
    names = {classic: alias for _, _, classic, alias, _ in SCALARS}
    out = []
    for line in lines:
        tok = line.split()
        if tok and tok[0] == "property":
            tok = [names.get(t, t) if i > 0 else t for i, t in enumerate(tok)]
            line = " ".join(tok)
        out.append(line)
    path_out.write_bytes("\n".join(out).encode() + data[end:])


def generate(out):
    out.mkdir(parents=True, exist_ok=True)
    for name, elements, comments, obj_info in files():
        for suffix, kw in FORMATS.items():
            path = out / f"{name}_{suffix}.ply"
            PlyData(elements, comments=comments, obj_info=obj_info, **kw).write(str(path))
            if name == "scalars":
                to_aliases(path, out / f"aliases_{suffix}.ply")
    # The alias files must read back identically with plyfile too.
    for suffix in FORMATS:
        check_scalars(PlyData.read(str(out / f"aliases_{suffix}.ply")))
    print(f"wrote {len(list(out.glob('*.ply')))} files to {out}")


def close(a, b, dtype):
    a = np.asarray(a, dtype=dtype)
    b = np.asarray(b, dtype=dtype)
    return a.shape == b.shape and bool(np.all(a == b))


def check_scalars(ply):
    el = ply["scalars"]
    for n, t, *_, values in SCALARS:
        assert el[n].dtype.str[1:] == t, (n, el[n].dtype)
        assert close(el[n], values, t), (n, el[n], values)


def check(dir_):
    failures = 0
    for suffix in FORMATS:
        try:
            ply = PlyData.read(str(dir_ / f"scalars_{suffix}.ply"))
            check_scalars(ply)
            assert [c for c in ply.comments] == COMMENTS, ply.comments

            ply = PlyData.read(str(dir_ / f"mesh_{suffix}.ply"))
            v = ply["vertex"]
            for k, axis in enumerate("xyz"):
                assert close(v[axis], [p[k] for p in MESH_VERTICES], "f4"), axis
            f = ply["face"]
            for k, (idx, red) in enumerate(MESH_FACES):
                assert list(f["vertex_indices"][k]) == idx and f["red"][k] == red, k
            assert f["vertex_indices"][0].dtype.str[1:] == "i4"

            ply = PlyData.read(str(dir_ / f"frame_{suffix}.ply"))
            v = ply["vertex"]
            for key, values in FRAME.items():
                assert v[key].dtype.str[1:] == FRAME_TYPES[key], (key, v[key].dtype)
                assert close(v[key], values, FRAME_TYPES[key]), key

            ply = PlyData.read(str(dir_ / f"loc_pose_{suffix}.ply"))
            t = ply["trajectory"]
            for key, values in TRAJECTORY.items():
                assert t[key].dtype.str[1:] == "f8" and close(t[key], values, "f8"), key
            print(f"ok: {suffix}")
        except Exception as e:  # report every format, then fail
            failures += 1
            print(f"FAILED {suffix}: {type(e).__name__}: {e}")
    return failures


def main():
    ap = argparse.ArgumentParser(description=__doc__, formatter_class=argparse.RawDescriptionHelpFormatter)
    ap.add_argument("out", nargs="?", default=str(pathlib.Path(__file__).resolve().parents[1] / "crates/io/tests/data/ply"))
    ap.add_argument("--check", metavar="DIR", help="check files written by our writer instead of generating")
    args = ap.parse_args()
    if args.check:
        sys.exit(1 if check(pathlib.Path(args.check)) else 0)
    generate(pathlib.Path(args.out))


if __name__ == "__main__":
    main()
