"""The uncertainty study: is the paper's simplification larger than what we do not know about the robot anyway?

``N`` parameter sets are drawn around a nominal one (each key's spread independent: ``KEY=normal:SIGMA`` or
``KEY=uniform:HALF``, absolute in the key's unit or relative with ``%``; and/or the estimated keys of an
identification from the multivariate normal of its estimates and covariance, around its identified parameter set;
:mod:`~deltarod.analysis.studies.draws`; draw ``i`` from the seeded generator
``numpy.random.default_rng([seed, i])``, so that a draw does not depend on how the cases are batched or where
they run). Along one standard trajectory (placed in the nominal robot's workspace, the same motion for every
draw) each case computes the reference's torques and the paper model's; it keeps per leg the reference's peak and
RMS torque and the paper model's error's peak and RMS (N·m; error = paper - reference). A draw the parameters
refuse (a negative mass) is kept with status ``error``, one the robot cannot follow with ``unreachable``.

Set against it, the model's structural error: the paper model's ladder against the reference at the nominal
parameters (:func:`deltarod.analysis.compare.ladder_rungs`).

Scale: the cases run in batches (``batch`` draws each) on a :class:`concurrent.futures.Executor` (a process
pool, or Dask's), with a bounded number in flight. Each finished batch is stored at once in ``OUT/parts/``: its
rows of the table (``part-BBBBBB.parquet``, or ``.csv`` without pyarrow: together, the study's table, a
partitioned dataset) and its share of the band over time (``part-BBBBBB.npz``: count, mean, sum of squared
deviations, minimum and maximum of the reference's torque and of the paper model's error at every sample, over
the batch's ``ok`` cases; written last, it marks the batch done). A run that is stopped loses only the batches in
flight; a re-run computes the others. The summary merges the batches' bands in batch order (Chan's pairwise
update: the same numbers whatever order the batches finished in) and reads the table one part at a time; nothing
holds the whole table.
"""

from __future__ import annotations

import concurrent.futures as cf
import dataclasses
import hashlib
import io
import json
import math
import re
import warnings
import zipfile
from collections.abc import Iterator, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np

from ...core import files, limits, trajectories
from ...core import params as params_mod
from ...core.errors import DeltarodError, UnreachableError, shown
from ...core.params import Params
from ...core.trajectories import Trajectory
from ...models import paper_model, reference, reference_states
from ..compare import ladder_rungs
from .cases import code_hash, module_file
from .draws import Correlated, Spread, from_identification, parse_spread, sample
from .executors import run_tasks
from .kinds import _params, _standard_motion
from .parts import claim_parts
from .table import Table, read_table

SCHEMA = "deltarod-uncertainty/1"
#: Draws per batch by default: a part of the table, and a task of the executor.
DEFAULT_BATCH = 250
#: Memory of one case's row of the table and of its share of a batch in flight, bytes (for the size check).
CASE_BYTES = 2000
LEGS = (1, 2, 3)


