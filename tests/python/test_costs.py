"""`tetwear bench costs` (item "only what a scene requires"): its figures are there with unit-named
keys, and what a scene declares but does not use leaves the trajectory bit for bit unchanged. The
timings themselves are for the benchmark, never asserted here."""
import json

import pytest

pytest.importorskip("tetwear._core")

from tetwear.cli import main  # noqa: E402


def test_declared_but_unused_features_leave_the_trajectory_unchanged(capsys):
    assert main(["bench", "costs", "--particles", "300", "--repeats", "1", "--steps", "20",
                 "--settle-time", "0.01", "--json"]) == 0
    fig = json.loads(capsys.readouterr().out)
    for name in ("wear_law_no_wall", "wear_walls_untouched", "rolling_torsion_zero"):
        assert fig[f"identical_trajectory_{name}"] is True
        assert fig[f"ratio_{name}"] > 0 and fig[f"ms_per_step_{name}"] > 0
    assert fig["ms_per_step_plain"] > 0 and "ratio_rolling_torsion_on" in fig and "meets_target" in fig


def test_bench_settle_reports_the_thread_speed_up_with_unit_named_keys(capsys):
    import json

    from tetwear.cli import main
    assert main(["bench", "settle", "--particles", "300", "--steps", "10", "--repeats", "1",
                 "--settle-time", "0.005", "--vs-threads", "2", "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["particles"] == 300
    for key in ("particle_steps_per_s", "ms_per_step", "peak_rss_mb", "particle_steps_per_s_2_threads",
                "ratio_2_threads_vs_1"):
        assert figures[key] > 0, key
    assert abs(figures["ratio_2_threads_vs_1"] - figures["particle_steps_per_s_2_threads"]
               / figures["particle_steps_per_s"]) < 1e-12


def test_bench_wear_floor_is_the_kuhn_plate_it_says(capsys):
    # The floors are boxes of cubes, six Kuhn tets each, anchored on their bottom faces: the
    # element count follows from the element size and the plate's extent and thickness.
    import json

    import numpy as np

    from tetwear.experiments.bench.wear import PLATE_THICKNESS_M, kuhn_plate
    from tetwear.cli import main
    nodes, tets, bottom = kuhn_plate(0.0, 0.1, 0.01, PLATE_THICKNESS_M)
    assert tets.shape == (6 * 10 * 10 * 2, 4) and nodes.shape == (11 * 11 * 3, 3)
    assert bottom.shape == (2 * 10 * 10, 3)
    assert np.all(np.abs(nodes[bottom][:, :, 2] + PLATE_THICKNESS_M) < 1e-15)
    assert main(["bench", "wear", "--particles", "300", "--steps", "5", "--repeats", "1", "--settle-time", "0.002",
                 "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert [f["element_size_m"] for f in figures["floors"]] == [0.01, 0.005]
    assert all(f["elements"] > 0 and f["ms_per_step_wear_off"] > 0 for f in figures["floors"])


@pytest.mark.parametrize("statistic", ["fastest", "mean"])
def test_bench_wear_reports_the_statistic_of_its_blocks(capsys, statistic):
    # The accelerated figure is the fastest block or the mean of the blocks the JSON lists.
    assert main(["bench", "wear", "--particles", "300", "--steps", "5", "--repeats", "3", "--settle-time", "0.002",
                 "--element-size", "0.01", "0.01", "--statistic", statistic, "--json"]) == 0
    figures = json.loads(capsys.readouterr().out)
    assert figures["statistic"] == statistic and figures["blocks"] == 3
    for f in figures["floors"]:
        blocks = f["ms_per_step_accelerated_blocks"]
        assert len(blocks) == 3 and len(f["elements_removed_accelerated_blocks"]) == 3
        want = min(blocks) if statistic == "fastest" else sum(blocks) / 3
        assert f["ms_per_step_accelerated"] == pytest.approx(want, rel=1e-12)
