"""Nonlinearity detection from the gradients of a black-box model.

After Tsialiamanis and Farrar, *On the Detection and Quantification of Nonlinearity via
Statistics of the Gradients of a Black-Box Model*. A neural network is fitted to predict a
signal at time t from its previous ``lags`` samples (and, optionally, those of an exogenous
input). The training decides how nonlinear the model is, not the user. For a linear system the
best one-step predictor is linear: its gradient with respect to each input is a constant (an
ARX coefficient), so the gradient distribution over the data is a sharp peak. For a nonlinear
system the local linearisation depends on the state and the distribution spreads and can have
several modes. Its standard deviation quantifies the nonlinearity.

Choices (the paper's abstract leaves them open):

* one hidden layer of 16 ``tanh`` units, a linear output: smooth, so the gradients vary
  continuously with the state (ReLU would give piecewise-constant gradients);
* inputs and target standardised on the training part; 25 % of the samples is held out as
  4 of 16 contiguous blocks spread over the record (not its tail: an RTHS trial is in ground
  contact only in its middle, and a tail split would validate on free flight alone). Training
  (L-BFGS on the mean squared error with an L2 penalty of 1e-3, SciPy) stops when the held-out
  error has not improved for 50 iterations. The output weights start small (a nearly constant
  function), so early stopping leaves only the curvature the data ask for: on the smooth free-
  flight RTHS records this halves the spurious spread of the standard initialisation;
* several seeds (3 by default), because training noise alone spreads the gradients somewhat
  even for linear data. The statistics are computed per network and averaged over the seeds:
  pooling the gradients of different networks would count their disagreement (training
  noise) as spread, and lift linear cases towards nonlinear ones;
* ``grad_std``: the mean over the inputs of the standard deviation of that input's gradient
  (standardised units, so it does not depend on the signals' scale). Beside it, per input:
  the excess kurtosis and the number of modes of a Gaussian kernel density estimate.
* ``grad_std_pooled``: the same over the gradients of all seeds together; it adds the
  networks' disagreement (training noise and what the data leave unidentified).
* ``linear_nmse`` beside ``validation_nmse``: the held-out error of the best linear predictor
  on the same inputs. A network far better than it has found structure no linear model holds.
* the restoring-force form (``signal_lags=0``): the signal from the input's present and past
  samples alone, e.g. a specimen's force from its motion. On a slow, smooth record sampled
  far above its dynamics (an RTHS trial: 4 ms samples, one 4 s descent and return) the
  one-step predictor with the signal's own lags is mostly extrapolation, f[t] ~ 2 f[t-1] -
  f[t-2], and a *linear* one already predicts a contact run to NMSE 1e-5: the nonlinearity
  hides in a residual below the networks' fitting error. Without its own lags the model must
  learn the specimen's force-motion relation, whose local slope (the gradient with respect to
  u[t]) is a dynamic stiffness: about zero in free flight, the spring's 8650 N/m on the ground.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field

import numpy as np
from scipy import optimize, stats


@dataclass(frozen=True)
class Settings:
    lags: int = 8
    signal_lags: int | None = None  # lags of the signal itself: None = ``lags``; 0 = from the input alone
    stride: int = 1  # samples between lags
    hidden: int = 16
    seeds: tuple[int, ...] = (0, 1, 2)
    holdout: float = 0.25  # fraction of the samples held out, in contiguous blocks spread over the record
    blocks: int = 16  # the record is cut into this many blocks; every k-th one is held out
    l2: float = 1e-3  # weight decay; 1e-4 lets networks fit noise with curvature on smooth records
    max_iter: int = 800
    patience: int = 50
    workers: int = 0  # processes training the seeds' networks: 0 = one per seed, at most one per CPU

    @property
    def own_lags(self) -> int:
        """Lags of the signal itself, ``signal_lags`` resolved."""
        return self.lags if self.signal_lags is None else self.signal_lags


@dataclass
class Score:
    grad_std: float
    per_input: list[dict]
    grad_std_pooled: float
    validation_nmse: float  # held-out mean squared error / variance of the target
    linear_nmse: float  # the same for the least-squares linear predictor on the same inputs
    inputs: list[str] = field(default_factory=list)
    gradients: np.ndarray | None = None

    def as_dict(self) -> dict:
        return {"grad_std": self.grad_std, "grad_std_pooled": self.grad_std_pooled,
                "validation_nmse": self.validation_nmse, "linear_nmse": self.linear_nmse,
                "per_input": self.per_input}


def lagged(signal: np.ndarray, lags: int, exogenous: np.ndarray | None = None,
           stride: int = 1, signal_lags: int | None = None) -> tuple[np.ndarray, np.ndarray, list[str]]:
    """Design matrix and target at t: the signal's previous ``signal_lags`` samples (default
    ``lags``) and the input's samples at t and its previous ``lags``, all ``stride`` apart."""
    s = np.asarray(signal, dtype=float)
    n = len(s)
    own = lags if signal_lags is None else signal_lags
    if own < 0 or lags < 0 or stride < 1:
        raise ValueError("lags must be >= 0 and stride >= 1")
    if own == 0 and exogenous is None:
        raise ValueError("with no lags of the signal itself an input (--input) is needed")
    span = max(own, lags if exogenous is not None else 0) * stride
    cols = [s[span - k * stride: n - k * stride] for k in range(1, own + 1)]
    names = [f"y[t-{k * stride}]" for k in range(1, own + 1)]
    if exogenous is not None:
        u = np.asarray(exogenous, dtype=float)
        if len(u) != n:
            raise ValueError(f"the input has {len(u)} samples, the signal {n}")
        cols += [u[span - k * stride: n - k * stride] for k in range(0, lags + 1)]
        names += [f"u[t-{k * stride}]" for k in range(0, lags + 1)]
    return np.column_stack(cols), s[span:], names


