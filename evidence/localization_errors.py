"""Evidence: what MR.CLAM Dataset7's sensor and command errors look like against the Vicon ground truth.

Analysis only (ground truth is used here, never in a filter). Per robot: range error ``z_r - r_true``
regressed on the true range (offset, scale), its spread after the fit, the spread of the per-landmark medians;
the bearing bias and spread; the correlation of two errors of one landmark against the time between them; the
residual after fitting the range offset, scale and distortion, and how it grows with the time between two
readings of a landmark (half structure function: its white part at short lags);
the lag of the true speed and turn rate behind the commanded ones (the shift maximizing their correlation),
the true/commanded scale at that lag, and how the integrated command errors grow with the window length.
Run: ``python evidence/localization_errors.py``.
"""

from __future__ import annotations

import numpy as np

from locmap.data.datasets import load_recording
from locmap.geometry.angles import wrap

GRID = 0.02  # s


def _mad(x):
    return 1.4826 * float(np.median(np.abs(x - np.median(x))))


def readings(rec):
    s = rec["landmarks"]
    t = s.t if s.offsets is None else np.repeat(s.t, np.diff(s.offsets))
    ids, r, b = np.asarray(s["id"]), np.asarray(s["range"], float), np.asarray(s["bearing"], float)
    rows = {int(i): k for k, i in enumerate(rec.landmarks.ids.tolist())}
    keep = np.array([int(i) in rows for i in ids.tolist()])
    t, ids, r, b = t[keep], ids[keep], r[keep], b[keep]
    xy = rec.landmarks.xy[[rows[int(i)] for i in ids], :2]
    gt = rec.groundtruth
    inside = (t > gt.t[0]) & (t < gt.t[-1])
    pose = gt.interpolate(t[inside]).planar
    d = xy[inside] - pose[:, :2]
    r_true = np.hypot(d[:, 0], d[:, 1])
    b_true = wrap(np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
    return t[inside], ids[inside], r[inside], r_true, wrap(b[inside] - b_true)


def velocities(rec):
    gt = rec.groundtruth
    cmd = rec["velocity"]
    t = np.arange(max(gt.t[0], cmd.t[0]) + 1, min(gt.t[-1], cmd.t[-1]) - 1, GRID)
    p = gt.interpolate(t).planar
    th = np.unwrap(p[:, 2])
    w_true = np.gradient(th, GRID)
    v_true = np.gradient(p[:, 0], GRID) * np.cos(th) + np.gradient(p[:, 1], GRID) * np.sin(th)
    k = np.searchsorted(cmd.t, t, side="right") - 1
    return t, v_true, w_true, cmd["v"][k], cmd["omega"][k]


def lag_and_scale(true, cmd):
    """(lag [s], scale true/cmd at that lag) of a true rate behind a commanded one, by cross-correlation."""
    # smooth both over 0.1 s (the Vicon derivative is noisy)
    kern = np.ones(5) / 5
    a, c = np.convolve(true, kern, "same"), np.convolve(cmd, kern, "same")
    shifts = np.arange(0, 40)  # 0 .. 0.8 s
    corr = [np.corrcoef(a[s:], c[: len(c) - s])[0, 1] for s in shifts]
    s = int(shifts[int(np.argmax(corr))])
    x, y = c[: len(c) - s], a[s:]
    return s * GRID, float(x @ y / (x @ x)), float(np.max(corr))


def main() -> None:
    print("range error e = z - r_true = offset + (scale - 1) r_true; bearing error; per robot, Vicon truth")
    print("robot  n     offset_m  scale  std_fit_m  mad_fit_m  lm_median_spread_m  bear_bias_rad  bear_mad")
    recs = load_recording("mrclam7")
    for rec in recs:
        _, ids, r, rt, eb = readings(rec)
        e = r - rt
        ok = np.abs(e - np.median(e)) < 5 * _mad(e)
        A = np.column_stack([np.ones(ok.sum()), rt[ok]])
        (off, slope), *_ = np.linalg.lstsq(A, e[ok], rcond=None)
        res = e - off - slope * rt
        med = [np.median(res[ok & (ids == i)]) for i in np.unique(ids) if np.sum(ok & (ids == i)) > 20]
        bb = eb[np.abs(eb) < 0.3]
        cells = [f"{off:+.3f}", f"{1 + slope:.3f}", f"{np.std(res[ok]):.3f}", f"{_mad(res[ok]):.3f}"]
        cells += [f"{np.std(med):.3f}", f"{np.median(bb):+.4f}", f"{_mad(bb):.4f}"]
        print(f"{rec.metadata['robot']:>5}  {len(e):>4}  " + "  ".join(f"{c:>9}" for c in cells))
        edges = [0, 1, 2, 3, 4, 5, 7]
        band = []
        for lo, hi in zip(edges[:-1], edges[1:], strict=True):
            m = ok & (rt >= lo) & (rt < hi)
            if np.sum(m) > 10:
                band.append(f"{lo}-{hi} m: {np.median(e[m]):+.3f} (n={np.sum(m)})")
        print("       median range error by true range: " + ", ".join(band))
    print()
    print("correlation of two range (bearing) errors of one landmark against the time between them")
    for rec in recs:
        t, ids, r, rt, eb = readings(rec)
        e = r - rt
        ok = np.abs(e) < 0.6
        cells = []
        for lo, hi in [(0, 0.5), (0.5, 2), (2, 5), (5, 20), (20, 100)]:
            pairs = [[], [], [], []]
            for i in np.unique(ids):
                m = np.flatnonzero((ids == i) & ok)
                gap = t[m][:, None] - t[m][None, :]
                a, b = np.nonzero((gap > lo) & (gap <= hi))
                for lst, v in zip(pairs, (e[m][a], e[m][b], eb[m][a], eb[m][b]), strict=True):
                    lst.append(v)
            ra, rb, ba, bb = (np.concatenate(p) for p in pairs)
            cells.append(f"{lo}-{hi} s: {np.corrcoef(ra, rb)[0, 1]:.2f} ({np.corrcoef(ba, bb)[0, 1]:.2f})")
        print(f"{rec.metadata['robot']:>5}  " + " | ".join(cells))
    print()
    print("range residual after fitting offset, scale and distortion (e = o + (s-1) r + d r b^2, Vicon b):")
    print("its std, the spread of the landmarks' mean residuals, and the half structure function")
    print("sqrt(E[(e(t+T) - e(t))^2] / 2) of one landmark's residual (its white part at small T) [m];")
    print("bearing: the same of the raw bearing error [rad]")
    for rec in recs:
        cells = structure(rec)
        print(f"{rec.metadata['robot']:>5}  " + cells)
    print()
    print(
        "commands vs truth (0.02 s grid): the lag maximizing the correlation of the true and commanded rate,"
    )
    print("the true/commanded scale at that lag, the peak correlation, for the speed v and the turn rate w")
    print("robot  v_lag_s  v_scale  v_corr  w_lag_s  w_scale  w_corr")
    lags = {}
    for rec in recs:
        t, vt, wt, vc, wc = velocities(rec)
        lv, kv, cv = lag_and_scale(vt, vc)
        lw, kw, cw = lag_and_scale(wt, wc)
        lags[rec.metadata["robot"]] = lw
        print(f"{rec.metadata['robot']:>5}  " + "  ".join(f"{c:7.3f}" for c in (lv, kv, cv, lw, kw, cw)))
    print()
    print("integrated command errors over windows of T s (lag applied, scale fitted per window length):")
    print(
        "std of the heading change error [rad] and of the distance error [m]; a random walk grows as sqrt(T)"
    )
    for rec in recs:
        t, vt, wt, vc, wc = velocities(rec)
        shift = int(round(lags[rec.metadata["robot"]] / GRID))
        cells = []
        for T in (0.1, 0.5, 1.0, 2.0, 5.0, 10.0):
            n = int(round(T / GRID))
            a = np.arange(0, len(wc) - shift - n - 1, n)
            d_true = _window(wt, a + shift, n), _window(vt, a + shift, n)
            d_cmd = _window(wc, a, n), _window(vc, a, n)
            sd = [np.std(x - (x @ c / (c @ c)) * c) for x, c in zip(d_true, d_cmd, strict=True)]
            cells.append(f"T={T:g}: {sd[0]:.3f} {sd[1]:.3f}")
        print(f"{rec.metadata['robot']:>5}  " + " | ".join(cells))


LAGS = (0.15, 0.3, 1.2, 5.0, 20.0, 80.0)  # s: upper edges of the lag bins (from the previous edge)


def structure(rec) -> str:
    """The fitted range residual's std, landmark-mean spread, and half structure functions (see main)."""
    t, ids, r, rt, eb = readings(rec)
    gt = rec.groundtruth
    rows = {int(i): k for k, i in enumerate(rec.landmarks.ids.tolist())}
    pose = gt.interpolate(t).planar
    d = rec.landmarks.xy[[rows[int(i)] for i in ids], :2] - pose[:, :2]
    b = wrap(np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2])
    e = r - rt
    ok = np.abs(e - np.median(e)) < 5 * _mad(e)
    A = np.column_stack([np.ones(len(rt)), rt, rt * b**2])
    coef, *_ = np.linalg.lstsq(A[ok], e[ok], rcond=None)
    res = e - A @ coef
    ok &= np.abs(res) < 5 * _mad(res[ok])
    okb = ok & (np.abs(eb) < 0.3)
    spread = np.std([np.mean(res[ok & (ids == i)]) for i in np.unique(ids) if np.sum(ok & (ids == i)) > 20])
    half_r, half_b = _half_structure(t, ids, res, ok), _half_structure(t, ids, eb, okb)
    cells = f"fit d={coef[2]:+.3f} std {np.std(res[ok]):.3f} landmark spread {spread:.3f} | T<=" + " ".join(
        f"{T:g}:{v:.3f}" for T, v in zip(LAGS, half_r, strict=True)
    )
    return cells + " | bearing " + " ".join(f"{v:.4f}" for v in half_b)


def _half_structure(t, ids, e, ok) -> list[float]:
    """sqrt(mean (e_a - e_b)^2 / 2) over pairs of one landmark's errors in each lag bin of ``LAGS``."""
    edges = (0.0, *LAGS)
    sums, counts = np.zeros(len(LAGS)), np.zeros(len(LAGS))
    for i in np.unique(ids):
        m = np.flatnonzero((ids == i) & ok)
        gap = t[m][:, None] - t[m][None, :]
        diff = e[m][:, None] - e[m][None, :]
        for k in range(len(LAGS)):
            sel = (gap > edges[k]) & (gap <= edges[k + 1])
            sums[k] += float(np.sum(diff[sel] ** 2))
            counts[k] += int(np.sum(sel))
    return [float(np.sqrt(s / c / 2)) if c else float("nan") for s, c in zip(sums, counts, strict=True)]


def _window(rate, start, n):
    """Integrals [rate * s] of a rate on the grid over windows of n samples from ``start``."""
    c = np.concatenate([[0.0], np.cumsum(rate)]) * GRID
    return c[start + n] - c[start]


if __name__ == "__main__":
    main()
