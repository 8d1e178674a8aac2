"""Evidence: localization on MR.CLAM with every number that uses the Vicon truth derived on other robots.

Two folds on Dataset7: derive on robots 1-3 and score on robots 4-5, then derive on 4-5 and score on 1-3.
What a fold derives from its training robots' truth (``derive``):
  - the command lag prior: the mean shift of the true speed and turn rate behind the commanded ones that
    maximizes their correlation (``localization_errors.lag_and_scale``); the filter estimates the lag online
    from it with a spread of ``LAG_STD`` (``lag_std``);
  - the slowdown c_v and the turn scale in place k_s (least squares of the true over the commanded rates);
  - the reading noise from the half structure functions of the range residual (after fitting offset, scale
    and distortion) and of the bearing error: white part (shortest lag), Gauss-Markov std (its rise to the
    longest lag) and correlation time (where it has risen by 1 - 1/e);
  - one factor on those noise stds, from ``FACTORS``, that puts the training robots' mean EKF NEES nearest 3.
EKF and UKF then run on the test robots with those settings (lag estimated online), the particle filter with
the derived lag held fixed (it has no lag state) and its own uniform calibration priors; RMSE, NEES, mean
NIS of the accepted readings, gated readings and the final lag are printed per robot.

Then with neutral priors that use no truth at all (``NEUTRAL``: zero lag with a 0.3 s spread, no slowdown,
unit spin scale: what a robot without a profile gets) on every robot of Dataset7 and Dataset1: the lag
estimates (one controller: they should agree), RMSE and NEES where there is truth, and on Dataset1, which
has no robot truth, the NIS and gating statistics and ekf-slam's landmark error against the surveyed map
(after the SE(2) fit; landmarks 11 and 17 are surveyed exchanged, see ``evidence/slam.py``).

Run: ``python evidence/cross_validation.py [folds|fold1|fold2|neutral|all] [pf]`` (default all, a few minutes;
``pf`` adds the particle filter to the folds, 1000 particles, much slower).
"""

from __future__ import annotations

import sys

import numpy as np

from locmap.data.datasets import load_recording
from locmap.evaluation.scoring import score_landmarks
from locmap.pipelines import ekf_localization, ekf_slam, pf_localization, ukf_localization
from locmap.pipelines.runner import score_result

sys.path.insert(0, __file__.rsplit("/", 1)[0])
from localization_errors import LAGS, _half_structure, _mad, lag_and_scale, readings, velocities  # noqa: E402

FOLDS = (((1, 2, 3), (4, 5)), ((4, 5), (1, 2, 3)))
FACTORS = (1.0, 1.5, 2.0, 3.0, 4.0)
LAG_STD = 0.1
NEUTRAL = {"lag": 0.0, "lag_std": 0.3, "slowdown_prior": [0.0, 1.0], "spin_scale_prior": [1.0, 0.5]}
PIPELINES = {"ekf": ekf_localization.PIPELINE, "ukf": ukf_localization.PIPELINE}


def derive(recs) -> dict:
    """The truth-derived settings of the robots ``recs`` (module doc), without the noise factor."""
    lags, cv, ks = [], [], []
    noise = []
    for rec in recs:
        t, vt, wt, vc, wc = velocities(rec)
        lags += [lag_and_scale(vt, vc)[0], lag_and_scale(wt, wc)[0]]
        shift = int(round(np.mean(lags[-2:]) / (t[1] - t[0])))
        vt, wt, vc, wc = vt[shift:], wt[shift:], vc[: len(vc) - shift], wc[: len(wc) - shift]
        turn = (np.abs(vc) > 0.02) & (np.abs(wc) > 0.05)
        A = np.column_stack([vc[turn], -np.abs(wc[turn]) * vc[turn]])  # v_true = (k_v - c_v |w|) v_cmd
        cv.append(np.linalg.lstsq(A, vt[turn], rcond=None)[0][1])
        spin = (np.abs(vc) <= 0.01) & (np.abs(wc) > 0.1)
        if np.any(spin):
            ks.append(float(wc[spin] @ wt[spin] / (wc[spin] @ wc[spin])))
        noise.append(_noise(rec))
    n = np.mean(noise, axis=0)
    return {
        "lag": float(np.mean(lags)),
        "lag_std": LAG_STD,
        "slowdown_prior": [float(np.mean(cv)), 0.3],
        "spin_scale_prior": [float(np.mean(ks)), 0.3],
        "range_std": n[0],
        "range_error_std": n[1],
        "range_error_tau": n[2],
        "range_common_std": 0.0,
        "bearing_std": n[3],
        "bearing_bias_std": n[4],
        "bearing_bias_tau": n[5],
    }


