"""Published per-action numbers of the thesis' short-term tables, for side-by-side comparison.

Transcribed from ``shared/research/THESIS_TABLES.md`` (S. Kiciroglu, EPFL thesis 2023, chapter 4):
Table 4.2 (Human3.6M 80-400 ms: TIM-GCN 5-10, DCT+GCN (LTD), convSeq2Seq), Table 4.3 (Human3.6M
560 / 1000 ms on walking, eating, smoking, discussion), Table 4.4 (CMU-Mocap 80-1000 ms). MPJPE in
mm, 32-joint (Human3.6M) / 38-joint (CMU) convention, the 8-window (SRNN / LTD) test protocols.
Action names are humomo's (``basketball_signal``, ``directing_traffic``).

:func:`average_over` averages a published method over exactly the actions we can evaluate, so
that "within 5 % of the thesis" compares like with like (the published "average (15)" is over
actions the data here does not all have).
"""

from __future__ import annotations

from collections.abc import Iterable, Mapping

__all__ = ["TABLE_4_2", "TABLE_4_3", "TABLE_4_4", "PUBLISHED_AVERAGES", "average_over", "published_table"]

#: Table 4.2 of the thesis (MPJPE mm at 80 / 160 / 320 / 400 ms): method -> action -> {ms: mm}.
TABLE_4_2: dict[str, dict[str, dict[int, float]]] = {
    'tim-gcn': {
        'walking': {80: 9.3, 160: 15.9, 320: 30.1, 400: 34.1},
        'eating': {80: 8.4, 160: 18.5, 320: 38.1, 400: 46.6},
        'smoking': {80: 6.9, 160: 13.8, 320: 24.6, 400: 29.1},
        'discussion': {80: 8.8, 160: 21.3, 320: 40.2, 400: 45.5},
        'directions': {80: 11.0, 160: 22.3, 320: 48.4, 400: 59.3},
        'greeting': {80: 13.7, 160: 29.1, 320: 72.6, 400: 88.9},
        'phoning': {80: 11.5, 160: 19.8, 320: 38.5, 400: 44.4},
        'posing': {80: 7.5, 160: 22.3, 320: 64.8, 400: 80.8},
        'purchases': {80: 19.0, 160: 39.2, 320: 65.9, 400: 74.6},
        'sitting': {80: 9.3, 160: 22.3, 320: 45.3, 400: 56.0},
        'sittingdown': {80: 11.3, 160: 28.0, 320: 54.8, 400: 64.8},
        'takingphoto': {80: 6.4, 160: 15.6, 320: 41.4, 400: 53.5},
        'waiting': {80: 9.2, 160: 21.7, 320: 55.9, 400: 72.1},
        'walkingdog': {80: 29.3, 160: 56.4, 320: 99.6, 400: 119.4},
        'walkingtogether': {80: 8.9, 160: 18.6, 320: 35.5, 400: 44.3},
    },
    'dct-gcn': {
        'walking': {80: 8.9, 160: 15.7, 320: 29.2, 400: 33.4},
        'eating': {80: 8.8, 160: 18.9, 320: 39.4, 400: 47.2},
        'smoking': {80: 7.8, 160: 14.9, 320: 25.3, 400: 28.7},
        'discussion': {80: 9.8, 160: 22.1, 320: 39.6, 400: 44.1},
        'directions': {80: 12.6, 160: 24.4, 320: 48.2, 400: 58.4},
        'greeting': {80: 14.5, 160: 30.5, 320: 74.2, 400: 89.0},
        'phoning': {80: 11.5, 160: 20.2, 320: 37.9, 400: 43.2},
        'posing': {80: 9.4, 160: 23.9, 320: 66.2, 400: 82.9},
        'purchases': {80: 19.6, 160: 38.5, 320: 64.4, 400: 72.2},
        'sitting': {80: 10.7, 160: 24.6, 320: 50.6, 400: 62.0},
        'sittingdown': {80: 11.4, 160: 27.6, 320: 56.4, 400: 67.6},
        'takingphoto': {80: 6.8, 160: 15.2, 320: 38.2, 400: 49.6},
        'waiting': {80: 9.5, 160: 22.0, 320: 57.5, 400: 73.9},
        'walkingdog': {80: 32.2, 160: 58.0, 320: 102.2, 400: 122.7},
        'walkingtogether': {80: 8.9, 160: 18.4, 320: 35.3, 400: 44.3},
    },
    'convseq2seq': {
        'walking': {80: 17.1, 160: 31.2, 320: 53.8, 400: 61.5},
        'eating': {80: 13.7, 160: 25.9, 320: 52.5, 400: 63.3},
        'smoking': {80: 11.1, 160: 21.0, 320: 33.4, 400: 38.3},
        'discussion': {80: 18.9, 160: 39.3, 320: 67.7, 400: 75.7},
        'directions': {80: 22.0, 160: 37.2, 320: 59.6, 400: 73.4},
        'greeting': {80: 24.5, 160: 46.2, 320: 90.0, 400: 103.1},
        'phoning': {80: 17.2, 160: 29.7, 320: 53.4, 400: 61.3},
        'posing': {80: 16.1, 160: 35.6, 320: 86.2, 400: 105.6},
        'purchases': {80: 29.4, 160: 54.9, 320: 82.2, 400: 93.0},
        'sitting': {80: 19.8, 160: 42.4, 320: 77.0, 400: 88.4},
        'sittingdown': {80: 17.1, 160: 34.9, 320: 66.3, 400: 77.7},
        'takingphoto': {80: 14.0, 160: 27.2, 320: 53.8, 400: 66.2},
        'waiting': {80: 17.9, 160: 36.5, 320: 74.9, 400: 90.7},
        'walkingdog': {80: 40.6, 160: 74.7, 320: 116.6, 400: 138.7},
        'walkingtogether': {80: 15.0, 160: 29.9, 320: 54.3, 400: 65.8},
    },
}

