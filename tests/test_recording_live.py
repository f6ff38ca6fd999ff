"""Tests of the recording's live sinks (hydrosim.outputs.recording.sinks): file streams, a gRPC server, the
prebuilt batches."""

from __future__ import annotations

import shutil
import uuid

import numpy as np
import pyarrow.compute as pc
import pytest
import rerun as rr
from recording_support import RERUN_CLI, make_trace, read_temporal, rrd_batches, rrd_reader
from tests_support import rerun_server, wait_until

from hydrosim.core.trace import Trace
from hydrosim.outputs import recording
from hydrosim.outputs.recording import LiveViewer, sim_time_ns


@pytest.fixture
def trace() -> Trace:
    return make_trace()


# -------------------------------------------------------------------------------------- live view
def test_live_viewer_chunks_through_a_file_stream(tmp_path, trace):
    path = tmp_path / "live.rrd"
    rid = str(uuid.uuid4())
    stream = rr.RecordingStream("hydrosim", recording_id=rid)
    stream.save(path)
    with LiveViewer(trace.rows(0, 0), stream=stream) as lv:
        assert lv.recording_id == rid
        for start in range(0, len(trace), 64):
            lv.send(trace.rows(start, start + 64))
    entity = recording.joint_entity("elbow", "error")
    times, err = read_temporal(path, entity, "Scalars:scalars")
    np.testing.assert_array_equal(err[:, 0], trace.col("elbow", "error"))
    np.testing.assert_array_equal(times, sim_time_ns(trace.t))
    assert len(rrd_batches(path, "/run/world/arm/link1/link1_box", "Boxes3D:half_sizes", static=True)) == 1
    assert len(rrd_batches(path, entity, "Scalars:scalars")) == 4  # one per chunk
    assert rrd_reader(path).blueprints()
    with pytest.raises(RuntimeError):
        lv.send(trace.rows(0, 1))
    lv.close()  # idempotent


@pytest.mark.skipif(not RERUN_CLI.exists() and shutil.which("rerun") is None, reason="no rerun CLI")
def test_live_viewer_to_a_real_grpc_server(tmp_path, trace):
    """`rerun --save` on a loopback port: a gRPC proxy that streams what it receives to a file."""
    out = tmp_path / "received.rrd"
    entity = recording.joint_entity("elbow", "error")
    with rerun_server(out) as address:
        port = address.rsplit(":", 1)[1]
        lv = LiveViewer(trace.rows(0, 0), address=f"127.0.0.1:{port}")
        other = LiveViewer(trace.rows(0, 0), address=f"rerun+http://127.0.0.1:{port}/proxy")
        other.close()
        assert lv.recording_id != other.recording_id
        for start in range(0, len(trace), 50):
            lv.send(trace.rows(start, start + 50))
        lv.close()
        got: dict = {}

        def written_whole() -> bool:
            try:
                reader = rrd_reader(out)
                rec = next(e for e in reader.recordings() if e.recording_id == lv.recording_id)
                chunks = [ch.to_record_batch() for ch in reader.stream(store=rec).filter(
                    content=entity, components="Scalars:scalars", is_static=False)]
                got["q"] = np.concatenate([pc.list_flatten(b.column("Scalars:scalars")).to_numpy() for b in chunks])
            except Exception:  # the file is still being written
                return False
            return len(got["q"]) == len(trace)

        wait_until(written_whole, 15.0, "the server writing every row")
        q = got["q"]
        assert q is not None and len(q) == len(trace)
        np.testing.assert_array_equal(np.sort(q), np.sort(trace.col("elbow", "error")))


def test_prebuilt_batches_equal_the_archetypes(tmp_path, trace):
    """The Scalars, SeriesLines and LineStrips3D arrays built by hand have exactly the archetypes' Arrow types."""
    ours = tmp_path / "ours.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(ours)
    recording.paths.send_series(rec, "/a", ["x", "y"], [(1, 2, 3), (4, 5, 6)], [trace.t, 2 * trace.t], trace.t,
                           recording.paths.time_column(trace.t), len(trace), True)
    rec.disconnect()
    theirs = tmp_path / "theirs.rrd"
    rec = rr.RecordingStream("hydrosim")
    rec.save(theirs)
    rec.log("/a", rr.SeriesLines(names=["x", "y"], colors=[(1, 2, 3), (4, 5, 6)]), static=True)
    rec.send_columns("/a", indexes=[recording.paths.time_column(trace.t)],
                     columns=rr.Scalars.columns(scalars=np.c_[trace.t, 2 * trace.t]))
    rec.disconnect()
    from tests_support import recording_content

    assert recording_content(ours) == recording_content(theirs)

    def types(path):
        return {(ch.entity_path, f.name): str(f.type) for ch in rrd_reader(path).stream()
                if ch.entity_path == "/a" for f in ch.to_record_batch().schema}

    assert types(ours) == types(theirs)
    strips = rr.components.LineStrip3DBatch([np.zeros((2, 3), np.float32)]).as_arrow_array().type
    assert recording.geometry.STRIP == strips
