"""Python gRPC stubs for xins.v1, generated from proto/ with Debian's python3-grpc-tools.

Used by the Python example (xins_example.py) and the integration tests
(tests/integration/xinsd_test.py), so the stubs are made one way only:

    import xins_stubs
    pb = xins_stubs.load(xins_stubs.generate("proto", "build/python"))
    pb["locator_pb2_grpc"].LocatorStub(channel)

or from the shell (what generate() runs):

    python3 -m grpc_tools.protoc -Iproto --python_out=build/python \\
        --grpc_python_out=build/python xins/v1/common.proto xins/v1/locator.proto xins/v1/admin.proto

(python3 -m grpc_tools.protoc adds the well-known types' include itself; generate() passes it.)
"""
import importlib
import os
import sys

PROTOS = ("common.proto", "locator.proto", "admin.proto")
MODULES = ("common_pb2", "locator_pb2", "locator_pb2_grpc", "admin_pb2", "admin_pb2_grpc")


def generate(proto_dir, out_dir):
    """Runs grpc_tools.protoc over proto_dir/xins/v1/*.proto into out_dir; returns out_dir."""
    from grpc_tools import protoc  # python3-grpc-tools
    import grpc_tools
    os.makedirs(out_dir, exist_ok=True)
    include = os.path.join(os.path.dirname(grpc_tools.__file__), "_proto")
    protos = [os.path.join("xins/v1", p) for p in PROTOS]
    rc = protoc.main(["protoc", f"-I{proto_dir}", f"-I{include}", f"--python_out={out_dir}",
                      f"--grpc_python_out={out_dir}"] + protos)
    if rc != 0:
        raise RuntimeError(f"grpc_tools.protoc failed with {rc} (protos in {proto_dir})")
    return out_dir


def load(out_dir):
    """Imports the generated modules from out_dir; returns {"locator_pb2": module, ...}."""
    if out_dir not in sys.path:
        sys.path.insert(0, out_dir)
    return {name: importlib.import_module(f"xins.v1.{name}") for name in MODULES}