#: Table 4.3 of the thesis (MPJPE mm at 560 / 1000 ms): method -> action -> {ms: mm}.
TABLE_4_3: dict[str, dict[str, dict[int, float]]] = {
    'tim-gcn': {
        'walking': {560: 39.6, 1000: 46.9},
        'eating': {560: 56.9, 1000: 68.6},
        'smoking': {560: 33.5, 1000: 61.7},
        'discussion': {560: 68.5, 1000: 97.0},
    },
    'dct-gcn': {
        'walking': {560: 42.3, 1000: 51.3},
        'eating': {560: 56.5, 1000: 68.6},
        'smoking': {560: 32.3, 1000: 60.5},
        'discussion': {560: 70.5, 1000: 103.5},
    },
}

#: Table 4.4 of the thesis (MPJPE mm at 80 / 160 / 320 / 400 / 1000 ms): method -> action -> {ms: mm}.
TABLE_4_4: dict[str, dict[str, dict[int, float]]] = {
    'tim-gcn': {
        'basketball': {80: 12.7, 160: 22.6, 320: 44.6, 400: 55.6, 1000: 102.0},
        'basketball_signal': {80: 3.0, 160: 5.6, 320: 11.6, 400: 15.5, 1000: 57.0},
        'directing_traffic': {80: 7.1, 160: 14.1, 320: 31.1, 400: 41.4, 1000: 138.3},
        'jumping': {80: 14.8, 160: 31.1, 320: 71.2, 400: 91.3, 1000: 163.5},
        'running': {80: 24.5, 160: 37.0, 320: 39.9, 400: 41.9, 1000: 62.6},
        'soccer': {80: 11.2, 160: 22.1, 320: 45.1, 400: 58.1, 1000: 122.1},
        'walking': {80: 7.1, 160: 11.1, 320: 19.9, 400: 22.8, 1000: 39.3},
        'washwindow': {80: 5.9, 160: 12.3, 320: 32.1, 400: 42.6, 1000: 80.4},
    },
    'dct-gcn': {
        'basketball': {80: 14.0, 160: 25.4, 320: 49.6, 400: 61.4, 1000: 106.1},
        'basketball_signal': {80: 3.5, 160: 6.1, 320: 11.7, 400: 15.2, 1000: 53.9},
        'directing_traffic': {80: 7.4, 160: 15.1, 320: 31.7, 400: 42.2, 1000: 152.4},
        'jumping': {80: 16.9, 160: 34.4, 320: 76.3, 400: 96.8, 1000: 164.6},
        'running': {80: 25.5, 160: 36.7, 320: 39.3, 400: 39.9, 1000: 58.2},
        'soccer': {80: 11.3, 160: 21.5, 320: 44.2, 400: 55.8, 1000: 117.5},
        'walking': {80: 7.7, 160: 11.8, 320: 19.4, 400: 23.1, 1000: 40.2},
        'washwindow': {80: 5.9, 160: 11.9, 320: 30.3, 400: 40.0, 1000: 79.3},
    },
    'convseq2seq': {
        'basketball': {80: 16.7, 160: 30.5, 320: 53.8, 400: 64.3, 1000: 91.5},
        'basketball_signal': {80: 8.4, 160: 16.2, 320: 30.8, 400: 37.8, 1000: 76.5},
        'directing_traffic': {80: 10.6, 160: 20.3, 320: 38.7, 400: 48.4, 1000: 115.5},
        'jumping': {80: 22.4, 160: 44.0, 320: 87.5, 400: 106.3, 1000: 162.6},
        'running': {80: 14.3, 160: 16.3, 320: 18.0, 400: 20.2, 1000: 27.5},
        'soccer': {80: 12.1, 160: 21.8, 320: 41.9, 400: 52.9, 1000: 94.6},
        'walking': {80: 7.6, 160: 12.5, 320: 23.0, 400: 27.5, 1000: 49.8},
        'washwindow': {80: 8.2, 160: 15.9, 320: 32.1, 400: 39.9, 1000: 58.9},
    },
}

