"""examples/fouling-plugin, an external plug-in package, installed into a fresh virtual environment.

Its own tests pass there, and its mission, recorded, does what it says: the
detector's trusted fouled views come only while the patch is ahead of the
crawler within the camera's reach, and the crawler crosses the patch slowly
and runs at full speed before and after it. The patch's place is the
mission's (``fouling_patches``); the crawler's comes from the truth.
"""

from __future__ import annotations

import json
import shutil

import pytest
import yaml
from conftest import REPO
from plugin_venv import make_venv

from eaauvs._recording import read_json

EXAMPLE = REPO / "examples" / "fouling-plugin"
ROOT = "eaauvs/crawler1"


@pytest.mark.mission
@pytest.mark.slow
@pytest.mark.timeout(600)
def test_the_fouling_plugin_installs_passes_its_tests_and_slows_over_the_patch(tmp_path):
    package = tmp_path / "fouling-plugin"
    shutil.copytree(EXAMPLE, package, ignore=shutil.ignore_patterns("__pycache__", "*.egg-info", ".pytest_cache"))
    venv = make_venv(tmp_path / "venv")
    venv.install(package)
    listed = venv.run("-m", "eaauvs", "agents", "--json", cwd=tmp_path)
    assert listed.returncode == 0, listed.stderr
    plugins = json.loads(listed.stdout)
    assert "eaauvs-fouling 0.1.0" in plugins["agents"]["fouling-detector"]["origin"]
    assert "eaauvs-fouling 0.1.0" in plugins["behaviours"]["slow-over-fouling"]["origin"]

    tests = venv.run("-m", "pytest", "-q", "-p", "no:cacheprovider", cwd=package, timeout=500)
    assert tests.returncode == 0, tests.stdout + tests.stderr
    assert " passed" in tests.stdout and "failed" not in tests.stdout and "skipped" not in tests.stdout

    mission_path = package / "missions" / "fouled-weld.yaml"
    record = tmp_path / "fouled-weld.mcap"
    run = venv.run("-m", "eaauvs", "run", str(mission_path), "--json", "--no-progress", "--record", str(record),
                   cwd=tmp_path, timeout=500)
    assert run.returncode == 0, run.stdout + run.stderr
    assert json.loads(run.stdout)["status"] == "succeeded"

    mission = yaml.safe_load(mission_path.read_text())
    (patch,) = mission["vehicle"]["params"]["sensors"]["camera"]["texture"]["fouling_patches"]
    slow = next(b for t in mission["plan"]["tasks"] for b in t["behaviours"]
                if b["type"] == "slow-over-fouling")["params"]["slow_speed"]
    patch_z, radius = -patch["v_m"], patch["radius_m"]  # on the wall, v is up: z = -v
    truth = [(d["t"], d["eta"][2], d["nu"][0]) for _, _, d in read_json(record, [f"{ROOT}/truth"])]

    def depth_at(t: float) -> float:
        return min(truth, key=lambda s: abs(s[0] - t))[1]

    views = [(d["stamp"], d["value"]["coverage"], d["confidence"])
             for _, _, d in read_json(record, [f"{ROOT}/rep/fouling/fouling-detector"])]
    trusted = [t for t, coverage, confidence in views if coverage >= 0.05 and confidence >= 0.2]
    assert len(trusted) > 50
    ahead = [depth_at(t) - patch_z for t in trusted]  # m from the body's centre up to the patch's (it climbs: -z)
    assert -radius < min(ahead) and max(ahead) < 0.8, (min(ahead), max(ahead))

    over = [u for _, z, u in truth if abs(z - patch_z) <= radius]  # the body's centre over the patch
    assert over and max(over) <= slow + 0.005, max(over)
    before = [u for _, z, u in truth if patch_z + 0.65 < z < patch_z + 0.85]
    after = [u for t, z, u in truth if z < patch_z - 0.55 and t < truth[-1][0] - 3.0]
    assert before and after and min(before) > 0.09 and min(after) > 0.09, (min(before), min(after))
    events = [d["kind"] for _, _, d in read_json(record, [f"{ROOT}/event/fouling"])]
    assert events == ["fouling.slowing", "fouling.cleared"]


def test_a_declared_fouling_patch_is_a_disc_of_fouling_on_the_texture_and_changes_nothing_else():
    import numpy as np

    from vehicles.sensors.camera import FoulingPatch, HullTexture, make_texture

    plain = HullTexture(fouling_fraction=0.0, tile_m=2.0, seam_spacing_m=1.0, butt_spacing_m=2.0)
    patch = FoulingPatch(u_m=0.5, v_m=-0.1, radius_m=0.2)  # v < 0: on the tile's far side, across its edge
    fouled = plain.model_copy(update={"fouling_patches": (patch,)})
    a, b = make_texture(plain), make_texture(fouled)
    assert (a.du, a.dv) == (b.du, b.dv)
    tile_a, tile_b = a.levels[0].astype(float), b.levels[0].astype(float)
    rows, cols = tile_a.shape
    u = (np.arange(cols) + 0.5) * a.du
    v = (np.arange(rows) + 0.5) * a.dv
    lu, lv = cols * a.du, rows * a.dv
    du_m = np.mod(u[None, :] - patch.u_m + lu / 2, lu) - lu / 2
    dv_m = np.mod(v[:, None] - patch.v_m + lv / 2, lv) - lv / 2
    d = np.hypot(du_m, dv_m)
    outside, inside = d > patch.radius_m + 2 * a.du, d < patch.radius_m - 2 * a.du
    assert np.array_equal(tile_a[outside], tile_b[outside])  # the rest of the hull is untouched, texel for texel
    assert tile_b[inside].mean() / 255.0 == pytest.approx(fouled.fouling_albedo, rel=0.05)
    assert tile_b[inside].std() / tile_b[inside].mean() == pytest.approx(0.35, rel=0.15)  # its grain
    assert inside[0, :].any() and inside[rows - 1, :].any()  # the disc straddles the tile's edge: it wraps


def test_the_example_imports_only_the_public_names_of_eaauvs():
    import ast

    import eaauvs

    for path in sorted((EXAMPLE / "src").rglob("*.py")):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.ImportFrom) and node.module and node.module.split(".")[0] == "eaauvs":
                assert node.module == "eaauvs", f"{path.name} imports {node.module}, not a public module"
                assert {a.name for a in node.names} <= set(eaauvs.__all__), path.name
            elif isinstance(node, ast.Import):
                assert not any(a.name.startswith(("eaauvs.", "vehicles", "agents")) for a in node.names), path.name