class MLP:
    """One tanh hidden layer, linear output; weights packed in one vector for SciPy."""

    def __init__(self, n_in: int, hidden: int):
        self.n_in, self.h = n_in, hidden
        self.sizes = (n_in * hidden, hidden, hidden, 1)

    def unpack(self, w: np.ndarray):
        a, b, c, _ = self.sizes
        w1 = w[:a].reshape(self.n_in, self.h)
        b1 = w[a: a + b]
        w2 = w[a + b: a + b + c]
        b2 = w[a + b + c]
        return w1, b1, w2, b2

    def init(self, rng: np.random.Generator) -> np.ndarray:
        """Hidden weights ~ 1/sqrt(n_in); output weights 100 times smaller, so training starts
        from a nearly constant function and early stopping leaves only the curvature the data ask for."""
        w1 = rng.normal(0.0, 1.0 / math.sqrt(self.n_in), (self.n_in, self.h))
        w2 = rng.normal(0.0, 0.01 / math.sqrt(self.h), self.h)
        return np.concatenate([w1.ravel(), np.zeros(self.h), w2, [0.0]])

    def predict(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        w1, b1, w2, b2 = self.unpack(w)
        return np.tanh(x @ w1 + b1) @ w2 + b2

    def loss_and_grad(self, w: np.ndarray, x: np.ndarray, y: np.ndarray, l2: float):
        w1, b1, w2, b2 = self.unpack(w)
        hid = np.tanh(x @ w1 + b1)
        err = hid @ w2 + b2 - y
        n = len(y)
        loss = float(err @ err) / n + l2 * (float(np.sum(w1 * w1)) + float(w2 @ w2))
        g_out = 2.0 * err / n
        g_w2 = hid.T @ g_out + 2.0 * l2 * w2
        g_b2 = g_out.sum()
        g_hid = np.outer(g_out, w2) * (1.0 - hid * hid)
        g_w1 = x.T @ g_hid + 2.0 * l2 * w1
        g_b1 = g_hid.sum(axis=0)
        return loss, np.concatenate([g_w1.ravel(), g_b1, g_w2, [g_b2]])

    def input_gradients(self, w: np.ndarray, x: np.ndarray) -> np.ndarray:
        """d output / d input for every sample: (n, n_in)."""
        w1, b1, w2, _ = self.unpack(w)
        hid = np.tanh(x @ w1 + b1)
        return ((1.0 - hid * hid) * w2) @ w1.T


def holdout_mask(n: int, settings: Settings) -> np.ndarray:
    """True for held-out rows: ``round(blocks * holdout)`` contiguous blocks, evenly spread.

    Held-out blocks across the whole record, not its tail: a short record with regimes (an RTHS
    trial is in ground contact only in its middle) must be validated on every regime, or early
    stopping judges the fit on one regime alone.
    """
    blocks = max(2, min(settings.blocks, n // 10))
    n_val = min(blocks - 1, max(1, round(blocks * settings.holdout)))
    held = np.round(np.linspace(0, blocks - 1, n_val + 2)[1:-1]).astype(int) if n_val < blocks - 1 else np.arange(1, blocks)
    edges = np.linspace(0, n, blocks + 1).astype(int)
    mask = np.zeros(n, dtype=bool)
    for b in held:
        mask[edges[b]:edges[b + 1]] = True
    return mask


def train(x: np.ndarray, y: np.ndarray, settings: Settings, seed: int,
          held: np.ndarray | None = None) -> tuple[MLP, np.ndarray, float]:
    """Fit on the training rows, early-stop on the held-out ones; returns (net, weights, val NMSE)."""
    held = holdout_mask(len(y), settings) if held is None else held
    xt, yt, xv, yv = x[~held], y[~held], x[held], y[held]
    net = MLP(x.shape[1], settings.hidden)
    best = {"val": math.inf, "w": None, "since": 0}

    def callback(wk: np.ndarray) -> None:
        pv = net.predict(wk, xv)
        val = float(np.mean((pv - yv) ** 2))
        if val < best["val"] - 1e-12:
            best.update(val=val, w=wk.copy(), since=0)
        else:
            best["since"] += 1
            if best["since"] >= settings.patience:
                raise StopIteration

    w0 = net.init(np.random.default_rng(seed))
    optimize.minimize(net.loss_and_grad, w0, args=(xt, yt, settings.l2), jac=True, method="L-BFGS-B",
                      callback=callback, options={"maxiter": settings.max_iter})
    w = best["w"] if best["w"] is not None else w0
    return net, w, best["val"] / max(float(np.var(yv)), 1e-300)


KDE_BINS = 4096  # the binned density estimate's bins: far below its bandwidth, so it is the KDE


def density(v: np.ndarray, xs: np.ndarray) -> np.ndarray:
    """The Gaussian KDE of ``v`` (Scott's bandwidth, as ``scipy.stats.gaussian_kde``) at ``xs``,
    by binning: a histogram of :data:`KDE_BINS` bins convolved with the Gaussian kernel, then
    interpolated. With bins a few hundredths of the bandwidth it is the direct sum to within
    3e-4 of the peak (and the same mode counts, in a test of 300 mixtures), in O(n + bins log bins) instead of O(n x grid)."""
    from scipy.signal import fftconvolve

    h = float(np.std(v, ddof=1)) * len(v) ** (-1.0 / 5.0)  # Scott's factor times the standard deviation
    lo, hi = float(v.min()) - 4.0 * h, float(v.max()) + 4.0 * h
    counts, edges = np.histogram(v, bins=KDE_BINS, range=(lo, hi))
    width = edges[1] - edges[0]
    half = int(np.ceil(4.0 * h / width))
    u = np.arange(-half, half + 1) * width
    kernel = np.exp(-0.5 * (u / h) ** 2) / (h * np.sqrt(2.0 * np.pi))
    dens = fftconvolve(counts.astype(float), kernel, mode="same") / len(v)
    centres = 0.5 * (edges[1:] + edges[:-1])
    return np.interp(xs, centres, dens)


def modes(values: np.ndarray, grid: int = 256) -> int:
    """Local maxima of a Gaussian KDE above 5 % of its peak."""
    v = values[np.isfinite(values)]
    if v.size < 10 or np.std(v) == 0:
        return 1
    xs = np.linspace(v.min(), v.max(), grid)
    d = density(v, xs)
    peak = d.max()
    inner = (d[1:-1] > d[:-2]) & (d[1:-1] >= d[2:]) & (d[1:-1] > 0.05 * peak)
    return int(inner.sum() + (d[0] > d[1] and d[0] > 0.05 * peak) + (d[-1] > d[-2] and d[-1] > 0.05 * peak))


def _fit_one(xs: np.ndarray, ys: np.ndarray, settings: Settings, seed: int, held: np.ndarray):
    """One seed's network: its input gradients and validation NMSE, on one BLAS thread."""
    from threadpoolctl import threadpool_limits

    with threadpool_limits(limits=1, user_api="blas"):
        net, w, val = train(xs, ys, settings, seed, held)
        return net.input_gradients(w, xs), val


def _fit_seeds(xs, ys, settings: Settings, held) -> list[tuple[np.ndarray, float]]:
    """Every seed's network, in parallel processes where there are CPUs for them.

    Each network is fitted on one BLAS thread: a multi-threaded BLAS sums in an order that
    depends on the thread count, which L-BFGS-B then carries into a different fit (the score
    changed with the thread count), and on these small matrices it is slower too. The seeds
    are independent, so the result is the same for any number of workers."""
    import os

    seeds = list(settings.seeds)
    n = settings.workers or min(len(seeds), os.cpu_count() or 1)
    if n <= 1 or len(seeds) <= 1:
        return [_fit_one(xs, ys, settings, seed, held) for seed in seeds]
    import multiprocessing
    from concurrent.futures import ProcessPoolExecutor

    ctx = multiprocessing.get_context("fork")  # the workers share the loaded modules and arrays
    with ProcessPoolExecutor(max_workers=n, mp_context=ctx) as pool:
        return list(pool.map(_fit_one, [xs] * len(seeds), [ys] * len(seeds), [settings] * len(seeds), seeds,
                             [held] * len(seeds)))


def score(signal: np.ndarray, exogenous: np.ndarray | None = None, settings: Settings = Settings()) -> Score:
    """Fit the networks and return the gradient statistics of ``signal``'s one-step predictor."""
    x, y, names = lagged(signal, settings.lags, exogenous, settings.stride, settings.own_lags)
    if len(y) < 50:
        raise ValueError(f"{len(y)} samples after lagging: too few to fit a model")
    if not (np.all(np.isfinite(x)) and np.all(np.isfinite(y))):
        raise ValueError("the signal holds non-finite values")
    held = holdout_mask(len(y), settings)
    mx, sx = x[~held].mean(axis=0), x[~held].std(axis=0)
    my, sy = y[~held].mean(), y[~held].std()
    sx[sx == 0] = 1.0
    xs, ys = (x - mx) / sx, (y - my) / (sy if sy > 0 else 1.0)
    grads, nmse = [], []
    for g, val in _fit_seeds(xs, ys, settings, held):
        grads.append(g)
        nmse.append(val)
    per = []
    for i, name in enumerate(names):
        cols = [gs[:, i] for gs in grads]
        per.append({"input": name,
                    "mean": float(np.mean([c.mean() for c in cols])),
                    "std": float(np.mean([c.std() for c in cols])),
                    "excess_kurtosis": float(np.mean([stats.kurtosis(c) for c in cols])),
                    "modes": int(np.median([modes(c) for c in cols]))})
    pooled = np.vstack(grads)
    return Score(float(np.mean([p["std"] for p in per])), per, float(pooled.std(axis=0).mean()),
                 float(np.mean(nmse)), linear_nmse(xs, ys, held), names, pooled)


def linear_nmse(x: np.ndarray, y: np.ndarray, held: np.ndarray) -> float:
    """Held-out NMSE of the least-squares linear (ARX) predictor on the same inputs.

    The classic companion of the gradient statistic: a network that predicts far better than
    the best linear predictor has found structure no linear model holds.
    """
    a = np.column_stack([x, np.ones(len(y))])
    coef, *_ = np.linalg.lstsq(a[~held], y[~held], rcond=None)
    err = a[held] @ coef - y[held]
    return float(np.mean(err * err) / max(float(np.var(y[held])), 1e-300))


def histograms(result: Score, path, title: str = "") -> None:
    """Histograms of the gradients per input as one PNG."""
    from ..base.figures import pyplot, save

    plt = pyplot()
    g = result.gradients
    n = g.shape[1]
    cols = min(n, 4)
    rows = math.ceil(n / cols)
    fig, axes = plt.subplots(rows, cols, figsize=(3 * cols, 2.2 * rows), squeeze=False)
    for i in range(rows * cols):
        ax = axes[i // cols][i % cols]
        if i >= n:
            ax.axis("off")
            continue
        ax.hist(g[:, i], bins=60, color="tab:blue", alpha=0.8)
        ax.set_title(f"{result.inputs[i]}: std {result.per_input[i]['std']:.3f}", fontsize=8)
        ax.tick_params(labelsize=7)
    fig.suptitle(f"{title}  grad_std {result.grad_std:.4f}", fontsize=10)
    save(fig, path, dpi=100)