#: Averages of peers that publish no per-action table here (``shared/research/PEERS.md``, 15 actions,
#: their own protocols): label -> {ms: mm}.
PUBLISHED_AVERAGES: dict[str, dict[int, float]] = {
    "siMLPe paper (256 windows, input 50, 15 actions)": {80: 9.6, 160: 21.7, 320: 46.3, 400: 57.3, 560: 75.7, 1000: 109.4},
    "HisRepItself (256 windows, input 50, 15 actions)": {80: 10.4, 160: 22.6, 320: 47.1, 400: 58.3, 560: 77.3, 1000: 112.1},
    "PGBIG (all windows, input 10, 15 actions)": {80: 10.3, 160: 22.7, 320: 47.4, 400: 58.5, 560: 76.9, 1000: 110.3},
}

_TABLES = {"4.2": TABLE_4_2, "4.3": TABLE_4_3, "4.4": TABLE_4_4}


def published_table(table: str) -> dict[str, dict[str, dict[int, float]]]:
    """``"4.2"``, ``"4.3"`` or ``"4.4"``: method -> action -> {ms: mm}."""
    if table not in _TABLES:
        raise ValueError(f"table: expected one of {sorted(_TABLES)}, got {table!r}")
    return _TABLES[table]


def average_over(table: str, method: str, actions: Iterable[str], horizons: Iterable[int]) -> dict[int, float]:
    """Mean of ``method``'s published numbers in ``table`` over ``actions`` at each of ``horizons``;
    an action or horizon the table does not have is an error (never silently skipped)."""
    t = published_table(table)
    if method not in t:
        raise ValueError(f"method: table {table} has {sorted(t)}, not {method!r}")
    rows: Mapping[str, dict[int, float]] = t[method]
    acts, hz = list(actions), list(horizons)
    if not acts:
        raise ValueError("actions: none given")
    missing = [a for a in acts if a not in rows]
    if missing:
        raise ValueError(f"actions: table {table} has no {missing}")
    bad = [h for h in hz if h not in rows[acts[0]]]
    if bad:
        raise ValueError(f"horizons: table {table} has no {bad} ms")
    return {h: sum(rows[a][h] for a in acts) / len(acts) for h in hz}
