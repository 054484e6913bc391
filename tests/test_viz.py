"""The Rerun dashboard (viz/, `avgcn viz`, `avgcn compare sgan`): recordings read back as a user's tool would.

Recordings are made from tiny checkpoints of the eth fold (1 epoch, 2 batches) trained once per session.
"""
from __future__ import annotations

import math
import os
import re
import subprocess
from pathlib import Path

import numpy as np
import pyarrow as pa
import pytest
import torch
from rerun.chunk import RrdReader
from typer.testing import CliRunner

from avgcn.checkpoint import default_checkpoint, sha256_file
from avgcn.config import NUM_SAMPLES, OBS_LEN, PRED_LEN, STATIONARY_SPEED
from avgcn.data import cache_at, load_split, make_batch
from avgcn.models.predictor import AvgcnPredictor
from cli import app
from viz import style
from viz.commands import Selection, compare_sgan, viz_scene
from viz.recording import DATA, cones
from viz.runs import all_windows, default_selection, run_model
from viz.viewer import ViewerUnavailable, headless_viewer, show, view_reports, viewer_binary

SCENE = "eth"
WINDOWS = ["3", "10,44"]  # 3 windows of eth's 70
WORDS = ("observed", "ground_truth", "samples", "mean", "attention", "visual_field")
runner = CliRunner()


# ----------------------------------------------------------------------------- fixtures and helpers


@pytest.fixture(scope="session")
def checkpoint(data_dir, _session_cache, tmp_path_factory) -> Path:
    """A tiny AVGCN checkpoint of the eth fold (attention network + predictor, 1 epoch of 2 batches)."""
    from avgcn.train import AttentionTrainConfig, PredictorTrainConfig, train_attention, train_predictor

    out = tmp_path_factory.mktemp("viz-checkpoints")
    with cache_at(_session_cache):
        train_attention(AttentionTrainConfig(SCENE, epochs=1, max_batches=2), data_dir, out / "att.pt", quiet=True)
        train_predictor(PredictorTrainConfig(SCENE, variant="avgcn", epochs=1, max_batches=2, val_samples=2,
                                             attention_checkpoint=str(out / "att.pt")),
                        data_dir, out / "avgcn.pt", quiet=True)
    return out / "avgcn.pt"


def record(tmp: Path, checkpoint: Path, data_dir: Path, name: str = "eth.rrd", **options) -> Path:
    """viz_scene on eth into ``tmp/name`` (3 windows unless ``sel`` says otherwise)."""
    sel = options.pop("sel", Selection(windows=WINDOWS))
    result = viz_scene(SCENE, sel, checkpoint=checkpoint, out=tmp / name, data=data_dir, **options)
    assert result.path == tmp / name and result.path.is_file()
    return result.path


@pytest.fixture(scope="module")
def rrd(checkpoint, data_dir, _session_cache, tmp_path_factory) -> Path:
    with cache_at(_session_cache):
        return record(tmp_path_factory.mktemp("viz"), checkpoint, data_dir)


@pytest.fixture(scope="module")
def windows(data_dir, _session_cache):
    with cache_at(_session_cache):
        return load_split(data_dir, SCENE, "test")


def entities(path: Path) -> list[str]:
    return sorted(RrdReader(str(path)).store().schema().entity_paths())


def rows(path: Path, entity: str) -> pa.Table:
    """The temporal rows of one entity (or of a subtree, ``entity/**``), in logging order."""
    chunks = RrdReader(str(path)).stream().filter(content=entity).to_chunks()
    batches = [c.to_record_batch() for c in chunks if not c.is_static]
    return pa.Table.from_batches(batches) if batches else pa.table({})


def content(path: Path) -> dict[str, list]:
    """Every entity's rows without row ids and start time: what two recordings must share to be 'identical'."""
    skip = {"rerun.controls.RowId", "RecordingInfo:start_time"}
    out: dict[str, list] = {}
    for chunk in RrdReader(str(path)).stream().to_chunks():
        batch = chunk.to_record_batch().to_pydict()
        out.setdefault(chunk.entity_path, []).append({k: v for k, v in batch.items() if k not in skip})
    return out


