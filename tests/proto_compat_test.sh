#!/bin/bash
# Old clients keep working (issue 18): the package stays neuropose.v1 and fields are only ever
# added. Two checks against tests/compat/*.proto, earlier versions of the proto as clients
# built them:
#   1. every field of each earlier message is still there, with its number, type and label
#      (names may be improved; numbers and types are the wire);
#   2. a client generated from each earlier proto solves, streams and lists against this
#      daemon on loopback.
# Usage: proto_compat_test.sh SOURCE_DIR NEUROPOSED
set -euo pipefail
source "$(dirname "$0")/daemon_lib.sh"
source=$(readlink -f "$1") daemon=$(readlink -f "$2")

protoc --proto_path="$source/proto" --descriptor_set_out="$work/current.pb" \
  neuropose/v1/pose_service.proto

start_daemon "$work/daemon.out" "$daemon" --listen 127.0.0.1:0 --metrics-listen off ||
  fail "neuroposed did not start: $(cat "$work/daemon.out")"

for old in "$source"/tests/compat/*.proto; do
  name=$(basename "$old" .proto)
  mkdir -p "$work/$name/neuropose/v1"
  cp "$old" "$work/$name/neuropose/v1/pose_service.proto"
  protoc --proto_path="$work/$name" --descriptor_set_out="$work/$name.pb" \
    --python_out="$work/$name" --grpc_python_out="$work/$name" \
    --plugin=protoc-gen-grpc_python="$(command -v grpc_python_plugin)" neuropose/v1/pose_service.proto
  touch "$work/$name/neuropose/__init__.py" "$work/$name/neuropose/v1/__init__.py"
  PYTHONPATH="$work/$name" /usr/bin/python3 - "$work/$name.pb" "$work/current.pb" "$address" <<'PY' ||
import sys
import grpc
from google.protobuf import descriptor_pb2
from neuropose.v1 import pose_service_pb2 as pb, pose_service_pb2_grpc as pb_grpc

def fields(path):
    files = descriptor_pb2.FileDescriptorSet.FromString(open(path, "rb").read())
    out = {}
    def walk(prefix, messages):
        for m in messages:
            for f in m.field:
                out[(prefix + m.name, f.number)] = (f.name, f.type, f.label, f.type_name)
            walk(prefix + m.name + ".", m.nested_type)
    for f in files.file:
        assert f.package == "neuropose.v1", f.package
        walk("", f.message_type)
    return out

old, new = fields(sys.argv[1]), fields(sys.argv[2])
for key, (name, kind, label, type_name) in old.items():
    assert key in new, f"{key[0]} field {key[1]} ({name}) was removed"
    assert new[key][1:] == (kind, label, type_name), f"{key[0]} field {key[1]} ({name}) changed type"
print(f"ok: {len(old)} earlier fields kept, {len(new) - len(old)} added")

with grpc.insecure_channel(sys.argv[3]) as channel:
    stub = pb_grpc.PoseServiceStub(channel)
    K = [600.0, 0, 320, 0, 600, 240, 0, 0, 1]
    X = [(x, y, z) for x in (-0.1, 0.1) for y in (-0.1, 0.1) for z in (-0.1, 0.1)]
    X += [(0, -0.1, -0.1), (0.1, 0, 0.1), (-0.1, 0.1, 0), (0, 0.1, 0.1)]
    x = []
    for (a, b, c) in X:  # the identity rotation, 0.8 m away
        x += [600 * a / (c + 0.8) + 320, 600 * b / (c + 0.8) + 240]
    request = pb.SolveRequest(id="old-client", options=pb.SolveOptions(backend="cpu"),
                              correspondences=pb.Correspondences(
                                  camera=pb.Camera(k=K), points2d=x,
                                  points3d=[v for p in X for v in p]))
    result = stub.SolvePnP(request, timeout=30)
    assert result.status.code == 0 and abs(result.pose.translation[2] - 0.8) < 1e-6, result
    frames = [pb.PoseFrame(sequence=i + 1, request=request) for i in range(3)]
    answers = list(stub.StreamPoses(iter(frames), timeout=30))
    assert [a.sequence for a in answers] == [1, 2, 3], answers
    listing = stub.ListBackends(pb.ListBackendsRequest(), timeout=30)
    assert any(b.name == "cpu" for b in listing.backends), listing
    print("ok: a client from the earlier proto solved, streamed and listed")
PY
    fail "$name"
done
echo PASS
