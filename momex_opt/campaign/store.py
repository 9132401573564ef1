"""The campaign folder: the spec, a partitioned Parquet dataset, the manifest.

Layout
------
::

    OUT/
      campaign.json                 the spec, its hash and the columns (written first)
      data/block-000000.parquet     runs 0 .. B-1, sorted by run (B = block_size)
      data/block-000001.parquet     runs B .. 2B-1, ...
      manifest.json                 written last: the campaign is finished

A block file is written only when all its runs are done, to a hidden temporary name and
then linked into place (:func:`momex_opt.results.write_atomic`): a kill never leaves a
half file under a block's name (readers of the dataset skip the hidden temporaries).
A block file never replaces another. Every block carries Parquet page checksums and, in
its metadata, the spec hash of its campaign and its block number: a resume (and
:func:`read_table`) reads each block whole, verifying them, so a damaged block or one
copied from another campaign is refused, naming the file, never read as results.
"""

import hashlib
import json
from pathlib import Path

import numpy as np

from ..exceptions import InputError
from ..results import write_atomic, write_json
from .runner import columns

SPEC_NAME = "campaign.json"
DATA_DIR = "data"
MANIFEST_NAME = "manifest.json"

#: Parquet key-value metadata of a block file: the spec hash of its campaign and its
#: block number (a block copied from another campaign is not trusted).
BLOCK_HASH_KEY = "momex_opt.campaign.spec_hash"
BLOCK_KEY = "momex_opt.campaign.block"

_ARROW = {"int": "int64", "float": "float64", "bool": "bool_", "str": "string"}


def schema(campaign):
    """The pyarrow schema of the campaign's rows."""
    import pyarrow as pa

    return pa.schema([(name, getattr(pa, _ARROW[kind])()) for name, kind in columns(campaign)])


def block_name(block):
    """File name of block ``block``."""
    return f"block-{block:06d}.parquet"


def block_runs(campaign, block):
    """``range`` of the run indices in ``block``."""
    B = campaign.block_size
    return range(block * B, min((block + 1) * B, campaign.total_runs))