def all_strings(path: Path) -> list[str]:
    """Every string value in every store of a .rrd (recording and blueprint), entity paths included."""
    reader = RrdReader(str(path))
    out: list[str] = []

    def walk(value):
        if isinstance(value, str):
            out.append(value)
        elif isinstance(value, dict):
            for k, v in value.items():
                walk(k), walk(v)
        elif isinstance(value, (list, tuple)):
            for v in value:
                walk(v)
        elif isinstance(value, bytes):
            out.append(value.decode("utf-8", "replace"))

    for store in reader.recordings() + reader.blueprints():
        for chunk in reader.stream(store=store).to_chunks():
            out.append(chunk.entity_path)
            walk(chunk.to_record_batch().to_pydict())
    return out


ABSOLUTE = re.compile(r"(?<![\w.+~-])(/[A-Za-z0-9_.-]+)/")


def absolute_paths(strings: list[str]) -> list[str]:
    """The strings naming a file by an absolute path: '/x/...' whose first folder exists here (entity
    paths such as /scene/world do not), a Windows drive path, or this machine's home or cwd."""
    top = {f"/{name}" for name in os.listdir("/")}
    found = []
    for s in strings:
        if any(m.group(1) in top for m in ABSOLUTE.finditer(s)) or re.search(r"\b[A-Za-z]:[\\/]", s) \
                or str(Path.cwd()) in s or str(Path.home()) in s:
            found.append(s)
    return found


def summary_text(path: Path) -> str:
    """The markdown of the notes panel."""
    chunk = RrdReader(str(path)).stream().filter(content="/notes/summary").to_chunks()[0]
    return chunk.to_record_batch().column("TextDocument:text").to_pylist()[0][0]


def assert_one_line_error(result, *words: str) -> None:
    assert result.exit_code != 0
    assert "Traceback" not in result.output
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1 and lines[0].startswith("error: "), result.stderr
    assert all(w in lines[0] for w in words), lines[0]


def no_recording_in(folder: Path) -> None:
    assert not [p.name for p in folder.rglob("*") if ".rrd" in p.name]


# ----------------------------------------------------------------------------- content


def test_entity_tree(rrd):
    paths = entities(rrd)
    for word in WORDS:
        assert any(word in p.split("/") or any(word == seg for seg in p.split("/")) for p in paths), word
    for p in (f"{DATA}/observed", f"{DATA}/ground_truth", f"{DATA}/pedestrians", f"{DATA}/velocity",
              "/scene/world/avgcn/mean", "/scene/world/avgcn/attention/circles", "/scene/world/avgcn/attention/values",
              "/scene/world/avgcn/visual_field/outline", "/metrics/ade/avgcn/best_of_20", "/metrics/fde/avgcn/mean",
              "/notes/summary", "/notes/window"):
        assert p in paths, p
    assert any(p.startswith("/scene/world/avgcn/samples/ped_") for p in paths)
    reader = RrdReader(str(rrd))
    assert len(reader.recordings()) == 1 and len(reader.blueprints()) == 1  # the default blueprint is embedded
    assert {str(i) for i in reader.store().schema().index_columns()} >= {"Index(timeline:frame)", "Index(timeline:window)"}


def test_strip_shapes(rrd, windows):
    shown = [3, 10, 44]
    observed = rows(rrd, f"{DATA}/observed")
    assert observed.column("window").to_pylist() == shown
    for kind, length in ((f"{DATA}/observed", OBS_LEN), (f"{DATA}/ground_truth", PRED_LEN),
                         ("/scene/world/avgcn/mean", PRED_LEN)):
        table = rows(rrd, kind)
        for w, row in zip(table.column("window").to_pylist(), table.column("LineStrips2D:strips").to_pylist()):
            assert len(row) == windows.sizes[w] and all(len(s) == length for s in row), kind
    samples = rows(rrd, "/scene/world/avgcn/samples/**")
    assert samples.num_rows == sum(windows.sizes[w] for w in shown)  # one row per pedestrian and window
    for row in samples.column("LineStrips2D:strips").to_pylist():
        assert len(row) == NUM_SAMPLES and all(len(s) == PRED_LEN for s in row)
    observed_pts = np.array(observed.column("LineStrips2D:strips").to_pylist()[0])
    np.testing.assert_allclose(observed_pts, windows.obs[windows.window_slice(3)], atol=1e-6)


