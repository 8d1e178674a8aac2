"""Evidence: what MR.CLAM Dataset7's sensor and command errors look like against the Vicon ground truth.

Analysis only (ground truth is used here, never in a filter). Per robot: range error ``z_r - r_true`` regressed
on the true range (offset, scale), its robust spread after the fit, the per-landmark median residual; the
bearing bias and spread; the lag of the commanded turn rate behind... (the shift maximizing the correlation of
commanded and true rates), the true/commanded scale at that lag, and the correlation time of the turn-rate
error (1/e of its autocorrelation). Run: ``python evidence/localization_errors.py``.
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
    return ids[inside], r[inside], r_true, wrap(b[inside] - b_true)


def velocities(rec):
    gt = rec.groundtruth
    cmd = rec["velocity"]
    t = np.arange(max(gt.t[0], cmd.t[0]) + 1, min(gt.t[-1], cmd.t[-1]) - 1, GRID)
    p = gt.interpolate(t).planar
    th = np.unwrap(p[:, 2])
    w_true = np.gradient(th, GRID)
    heading = 0.5 * (th[1:] + th[:-1])
    v_true = np.gradient(p[:, 0], GRID) * np.cos(th) + np.gradient(p[:, 1], GRID) * np.sin(th)
    k = np.searchsorted(cmd.t, t, side="right") - 1
    del heading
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


def correlation_time(e):
    e = e - e.mean()
    f = np.fft.rfft(e, 2 * len(e))
    ac = np.fft.irfft(f * np.conj(f))[: len(e)]
    ac /= ac[0]
    return GRID * int(np.argmax(ac < np.exp(-1)))


def main() -> None:
    print("range error e = z - r_true = offset + (scale - 1) r_true; bearing error; per robot, Vicon truth")
    print("robot  n     offset_m  scale   std_fit_m  mad_fit_m  lm_median_spread_m  bear_bias_rad  bear_mad")
    recs = load_recording("mrclam7")
    for rec in recs:
        ids, r, rt, eb = readings(rec)
        e = r - rt
        ok = np.abs(e - np.median(e)) < 5 * _mad(e)
        A = np.column_stack([np.ones(ok.sum()), rt[ok]])
        (off, slope), *_ = np.linalg.lstsq(A, e[ok], rcond=None)
        res = e - off - slope * rt
        med = [np.median(res[ok & (ids == i)]) for i in np.unique(ids) if np.sum(ok & (ids == i)) > 20]
        bb = eb[np.abs(eb) < 0.3]
        print(
            f"{rec.metadata['robot']:>5}  {len(e):>4}  {off:+.3f}    {1 + slope:.3f}   {np.std(res[ok]):.3f}      "
            f"{_mad(res[ok]):.3f}      {np.std(med):.3f}               {np.median(bb):+.4f}        {_mad(bb):.4f}"
        )
        edges = [0, 1, 2, 3, 4, 5, 7]
        band = [
            f"{lo}-{hi} m: {np.median(e[ok & (rt >= lo) & (rt < hi)]):+.3f} (n={np.sum(ok & (rt >= lo) & (rt < hi))})"
            for lo, hi in zip(edges[:-1], edges[1:], strict=True)
            if np.sum(ok & (rt >= lo) & (rt < hi)) > 10
        ]
        print("       median range error by true range: " + ", ".join(band))
    print()
    print(
        "commands vs truth (0.02 s grid): lag maximizing correlation, true/commanded scale, peak correlation;"
    )
    print("correlation time (1/e) of the rate error w_true - k w_cmd(t - lag); error std")
    print(
        "robot  v_lag_s  v_scale  v_corr  w_lag_s  w_scale  w_corr  w_err_tau_s  w_err_std  v_err_tau_s  v_err_std"
    )
    for rec in recs:
        t, vt, wt, vc, wc = velocities(rec)
        lv, kv, cv = lag_and_scale(vt, vc)
        lw, kw, cw = lag_and_scale(wt, wc)
        sv, sw = int(round(lv / GRID)), int(round(lw / GRID))
        ew = wt[sw:] - kw * wc[: len(wc) - sw]
        ev = vt[sv:] - kv * vc[: len(vc) - sv]
        print(
            f"{rec.metadata['robot']:>5}  {lv:.2f}     {kv:.3f}    {cv:.3f}   {lw:.2f}     {kw:.3f}    {cw:.3f}   "
            f"{correlation_time(ew):.2f}         {np.std(ew):.3f}      {correlation_time(ev):.2f}         {np.std(ev):.3f}"
        )


if __name__ == "__main__":
    main()