def nblocks(campaign):
    """Number of blocks of the campaign."""
    return -(-campaign.total_runs // campaign.block_size)


def write_block(folder, campaign, block, rows):
    """Write a complete block (its rows, any order) atomically as a new file; returns the path."""
    import pyarrow as pa
    import pyarrow.parquet as pq

    rows = sorted(rows, key=lambda r: r["run"])
    want = list(block_runs(campaign, block))
    if [r["run"] for r in rows] != want:
        raise ValueError(f"block {block}: rows {[r['run'] for r in rows]} are not runs {want}")
    table = pa.Table.from_pylist(rows, schema=schema(campaign).with_metadata(
        {BLOCK_HASH_KEY: campaign.spec_hash, BLOCK_KEY: str(block)}))
    sink = pa.BufferOutputStream()
    pq.write_table(table, sink, write_page_checksum=True)
    return write_atomic(Path(folder) / DATA_DIR / block_name(block), sink.getvalue().to_pybytes())


def completed_blocks(folder, campaign):
    """Blocks already written in ``folder``, checked: ``{block: path}``.

    Raises
    ------
    InputError
        A block file that is not one of this campaign's (a wrong name, wrong runs or
        columns): the folder was changed by hand and is not resumed.
    """
    data = Path(folder) / DATA_DIR
    out = {}
    if not data.is_dir():
        return out
    names = {block_name(b): b for b in range(nblocks(campaign))}
    want_schema = schema(campaign)
    for path in sorted(data.iterdir()):
        if path.name.startswith("."):
            continue                     # a temporary of a write that was killed
        if path.name not in names:
            raise InputError(f"{path}: not a block file of this campaign (expected "
                             f"block-NNNNNN.parquet, 0..{nblocks(campaign) - 1})", field="out")
        b = names[path.name]
        table = _read_block(path)
        runs = table.column("run").to_pylist()
        if not table.schema.equals(want_schema) or runs != list(block_runs(campaign, b)):
            raise InputError(f"{path}: holds other runs or columns than block {b} of this "
                             f"campaign", field="out")
        meta = table.schema.metadata or {}
        if meta.get(BLOCK_HASH_KEY.encode()) != campaign.spec_hash.encode() \
                or meta.get(BLOCK_KEY.encode()) != str(b).encode():
            raise InputError(f"{path}: not written by this campaign (its spec hash "
                             f"{meta.get(BLOCK_HASH_KEY.encode(), b'none').decode()[:12]}... "
                             f"is not {campaign.spec_hash[:12]}...); remove it to recompute "
                             f"its runs", field="out")
        out[b] = path
    return out


def _read_block(path):
    """A block file read whole with its page checksums verified (InputError if not)."""
    import pyarrow.parquet as pq

    try:
        return pq.read_table(path, page_checksum_verification=True)
    except Exception as e:
        raise InputError(f"{path}: unreadable or corrupted block file ({type(e).__name__}: "
                         f"{e}); remove it to recompute its runs", field="out") from None


def remove_temporaries(folder):
    """Delete the hidden temporaries that killed block writes left in ``data/``."""
    data = Path(folder) / DATA_DIR
    if data.is_dir():
        for path in data.glob(".block-*.tmp"):
            path.unlink(missing_ok=True)


def hash_spec(spec):
    """The :attr:`Campaign.spec_hash` of a :meth:`Campaign.to_dict` (or of the ``spec``
    stored in a folder's ``campaign.json``, to check it was not edited): SHA-256 of its
    canonical JSON with the problem reduced to its content hash."""
    d = dict(spec)
    d["problem"] = {"sha256": (d.get("problem") or {}).get("sha256")}
    text = json.dumps(d, sort_keys=True, separators=(",", ":"))
    return hashlib.sha256(text.encode()).hexdigest()


def _read_json(path):
    """A JSON object (dict) file of a campaign folder; InputError naming it otherwise."""
    try:
        obj = json.loads(Path(path).read_text(encoding="utf-8"))
    except (OSError, UnicodeDecodeError, ValueError) as e:
        raise InputError(f"{path}: unreadable ({type(e).__name__}: {e}); the campaign folder "
                         f"was changed by hand", field="out") from None
    if not isinstance(obj, dict):
        raise InputError(f"{path}: not a JSON object; the campaign folder was changed by "
                         f"hand", field="out")
    return obj


def read_spec(folder):
    """The stored ``campaign.json`` of ``folder`` (dict), checked: its ``spec`` hashes to
    its ``spec_hash`` and its ``points`` are the grid of its sweep.

    Raises
    ------
    InputError
        Unreadable, or edited by hand (the message names the file).
    """
    import itertools

    path = Path(folder) / SPEC_NAME
    stored = _read_json(path)
    spec = stored.get("spec")
    try:
        ok = isinstance(spec, dict) and hash_spec(spec) == stored.get("spec_hash")
        sweep = spec["sweep"] if ok else []
        keys = [k for k, _ in sweep]
        points = [{k: float(v) for k, v in zip(keys, values)}
                  for values in itertools.product(*(v for _, v in sweep))]
        ok = ok and stored.get("points") == points and isinstance(stored.get("columns"), list)
    except (TypeError, ValueError, KeyError, AttributeError):
        ok = False
    if not ok:
        raise InputError(f"{path}: its spec does not match its spec_hash (or its points "
                         f"their sweep): the file was edited by hand and is not trusted",
                         field="out")
    return stored


def read_manifest(folder, stored):
    """The ``manifest.json`` of ``folder`` (None if absent), checked against the stored
    spec: same spec hash and run count (InputError naming the file otherwise)."""
    path = Path(folder) / MANIFEST_NAME
    if not path.is_file():
        return None
    m = _read_json(path)
    spec = stored["spec"]
    total = spec["runs"] * len(stored["points"])
    if m.get("spec_hash") != stored["spec_hash"] or m.get("runs_total") != total:
        raise InputError(f"{path}: spec hash {str(m.get('spec_hash'))[:12]}... / "
                         f"{m.get('runs_total')} runs, but {SPEC_NAME} holds "
                         f"{stored['spec_hash'][:12]}... / {total} runs: edited by hand, not "
                         f"trusted", field="out")
    return m


def check_complete(folder, runs, total):
    """Raise InputError unless the block files of a finished folder hold runs 0..total-1."""
    want = list(range(total))
    if runs != want:
        missing = sorted(set(want) - set(runs))
        raise InputError(f"{folder}: finished (manifest.json) but its block files hold "
                         f"{len(runs)} of {total} runs (missing {missing[:10]}"
                         f"{'...' if len(missing) > 10 else ''}): a block was removed or "
                         f"changed by hand; the folder is not trusted", field="out")


def prepare(folder, campaign, resume):
    """Check ``folder`` for ``campaign`` and create what is missing.

    Returns
    -------
    str
        ``"new"``, ``"resume"`` (an unfinished campaign with the same spec hash) or
        ``"finished"`` (the same campaign, already complete: nothing is written).

    Raises
    ------
    InputError
        The folder holds a different campaign (another spec hash), an unfinished one and
        ``resume`` is False, or files that are not a campaign's.
    """
    folder = Path(folder)
    spec = folder / SPEC_NAME
    if folder.exists() and not folder.is_dir():
        raise InputError(f"out = {str(folder)!r}: a file, not a folder", field="out")
    if spec.is_file():
        stored = read_spec(folder)
        if stored.get("spec_hash") != campaign.spec_hash:
            raise InputError(f"out = {str(folder)!r} holds another campaign (spec hash "
                             f"{str(stored.get('spec_hash'))[:12]}..., this one "
                             f"{campaign.spec_hash[:12]}...): choose a new folder; a "
                             f"campaign folder is never overwritten", field="out")
        if read_manifest(folder, stored) is not None:
            blocks = completed_blocks(folder, campaign)
            check_complete(folder, [i for b in sorted(blocks) for i in block_runs(campaign, b)],
                           campaign.total_runs)
            return "finished"
        if not resume:
            raise InputError(f"out = {str(folder)!r} holds this campaign, unfinished: resume "
                             f"it (resume=True, --resume) or choose a new folder",
                             field="out")
        (folder / DATA_DIR).mkdir(exist_ok=True)
        return "resume"
    if folder.is_dir() and any(folder.iterdir()):
        raise InputError(f"out = {str(folder)!r} exists and is not a campaign folder (no "
                         f"{SPEC_NAME}): choose a new or empty folder", field="out")
    try:
        folder.mkdir(parents=True, exist_ok=True)
        (folder / DATA_DIR).mkdir(exist_ok=True)
    except OSError as e:
        raise InputError(f"out = {str(folder)!r}: cannot create the campaign folder "
                         f"({type(e).__name__}: {e.strerror or e})", field="out") from None
    write_json(spec, {"spec_hash": campaign.spec_hash, "name": campaign.name,
                      "title": campaign.title, "spec": campaign.to_dict(),
                      "points": [{k: float(v) for k, v in p.items()} for p in campaign.points],
                      "columns": [[n, k] for n, k in columns(campaign)]})
    return "new"


def read_table(folder):
    """Every block file of ``folder`` as one pyarrow Table sorted by run."""
    import pyarrow as pa

    data = Path(folder) / DATA_DIR
    paths = sorted(p for p in data.glob("block-*.parquet")) if data.is_dir() else []
    if not paths:
        return None
    table = pa.concat_tables([_read_block(p).replace_schema_metadata(None) for p in paths])
    order = np.argsort(np.asarray(table.column("run").to_pylist()), kind="stable")
    return table.take(order)