def test_attention_is_the_models_output(rrd, windows, checkpoint):
    circles = rows(rrd, "/scene/world/avgcn/attention/circles")
    focal = rows(rrd, "/scene/world/avgcn/attention/focal")
    assert circles.column("frame").to_pylist() == focal.column("frame").to_pylist()
    predictor = AvgcnPredictor.from_checkpoint(SCENE, "avgcn", str(checkpoint))
    adjacency = {}
    seen: dict[int, set] = {}
    for w, f, weights, half in zip(circles.column("window").to_pylist(), focal.column("focal_id").to_pylist(),
                                   circles.column("weight").to_pylist(), circles.column("Ellipses2D:half_sizes").to_pylist()):
        ids = windows.ped_ids[windows.window_slice(w)].tolist()
        weights = np.array(weights)
        assert len(weights) == len(ids)
        assert weights.min() >= 0 and weights.max() <= 1 and weights.sum() == pytest.approx(1, abs=1e-5)
        np.testing.assert_allclose(np.array(half)[:, 0], weights * style.ATTENTION_RADIUS, atol=1e-6)
        if w not in adjacency:
            with torch.no_grad():
                pred = predictor.predict(make_batch(windows, [w]), 2, torch.Generator().manual_seed(0))
            adjacency[w] = pred.extras["adjacency"][0].numpy()
        np.testing.assert_allclose(weights, adjacency[w][ids.index(f[0])], atol=1e-5)
        seen.setdefault(w, set()).add(f[0])
    assert all(seen[w] == set(windows.ped_ids[windows.window_slice(w)].tolist()) for w in seen)  # each in turn