def _noise(rec) -> list[float]:
    """[white, Gauss-Markov std, tau] of the range residual and of the bearing error of one robot."""
    t, ids, r, rt, eb = readings(rec)
    gt = rec.groundtruth
    rows = {int(i): k for k, i in enumerate(rec.landmarks.ids.tolist())}
    pose = gt.interpolate(t).planar
    d = rec.landmarks.xy[[rows[int(i)] for i in ids], :2] - pose[:, :2]
    b = np.arctan2(d[:, 1], d[:, 0]) - pose[:, 2]
    b = (b + np.pi) % (2 * np.pi) - np.pi
    e = r - rt
    ok = np.abs(e - np.median(e)) < 5 * _mad(e)
    A = np.column_stack([np.ones(len(rt)), rt, rt * b**2])
    res = e - A @ np.linalg.lstsq(A[ok], e[ok], rcond=None)[0]
    ok &= np.abs(res) < 5 * _mad(res[ok])
    okb = ok & (np.abs(eb - np.median(eb)) < 0.3)
    out = []
    for err, mask in ((res, ok), (eb - np.median(eb[okb]), okb)):
        h = np.array(_half_structure(t, ids, err, mask))[1:]  # from 0.15-0.3 s: few pairs below
        white, total = h[0], max(h[-1], h[0])
        gm = float(np.sqrt(total**2 - white**2))
        rise = white**2 + (1 - np.exp(-1)) * gm**2
        tau = float(np.interp(rise, np.maximum.accumulate(h**2), LAGS[1:]))
        out += [float(white), gm, max(tau, 1.0)]
    return out


def scaled(settings: dict, factor: float) -> dict:
    """``settings`` with every noise std multiplied by ``factor``."""
    keys = ("range_std", "range_error_std", "bearing_std", "bearing_bias_std")
    return {**settings, **{k: settings[k] * factor for k in keys}}


def run(name: str, rec, settings: dict) -> dict:
    """One pipeline run's numbers (truth scores where the recording has truth)."""
    if name == "pf":
        p = pf_localization.PIPELINE
        keep = {k: v for k, v in settings.items() if k in {s.name for s in p.settings}}
        res = p.run(rec, p.resolve(keep), np.random.default_rng(1), lambda it, **k: it)
    else:
        p = PIPELINES[name]
        res = p.run(rec, p.resolve(settings), np.random.default_rng(0), lambda it, **k: it)
    x, c = res.extra_metrics, res.counters
    out = {"lag": x.get("final_lag"), "nis_mean": x.get("nis_mean"), "nis_median": x.get("nis_median")}
    out.update(used=c.get("used"), gated=c.get("gated_out"), relocalized=c.get("relocalized"))
    if rec.groundtruth is not None:
        m = score_result(res, rec.groundtruth).metrics
        out.update(rmse=m["ate_rmse_m"], nees=m["nees_mean"])
    return out


def folds(recs, filters=("ekf", "ukf"), which=(0, 1)) -> None:
    by_robot = {rec.metadata["robot"]: rec for rec in recs}
    for train, test in (FOLDS[i] for i in which):
        base = derive([by_robot[r] for r in train])
        nees = {
            f: np.mean([run("ekf", by_robot[r], scaled(base, f))["nees"] for r in train]) for f in FACTORS
        }
        factor = min(FACTORS, key=lambda f: abs(np.log(nees[f] / 3.0)))
        settings = scaled(base, factor)
        print(f"\nderived on robots {train} (Vicon), scored on robots {test}")
        print(
            "  training EKF mean NEES by noise factor: "
            + ", ".join(f"{f:g}: {v:.2f}" for f, v in nees.items())
        )
        print(f"  factor {factor:g}; settings " + ", ".join(f"{k}={_short(v)}" for k, v in settings.items()))
        table({name: {r: run(name, by_robot[r], settings) for r in test} for name in filters})