@dataclass(frozen=True)
class Uncertainty:
    """An uncertainty study: ``cases`` draws of the parameters around ``nominal`` (``spreads``, and the keys of
    ``correlated`` from an identification's covariance; seeded by ``seed``) along the standard ``trajectory`` (its
    ``waypoints`` and ``durations_ms`` placed in the nominal's workspace); ``batch`` draws per part of the table."""

    nominal: Params
    params_name: str
    spreads: tuple[Spread, ...]
    cases: int
    seed: int
    trajectory: str
    waypoints: tuple[tuple[float, float, float], ...]
    durations_ms: tuple[int, ...]
    batch: int = DEFAULT_BATCH
    correlated: Correlated | None = None

    kind = "uncertainty"

    @property
    def keys(self) -> tuple[str, ...]:
        """The keys drawn: the spreads', then the covariance's."""
        return tuple(s.key for s in self.spreads) + (self.correlated.keys if self.correlated is not None else ())

    @property
    def distribution(self) -> str:
        """Where the draws come from, in words."""
        parts = (
            [", ".join(f"`{sp.text}`" for sp in self.spreads) + " (independent; % = of the nominal value)"]
            if self.spreads
            else []
        )
        if self.correlated is not None:
            c = self.correlated
            parts.append(
                f"the multivariate normal of `{c.source}` (the {c.model or 'identified'} model's estimates and their "
                f"covariance) over {', '.join(c.keys)}"
                + (f", with {', '.join(c.held)} held at the nominal value (not identified alone)" if c.held else "")
            )
        return "; ".join(parts)

    @property
    def batches(self) -> int:
        return -(-self.cases // self.batch)

    def to_dict(self) -> dict[str, Any]:
        """Plain JSON-ready data (``study.json``); :func:`from_dict` inverts it."""
        return {
            "schema": SCHEMA,
            "kind": self.kind,
            "params": self.params_name,
            "nominal": self.nominal.to_dict(),
            "spreads": [dataclasses.asdict(s) for s in self.spreads],
            "cases": self.cases,
            "seed": self.seed,
            "trajectory": {
                "name": self.trajectory,
                "waypoints": [list(w) for w in self.waypoints],
                "durations_ms": list(self.durations_ms),
            },
            "batch": self.batch,
        } | ({"covariance": self.correlated.to_dict()} if self.correlated is not None else {})

    def identity(self) -> dict[str, Any]:
        """What the stored parts depend on: :meth:`to_dict` but the number of cases (draw ``i`` does not depend on
        it, so a larger study extends a smaller one's parts)."""
        return {k: v for k, v in self.to_dict().items() if k != "cases"}

    @property
    def key(self) -> str:
        """First 16 hex digits of the SHA-256 of the canonical JSON of :meth:`identity`: what its parts belong to."""
        return hashlib.sha256(json.dumps(self.identity(), sort_keys=True, separators=(",", ":")).encode()).hexdigest()[:16]

    def make_trajectory(self) -> Trajectory:
        return trajectories.from_segments(self.trajectory, self.waypoints, [n / 1000 for n in self.durations_ms])

    def values(self, i: int) -> dict[str, float]:
        """The drawn values of draw ``i``, by key (in the keys' units; :func:`~deltarod.analysis.studies.draws.sample`)."""
        return sample(self.seed, i, self.spreads, self.nominal.to_dict(), self.correlated)

    def draw(self, i: int) -> Params | str:
        """The parameters of draw ``i``, or why they are not a robot (one line)."""
        try:
            return self.nominal.replace(**self.values(i))
        except DeltarodError as exc:
            return f"draw {i}: {exc}"


def from_dict(d: dict) -> Uncertainty:
    if d.get("schema") != SCHEMA:
        raise DeltarodError(f"not an uncertainty study of schema {SCHEMA}: {d.get('schema')!r}")
    tr = d["trajectory"]
    return Uncertainty(
        params_mod.from_mapping(d["nominal"], "the study's nominal parameters"),
        str(d["params"]),
        tuple(Spread(**s) for s in d["spreads"]),
        int(d["cases"]),
        int(d["seed"]),
        str(tr["name"]),
        tuple((float(x), float(y), float(z)) for x, y, z in tr["waypoints"]),
        tuple(int(n) for n in tr["durations_ms"]),
        int(d["batch"]),
        Correlated.from_dict(d["covariance"]) if "covariance" in d else None,
    )


def uncertainty(
    params: str | Path | Params | None = None,
    spreads: Sequence[str | Spread] | str | None = None,
    cases: int = 1000,
    seed: int = 0,
    trajectory: str = "gate",
    centre_z: float | None = None,
    scale: float | None = None,
    batch: int = DEFAULT_BATCH,
    max_samples: int = limits.MAX_CASES,
    identification: str | Path | None = None,
) -> Uncertainty:
    """The uncertainty study of ``cases`` draws of the parameters ``spreads`` (see :func:`parse_spread`; default
    ``m_p=normal:10%`` without ``identification``) around ``params`` (default ``paper``) along ``trajectory``
    (placed in its workspace).

    ``identification``: an ``identification.json`` (schema ``deltarod-identification/2``); its estimated keys are
    drawn from the multivariate normal of their estimates and covariance, around its identified parameter set
    (the nominal, so ``params`` is not given with it: the covariance belongs to that set's geometry and base
    values); ``spreads`` may add independent spreads of other keys. Every input is checked here: more than
    ``max_samples`` cases are refused before any is drawn."""
    correlated = None
    if identification is not None:
        if params is not None:
            raise DeltarodError(
                f"uncertainty study: the identification {identification} gives the nominal parameters (its identified "
                "set, whose geometry its covariance belongs to): give no other parameter set"
            )
        correlated, nominal = from_identification(identification)
        pname = f"the parameters identified in {identification}"
    else:
        nominal, pname = _params("paper" if params is None else params)
    if spreads is None:
        spreads = () if identification is not None else ("m_p=normal:10%",)
    if isinstance(spreads, (str, Spread)):
        spreads = [spreads]
    sp = tuple(parse_spread(s) for s in spreads)
    if not sp and correlated is None:
        raise DeltarodError("uncertainty study: give at least one parameter spread (KEY=normal:SIGMA) or an identification")
    keys = [s.key for s in sp]
    if len(set(keys)) != len(keys):
        raise DeltarodError(f"uncertainty study: parameter {next(k for k in keys if keys.count(k) > 1)!r} given twice")
    if correlated is not None:
        both = [k for k in keys if k in correlated.keys]
        if both:
            raise DeltarodError(
                f"parameter spread {both[0]}: {both[0]} is drawn from the covariance of {identification} already "
                "(give each key one way)"
            )
    for s in sp:
        if getattr(nominal, s.key) is None:
            raise DeltarodError(f"parameter spread {s.key}: the nominal parameters do not give {s.key} (nothing to vary)")
        if s.relative and s.width > 0 and getattr(nominal, s.key) == 0:
            warnings.warn(
                f"parameter spread {s.text}: the nominal {s.key} is 0, and {s.width:g} % of 0 is 0 (no spread); give "
                f"it in {s.key}'s unit (e.g. {s.key}={s.kind}:0.01)",
                stacklevel=2,
            )
    for what, v, lo in (("cases", cases, 1), ("batch", batch, 1), ("seed", seed, 0)):
        if isinstance(v, bool) or not isinstance(v, int) or v < lo:
            raise DeltarodError(f"uncertainty study: {what} must be a whole number >= {lo}, got {shown(v)}")
    limits.check_size("the uncertainty study", cases, max_samples, "cases", CASE_BYTES)
    waypoints, ms = _standard_motion(trajectory, nominal, centre_z, scale)
    return Uncertainty(nominal, pname, sp, cases, seed, trajectory, waypoints, ms, batch, correlated)


# ============================================================================================ one batch
_CODE = hashlib.sha256(
    (code_hash() + "\0").encode() + module_file(__name__).read_bytes() + b"\0" + module_file(sample.__module__).read_bytes()
).hexdigest()[:16]


def study_code() -> str:
    """Hash of the code that makes the study's numbers (the cases' modules, this one and the draws')."""
    return _CODE


#: The table's per-leg columns: the reference's peak and RMS torque, the paper model's error's peak and RMS (N·m).
VALUE_COLUMNS = tuple(f"{q}_{leg}" for q in ("reference_peak", "reference_rms", "error_peak", "error_rms") for leg in LEGS)


def columns(study: Uncertainty) -> list[str]:
    """The table's columns, in order."""
    return ["draw", "status", "message"] + [f"p_{k}" for k in study.keys] + list(VALUE_COLUMNS)


def _stats(x: np.ndarray) -> dict[str, np.ndarray]:
    """Count, mean, sum of squared deviations, minimum, maximum over axis 0 of ``x`` (n, N, 3)."""
    n = x.shape[0]
    if n == 0:
        shape = x.shape[1:]
        return {
            "n": np.array(0),
            "mean": np.zeros(shape),
            "m2": np.zeros(shape),
            "min": np.full(shape, np.inf),
            "max": np.full(shape, -np.inf),
        }
    mean = x.mean(axis=0)
    return {"n": np.array(n), "mean": mean, "m2": ((x - mean) ** 2).sum(axis=0), "min": x.min(axis=0), "max": x.max(axis=0)}


def merge(a: dict[str, np.ndarray], b: dict[str, np.ndarray]) -> dict[str, np.ndarray]:
    """Two shares of a band as one (Chan et al.'s pairwise update of the mean and the squared deviations)."""
    na, nb = int(a["n"]), int(b["n"])
    if nb == 0:
        return a
    if na == 0:
        return b
    n = na + nb
    d = b["mean"] - a["mean"]
    return {
        "n": np.array(n),
        "mean": a["mean"] + d * (nb / n),
        "m2": a["m2"] + b["m2"] + d * d * (na * nb / n),
        "min": np.minimum(a["min"], b["min"]),
        "max": np.maximum(a["max"], b["max"]),
    }


def run_batch(study_dict: dict, b: int) -> dict[str, Any]:
    """Worker task: the draws of batch ``b`` (their rows of the table, and their share of the band)."""
    study = from_dict(study_dict)
    traj = study.make_trajectory()
    lo, hi = _draws(study, b)
    rows: dict[str, list] = {c: [] for c in columns(study)}
    ref_ok, err_ok = [], []
    nan3 = [math.nan] * 3
    shared: tuple[tuple, reference.States] | None = None  # the last geometry's states (the draws' masses differ)
    for i in range(lo, hi):
        drawn, prm = study.values(i), study.draw(i)
        status, message, values = "ok", "", {}
        if isinstance(prm, str):
            status, message = "error", prm
        else:
            try:
                with np.errstate(all="ignore"):
                    model = dataclasses.replace(reference.build(prm), threads=1)
                    geometry = tuple(getattr(prm, k) for k in reference_states.GEOMETRY)
                    if shared is None or shared[0] != geometry:
                        shared = (geometry, model.states(traj))
                    ref = model.torques(traj, shared[1])
                    err = paper_model.torques(prm, traj) - ref
            except (DeltarodError, ArithmeticError, np.linalg.LinAlgError) as exc:
                status = "unreachable" if isinstance(exc, UnreachableError) else "error"
                message = str(exc) if isinstance(exc, DeltarodError) else f"{type(exc).__name__}: {exc}"
            else:
                ref_ok.append(ref)
                err_ok.append(err)
                values = {
                    "reference_peak": np.abs(ref).max(axis=0),
                    "reference_rms": np.sqrt(np.mean(ref * ref, axis=0)),
                    "error_peak": np.abs(err).max(axis=0),
                    "error_rms": np.sqrt(np.mean(err * err, axis=0)),
                }
        rows["draw"].append(i)
        rows["status"].append(status)
        rows["message"].append(message)
        for k in study.keys:
            rows[f"p_{k}"].append(drawn[k])
        for q in ("reference_peak", "reference_rms", "error_peak", "error_rms"):
            for leg, v in zip(LEGS, values.get(q, nan3)):
                rows[f"{q}_{leg}"].append(float(v))
    N = len(traj)
    stack = lambda xs: np.stack(xs) if xs else np.empty((0, N, 3))  # noqa: E731
    return {"batch": b, "rows": rows, "reference": _stats(stack(ref_ok)), "error": _stats(stack(err_ok)), "code": study_code()}


def _table(study: Uncertainty, rows: dict[str, list]) -> Table:
    cols: dict[str, np.ndarray] = {}
    for c in columns(study):
        if c == "draw":
            cols[c] = np.asarray(rows[c], dtype=np.int64)
        elif c in ("status", "message"):
            cols[c] = np.array(rows[c], dtype=object)
        else:
            cols[c] = np.asarray(rows[c], dtype=float)
    return Table(cols)


# ============================================================================================ the parts
def _part(out: Path, b: int, suffix: str) -> Path:
    return out / "parts" / f"part-{b:06d}{suffix}"


def _draws(study: Uncertainty, b: int) -> tuple[int, int]:
    """The draws of batch ``b``: from, to (exclusive)."""
    return b * study.batch, min(study.cases, (b + 1) * study.batch)


def _band_file(study: Uncertainty, out: Path, b: int) -> dict[str, dict[str, np.ndarray]] | None:
    """Batch ``b``'s stored share of the band, or None when it is not stored whole by this study and code."""
    try:
        with np.load(_part(out, b, ".npz"), allow_pickle=False) as z:
            if str(z["study"]) != study.key or str(z["code"]) != study_code():
                return None
            if [int(x) for x in z["draws"]] != list(_draws(study, b)):  # the last part of a smaller study
                return None
            if not (_part(out, b, ".parquet").exists() or _part(out, b, ".csv").exists()):
                return None
            return {q: {k: z[f"{q}_{k}"] for k in ("n", "mean", "m2", "min", "max")} for q in ("reference", "error")}
    except _UNREADABLE:
        return None


#: What reading a damaged part raises (truncated, overwritten): a damaged part of the cache is computed again.
_UNREADABLE = (OSError, ValueError, KeyError, TypeError, IndexError, EOFError, zipfile.BadZipFile, UnicodeDecodeError)


def _table_part(study: Uncertainty, out: Path, b: int) -> Table | str:
    """Batch ``b``'s rows of the table (its draws, this study's columns), or why its file cannot be read."""
    path = _part(out, b, ".parquet") if _part(out, b, ".parquet").exists() else _part(out, b, ".csv")
    try:
        t = read_table(path)
        cols = dict(t.columns)
        cols["draw"] = np.asarray(cols["draw"]).astype(np.int64)
        cols["status"] = np.asarray(cols["status"], dtype=object)
        cols["message"] = np.array(["" if m is None else str(m) for m in cols["message"]], dtype=object)
        part = Table({c: np.asarray(cols[c]) for c in columns(study)})
    except DeltarodError as exc:
        return str(exc)
    except _UNREADABLE as exc:
        return f"{path}: not a readable part of the table ({type(exc).__name__}: {exc})"
    if list(part["draw"]) != list(range(*_draws(study, b))):
        return f"{path}: not the draws {_draws(study, b)[0]} to {_draws(study, b)[1] - 1} of this study"
    return part


def _store(study: Uncertainty, out: Path, res: dict[str, Any]) -> None:
    """Write a finished batch: its rows of the table, then its share of the band (which marks it done)."""
    b = res["batch"]
    suffix, data = _table(study, res["rows"]).encode()
    for other in (".parquet", ".csv"):
        if other != suffix:
            _part(out, b, other).unlink(missing_ok=True)
    files.write_cached(_part(out, b, suffix), data)
    buf = io.BytesIO()
    arrays = {f"{q}_{k}": np.asarray(v) for q in ("reference", "error") for k, v in res[q].items()}
    arrays.update(study=np.array(study.key), code=np.array(res["code"]), draws=np.array(_draws(study, b)))
    np.savez(buf, **arrays)  # type: ignore[arg-type]
    files.write_cached(_part(out, b, ".npz"), buf.getvalue())


def pending(study: Uncertainty, out: str | Path) -> list[int]:
    """The batches of ``study`` not stored whole in ``OUT/parts`` by this code."""
    out = Path(out)
    return [
        b for b in range(study.batches) if _band_file(study, out, b) is None or not isinstance(_table_part(study, out, b), Table)
    ]


@dataclass(frozen=True)
class Computed:
    """What :func:`compute` did: batches computed now, and reused (stored by an earlier run of this code)."""

    computed: int
    reused: int


def compute(
    study: Uncertainty,
    out: str | Path,
    executor: cf.Executor | None = None,
    *,
    workers: int | None = None,
    progress: bool = True,
    in_flight: int | None = None,
) -> Computed:
    """Compute the batches of ``study`` not stored yet in ``out`` (on ``executor``, or a local process pool of
    ``workers`` processes), storing each as it finishes; at most ``in_flight`` batches (default: twice the
    executor's workers) are submitted at a time, so that memory does not grow with the study."""
    out = Path(out)
    files.claim_dir(out, "parts")
    files.remove_stale_temporaries(out / "parts")
    claim_parts(out, study.identity(), study.key, study.cases)
    todo = pending(study, out)
    reused = study.batches - len(todo)
    if not todo:
        return Computed(0, reused)
    done_cases = sum(
        min(study.cases, (b + 1) * study.batch) - b * study.batch for b in range(study.batches) if b not in set(todo)
    )

    def store(res: dict[str, Any]) -> int:
        """Store a finished batch; its draws."""
        _store(study, out, res)
        return len(res["rows"]["draw"])

    d = study.to_dict()
    run_tasks(
        run_batch,
        ((d, b) for b in todo),
        store,
        executor,
        workers=workers,
        window=in_flight,
        desc="uncertainty study",
        total=study.cases,
        initial=done_cases,
        progress=progress,
        finished="batches",
        stored_in=out / "parts",
    )
    return Computed(len(todo), reused)


# ============================================================================================ reading back
def parts(study: Uncertainty, out: str | Path) -> Iterator[Table]:
    """The table's parts, in batch order (each read when asked: the whole table is never held)."""
    out = Path(out)
    for b in range(study.batches):
        if _band_file(study, out, b) is None:
            raise DeltarodError(f"batch {b} of the uncertainty study is not stored in {out / 'parts'} (run the study first)")
        part = _table_part(study, out, b)
        if not isinstance(part, Table):
            raise DeltarodError(f"{part} (run the study again to compute it anew)")
        yield part


def table(study: Uncertainty, out: str | Path) -> Table:
    """The whole table (for a small study: tests, a notebook)."""
    ps = list(parts(study, out))
    return Table({c: np.concatenate([p[c] for p in ps]) for c in columns(study)})


@dataclass(frozen=True)
class Band:
    """Per sample (N,) and leg (3): count ``n`` of ok cases, ``mean``, ``std`` (population), ``min``, ``max`` of a
    torque (N·m) over the study's ok cases."""

    n: int
    mean: np.ndarray
    std: np.ndarray
    min: np.ndarray
    max: np.ndarray


@dataclass(frozen=True)
class Summary:
    """What the study found: the ``reference`` torque's band and the paper model's ``error`` band along the
    trajectory ``t`` (s); the status counts; per leg the quantiles (5 %, 50 %, 95 %) over the ok cases of each
    per-case number of :data:`VALUE_COLUMNS`; the ``ladder`` at the nominal parameters (rung -> peak error per
    leg, N·m), the nominal reference's torque and the paper model's error there (N, 3) N·m; the ``refused`` draws
    by reason (:func:`refusal`), most first."""

    study: Uncertainty
    t: np.ndarray
    reference: Band
    error: Band
    counts: dict[str, int]
    quantiles: dict[str, tuple[float, float, float]]
    ladder: dict[str, np.ndarray]
    nominal_torque: np.ndarray
    nominal_error: np.ndarray
    refused: dict[str, int] = dataclasses.field(default_factory=dict)


def _band(s: dict[str, np.ndarray]) -> Band:
    """The band of merged shares; without an ok case every number is NaN (not a mean of 0 and a min of inf)."""
    n = int(s["n"])
    if not n:
        nan = np.full_like(s["mean"], np.nan, dtype=float)
        return Band(0, nan, nan, nan, nan)
    return Band(n, s["mean"], np.sqrt(s["m2"] / n), s["min"], s["max"])


def summarize(study: Uncertainty, out: str | Path) -> Summary:
    """Merge the stored batches' bands (in batch order) and read the table part by part."""
    out = Path(out)
    shares: dict[str, dict[str, np.ndarray] | None] = {"reference": None, "error": None}
    for b in range(study.batches):
        band = _band_file(study, out, b)
        if band is None:
            raise DeltarodError(f"batch {b} of the uncertainty study is not stored in {out / 'parts'} (run the study first)")
        for q in shares:
            prev = shares[q]
            shares[q] = band[q] if prev is None else merge(prev, band[q])
    counts = {"ok": 0, "unreachable": 0, "error": 0}
    refusals: dict[str, int] = {}
    values: dict[str, list[np.ndarray]] = {c: [] for c in VALUE_COLUMNS}
    for p in parts(study, out):
        for s in counts:
            counts[s] += int(np.sum(p["status"] == s))
        for m in p["message"][p["status"] == "error"]:
            r = refusal(str(m))
            refusals[r] = refusals.get(r, 0) + 1
        ok = p["status"] == "ok"
        for c in VALUE_COLUMNS:
            values[c].append(p[c][ok])
    quant = {}
    for c, xs in values.items():
        x = np.concatenate(xs)
        quant[c] = tuple(float(v) for v in np.quantile(x, (0.05, 0.5, 0.95))) if x.size else (math.nan,) * 3
    traj = study.make_trajectory()
    ref = reference.build(study.nominal)
    tau = ref.torques(traj)
    errors = {label: paper_model.torques(study.nominal, traj, fix) - tau for label, fix in ladder_rungs()}
    ladder = {label: np.abs(e).max(axis=0) for label, e in errors.items()}
    first = next(iter(errors.values()))  # the paper's model itself, no switch
    refused = dict(sorted(refusals.items(), key=lambda kv: (-kv[1], kv[0])))
    bands = (_band(shares["reference"]), _band(shares["error"]))  # type: ignore[arg-type]
    return Summary(study, traj.t, *bands, counts, quant, ladder, tau, first, refused)  # type: ignore[arg-type]


_DRAW = re.compile(r"^draw \d+: ")


def refusal(message: str) -> str:
    """The reason of a refused draw, without the draw's number and value: ``c_d must not be negative``."""
    text = _DRAW.sub("", message)
    return text.split(" (", 1)[0].split(": value", 1)[0].strip() or "refused"
