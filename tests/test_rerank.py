"""Re-ranking a K-NN mode's first candidates by ICP fitness (streetloc/place/rerank.py) and the
table it makes (the re-ranked view becomes the top-1 match)."""

from __future__ import annotations

import dataclasses

import numpy as np
import pandas as pd

from streetloc.icp.registration import icp_spec
from streetloc.place.localizer import _top1_registrations, rerank_icp_spec
from streetloc.place.matches import icp_matches, knn_matches, vote_all
from streetloc.place.modes import (
    MODES,
    RERANK_MAX_CORRECTION_M,
    RERANK_MODES,
    SWEPT_MODES,
    TRACKED_MODES,
    base_modes,
    mode_sensors,
)
from streetloc.place.rerank import (
    candidate_views,
    distinct_candidates,
    memoized,
    pooled_candidates,
    rerank_by_icp,
)

# Six map frames on two streets, each as two blocks of views (as seen and turned round).
FRAMES = np.arange(6) * 10
ROWS = {"x": np.tile(np.arange(6) * 5.0, 2), "y": np.zeros(12), "yaw": np.zeros(12),
        "street": np.tile([1, 1, 1, 2, 2, 2], 2), "frame": np.tile(FRAMES, 2),
        "turned": np.repeat([False, True], 6)}
QUERIES = pd.DataFrame({"frame": [100, 101, 102], "x": [10.2, 20.1, 0.3], "y": [0.0, 0.0, 0.0],
                        "yaw": [0.0, 0.0, 0.0], "street": [1, 2, 1]})
# Nearest rows, best first: query 0's first two rows are one frame as seen twice over (as if a
# clear and a fog-thinned view), query 2 has only two distinct views among its four.
IDX = np.array([[0, 0, 2, 3, 4], [5, 11, 4, 1, 0], [1, 0, 1, 0, 0]])
DIST = np.tile(np.linspace(0.1, 0.5, 5), (3, 1)).astype(np.float32)


def _matches(idx: np.ndarray = IDX) -> dict:
    return knn_matches(QUERIES, DIST, idx, ROWS, np.array([1, 2]))


def _rerank(matches: dict, depth: int, register, first=None) -> dict:
    return rerank_by_icp(candidate_views(matches, depth), matches["query_frame"], register, first)


def _register(fitness: dict[tuple[int, int, bool], float], calls: list):
    """Registrations whose fitness is looked up per (query, map frame, turned): accepted above
    0.5, the registered pose the map frame's position plus 0.1 m."""
    def register(qf: np.ndarray, mf: np.ndarray, turned: np.ndarray) -> dict[str, np.ndarray]:
        calls.append(list(zip(qf.tolist(), mf.tolist(), turned.tolist())))
        fit = np.array([fitness.get((int(q), int(m), bool(t)), 0.0) for q, m, t in zip(qf, mf, turned)])
        return {"x": mf / 2.0 + 0.1, "y": np.zeros(len(qf)), "yaw": np.zeros(len(qf)), "fitness": fit,
                "accepted": (fit > 0.5).astype(np.int64)}
    return register


def test_distinct_candidates_are_distinct_views_best_first_and_padded_with_the_last():
    rows = distinct_candidates(_matches(), 3)
    np.testing.assert_array_equal(rows, [[0, 2, 3], [5, 11, 4], [1, 0, 0]])
    # A turned view of a frame is another candidate (the registration starts turned round).
    assert ROWS["frame"][5] == ROWS["frame"][11] and ROWS["turned"][11]


def test_the_best_accepted_fitness_wins_and_none_accepted_keeps_the_top1():
    calls: list = []
    fitness = {(100, 0, False): 0.6, (100, 20, False): 0.9, (100, 30, False): 0.9,  # a tie: the better ranked
               (101, 50, False): 0.4, (101, 50, True): 0.45,  # none accepted
               (102, 10, False): 0.7, (102, 0, False): 0.6}
    out = _rerank(_matches(), 3, _register(fitness, calls))
    np.testing.assert_array_equal(out["rank"], [1, 0, 0])
    np.testing.assert_array_equal(out["frame"], [20, 50, 10])
    np.testing.assert_array_equal(out["accepted"], [1, 0, 1])
    np.testing.assert_array_equal(out["street"], [1, 2, 1])
    np.testing.assert_allclose(out["x"][[0, 2]], [10.1, 5.1])
    np.testing.assert_allclose(out["fitness"], [0.9, 0.4, 0.7])
    # Query 2's padding is not registered again: its third column repeats its second.
    assert [len(c) for c in calls] == [3, 3, 2]


def test_the_top1_registrations_made_already_are_not_made_again():
    calls: list = []
    fitness = {(100, 20, False): 0.8, (101, 50, True): 0.7}
    first = {"x": np.array([0.1, 25.1, 5.1]), "y": np.zeros(3), "yaw": np.zeros(3),
             "fitness": np.array([0.6, 0.9, 0.2]), "accepted": np.array([1, 1, 0])}
    out = _rerank(_matches(), 2, _register(fitness, calls), first)
    assert len(calls) == 1  # the second column only
    np.testing.assert_array_equal(out["rank"], [1, 0, 0])  # 0.9 at the top-1 beats 0.7 below it
    np.testing.assert_allclose(out["x"], [10.1, 25.1, 5.1])


