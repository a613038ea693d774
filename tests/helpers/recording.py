"""Reading a rerun recording back, and recording episodes while keeping what the environment said (what the
recording tests compare the file against)."""

from __future__ import annotations

from collections import defaultdict

import numpy as np
import pyarrow as pa
from rerun.chunk import RrdReader

SCALARS = "Scalars:scalars"


def read_recording(path):
    """{entity: {"step": (n,), "sim_time": (n,) seconds, column: [rows]}} for temporal data, and
    {entity: {column: value}} for static data, from rerun's reader."""
    reader = RrdReader(path)
    assert len(reader.recordings()) == 1
    temporal: dict[str, dict[str, list]] = defaultdict(lambda: defaultdict(list))
    static: dict[str, dict] = defaultdict(dict)
    for chunk in reader.stream():
        batch = chunk.to_record_batch()
        columns = [n for n in batch.schema.names if n != "rerun.controls.RowId"]
        if chunk.is_static:
            for name in columns:
                static[chunk.entity_path][name] = batch.column(name).to_pylist()[0]
            continue
        for name in columns:
            if name == "sim_time":  # a duration in nanoseconds
                values = list(np.asarray(batch.column(name).cast(pa.int64())) * 1e-9)
            else:
                values = batch.column(name).to_pylist()
            temporal[chunk.entity_path][name].extend(values)
    out = {}
    for entity, cols in temporal.items():
        order = np.argsort(cols["step"], kind="stable")
        out[entity] = {k: [v[i] for i in order] for k, v in cols.items()}
        out[entity]["step"] = np.asarray(out[entity]["step"])
    return out, dict(static), reader


def run_and_record(env, recorder, episodes, policy, metadata=None):
    """Runs episodes through the recorder hook, collecting what the environment says at every timestep."""
    truth = []
    for e in range(episodes):
        recorder.begin_episode({"eval_episode": e} if metadata is None else metadata)
        ts = env.reset()
        recorder.record_step(ts, None, env)
        rows = [dict(reward=None, diag=env.task.diagnostics(env.physics), obs=dict(ts.observation), action=None)]
        while not ts.last():
            action = policy(ts.observation)
            ts = env.step(action)
            recorder.record_step(ts, action, env)
            rows.append(dict(reward=ts.reward, diag=env.task.diagnostics(env.physics), obs=dict(ts.observation),
                             action=np.asarray(action)))
        recorder.end_episode()
        truth.append(dict(rows=rows, success=env.task.success(env.physics)))
    return truth
