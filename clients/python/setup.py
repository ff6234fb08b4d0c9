"""Build hook of rumbo-client: generates the gRPC stubs from rumbo's .proto contract.

The stubs are not checked in. `build_py` runs `grpc_tools.protoc` on every
`rumbo/**/v1/*.proto` with the proto root as the only import path, so the generated
modules land at `rumbo/<package>/v1/<file>_pb2.py` and import each other as
`from rumbo.common.v1 import geometry_pb2` -- inside the `rumbo` package of this
distribution.

Where the protos are found, first match wins:
1. `$RUMBO_PROTO_DIR` (a directory holding `rumbo/common/v1/geometry.proto`);
2. `proto/` next to this file (what an sdist carries: `sdist` copies them in);
3. `../../proto` from this file's real location (the repository layout:
   `clients/python/setup.py` -> `proto/`). pip >= 21.3 builds a local directory in
   place, so this works for `pip install ./clients/python`.
Otherwise the build stops with a message saying where it looked.
"""

from __future__ import annotations

import os
import re
import shutil
from pathlib import Path

from setuptools import setup
from setuptools.command.build_py import build_py
from setuptools.command.sdist import sdist

HERE = Path(__file__).resolve().parent
MARKER = Path("rumbo", "common", "v1", "geometry.proto")
# The oldest protobuf runtime the generated code may require; must match pyproject.toml's
# `protobuf>=` lower bound.
PROTOBUF_RUNTIME_MIN = (7, 35, 1)


def find_proto_root() -> Path:
    """Returns the directory that holds `rumbo/<package>/v1/*.proto`."""
    candidates: list[tuple[str, Path]] = []
    env = os.environ.get("RUMBO_PROTO_DIR")
    if env:
        candidates.append(("$RUMBO_PROTO_DIR", Path(env).expanduser().resolve()))
    candidates.append(("the sdist copy", HERE / "proto"))
    candidates.append(("the repository", (HERE / ".." / ".." / "proto").resolve()))
    for _, root in candidates:
        if (root / MARKER).is_file():
            return root
    looked = "\n".join(f"  - {why}: {root / MARKER}" for why, root in candidates)
    raise SystemExit(
        "rumbo-client: cannot find rumbo's .proto files. Looked for:\n"
        f"{looked}\n"
        "Build from the repository (pip install ./clients/python) or set RUMBO_PROTO_DIR "
        "to the directory that contains rumbo/common/v1/geometry.proto."
    )


def proto_files(root: Path) -> list[str]:
    files = sorted(p.relative_to(root).as_posix() for p in root.glob("rumbo/*/v1/*.proto"))
    if not files:
        raise SystemExit(f"rumbo-client: no rumbo/*/v1/*.proto under {root}")
    return files


def generate(out_dir: Path) -> list[Path]:
    """Runs protoc into `out_dir`; returns the files written."""
    import grpc_tools
    from grpc_tools import protoc

    root = find_proto_root()
    files = proto_files(root)
    well_known = Path(grpc_tools.__file__).parent / "_proto"
    out_dir.mkdir(parents=True, exist_ok=True)
    args = [
        "grpc_tools.protoc",
        f"-I{root}",
        f"-I{well_known}",
        f"--python_out={out_dir}",
        f"--pyi_out={out_dir}",
        f"--grpc_python_out={out_dir}",
        *files,
    ]
    print(f"rumbo-client: generating stubs for {len(files)} protos from {root}")
    if protoc.main(args) != 0:
        raise SystemExit(f"rumbo-client: protoc failed on {root} (command: {' '.join(args)})")

    written: list[Path] = []
    for proto in files:
        stem = out_dir / proto[: -len(".proto")]
        for suffix in ("_pb2.py", "_pb2.pyi", "_pb2_grpc.py"):
            written.append(Path(f"{stem}{suffix}"))
    # Make every generated directory a regular package (rumbo/ itself is the client's).
    for proto in files:
        parent = (out_dir / proto).parent
        while parent != out_dir / "rumbo":
            init = parent / "__init__.py"
            if not init.exists():
                init.write_text('"""Generated from rumbo\'s .proto files; do not edit."""\n')
            written.append(init)
            parent = parent.parent
    check_gencode_version(written)
    return sorted(set(written))


def check_gencode_version(files: list[Path]) -> None:
    """Fails when protoc emitted code that needs a newer protobuf than we declare."""
    for f in files:
        if f.name.endswith("_pb2.py"):
            m = re.search(r"Protobuf Python Version: (\d+)\.(\d+)\.(\d+)", f.read_text())
            if m and tuple(int(g) for g in m.groups()) > PROTOBUF_RUNTIME_MIN:
                raise SystemExit(
                    f"rumbo-client: {f.name} needs protobuf >= {'.'.join(m.groups())}, but "
                    "pyproject.toml allows older; update PROTOBUF_RUNTIME_MIN and the "
                    "protobuf requirement together with the grpcio-tools pin."
                )
            return


class BuildPyWithStubs(build_py):
    """build_py that also generates the stubs (into the build dir, or in place for -e)."""

    def run(self) -> None:
        super().run()
        if getattr(self, "editable_mode", False):
            generate(HERE / "src")
            return
        # The client's own modules are flat, so every sub-directory of build/lib/rumbo is
        # generated: clear it so that a proto removed since the last build leaves nothing.
        out = Path(self.build_lib)
        for stale in (out / "rumbo").glob("*/"):
            if stale.is_dir() and stale.name != "__pycache__":
                shutil.rmtree(stale)
        generate(out)


class SdistWithProtos(sdist):
    """sdist that carries the protos, so that building from it needs no repository."""

    def make_release_tree(self, base_dir: str, files: list[str]) -> None:
        super().make_release_tree(base_dir, files)
        root = find_proto_root()
        dest = Path(base_dir, "proto")
        for rel in proto_files(root):
            target = dest / rel
            target.parent.mkdir(parents=True, exist_ok=True)
            shutil.copy2(root / rel, target)


setup(cmdclass={"build_py": BuildPyWithStubs, "sdist": SdistWithProtos})