def table(results: dict) -> None:
    """Per filter and robot: RMSE, NEES, NIS mean (accepted) and median, used/gated, lag; then the mean."""
    print("  filter robot  rmse_m   nees  nis_mean  nis_median  used  gated  reloc  lag_s", flush=True)
    for name, rows in results.items():
        for r, o in rows.items():
            print(f"  {name:>6} {r:>5}  " + _row(o))
        keys = ("rmse", "nees", "nis_mean", "nis_median")
        mean = {
            k: np.mean([o[k] for o in rows.values()])
            for k in keys
            if all(o.get(k) is not None for o in rows.values())
        }
        print(f"  {name:>6}  mean  " + _row(mean))


def _row(o: dict) -> str:
    cells = [f"{o.get('rmse', np.nan):6.3f}", f"{o.get('nees', np.nan):5.2f}"]
    cells += [f"{o.get('nis_mean') or np.nan:8.2f}", f"{o.get('nis_median') or np.nan:10.3f}"]
    cells += [f"{o.get('used', '')!s:>5}", f"{o.get('gated', '')!s:>5}", f"{o.get('relocalized', '')!s:>5}"]
    lag = o.get("lag")
    return "  ".join(cells + [f"{lag:5.3f}" if lag is not None else "    -"])


def neutral() -> None:
    lags = []
    for ds in ("mrclam7", "mrclam1"):
        recs = load_recording(ds)
        print(f"\n{ds}: neutral priors ({', '.join(f'{k}={v}' for k, v in NEUTRAL.items())}), no truth used")
        results = {
            name: {rec.metadata["robot"]: run(name, rec, NEUTRAL) for rec in recs} for name in PIPELINES
        }
        table(results)
        lags += [o["lag"] for o in results["ekf"].values()]
        if ds == "mrclam1":
            slam(recs)
    print(f"\nEKF lag estimates, mrclam7 then mrclam1 [s]: {' '.join(f'{v:.3f}' for v in lags)}")
    print(f"  spread (max - min) {np.ptp(lags):.3f} s, mean {np.mean(lags):.3f} s")


def slam(recs) -> None:
    """ekf-slam's landmark error on each robot against the surveyed map (after the SE(2) fit)."""
    p = ekf_slam.PIPELINE
    print("  ekf-slam landmark RMSE against the surveyed map [m] (all / with 11 and 17 exchanged back):")
    for rec in recs:
        res = p.run(rec, p.resolve({}), np.random.default_rng(0), lambda it, **k: it)
        m = score_landmarks(res.landmarks, rec.landmarks)
        errs = {int(k): v for k, v in m["landmark_errors_m"].items()}
        others = [v for k, v in errs.items() if k not in (11, 17)]
        print(
            f"  robot {rec.metadata['robot']}: {m['landmark_rmse_m']:.3f} over {m['landmarks_scored']}; "
            f"without 11/17 {np.sqrt(np.mean(np.square(others))):.3f} over {len(others)}"
        )


def _short(v):
    return [round(x, 3) for x in v] if isinstance(v, list) else round(v, 3) if isinstance(v, float) else v


def main(which: str = "all", pf: str = "") -> None:
    filters = ("ekf", "ukf", "pf") if pf == "pf" else ("ekf", "ukf")
    if which in ("folds", "fold1", "fold2", "all"):
        fold = {"fold1": (0,), "fold2": (1,)}.get(which, (0, 1))
        folds(load_recording("mrclam7"), filters, fold)
    if which in ("neutral", "all"):
        neutral()


if __name__ == "__main__":
    main(*sys.argv[1:])