def test_cone_angles_are_the_field_angle(rrd, windows, checkpoint):
    field = AvgcnPredictor.from_checkpoint(SCENE, "avgcn", str(checkpoint)).model.cfg.field_angle
    table = rows(rrd, "/scene/world/avgcn/visual_field/outline")
    checked = 0
    for w, strips, angles in zip(table.column("window").to_pylist(), table.column("LineStrips2D:strips").to_pylist(),
                                 table.column("angle_deg").to_pylist()):
        obs = windows.obs[windows.window_slice(w)]
        vel = (obs[:, -1] - obs[:, -2]) / 0.4
        for strip, angle, v in zip(strips, angles, vel):
            strip = np.array(strip)
            moving = np.linalg.norm(v) >= STATIONARY_SPEED
            assert angle == pytest.approx(field if moving else 360.0)
            if moving:
                a, b = strip[1] - strip[0], strip[-2] - strip[0]
                between = math.degrees(math.acos(np.clip(a @ b / np.linalg.norm(a) / np.linalg.norm(b), -1, 1)))
                assert between == pytest.approx(field, abs=1e-3)
                mid = strip[len(strip) // 2] - strip[0]
                assert mid @ v / np.linalg.norm(mid) / np.linalg.norm(v) == pytest.approx(1.0, abs=1e-5)
                checked += 1
    assert checked > 0


def test_cones_full_circle_when_stationary():
    geo = cones(np.zeros((2, 2)), np.array([[1.0, 0.0], [0.0, 0.0]]), 120.0)
    assert geo["angle"].tolist() == [120.0, 360.0]
    assert geo["outline"].shape == (2, style.FIELD_ARC_POINTS + 2, 2)


def test_metrics_and_notes(rrd, windows):
    ade = rows(rrd, "/metrics/ade/avgcn/best_of_20")
    assert ade.column("window").to_pylist() == [3, 10, 44]
    assert all(v[0] >= 0 for v in ade.column("Scalars:scalars").to_pylist())
    text = summary_text(rrd)
    assert "PROXY gaze" in text and "NOT human gaze" in text and "Seed** 0" in text
    assert "ADE (best-of-20)" in text
    window_notes = [t[0] for t in rows(rrd, "/notes/window").column("TextDocument:text").to_pylist()]
    texts = [text, *window_notes, *[x for r in rows(rrd, f"{DATA}/pedestrians").column("Points2D:labels").to_pylist() for x in r]]
    assert all(t.isascii() for t in texts)  # the viewer aborts on glyphs its font lacks


def test_properties(rrd, windows, checkpoint):
    props = {c.entity_path: c.to_record_batch().to_pylist()[0]
             for c in RrdReader(str(rrd)).stream().filter(content="/__properties/**").to_chunks()}
    run = props["/__properties/run"]
    assert run["model"] == ["avgcn"] and run["variant"] == ["avgcn"]
    assert run["checkpoint_sha256"] == [sha256_file(checkpoint)]
    assert run["data_sha256"] == [windows.data_sha256]
    assert run["seed"] == [0] and run["samples"] == [NUM_SAMPLES]
    import avgcn

    assert run["package_version"] == [avgcn.__version__]
    assert props["/__properties/model_avgcn"]["field_angle"] == [120.0]
    frame = AvgcnPredictor.from_checkpoint(SCENE, "avgcn", str(checkpoint)).model.cfg.frame
    assert props["/__properties/model_avgcn"]["frame"] == [frame]
    assert f"coordinate frame: {frame}" in summary_text(rrd)


def test_no_absolute_path_in_any_string(rrd, checkpoint, data_dir):
    strings = all_strings(rrd)
    assert len(strings) > 100 and any("/scene/world" in s for s in strings)  # entity paths and blueprint read
    assert absolute_paths(strings) == []
    assert absolute_paths([f"x `{checkpoint}` y", str(data_dir.resolve())]) != []  # the check can fail
    text = summary_text(rrd)
    assert f"`{checkpoint.parent.name}/{checkpoint.name}`" in text and f"`{data_dir.resolve().name}`" in text
    assert sha256_file(checkpoint) in text


def test_portable_names(data_dir, tmp_path):
    from viz.runs import portable_name

    assert portable_name(default_checkpoint("zara1", "avgcn")) == "avgcn/checkpoints/zara1-avgcn.pt"
    assert portable_name(data_dir / "zara1" / "test" / "crowds_zara01.txt", data_dir) == \
        f"{data_dir.resolve().name}/zara1/test/crowds_zara01.txt"
    assert portable_name(tmp_path / "sgan-models" / "zara1_12_model.pt") == "sgan-models/zara1_12_model.pt"
    assert portable_name("relative/x.pt") == "relative/x.pt"


def test_rrd_verify(rrd):
    out = subprocess.run([str(viewer_binary()), "rrd", "verify", str(rrd)], capture_output=True, text=True, timeout=120)
    assert out.returncode == 0, out.stderr
    assert "verified without error" in out.stdout + out.stderr


def test_same_seed_same_content_other_seed_other_samples(rrd, checkpoint, data_dir, tmp_path):
    again = record(tmp_path, checkpoint, data_dir, "again.rrd")
    other = record(tmp_path, checkpoint, data_dir, "other.rrd", seed=1)
    a, b, c = content(rrd), content(again), content(other)
    assert a == b
    sample_paths = [p for p in a if "/samples/" in p]
    assert sample_paths and all(a[p] != c[p] for p in sample_paths)
    assert a[f"{DATA}/observed"] == c[f"{DATA}/observed"]


def test_default_windows(checkpoint, data_dir, windows, tmp_path):
    path = record(tmp_path, checkpoint, data_dir, sel=Selection())
    predictor = AvgcnPredictor.from_checkpoint(SCENE, "avgcn", str(checkpoint))
    expected = default_selection(run_model("avgcn", predictor, all_windows(SCENE, windows), NUM_SAMPLES, 0))
    shown = rows(path, f"{DATA}/observed").column("window").to_pylist()
    assert shown == expected.tolist() and len(shown) == 10
    assert int(np.argmax(windows.sizes)) in shown  # the most crowded window is among them


def test_focal_and_frames(checkpoint, data_dir, windows, tmp_path):
    pid = float(windows.ped_ids[windows.window_slice(3)][1])
    path = record(tmp_path, checkpoint, data_dir, sel=Selection(focal=pid))
    has = [w for w in range(windows.num_windows) if pid in windows.ped_ids[windows.window_slice(w)]]
    assert rows(path, f"{DATA}/observed").column("window").to_pylist() == has
    assert {f[0] for f in rows(path, "/scene/world/avgcn/attention/focal").column("focal_id").to_pylist()} == {pid}
    lo, hi = windows.frames[5, 0], windows.frames[7, -1]
    path = record(tmp_path, checkpoint, data_dir, "frames.rrd", sel=Selection(frames=f"{lo:g}:{hi:g}"))
    assert rows(path, f"{DATA}/observed").column("window").to_pylist() == [5, 6, 7]


def test_no_partial_file_when_logging_fails(checkpoint, data_dir, tmp_path, monkeypatch):
    import viz.recording

    def boom(*args, **kwargs):
        raise OSError("disk full")

    monkeypatch.setattr(viz.recording, "log_samples", boom)
    with pytest.raises(OSError):
        record(tmp_path, checkpoint, data_dir)
    no_recording_in(tmp_path)


# ----------------------------------------------------------------------------- command line


def viz_cli(*args: str):
    return runner.invoke(app, ["viz", "scene", *args])


@pytest.mark.parametrize("command", [["viz"], ["viz", "scene"], ["viz", "screenshot"], ["viz", "bench"],
                                     ["compare"], ["compare", "sgan"]])
def test_help(command):
    result = runner.invoke(app, [*command, "--help"])
    assert result.exit_code == 0 and "Usage" in result.stdout


def test_cli_writes_and_says_how_to_open(checkpoint, data_dir, tmp_path):
    out = tmp_path / "cli.rrd"
    result = viz_cli(SCENE, "--window", "3", "--checkpoint", str(checkpoint), "--out", str(out), "--data", str(data_dir))
    assert result.exit_code == 0, result.output
    assert out.is_file() and f"rerun {out}" in result.stdout


def test_cli_bad_scene(tmp_path):
    assert_one_line_error(viz_cli("mars", "--out", str(tmp_path / "x.rrd")), "mars", "zara1")
    no_recording_in(tmp_path)


def test_cli_window_out_of_range(checkpoint, data_dir, tmp_path):
    result = viz_cli(SCENE, "--window", "70", "--checkpoint", str(checkpoint), "--out", str(tmp_path / "x.rrd"),
                     "--data", str(data_dir))
    assert_one_line_error(result, "window 70", "0..69")
    no_recording_in(tmp_path)


def test_cli_missing_checkpoint(data_dir, tmp_path):
    result = viz_cli(SCENE, "--checkpoint", str(tmp_path / "none.pt"), "--out", str(tmp_path / "x.rrd"),
                     "--data", str(data_dir))
    assert_one_line_error(result, "none.pt", "not found")
    no_recording_in(tmp_path)


def test_cli_unwritable_output(checkpoint, data_dir, tmp_path):
    (tmp_path / "a_file").write_text("")
    result = viz_cli(SCENE, "--window", "3", "--checkpoint", str(checkpoint), "--out", str(tmp_path / "a_file" / "x.rrd"),
                     "--data", str(data_dir))
    assert_one_line_error(result, "cannot write", "x.rrd")
    no_recording_in(tmp_path)


def test_cli_connect_without_viewer(checkpoint, data_dir, tmp_path):
    from viz.viewer import free_port

    url = f"rerun+http://127.0.0.1:{free_port()}/proxy"
    result = viz_cli(SCENE, "--window", "3", "--checkpoint", str(checkpoint), "--connect", url, "--data", str(data_dir))
    assert_one_line_error(result, "no Rerun viewer", url)


# ----------------------------------------------------------------------------- a real (headless) viewer


@pytest.fixture(scope="module")
def viewer():
    """A headless viewer on 127.0.0.1 (software Vulkan); the tests using it skip if it cannot start."""
    try:
        ctx = headless_viewer()
        client, url = ctx.__enter__()
    except ViewerUnavailable as e:
        pytest.skip(f"headless Rerun viewer unavailable: {e}")
    yield client, url
    ctx.__exit__(None, None, None)


def test_viewer_shows_recording_without_errors(viewer, rrd, tmp_path):
    client, _ = viewer
    show(client, rrd, settle=2.0)
    state = client.get_state()
    assert {v.view_class for v in state.views} >= {"2D", "TimeSeries", "TextDocument"}
    assert [r for r in view_reports(client) if "error" in r.lower()] == []
    png = tmp_path / "shot.png"
    png.write_bytes(client.take_screenshot())
    assert png.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n" and png.stat().st_size > 10_000


def test_connect_streams_to_viewer(viewer, checkpoint, data_dir):
    client, url = viewer
    result = viz_scene(SCENE, Selection(windows=["3"]), checkpoint=checkpoint, connect=url, data=data_dir)
    assert result.path is None and result.connect == url
    recording = next(r for r in client.get_state().recordings if r.store_id.endswith(result.recording_id))
    schema = client.get_recording_schema(recording.store_id, paths_only=True)
    paths = {e.entity_path for e in schema.entities}
    assert {f"{DATA}/observed", "/scene/world/avgcn/mean"} <= paths
    assert any("/samples/ped_" in p for p in paths)


def test_connect_cli_with_url_and_file(viewer, checkpoint, data_dir, tmp_path):
    client, url = viewer
    out = tmp_path / "both.rrd"
    result = viz_cli(SCENE, url, "--connect", "--window", "10", "--checkpoint", str(checkpoint), "--out", str(out),
                     "--data", str(data_dir))
    assert result.exit_code == 0, result.output
    assert out.is_file() and url in result.stdout  # streamed and written
    assert len(client.get_state().recordings) >= 2
    result = viz_cli(SCENE, url, "--window", "10", "--checkpoint", str(checkpoint), "--data", str(data_dir))
    assert_one_line_error(result, "--connect")


# ----------------------------------------------------------------------------- comparison with Social-GAN


@pytest.fixture(scope="module")
def sgan_dir() -> Path:
    path = Path(os.environ.get("AVGCN_SGAN_DIR", "")).expanduser()
    if not os.environ.get("AVGCN_SGAN_DIR") or not (path / "sgan-models" / f"{SCENE}_12_model.pt").is_file():
        pytest.skip("no Social-GAN checkpoints (set AVGCN_SGAN_DIR)")
    return path


def test_compare_recording(checkpoint, data_dir, sgan_dir, windows, tmp_path, _session_cache):
    out = tmp_path / "cmp.rrd"
    result = compare_sgan(SCENE, Selection(windows=WINDOWS), checkpoint=checkpoint, sgan_dir=sgan_dir, out=out,
                          data=data_dir)
    assert result.path == out
    paths = entities(out)
    for model in ("avgcn", "sgan-models"):
        table = rows(out, f"/scene/world/{model}/samples/**")
        assert sorted(table.column("window").to_pylist()) == sorted(sum(([w] * windows.sizes[w] for w in (3, 10, 44)), []))
        for row in table.column("LineStrips2D:strips").to_pylist():
            assert len(row) == NUM_SAMPLES and all(len(s) == PRED_LEN for s in row)
        assert f"/metrics/ade/{model}/best_of_20" in paths
    assert f"{DATA}/observed" in paths  # one copy of the shared data
    assert absolute_paths(all_strings(out)) == []  # the Social-GAN file by a portable name too
    assert "/scene/world/sgan-models/attention/circles" not in paths  # Social-GAN has no attention
    props = {c.entity_path: c.to_record_batch().to_pylist()[0]
             for c in RrdReader(str(out)).stream().filter(content="/__properties/**").to_chunks()}
    assert props["/__properties/run"]["models"] == ["avgcn,sgan-models"]
    assert props["/__properties/model_sgan_models"]["checkpoint_sha256"] == [
        sha256_file(sgan_dir / "sgan-models" / f"{SCENE}_12_model.pt")]
    assert props["/__properties/model_avgcn"]["checkpoint_sha256"] == [sha256_file(checkpoint)]
    text = summary_text(out)
    assert "wins most" in text and "loses most" in text and "sgan-models" in text


def test_compare_cli(checkpoint, data_dir, sgan_dir, tmp_path):
    out = tmp_path / "cmp.rrd"
    result = runner.invoke(app, ["compare", "sgan", SCENE, "--window", "3", "--checkpoint", str(checkpoint),
                                 "--sgan-dir", str(sgan_dir), "--out", str(out), "--data", str(data_dir)])
    assert result.exit_code == 0, result.output
    assert out.is_file()
    result = runner.invoke(app, ["compare", "sgan", SCENE, "--checkpoint", str(checkpoint), "--sgan-checkpoint",
                                 str(tmp_path / "none.pt"), "--out", str(tmp_path / "y.rrd"), "--data", str(data_dir)])
    assert_one_line_error(result, "none.pt")
