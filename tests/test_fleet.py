"""Several vehicles in one process on one simulated clock (eaauvs._fleet)."""

from __future__ import annotations

import asyncio

import pytest

from conftest import MISSIONS, endpoint
from eaauvs import MissionError, load_mission
from eaauvs._fleet import renamed, run_fleet
from eaauvs._mission import NetworkSpec
from eaauvs._recording import read_json


@pytest.mark.mission
def test_three_vehicles_share_one_clock_and_fly_alike(registry, tmp_path):
    base = load_mission(MISSIONS / "default.yaml", registry)
    fleet = [renamed(base, f"rov{i}") for i in (1, 2, 3)]
    results = asyncio.run(run_fleet(fleet, registry, network=NetworkSpec(listen=[endpoint()]),
                                    record_dir=tmp_path))
    assert [r.status for r in results] == ["succeeded"] * 3, [r.reasons for r in results]
    assert {r.sim_time for r in results} == {60.0}
    truths = []
    for i in (1, 2, 3):
        rec = tmp_path / f"rov{i}.mcap"
        truths.append([(d["t"], d["eta"]) for _, _, d in read_json(rec, [f"eaauvs/rov{i}/truth"])])
    # same mission, same seed, same start: the same trajectory, sample for sample, whatever the interleaving
    assert len(truths[0]) == 601 and truths[0] == truths[1] == truths[2]


def test_two_vehicles_of_one_name_are_refused(registry):
    base = load_mission(MISSIONS / "default.yaml", registry)
    with pytest.raises(MissionError, match="two missions of the fleet drive a vehicle named 'rov1'"):
        asyncio.run(run_fleet([base, base], registry, network=NetworkSpec(listen=[endpoint()])))


@pytest.mark.mission
def test_copies_of_a_recorded_mission_record_one_file_each(registry, tmp_path):
    from eaauvs._mission import RecordSpec
    base = load_mission(MISSIONS / "default.yaml", registry).model_copy(
        update={"record": RecordSpec(path=tmp_path / "shared.mcap")})
    fleet = [renamed(base, f"rov{i}") for i in (1, 2)]
    results = asyncio.run(run_fleet(fleet, registry, network=NetworkSpec(listen=[endpoint()]), until=5.0))
    assert [r.record_path for r in results] == [tmp_path / "shared-rov1.mcap", tmp_path / "shared-rov2.mcap"]
    for i in (1, 2):
        topics = {t.split("/")[1] for t, _, _ in read_json(tmp_path / f"shared-rov{i}.mcap")}
        assert topics == {f"rov{i}"}
