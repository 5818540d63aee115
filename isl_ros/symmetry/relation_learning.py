"""Learning primary relations from discovered level sets (Eq. 8 by multiple linear regression).

:func:`learn_primary_relations` matches configurations of L'(a tau*) and L'(a Upsilon tau*)
over all tau* RANSAC-style and fits q_s = A q_r + d; :class:`RelationSearch` holds its
tolerances and budgets; :func:`relations_to_publish` is what discovery publishes of them.
"""
import itertools
import math
from dataclasses import dataclass, field
from typing import Optional

import numpy as np

from isl_ros.symmetry.angles import angle_dist, sign_key, sign_patterns, wrap_angle
from isl_ros.symmetry.discovery import DiscoveryResult
from isl_ros.symmetry.group import close_group
from isl_ros.symmetry.relations import PrimaryRelation, check_relations, snap_relation


@dataclass
class RelationLearningResult:
    """Output of :func:`learn_primary_relations`.

    relations: accepted relations (snapped where possible if ``snap_tol`` was
    given, else the raw regression), best supported first, identity excluded;
    raw: the raw regression results for the same relations; rejected: list of
    (relation or None, reason); reason: why ``relations`` is empty ('' if not).
    """
    relations: list = field(default_factory=list)
    raw: list = field(default_factory=list)
    rejected: list = field(default_factory=list)
    reason: str = ''
    n_tau: int = 0


def _normalise_level_sets(level_sets):
    out, n = [], None
    for entry in level_sets:
        ls = entry.level_sets if isinstance(entry, DiscoveryResult) else entry
        clean = {}
        for k, v in (ls or {}).items():
            arr = np.asarray(v, dtype=float)
            if arr.size == 0:
                continue
            arr = wrap_angle(arr.reshape(-1, arr.shape[-1]))
            arr = arr[np.all(np.isfinite(arr), axis=1)]
            if len(arr) == 0:
                continue
            key = sign_key(k)
            if n is None:
                n = arr.shape[1]
            if arr.shape[1] != n or len(key) != n:
                raise ValueError('level sets of inconsistent dimension')
            clean[key] = arr
        out.append(clean)
    return out, n


class _PairData:
    """All candidate pairs (q_r in L'(a tau*), q_s in L'(a*Upsilon tau*)) for one Upsilon."""

    def __init__(self, sets, ups):
        self.groups = []   # (t, Pa, Pb, same)
        ident = all(u == 1 for u in ups)
        for t, ls in enumerate(sets):
            for a, Pa in ls.items():
                b = tuple(x * y for x, y in zip(a, ups))
                if b in ls:
                    self.groups.append((t, Pa, ls[b], ident))
        if self.groups:
            self.qr = np.vstack([g[1] for g in self.groups])
            self.owner = np.concatenate([[gi] * len(g[1]) for gi, g in enumerate(self.groups)])
            self.local = np.concatenate([np.arange(len(g[1])) for g in self.groups])
        self.tids = {g[0] for g in self.groups}
        self.n_qr = sum(len(g[1]) for g in self.groups)

    def n_observable(self, A, d, lower=None, upper=None, margin=0.02):
        """How many q_r have their partner wrap(A q_r + d) inside [lower, upper] (all if no limits)."""
        if lower is None or upper is None or not self.n_qr:
            return self.n_qr
        P = wrap_angle(self.qr @ np.asarray(A).T + d)
        return int(np.sum(np.all((P >= np.asarray(lower) - margin) & (P <= np.asarray(upper) + margin), axis=1)))

    def match(self, A, d, tol):
        """Nearest partner of every q_r under (A, d); returns inlier arrays."""
        X, Y, T, keys, R = [], [], [], [], []
        for gi, (t, Pa, Pb, same) in enumerate(self.groups):
            pred = Pa @ A.T + d
            diff = wrap_angle(Pb[None, :, :] - pred[:, None, :])
            dist = np.linalg.norm(diff, axis=2)
            if same:   # a relation with Upsilon = I must not pair q with itself
                self_d = np.linalg.norm(wrap_angle(Pb[None, :, :] - Pa[:, None, :]), axis=2)
                dist = np.where(self_d < 1e-9, np.inf, dist)
            j = np.argmin(dist, axis=1)
            for i in range(len(Pa)):
                if dist[i, j[i]] <= tol:
                    X.append(Pa[i])
                    Y.append(pred[i] + diff[i, j[i]])
                    T.append(t)
                    keys.append((gi, i, int(j[i])))
                    R.append(diff[i, j[i]])
        return (np.array(X).reshape(-1, A.shape[0]), np.array(Y).reshape(-1, A.shape[0]),
                np.array(T, dtype=int), keys, np.array(R).reshape(-1, A.shape[0]))


