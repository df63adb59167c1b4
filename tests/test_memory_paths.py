"""Long motions in bounded memory: the chunked and windowed forms give the numbers of the whole-array forms."""

from __future__ import annotations

import json

import numpy as np


def test_trace_in_chunks_is_the_trace_of_the_whole_motion(kin, monkeypatch):
    """trace_tool a few samples at a time gives the numbers of one pass over the motion."""
    from suturecli.analysis import metrics
    from suturecli.planning.body import centreline_distance, insertion_depth

    rng = np.random.default_rng(8)
    lim = kin.robot.limits
    q = rng.uniform(0.5 * lim.lower, 0.5 * lim.upper, (101, 8))
    tip_in_jaw, trocar = np.array([-0.002, -0.01, 0.0]), np.array([0.5, 0.0, 0.3])
    whole = metrics.trace_tool(kin, q, tip_in_jaw, trocar)
    monkeypatch.setattr(metrics, "TRACE_CHUNK", 7)
    chunked = metrics.trace_tool(kin, q, tip_in_jaw, trocar)
    for a, b in zip(whole, chunked):
        np.testing.assert_array_equal(a, b)
    poses = kin.poses(q)
    np.testing.assert_array_equal(whole.tip, poses.p_base_jaw + poses.R_base_jaw @ tip_in_jaw)
    np.testing.assert_array_equal(whole.rcm_error, centreline_distance(trocar, poses.p_base_P, poses.p_base_tool,
                                                                       poses.p_base_yaw, poses.p_base_jaw))
    assert whole.shaft() == whole[:4]
    axis = whole.p_tool - whole.p_P
    np.testing.assert_array_equal(insertion_depth(trocar, whole.p_P, whole.p_tool),
                                  np.einsum("ij,ij->i", whole.p_tool - trocar, axis) / np.linalg.norm(axis, axis=1))


def test_log_read_in_chunks_is_the_whole_file(tmp_path, monkeypatch):
    """A log read LOG_CHUNK_ROWS lines at a time holds numpy's whole-file numbers and every phase; q and tip
    are views of one array."""
    from suturecli.files.writers import plan_csv_header, write_csv
    from suturecli.replay import folder

    rng = np.random.default_rng(9)
    n = 1000
    path = tmp_path / "plan.csv"
    phases = [["dock", "insert", "suture", "transfer"][k % 4] for k in range(n)]
    write_csv(path, plan_csv_header(), [np.arange(n) * 1e-3, rng.normal(size=(n, 8)), rng.normal(size=(n, 3)),
                                        rng.random(n), rng.random(n), rng.random(n) > 0.5], [phases])
    monkeypatch.setattr(folder, "LOG_CHUNK_ROWS", 37)
    log = folder.read_log(path)
    whole = np.loadtxt(path, delimiter=",", skiprows=1, usecols=range(14))
    np.testing.assert_array_equal(log.t_s, whole[:, 0])
    np.testing.assert_array_equal(log.q, whole[:, 1:9])
    np.testing.assert_array_equal(log.tip, whole[:, 9:12])
    np.testing.assert_array_equal(log.rcm_error_m, whole[:, 13])
    assert log.phase == phases
    assert log.q.base is log.t_s.base is log.tip.base  # views of the one array read


def test_page_written_in_pieces_holds_the_json_of_the_data(tmp_path):
    """view.html's data is json.dumps of the replay data (t and q as base64 float64) with `</` escaped, though
    written piece by piece."""
    import base64

    from suturecli.replay.page import render_page, write_page

    t = np.linspace(0.0, 1.0, 11)
    q = [np.sin(t + j) for j in range(8)]
    data = {"title": "a </script> title", "kind": "plan", "t": t, "q": q, "traces": {"e [mm]": [[0.0, 1.0], [2.5, 1e-9]]}}
    path, _ = write_page(data, tmp_path / "view.html")
    text = path.read_text(encoding="utf-8")
    assert text == render_page(data)
    blob = text.split('type="application/json">', 1)[1].split("</script>", 1)[0]
    b64 = lambda a: base64.b64encode(np.ascontiguousarray(a, dtype="<f8").tobytes()).decode("ascii")
    want = json.dumps({**data, "t": b64(t), "q": [b64(c) for c in q]}, separators=(",", ":")).replace("</", "<\\/")
    assert blob == want
    assert [p.name for p in tmp_path.iterdir()] == ["view.html"]
