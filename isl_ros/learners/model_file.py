"""The model file of every learner (on-disk format, atomic writes, validation on load) and the
input checks all learners share.

File format (version 1): a NumPy ``.npz`` archive written atomically (temporary
file in the same directory, fsync, ``os.replace``).  Entry ``header`` holds a
JSON document ``{"format": "isl_ros.learner", "version": 1, "kind": ...,
"hyper": {...}, "meta": {...}}``; every other entry is a state array of the
learner.  Pickle is never used (``allow_pickle=False``).
"""
import io
import json
import os
import tempfile
import zipfile

import numpy as np

FORMAT = 'isl_ros.learner'
VERSION = 1


def check_X(X, n_in, name='X'):
    """``X`` as a finite float array of shape (N, n_in); ValueError otherwise."""
    X = np.asarray(X, dtype=float)
    if X.ndim != 2 or X.shape[1] != n_in:
        raise ValueError(f'{name} must have shape (n_samples, {n_in}), got {X.shape}')
    if not np.all(np.isfinite(X)):
        raise ValueError(f'{name} contains NaN or infinite values')
    return X


def check_fit_args(X, y, sample_weight, n_in, n_out):
    """Validate ``partial_fit`` arguments; returns (X, y, w) as float arrays."""
    X = check_X(X, n_in, 'X')
    y = check_X(y, n_out, 'y')
    if y.shape[0] != X.shape[0]:
        raise ValueError(f'X has {X.shape[0]} rows but y has {y.shape[0]}')
    if sample_weight is None:
        w = np.ones(X.shape[0])
    else:
        w = np.asarray(sample_weight, dtype=float)
        if w.ndim == 0:
            w = np.full(X.shape[0], float(w))
        if w.shape != (X.shape[0],):
            raise ValueError(f'sample_weight must be a scalar or have shape ({X.shape[0]},), got {w.shape}')
        if not np.all(np.isfinite(w)):
            raise ValueError('sample_weight contains NaN or infinite values')
        if np.any(w < 0):
            raise ValueError('sample_weight must be non-negative')
    return X, y, w


def check_vector(v, n, name):
    """``v`` as a finite float vector of length n (a scalar is broadcast)."""
    v = np.asarray(v, dtype=float)
    if v.ndim == 0:
        v = np.full(n, float(v))
    if v.shape != (n,):
        raise ValueError(f'{name} must have shape ({n},), got {v.shape}')
    if not np.all(np.isfinite(v)):
        raise ValueError(f'{name} contains NaN or infinite values')
    return v


def save_npz(path, kind, hyper, meta, arrays):
    """Write ``arrays`` plus the JSON header atomically to ``path``."""
    header = {'format': FORMAT, 'version': VERSION, 'kind': kind,
              'hyper': hyper, 'meta': dict(meta or {})}
    try:
        text = json.dumps(header, allow_nan=False)
    except (TypeError, ValueError) as exc:
        raise ValueError(f'meta/hyper-parameters must be JSON serialisable: {exc}') from None
    path = os.fspath(path)
    directory = os.path.dirname(os.path.abspath(path))
    fd, tmp = tempfile.mkstemp(prefix='.' + os.path.basename(path) + '.', suffix='.tmp', dir=directory)
    try:
        with os.fdopen(fd, 'wb') as fh:
            np.savez(fh, header=np.array(text), **arrays)
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, path)
    except BaseException:
        if os.path.exists(tmp):
            os.unlink(tmp)
        raise


def read_npz(path, kind=None):
    """Read a learner file; returns (header, arrays).

    Raises ValueError for a file that is not a learner file, is corrupt, has
    another format version, or (if ``kind`` is given) holds another kind.
    """
    path = path if isinstance(path, ModelBytes) else os.fspath(path)
    try:
        with np.load(path, allow_pickle=False) as data:
            arrays = {k: data[k] for k in data.files}
    except FileNotFoundError:
        raise
    except (OSError, ValueError, zipfile.BadZipFile, EOFError, KeyError) as exc:
        raise ValueError(f'{path}: not a readable learner file ({exc})') from None
    if 'header' not in arrays:
        raise ValueError(f'{path}: not a learner file (no header)')
    try:
        header = json.loads(str(arrays.pop('header')))
    except (TypeError, ValueError) as exc:
        raise ValueError(f'{path}: corrupt learner header ({exc})') from None
    if not isinstance(header, dict) or header.get('format') != FORMAT:
        raise ValueError(f'{path}: not an {FORMAT} file')
    if header.get('version') != VERSION:
        raise ValueError(f"{path}: format version {header.get('version')!r} is not supported "
                         f'(this code reads version {VERSION})')
    if kind is not None and header.get('kind') != kind:
        raise ValueError(f"{path}: holds a learner of kind {header.get('kind')!r}, expected {kind!r}")
    return header, arrays


class ModelBytes(io.BytesIO):
    """A model file's bytes (e.g. received on ``wire.LEARNED_MODEL``), accepted wherever a path is
    (:func:`read_npz`, ``load_learner``): the same validation as a file; ``name`` stands for the
    path in error messages."""

    def __init__(self, data, name='<model bytes>'):
        super().__init__(bytes(data))
        self.name = name

    def __str__(self):
        return self.name


def require_arrays(path, arrays, shapes):
    """Check that every named state array exists with the expected shape."""
    for name, shape in shapes.items():
        if name not in arrays:
            raise ValueError(f'{path}: corrupt learner file (missing {name!r})')
        a = arrays[name]
        if a.ndim != len(shape) or any(s is not None and s != d for s, d in zip(shape, a.shape)):
            raise ValueError(f'{path}: corrupt learner file ({name!r} has shape {a.shape})')
        if a.dtype.kind == 'f' and not np.all(np.isfinite(a)):
            raise ValueError(f'{path}: corrupt learner file ({name!r} has NaN/inf)')


class Persistent:
    """Explicit save/load shared by the learners (``kind``, ``get_params``,
    ``_arrays`` and ``_restore`` are the learner's own)."""

    kind = None
    meta = {}

    def save(self, path, meta=None):
        """Write the model atomically to ``path`` (npz + JSON header with ``meta``)."""
        save_npz(path, self.kind, self.get_params(), meta, self._arrays())
        self.meta = dict(meta or {})

    @classmethod
    def load(cls, path):
        """Read a model written by :meth:`save`; ``.meta`` holds the stored meta dict."""
        header, arrays = read_npz(path, cls.kind)
        return cls._from_parts(path, header, arrays)

    @classmethod
    def _from_parts(cls, path, header, arrays):
        try:
            model = cls(**header['hyper'])
        except (TypeError, ValueError, KeyError) as exc:
            raise ValueError(f'{path}: corrupt hyper-parameters ({exc})') from None
        model._restore(path, arrays)
        model.meta = header.get('meta', {})
        return model
