"""``eaauvs plot``: the presets render real figures from real recordings; bad input gets a sentence."""

from __future__ import annotations

import matplotlib.image
import numpy as np
import pytest

from eaauvs.plot import lag, settling_time

from conftest import MISSIONS, endpoint, run_cli


@pytest.fixture(scope="module")
def recordings(tmp_path_factory):
    """Short recordings (4 s) of the three Searazor missions."""
    out = {}
    base = tmp_path_factory.mktemp("rec")
    for name in ("searazor-attitude", "searazor-steering", "searazor-stabilisation"):
        path = base / f"{name}.mcap"
        proc = run_cli("run", str(MISSIONS / f"{name}.yaml"), "--until", "4", "--listen", endpoint(), "--record",
                       str(path), "--no-progress")
        assert path.exists(), proc.stderr
        out[name] = path
    return out


def assert_a_real_figure(path):
    assert path.exists() and path.stat().st_size > 10_000
    img = matplotlib.image.imread(path)
    assert img.shape[0] >= 300 and img.shape[1] >= 700
    gray = img[..., :3].mean(axis=2)
    assert gray.std() > 0.05  # not blank: lines and text on the white background
    assert (gray < 0.5).mean() > 0.005  # dark ink covers part of it


@pytest.mark.parametrize("preset, mission", [("figure13", "searazor-attitude"), ("figure14", "searazor-steering"),
                                             ("figure15", "searazor-stabilisation"),
                                             ("figure16", "searazor-stabilisation")])
def test_each_preset_renders_a_non_empty_png(recordings, tmp_path, preset, mission):
    proc = run_cli("plot", str(recordings[mission]), "--preset", preset, "-o", str(tmp_path / "figs"))
    assert proc.returncode == 0, proc.stderr
    (line,) = proc.stdout.splitlines()
    assert line.endswith(f"{mission}-{preset}.png")
    assert_a_real_figure(tmp_path / "figs" / f"{mission}-{preset}.png")


def test_without_a_preset_every_overview_the_recording_has(recordings, tmp_path):
    proc = run_cli("plot", str(recordings["searazor-attitude"]), "-o", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    names = sorted(p.name for p in tmp_path.glob("*.png"))
    for part in ("attitude", "thruster", "wheels", "heading", "depth", "moments", "actuators", "setpoints"):
        assert f"searazor-attitude-{part}.png" in names
    for p in tmp_path.glob("*.png"):
        assert_a_real_figure(p)


def test_an_openrov_recording_gets_its_overviews_too(tmp_path):
    rec = tmp_path / "rov.mcap"
    proc = run_cli("run", "missions/default.yaml", "--until", "5", "--listen", endpoint(), "--record", str(rec),
                   "--no-progress")
    assert proc.returncode in (0, 1)
    proc = run_cli("plot", str(rec), "-o", str(tmp_path))
    assert proc.returncode == 0, proc.stderr
    assert (tmp_path / "rov-depth.png").exists() and not (tmp_path / "rov-wheels.png").exists()
    proc = run_cli("plot", str(rec), "--preset", "figure14", "-o", str(tmp_path))
    assert proc.returncode == 2 and "which preset figure14 needs" in proc.stderr
    assert len(proc.stderr.strip().splitlines()) == 1 and "Traceback" not in proc.stderr


@pytest.mark.parametrize("args, says", [
    (["nosuch.mcap"], "nosuch.mcap does not exist"),
    (["README.md"], "README.md is not an MCAP file"),
    (["missions"], "missions is a directory, not a recording"),
    (["RECORDING", "--preset", "figure99"], "there is no preset 'figure99'; the presets are: figure13, figure14, "
                                            "figure15, figure16"),
    (["RECORDING", "-o", "README.md"], "-o README.md is a file; give a directory for the figures"),
])
def test_bad_input_gets_one_sentence_and_exit_code_2(recordings, tmp_path, args, says):
    args = [str(recordings["searazor-attitude"]) if a == "RECORDING" else a for a in args]
    proc = run_cli("plot", *args, "-o", str(tmp_path)) if "-o" not in args else run_cli("plot", *args)
    assert proc.returncode == 2
    assert proc.stderr.strip() == f"eaauvs: {says}" and proc.stdout == ""


def test_the_measures():
    t = np.arange(0.0, 10.0, 0.01)
    y = 1.0 - np.exp(-t)
    assert settling_time(t, y, 1.0, 0.02) == pytest.approx(-np.log(0.02), abs=0.011)
    assert settling_time(t, np.ones_like(t), 1.0, 0.02) == 0.0
    assert settling_time(t, t, 1.0, 0.02) == float("inf")
    x = np.sin(t)
    assert lag(t, x, np.sin(t - 0.07)) == pytest.approx(0.07, abs=1e-9)
