"""An index built in shards of bounded memory, resumable after a kill, merged into one on-disk file.

Beside the output `<name>.faiss`, the folder `<name>.faiss.build/` holds `state.json` (what is being built),
`trained.faiss` + `resolved.json` (the trained, empty index) and one `shard-NNNNN.faiss` per finished shard of
`shard_rows` references, each written atomically. Run again with the same descriptors and settings, a killed
build reuses the training and the finished shards, whatever the thread count of either process (training
and adding are single-threaded, `vpr_night.faiss_index`); one interrupted under other faiss or numpy versions
starts over, saying so. The merge moves the shards one at a time into the trained
index (faiss `merge_from`: RAM holds the codes of the whole index and one shard, never the float descriptors) and
writes the result atomically; the build folder is then removed. Queries memory-map the file (`read_index`).
"""

from __future__ import annotations

import dataclasses
import math
import shutil
from collections.abc import Callable
from pathlib import Path

from adfa.core.errors import UserError
from adfa.core.fileio import read_json, write_json
from vpr_night.faiss_index import add_rows, build_env, index_info, save_index, train_index
from vpr_night.index_spec import IndexParams, Resolved

SHARD_BYTES = 1 << 30


def default_shard_rows(dim: int) -> int:
    """References per shard: 1 GiB of float32 descriptors."""
    return max(1, SHARD_BYTES // (4 * dim))


def _resume(work: Path, state: dict, log: Callable[[str], None]):
    """(trained index, Resolved) from an interrupted build of the same `state`, else None (the folder cleared)."""
    import faiss

    trained, resolved = work / "trained.faiss", work / "resolved.json"
    old = read_json(work / "state.json") if (work / "state.json").is_file() else None
    if old is not None and old != state and {**old, "build_env": state["build_env"]} == state:
        log(f"{work}: starting the index build over: the interrupted one ran with "
            f"{_env_text(old.get('build_env', {}))}, this one runs with {_env_text(state['build_env'])} "
            "(their indices would differ)")
    elif old == state and resolved.is_file() and trained.is_file():
        done = len(list(work.glob("shard-*.faiss")))
        log(f"{work}: resuming the index build after {done} finished shard(s)")
        return faiss.read_index(str(trained)), Resolved(**read_json(resolved))
    shutil.rmtree(work, ignore_errors=True)
    return None


def _env_text(env: dict) -> str:
    return ", ".join(f"{name} {value}" for name, value in env.items()) or "unrecorded versions"


def build_sharded(out: Path, descriptors, params: IndexParams, key: str, shard_rows: int | None = None,
                  progress: bool = False, log: Callable[[str], None] = print) -> tuple[object, dict]:
    """Build the index of `descriptors` (N x d; memory-mapped is fine) described by `key` into `out`.

    Returns (the merged index, its info)."""
    import faiss
    from tqdm import tqdm

    n, dim = descriptors.shape
    shard_rows = default_shard_rows(dim) if shard_rows is None else shard_rows
    if shard_rows < 1:
        raise UserError(f"--shard-size must be at least 1, got {shard_rows}")
    work = out.with_name(out.name + ".build")
    state = {"key": key, "params": dataclasses.asdict(params), "count": n, "dim": dim, "shard_rows": shard_rows,
             "build_env": build_env()}
    resumed = _resume(work, state, log)
    if resumed is None:
        index, res = train_index(descriptors, params)
        save_index(index, work / "trained.faiss")
        write_json(work / "resolved.json", dataclasses.asdict(res))
        write_json(work / "state.json", state)
    else:
        index, res = resumed
    shards = [work / f"shard-{s:05d}.faiss" for s in range(math.ceil(n / shard_rows))]
    for s, path in enumerate(tqdm(shards, desc=f"index {res.kind}", unit="shard", disable=not progress)):
        if not path.exists():
            index.reset()
            add_rows(index, descriptors, s * shard_rows, min(n, (s + 1) * shard_rows))
            save_index(index, path)
    index = faiss.read_index(str(work / "trained.faiss"))   # as read from disk, of the shards' exact type
    for path in shards:
        index.merge_from(faiss.read_index(str(path)), 0)      # one shard in RAM at a time; merge_from empties it
    save_index(index, out)
    shutil.rmtree(work)
    return index, index_info(res, index, n)