def _lstsq_affine(X, Y, cond_max=1e8):
    """Multiple linear regression Y = X A^T + d; None if degenerate."""
    n = X.shape[1]
    D = np.hstack([X, np.ones((len(X), 1))])
    if len(X) < n + 1:
        return None
    s = np.linalg.svd(D, compute_uv=False)
    if s[-1] <= 1e-12 or s[0] / s[-1] > cond_max:
        return None
    W, *_ = np.linalg.lstsq(D, Y, rcond=None)
    return W[:n].T, W[n]


def _hypothesis(data, seed, n, tol, rng, n_verify, max_combos):
    """Local minimal-sample fit around one seed pair (RANSAC-style)."""
    gi0, i0, j0 = seed
    t0, Pa0, Pb0, _ = data.groups[gi0]
    qr0, qs0 = Pa0[i0], Pb0[j0]
    dist = angle_dist(data.qr, qr0)
    dist[(data.owner == gi0) & (data.local == i0)] = np.inf
    order = np.argsort(dist)
    order = order[np.isfinite(dist[order])]
    if len(order) < n + 1:
        return None
    base, verify = order[:n], order[n:n + n_verify]

    def lift_r(k):
        return qr0 + wrap_angle(data.qr[k] - qr0)

    cand = [data.groups[data.owner[k]][2] for k in base]
    combos = list(itertools.product(*[range(len(c)) for c in cand]))
    if len(combos) > max_combos:
        idx = rng.choice(len(combos), size=max_combos, replace=False)
        combos = [combos[i] for i in idx]
    Xb = np.vstack([qr0] + [lift_r(k) for k in base])
    best, best_score = None, (-1, np.inf)
    for combo in combos:
        Ys = [qs0] + [qs0 + wrap_angle(cand[m][c] - qs0) for m, c in enumerate(combo)]
        fit = _lstsq_affine(Xb, np.vstack(Ys), cond_max=1e6)
        if fit is None:
            continue
        A, dd = fit
        cnt, err = 0, 0.0
        for k in verify:
            Pb = data.groups[data.owner[k]][2]
            e = np.min(angle_dist(Pb, lift_r(k) @ A.T + dd))
            if e <= tol:
                cnt += 1
                err += e
        score = (cnt, err)
        if cnt > best_score[0] or (cnt == best_score[0] and err < best_score[1]):
            best, best_score = (A, dd), score
    if best is None or best_score[0] < max(1, len(verify) // 2):
        return None
    return best


@dataclass(frozen=True)
class RelationSearch:
    """How :func:`learn_primary_relations` searches and what it accepts.

    ``inlier_tol``: matching tolerance [rad] (wrapped); ``max_rms``: largest accepted RMS
    residual (None: inlier_tol / 4); support >= max(``min_support``, n + 2,
    ``min_support_frac`` * #eligible tau*); coverage (fraction of the candidate q_r that found a
    partner) >= ``min_coverage``; ``snap_tol``: also snap with :func:`snap_relation` (entries of A
    up to ``max_int``), kept only if the snapped RMS stays <= max_rms; budget per Upsilon: at
    most ``max_seeds`` seeds, stopping after ``max_failures`` seeds in a row without an accepted
    relation; a seed's fit is scored on ``n_verify`` further neighbours (None: 2n + 2) over at
    most ``max_combos`` partner choices and refined ``refine_iters`` times; two maps with the same
    Upsilon claiming more than ``overlap_frac`` of the same pairs contradict each other.
    """

    inlier_tol: float = 0.1
    max_rms: Optional[float] = None
    min_support: Optional[int] = None
    min_support_frac: float = 0.2
    snap_tol: Optional[float] = None
    max_int: int = 2
    max_seeds: int = 300
    n_verify: Optional[int] = None
    max_combos: int = 128
    refine_iters: int = 4
    overlap_frac: float = 0.3
    min_coverage: float = 0.5
    max_failures: int = 40


def learn_primary_relations(level_sets, config=RelationSearch(), *, lower=None, upper=None, rng=None):
    """Learn primary relations q_s = A q_r + d (Eq. 8, N = I, M = -A) from level sets.

    ``level_sets``: one entry per tau* -- a dict Upsilon -> configurations in
    L'(Upsilon tau*) (e.g. ``SymmetryDiscovery.level_sets()`` or its results).
    For every relation sign pattern Upsilon the candidate pairs are
    (q_r in L'(a tau*), q_s in L'(a Upsilon tau*)) for all a and all tau*.
    The matching problem is solved RANSAC-style: a seed pair plus its n nearest
    q_r neighbours (all partner choices enumerated) gives a minimal exact fit,
    scored on the next neighbours; then, alternately, every q_r is matched to
    its nearest partner within the inlier tolerance (wrapped) and A, d are refitted by
    multiple linear regression (least squares over all matched pairs of all
    tau*).  Accepted under the rules of ``config`` (:class:`RelationSearch`): a primary
    relation must hold for every tau*, whereas locally-affine fits of secondary symmetries
    only catch some pairs by chance, hence the coverage test.  Contradicting candidates: the
    better supported (then lower RMS) is kept, the other goes to ``rejected``.  Never raises on
    bad data; an empty result carries ``reason``.  ``lower``/``upper`` (joint limits, optional):
    the coverage then counts only the q_r whose partner A q_r + d lies inside them -- a
    relation cannot be observed where its partner is out of range, and on a robot whose range
    is not invariant most relations would otherwise fail the coverage test.
    """
    rng = rng if rng is not None else np.random.default_rng(0)
    res = RelationLearningResult()
    try:
        sets, n = _normalise_level_sets(level_sets)
    except (ValueError, TypeError) as exc:
        res.reason = f'bad input: {exc}'
        return res
    res.n_tau = len(sets)
    if n is None:
        res.reason = 'no configurations in the level sets'
        return res
    if len(sets) < n + 2:
        res.reason = f'too few tau* ({len(sets)}); need at least n + 2 = {n + 2} for a regression'
        return res
    cfg = config
    max_rms = cfg.inlier_tol / 4 if cfg.max_rms is None else cfg.max_rms
    accepted = []   # (rel, keyset)
    for ups in sign_patterns(n):
        ups = tuple(int(u) for u in ups)
        data = _PairData(sets, ups)
        if not data.groups:
            continue
        need = max(n + 2, cfg.min_support or 0, int(math.ceil(cfg.min_support_frac * len(data.tids))))
        if len(data.tids) < need:
            res.rejected.append((None, f'Upsilon={ups}: only {len(data.tids)} tau* with pairs, need {need}'))
            continue
        cands = _search(data, ups, n, need, max_rms, cfg, rng, res.rejected, lower, upper)
        accepted.extend(resolve_contradictions(cands, cfg.overlap_frac, res.rejected))
    accepted.sort(key=lambda c: (-c[0].support, c[0].rms))
    res.raw = [c[0] for c in accepted]
    res.relations = list(res.raw) if cfg.snap_tol is None else _snapped(res.raw, sets, max_rms, cfg)
    if not res.relations:
        res.reason = ('no relation with enough support and small residual'
                      + (f' ({len(res.rejected)} candidates rejected)' if res.rejected else ''))
    return res


def _search(data, ups, n, need, max_rms, cfg, rng, rejected, lower, upper):
    """Candidate relations of one Upsilon, each with its set of matched pairs (RANSAC-style seeds)."""
    n_verify = 2 * n + 2 if cfg.n_verify is None else cfg.n_verify
    seeds = [(gi, i, j) for gi, (t, Pa, Pb, same) in enumerate(data.groups)
             for i in range(len(Pa)) for j in range(len(Pb))
             if not (same and angle_dist(Pa[i], Pb[j]) < 1e-9)]
    explained, cands, fails = set(), [], 0
    for s in rng.permutation(len(seeds))[:cfg.max_seeds]:
        seed = seeds[s]
        if seed in explained:
            continue
        if fails >= cfg.max_failures:
            break
        fails += 1
        fit = _fit_from_seed(data, seed, n, n_verify, cfg, rng)
        if fit is None:
            continue
        A, dd = fit
        X, Y, T, keys, R = data.match(A, dd, cfg.inlier_tol)
        if len(X) == 0:
            continue
        explained.update(keys)
        rel = PrimaryRelation(ups, A, dd, rms=float(np.sqrt(np.mean(R ** 2))), support=len(set(T.tolist())),
                              n_pairs=len(X))
        rel.coverage = len(X) / max(1, data.n_observable(A, dd, lower, upper))
        if rel.is_identity(tol=1e-3) or any(rel.same_map(c[0], tol=1e-3) for c in cands):
            continue
        why = _refusal(rel, X, Y, need, max_rms, cfg)
        if why:
            rejected.append((rel, why))
            continue
        cands.append((rel, set(keys)))
        fails = 0
    return cands


def _fit_from_seed(data, seed, n, n_verify, cfg, rng):
    """A minimal fit around the seed pair, refined by matching and refitting; (A, d) or None."""
    hyp = _hypothesis(data, seed, n, cfg.inlier_tol, rng, n_verify, cfg.max_combos)
    if hyp is None:
        return None
    A, dd = hyp
    for _ in range(cfg.refine_iters):
        X, Y, T, keys, _R = data.match(A, dd, cfg.inlier_tol)
        fit = _lstsq_affine(X, Y) if len(X) else None
        if fit is None:
            return None
        A, dd = fit
    return A, dd


def _refusal(rel, X, Y, need, max_rms, cfg):
    """Why a candidate relation is not accepted ('' if it is)."""
    if _lstsq_affine(X, Y) is None:
        return 'degenerate regression (rank-deficient design)'
    if rel.support < need:
        return f'support {rel.support} < {need} tau*'
    if rel.coverage < cfg.min_coverage:
        return f'coverage {rel.coverage:.2f} < {cfg.min_coverage:.2f} of the q_r'
    if rel.rms > max_rms:
        return f'rms {rel.rms:.3g} > {max_rms:.3g}'
    return ''


def _snapped(raw, sets, max_rms, cfg):
    """The raw relations snapped to the exact form where the snapped one still fits (else kept raw)."""
    out = []
    for r in raw:
        sn = snap_relation(r, cfg.snap_tol, cfg.max_int)
        if sn.exact:
            X, Y, T, keys, R = _PairData(sets, sn.upsilon).match(sn.A, sn.d, cfg.inlier_tol)
            if len(R) and np.sqrt(np.mean(R ** 2)) <= max_rms:
                sn.rms, sn.support, sn.n_pairs = float(np.sqrt(np.mean(R ** 2))), len(set(T.tolist())), len(R)
            else:
                sn = r
        if not any(sn.same_map(o, 1e-9) for o in out):
            out.append(sn)
    return out


def resolve_contradictions(candidates, overlap_frac=0.3, rejected=None):
    """Keep one of every group of contradicting candidate relations.

    ``candidates``: list of (PrimaryRelation, set of matched-pair keys).  Two
    relations with the same Upsilon but different maps contradict if they claim
    the same matched pairs: |keys1 & keys2| > overlap_frac * min(|keys1|,
    |keys2|).  The better supported one (more tau*, then lower RMS) is kept;
    the others are appended to ``rejected`` as (relation, reason).
    """
    order = sorted(candidates, key=lambda c: (-c[0].support, c[0].rms))
    kept = []
    for rel, keys in order:
        clash = None
        for krel, kkeys in kept:
            if krel.upsilon != rel.upsilon:
                continue
            ov = len(keys & kkeys)
            if ov > overlap_frac * max(1, min(len(keys), len(kkeys))):
                clash = krel
                break
        if clash is None:
            kept.append((rel, keys))
        elif rejected is not None:
            rejected.append((rel, f'contradicts a better supported relation (support {clash.support} '
                                  f'vs {rel.support}, same Upsilon={rel.upsilon}, shared pairs)'))
    return kept


def relations_to_publish(relations, require_exact=True, close=True):
    """What discovery publishes of the relations it learned.

    ``require_exact``: only relations that snapped to the exact form (integer A, d a
    multiple of pi); an unusable set (:func:`check_relations`) gives none; ``close``: the
    group the (exact) relations generate, without the identity (a generator keeps its own
    record where it is a member).  Returns (relations, inexact ones dropped, problems).
    """
    rels = list(relations)
    dropped = [r for r in rels if not r.exact] if require_exact else []
    rels = [r for r in rels if r.exact] if require_exact else rels
    problems = check_relations(rels)
    if problems:
        return [], dropped, problems
    if rels and close and all(r.exact for r in rels):
        rels = [next((r for r in rels if r.same_map(g, 1e-9)), g) for g in close_group(rels) if not g.is_identity()]
    return rels, dropped, []
