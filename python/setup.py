"""Builds the package, generating the wire stubs from the one proto at build time.

The stubs come from proto/neuropose/v1/pose_service.proto (beside this folder in the source
tree, or NEUROPOSE_PROTO_DIR), made with Debian's protoc and grpc_python_plugin, the same
versions as the python3-protobuf and python3-grpcio runtimes. The version is the project's
one version, project(VERSION) in ../CMakeLists.txt (or NEUROPOSE_VERSION).
"""
import os
import pathlib
import re
import shutil
import subprocess

from setuptools import setup
from setuptools.command.build_py import build_py

HERE = pathlib.Path(__file__).resolve().parent
PROTO = "neuropose/v1/pose_service.proto"


def project_version():
    if os.environ.get("NEUROPOSE_VERSION"):
        return os.environ["NEUROPOSE_VERSION"]
    cmake = (HERE.parent / "CMakeLists.txt").read_text()
    match = re.search(r"project\(neuropose VERSION ([0-9.]+)", cmake)
    if not match:
        raise RuntimeError("no project(neuropose VERSION ...) in ../CMakeLists.txt")
    return match.group(1)


def proto_dir():
    candidates = [os.environ.get("NEUROPOSE_PROTO_DIR"), HERE.parent / "proto"]
    for candidate in candidates:
        if candidate and (pathlib.Path(candidate) / PROTO).is_file():
            return pathlib.Path(candidate)
    raise RuntimeError(f"{PROTO} not found: set NEUROPOSE_PROTO_DIR to the folder holding it")


class BuildWithStubs(build_py):
    def run(self):
        super().run()
        protoc = shutil.which("protoc")
        plugin = shutil.which("grpc_python_plugin")
        if not protoc or not plugin:
            raise RuntimeError("needs protoc and grpc_python_plugin (Debian: protobuf-compiler, "
                               "protobuf-compiler-grpc)")
        out = pathlib.Path(self.build_lib)
        (out / "neuropose" / "v1").mkdir(parents=True, exist_ok=True)
        subprocess.run([protoc, f"--proto_path={proto_dir()}", f"--python_out={out}",
                        f"--grpc_python_out={out}", f"--plugin=protoc-gen-grpc_python={plugin}",
                        PROTO], check=True)


setup(version=project_version(), cmdclass={"build_py": BuildWithStubs})