def test_the_table_takes_the_reranked_view_as_its_match():
    calls: list = []
    matches = {"lidar": _matches()}
    registered = _rerank(matches["lidar"], 3, _register({(100, 30, False): 0.9, (101, 40, False): 0.8},
                                                              calls))
    matches["lidar_rerank"] = icp_matches("lidar", registered, QUERIES)
    tables = vote_all(matches, 1)
    base, rr = tables["lidar"], tables["lidar_rerank"]
    np.testing.assert_array_equal(rr["top1_frame"], [30, 40, 10])
    np.testing.assert_array_equal(rr["pred_street"], [2, 2, base["pred_street"][2]])
    np.testing.assert_allclose(rr["top1_true_distance_m"], [abs(15.0 - 10.2), abs(20.0 - 20.1), 5.0 - 0.3])
    np.testing.assert_array_equal(rr["rerank_rank"], [2, 2, 0])
    assert rr["pred_x"][2] == base["pred_x"][2]  # nothing accepted: the mode's own estimate
    assert "rerank_rank" not in base


def test_pooled_candidates_register_a_view_both_modes_name_once_and_either_modes_view_may_win():
    calls: list = []
    # The other mode's candidates: query 0 shares frame 20 and adds frame 50; query 1 adds
    # none it lacks; query 2 adds frame 30 as seen and frame 0 turned round.
    other = _matches(np.array([[2, 5, 2, 2, 2], [4, 1, 5, 5, 5], [3, 6, 1, 1, 1]]))
    pooled = pooled_candidates(candidate_views(_matches(), 3), candidate_views(other, 2))
    np.testing.assert_array_equal(pooled["frame"], [[0, 20, 30, 20, 50], [50, 50, 40, 40, 10],
                                                    [10, 0, 0, 30, 0]])
    np.testing.assert_array_equal(pooled["new"], [[1, 1, 1, 0, 1], [1, 1, 1, 0, 1], [1, 1, 0, 1, 1]])
    fitness = {(100, 50, False): 0.8, (100, 0, False): 0.6, (101, 10, False): 0.7, (102, 0, True): 0.9}
    out = rerank_by_icp(pooled, QUERIES["frame"].to_numpy(), _register(fitness, calls))
    np.testing.assert_array_equal(out["rank"], [4, 4, 4])
    np.testing.assert_array_equal(out["frame"], [50, 10, 0])
    np.testing.assert_array_equal(out["turned"], [False, False, True])
    np.testing.assert_array_equal(out["street"], [2, 1, 1])
    # Each (query, view) registered once: 4 new views for each query.
    registered = [pair for call in calls for pair in call]
    assert len(registered) == len(set(registered)) == 12


def test_a_pooling_mode_builds_on_both_modes():
    assert base_modes("lidar_union_rerank") == ("lidar_retrieval", "lidar")
    assert base_modes("lidar") == ()
    assert mode_sensors("lidar_union_rerank") == {"lidar"}


def test_rerank_modes_are_single_frame_only():
    assert set(RERANK_MODES) == {"lidar_retrieval_rerank", "lidar_union_rerank", "depth25d_rerank"}
    assert all(MODES[m].kind == "icp" and MODES[m].rerank > 1 for m in RERANK_MODES)
    assert not set(RERANK_MODES) & (set(TRACKED_MODES) | set(SWEPT_MODES))
    assert set(SWEPT_MODES) | set(RERANK_MODES) == set(MODES)


def test_a_memoized_registrar_registers_each_pair_once_with_the_same_arrays():
    calls: list = []
    fitness = {(100, 0, False): 0.6, (100, 20, False): 0.9, (101, 50, True): 0.7, (102, 10, False): 0.4}
    register = _register(fitness, calls)
    once = memoized(_register(fitness, calls_once := []))
    pooled = pooled_candidates(candidate_views(_matches(), 3), candidate_views(_matches(), 3))
    # The second mode asks for the first's views again, one pair of them twice in one call.
    first = rerank_by_icp(candidate_views(_matches(), 3), QUERIES["frame"].to_numpy(), once)
    asked = once(np.array([100, 100, 101]), np.array([20, 20, 50]), np.array([False, False, True]))
    again = rerank_by_icp(pooled, QUERIES["frame"].to_numpy(), once)
    plain = rerank_by_icp(candidate_views(_matches(), 3), QUERIES["frame"].to_numpy(), register)
    for key in plain:
        np.testing.assert_array_equal(first[key], plain[key])
        np.testing.assert_array_equal(again[key], plain[key])
    np.testing.assert_array_equal(asked["fitness"], [0.9, 0.9, 0.7])
    assert asked["accepted"].dtype == np.int64
    registered = [pair for call in calls_once for pair in call]
    assert len(registered) == len(set(registered)) == len([p for call in calls for p in call])


def test_lidar_rerank_modes_accept_moves_within_the_recall_radius_and_do_not_reuse_2m_checks():
    for name in ("lidar_retrieval_rerank", "lidar_union_rerank"):
        spec = rerank_icp_spec(MODES[name])
        assert spec.max_correction_m == RERANK_MAX_CORRECTION_M == 5.0
        assert spec == dataclasses.replace(icp_spec("lidar"), max_correction_m=5.0)
        made = {"lidar_retrieval_icp": {"registered_x": np.zeros(1)}}
        assert _top1_registrations(made, MODES[name]) is None
    # The camera's re-ranking keeps the 2 m check (its wedge slides along a lone facade), and
    # so reuses depth25d_icp's registrations at the top-1.
    assert rerank_icp_spec(MODES["depth25d_rerank"]) == icp_spec("depth")
    top1 = {"registered_x": np.zeros(1)}
    reused = _top1_registrations({"depth25d_icp": top1}, MODES["depth25d_rerank"])
    assert reused == {"x": top1["registered_x"]}
